"""Load a trainval-scale table set with einet's reader and with nuscenes-devkit's NuScenes().

Each loader runs in a fresh process (best of --repeat), timing from the import to a usable index and
reading the process's peak resident memory. Target: at least 3x faster, at most 1/3 the memory.

    python benchmarks/reader_vs_devkit.py [--dataroot DIR]   # default: generates the metadata-only world
"""

from __future__ import annotations

import argparse

from harness import dataroot_or_world, measure_in_subprocess, print_table, save

_TEMPLATE = """
import json, resource, time
t = time.perf_counter()
{body}
seconds = time.perf_counter() - t
print(json.dumps({{"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "keyframes": n}}))
"""
EINET = """
from einet.nuscenes import NuScenesReader
r = NuScenesReader({root!r}, {version!r})
n = len(r)
"""
EINET_FRAMES = EINET + "n = len(r.frames())\n"
DEVKIT = """
from nuscenes.nuscenes import NuScenes
nusc = NuScenes({version!r}, {root!r}, verbose=False)
n = len(nusc.sample)
"""


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataroot", help="nuScenes-format dataroot (default: a fresh trainval-scale synthetic one)")
    parser.add_argument("--version", default="v1.0-trainval")
    parser.add_argument("--repeat", type=int, default=1, help="runs per loader, best kept (default: 1)")
    args = parser.parse_args(argv)
    with dataroot_or_world(args.dataroot, "trainval", metadata_only=True) as dataroot:
        return run(dataroot, args.version, args.repeat)


def run(dataroot: str, version: str, repeat: int) -> dict:
    results = {}
    for name, body in (("einet reader", EINET), ("einet reader + Frame objects", EINET_FRAMES),
                       ("nuscenes-devkit NuScenes()", DEVKIT)):
        code = _TEMPLATE.format(body=body.format(root=dataroot, version=version))
        runs = [measure_in_subprocess(code) for _ in range(repeat)]
        results[name] = min(runs, key=lambda r: r["seconds"])
    ref = results["nuscenes-devkit NuScenes()"]
    rows = [[name, r["keyframes"], f"{r['seconds']:.2f}", f"{r['peak_mb']:.0f}",
             f"{ref['seconds'] / r['seconds']:.2f}x", f"{r['peak_mb'] / ref['peak_mb']:.2f}"]
            for name, r in results.items()]
    print_table(f"Loading {dataroot} ({version}), best of {repeat}",
                ["loader", "keyframes", "seconds", "peak MB", "speed-up vs devkit", "memory vs devkit"], rows)
    path = save("reader_vs_devkit", {"dataroot": dataroot, "version": version, "results": results})
    print(f"\nwritten {path}")
    return results


if __name__ == "__main__":
    main()
