"""`einet demo`: the whole pipeline on the synthetic `small` world in about 20 minutes on a 2-core CPU.

Generates the world's boston-seaport, the only location Table I uses (reused when it exists), builds
NUSC-PR, preprocesses, trains OverlapTransformer (tiny preset), LCPR, EINet and EINet+ (CPU presets, as the
learning benchmark trains them) for a fixed budget, scores them with EINet's untrained initialisation and the
training-free descriptors as a floor, and prints a Table I-style table. A second run reuses the world, the
splits, the cache and the finished runs.
"""

from __future__ import annotations

from pathlib import Path

from ..synth import generate
from ..train.config import TrainConfig
from .config import ExperimentConfig
from .report import run_experiments

# The strict protocol: under the paper's, a test query's own drive sits in the database and every method,
# even the training-free ones, is near 100 % on the synthetic world. Budgets fit the 20-minute target on two
# CPU cores, world generation included: boston-seaport has 362 training tuples; OT (tiny) sees each 5 times,
# LCPR, EINet and EINet+ at their CPU presets (several times OT's cost a step) twice. A higher learning rate than the
# paper's 1e-5 for so few steps, as in the learning study.
DEMO = ExperimentConfig(
    preset="tiny", presets={"lcpr": "cpu", "einet": "cpu", "einet_plus": "cpu"}, protocol="strict", tables=("I",),
    table1=("ot", "lcpr", "einet", "einet_plus"), untrained=("einet",),
    train=TrainConfig(recipe="paper-common", epochs=2, steps_per_epoch=0, lr=1e-4, lr_step=100, validate=False),
    budgets={"ot": {"epochs": 5}})


# Table I trains and tests on boston-seaport alone: the `small` world's other three locations would be
# four minutes of rendering nobody reads. Boston-seaport is the world's first location, so its frames
# are the same as in the full `small` world.
DEMO_WORLD = {"locations": ("boston-seaport",), "logs_per_location": (12,), "scenes_per_location": (24,)}


def run_demo(out: str | Path = "data/demo", workers: int = -1, progress: bool = True,
             cfg: ExperimentConfig = DEMO, world_preset: str = "small", world_overrides: dict | None = None) -> dict:
    out = Path(out)
    world = out / "world"
    if world_overrides is None:
        world_overrides = DEMO_WORLD if world_preset == "small" else {}
    generate(world, world_preset, seed=0, workers=workers, progress=progress, **world_overrides)
    return run_experiments(world, "v1.0-trainval", out / "report", cfg, progress)
