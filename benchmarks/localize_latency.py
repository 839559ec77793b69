"""Live localization latency per model and preset: `einet localize`'s per-stage p50 / p99 (decode, preprocess,
model, search, total) for one scene of the tiny synthetic world replayed frame by frame from its sensor
files against a map of other scenes, on this CPU.

The reference row is OverlapTransformer's tiny preset (the simplest learned model); beside it EINet's tiny,
CPU and paper presets. Latency does not depend on the weights, so learned models run at their (random)
initialisation (`pretrained=False` for the paper preset: no ImageNet weights are needed to time it), and it
hardly depends on the map's size at these sizes (benchmarks/map_scale.py measures search alone up to 1e7).

    python benchmarks/localize_latency.py [--models ot:tiny,einet:tiny,einet:cpu,einet:paper] [--threads 2]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from harness import print_table, save

STAGES = ("decode", "preprocess", "model", "search", "total")


def measure(world: Path, work: Path, name: str, preset: str, map_scenes: list[str], scene: str) -> dict:
    from einet.models import model_class
    from einet.nuscenes import NuScenesReader
    from einet.online import FrameSelection, PlaceRecognizer
    from einet.online.localize import localize_scene

    overrides = {"pretrained": False} if model_class(name).pretrainable else {}
    recognizer = PlaceRecognizer.from_model(name, preset, **overrides)
    place_map = recognizer.build_map(world, "v1.0-trainval", work / f"map-{name}-{preset}",
                                     FrameSelection(scenes=map_scenes))
    result = localize_scene(recognizer, place_map, NuScenesReader(world, "v1.0-trainval"), scene)
    params = sum(p.numel() for p in recognizer.model.parameters()) / 1e6
    return {"model": name, "preset": preset, "parameters_M": params, "frames": result["frames"],
            "map_entries": len(place_map), "latency_ms": result["latency_ms"]}


def main(argv=None) -> dict:
    from einet.synth import generate

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="ot:tiny,einet:tiny,einet:cpu,einet:paper",
                        help="comma-separated MODEL:PRESET (the first is the reference)")
    parser.add_argument("--work", type=Path, default=Path("/tmp/einet-localize"), help="maps (and the world)")
    parser.add_argument("--world", type=Path, default=None, help="a dataroot to use (default: the tiny world, "
                                                                  "generated in --work)")
    parser.add_argument("--map-scenes", type=int, default=2, help="scenes in the map")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--out", type=Path, default=None, help="JSON path (default: benchmarks/results/)")
    args = parser.parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    world = args.world or args.work / "world"
    if args.world is None:
        generate(world, "tiny", seed=0, workers=2, progress=True)  # reused when already there
    from einet.nuscenes import NuScenesReader

    scenes = sorted({f.scene_name for f in NuScenesReader(world, "v1.0-trainval").frames()})
    results = []
    for spec in args.models.split(","):
        name, preset = spec.split(":")
        results.append(measure(world, args.work, name, preset, scenes[:args.map_scenes], scenes[-1]))
    rows = [[r["model"], r["preset"], f"{r['parameters_M']:.1f}",
             *[f"{r['latency_ms'][s]['p50']:.1f} / {r['latency_ms'][s]['p99']:.1f}" for s in STAGES],
             f"{r['latency_ms']['total']['p99'] / results[0]['latency_ms']['total']['p99']:.1f}x"]
            for r in results]
    print_table(f"Live localization on this CPU ({torch.get_num_threads()} torch threads): p50 / p99 ms a frame, "
                f"scene {scenes[-1]} ({results[0]['frames']} frames) against a map of {args.map_scenes} scenes",
                ["model", "preset", "params M", *STAGES, "p99 vs reference"], rows)
    payload = {"threads": torch.get_num_threads(), "scene": scenes[-1], "results": results}
    print(f"written {save('localize_latency', payload, args.out)}")
    return payload


if __name__ == "__main__":
    main()
