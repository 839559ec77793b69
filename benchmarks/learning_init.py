"""What the learning benchmark's models score before any training: each at its initialisation (random
weights, NetVLAD clusters set from training frames as `einet train` starts a run), on the benchmark's test
queries, for a few seeds. The reference for how much the benchmark's training adds (docs/learning.md).

    python benchmarks/learning.py        # once: the world, the split and the cache
    python benchmarks/learning_init.py [--work data/learning] [--models ot,einet] [--seeds 0,1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, save  # noqa: E402
from learning import NS, SCHEDULES, VERSION, layout, recall  # noqa: E402


def init_scores(work: Path, name: str, seed: int) -> dict:
    from einet.data import CachedFrames
    from einet.evaluate.run import evaluate_model
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader
    from einet.train.loop import initialise

    world, split, cache = layout(work)
    loader = CachedFrames(NuScenesReader(world, VERSION), cache)
    torch.manual_seed(seed)
    model = create_model(name, preset=SCHEDULES[name]["preset"])
    initialise(model, loader, split, seed)
    out = work / "init" / f"{name}-seed{seed}"
    result = evaluate_model(model, f"{name} (untrained)", loader, split, out, "test", NS, figure=False)
    return {"model": name, "seed": seed, **{f"ar@{n}": recall(result, n) for n in NS}}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=Path("data/learning"), help="the learning benchmark's folder")
    parser.add_argument("--models", default="ot,einet", help=f"comma-separated, among {', '.join(SCHEDULES)}")
    parser.add_argument("--seeds", default="0,1", help="comma-separated seeds")
    args = parser.parse_args(argv)
    results = [init_scores(args.work, m, int(s)) for m in args.models.split(",") for s in args.seeds.split(",")]
    print_table("The learning benchmark's models at their initialisation: test AR@N (%)",
                ["model", "seed", *[f"AR@{n}" for n in NS]],
                [[r["model"], r["seed"], *[f"{r[f'ar@{n}']:.1f}" for n in NS]] for r in results])
    print(f"\nwritten {save('learning_init', {'results': results})}")
    return {"results": results}


if __name__ == "__main__":
    main()
