"""`einet info`: what a dataroot holds, per location (read with einet's own reader)."""

from __future__ import annotations

from collections import Counter, defaultdict

from .common import add_dataroot_args


def register(sub) -> None:
    p = sub.add_parser("info", help="summarise a nuScenes-format dataroot: scenes, keyframes, dates per location",
                       description="Read a nuScenes-format dataroot with einet's reader and print, per location, "
                                   "the number of logs, scenes and keyframes and the span of dates.")
    add_dataroot_args(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..nuscenes import NuScenesReader

    reader = NuScenesReader(args.dataroot, args.version)
    frames = reader.frames()
    per_loc = Counter(f.location for f in frames)
    scenes = Counter(s.location for s in reader.scenes)
    logs, dates = defaultdict(set), defaultdict(set)
    for s in reader.scenes:
        logs[s.location].add(s.log_token)
        dates[s.location].add(s.date)
    print(f"{'location':<26} {'logs':>5} {'scenes':>7} {'keyframes':>10}  dates")
    for loc in sorted(per_loc):
        d = sorted(dates[loc])
        print(f"{loc:<26} {len(logs[loc]):>5} {scenes[loc]:>7} {per_loc[loc]:>10}  {d[0]} .. {d[-1]}")
    print(f"{'total':<26} {sum(len(v) for v in logs.values()):>5} {len(reader.scenes):>7} {len(frames):>10}")
    return 0
