"""How hard is the synthetic world? AR@1 of training-free descriptors on NUSC-PR (strict protocol).

The world is tuned so that each single modality stays below 70 % AR@1 and their fusion is at least 10
points above the better one (issue 3): each modality alone must be ambiguous somewhere.

    python benchmarks/world_difficulty.py [--dataroot DIR] [--protocol strict]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import dataroot_or_world, print_table, save  # noqa: E402

MODELS = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")


def descriptors(reader, tokens, models, batch_size=32):
    from einet.data import frame_batch

    by_token = {f.sample_token: f for f in reader.frames()}
    out = {m: {} for m in models}
    for i in range(0, len(tokens), batch_size):
        chunk = [by_token[t] for t in tokens[i:i + batch_size]]
        batch = frame_batch(reader, chunk)
        with torch.no_grad():
            for name, model in models.items():
                d = model(batch)["descriptor"].numpy()
                out[name].update(zip((f.sample_token for f in chunk), d))
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataroot", help="default: generate the `small` world in a temporary folder")
    parser.add_argument("--version", default="v1.0-trainval")
    parser.add_argument("--protocol", default="strict", choices=["paper", "strict"])
    args = parser.parse_args(argv)
    with dataroot_or_world(args.dataroot, "small", workers=2) as dataroot:
        return run(dataroot, args.version, args.protocol)


def run(dataroot: str, version: str, protocol: str) -> dict:
    from einet.benchmark import SplitConfig, build, load_set
    from einet.benchmark.evaluate import evaluate_split
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader

    tmp = tempfile.TemporaryDirectory()
    reader = NuScenesReader(dataroot, version)
    split = Path(tmp.name) / "split"
    manifest = build(dataroot, version, SplitConfig(protocol=protocol), split, reader=reader)
    locations = [loc for loc, c in manifest["locations"].items() if c["test"]]
    tokens = sorted({t for loc in locations for name in ("database", "test")
                     for t in load_set(split, loc, name).tokens})
    models = {m: create_model(m).eval() for m in MODELS}
    desc = descriptors(reader, tokens, models)
    rows, results = [], {}
    for name in MODELS:
        r = evaluate_split(split, desc[name], "test")
        results[name] = r
        per_loc = [r["locations"][loc]["recall_at"]["1"] for loc in locations]
        weights = [r["locations"][loc]["queries"] for loc in locations]
        overall = float(np.average(per_loc, weights=weights))
        results[name]["overall_ar1"] = overall
        rows.append([name, f"{overall:.1f}"] + [f"{v:.1f}" for v in per_loc])
    print_table(f"AR@1 (%) of training-free descriptors, NUSC-PR supervised/{protocol}, test queries",
                ["descriptor", "all"] + locations, rows)
    lidar, camera, fusion = (results[m]["overall_ar1"] for m in MODELS)
    verdict = {"single_below_70": max(lidar, camera) < 70, "fusion_margin": fusion - max(lidar, camera)}
    print(f"\nsingle modalities below 70 %: {verdict['single_below_70']}; fusion - best single = "
          f"{verdict['fusion_margin']:.1f} points (target >= 10)")
    path = save("world_difficulty", {"dataroot": dataroot, "protocol": protocol,
                                     "counts": manifest["locations"], "results": results, "verdict": verdict})
    print(f"written {path}")
    tmp.cleanup()
    return verdict


if __name__ == "__main__":
    main()
