"""`einet synth`: generate the synthetic world as a nuScenes-format dataroot."""

from __future__ import annotations

import json

from .common import add_workers_arg


def register(sub) -> None:
    p = sub.add_parser("synth", help="write a synthetic nuScenes-format dataset (tables, maps, LiDAR, images)",
                       description="Generate the synthetic world: a procedural city per location, driven on "
                                   "many dates and sensed by six cameras and a 32-beam LiDAR, written in the "
                                   "nuScenes layout. Same preset and seed give the same bytes; an existing "
                                   "identical world in --out is reused.")
    p.add_argument("--out", required=True, help="folder to write the dataset into (its dataroot)")
    p.add_argument("--preset", default="tiny", choices=["tiny", "small", "medium", "medium-singapore"],
                   help="tiny: one location, for tests; small: four locations, the demo's data; medium: boston-seaport "
                        "with 48 logs, 96 scenes and traffic, the learning study's data; medium-singapore: the three "
                        "Singapore locations at medium's density (80 scenes), the study's zero-shot generalisation "
                        "(Table III) (default: tiny)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--metadata-only", action="store_true", help="write the tables and maps only, no sensor files")
    p.add_argument("--scale", choices=["preset", "trainval"], default="preset",
                   help="trainval: nuScenes v1.0-trainval size (850 scenes, ~34k keyframes); "
                        "needs --metadata-only")
    p.add_argument("--image-size", metavar="WxH", help="camera resolution, e.g. 480x270 (default: the preset's)")
    add_workers_arg(p, pool=True)
    p.add_argument("--force", action="store_true",
                   help="write the world anew, replacing the one in --out (without it the same world is reused and "
                        "another one refused)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import EINetError
    from ..synth import generate

    overrides = {}
    if args.image_size:
        try:
            w, h = (int(v) for v in args.image_size.lower().split("x"))
        except ValueError:
            raise EINetError(f"--image-size must look like 480x270, got {args.image_size!r}") from None
        overrides.update(image_width=w, image_height=h)
    preset = "trainval" if args.scale == "trainval" else args.preset
    if preset == "trainval" and not args.metadata_only:
        raise EINetError("--scale trainval needs --metadata-only (sensor files at that scale would take hours here)")
    manifest = generate(args.out, preset=preset, seed=args.seed, metadata_only=args.metadata_only,
                        workers=args.workers, force=args.force, progress=not args.quiet, **overrides)
    summary = {k: manifest[k] for k in ("preset", "seed", "version", "logs", "scenes", "keyframes", "seconds")}
    print(json.dumps(summary))
    return 0
