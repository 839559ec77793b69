"""The budgets the paper's experiments run at (`einet experiments --budget NAME`): each is data, not code.

A budget names its world (a synthetic preset made in WORK/world, or the user's --dataroot), the protocol, the
seeds, the rows of each table and the schedule each model trains on (preset, epochs, steps, learning rate),
and the recipe every row shares. `demo` checks the pipeline in minutes (`einet demo`); `study` is the
learning study's budget on the `medium` world, three seeds, sized so that every curve levels off on a 2-core
machine (docs/learning.md); `paper` is the paper's setting on real nuScenes: paper presets, each model's own
recipe and epochs, one seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..errors import EINetError
from ..spec import PAPER_IMAGE_SIZE, ImageSize

SCHEMES = ("supervised", "self-supervised")
PROTOCOLS = ("strict", "paper")
CACHE_SIZE = ImageSize(64, 32)  # EINet's CPU preset's working resolution (the other models resize at load)
TABLES = ("I", "II", "fig3", "III", "protocol", "IV")
FLOOR = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")
PAPER_TABLE1 = ("netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet")
PAPER_ABLATION = ("einet", "einet_rl", "einet_rc")
PAPER_FUSION = ("adafusion", "lcpr", "einet")  # Fig. 3 and Table III

# The study's schedules: OT's steps are cheap, the fusion models' cost more; the last epoch or two run at half
# the learning rate. Sized from `benchmarks/train_step.py` and the cost of a validation pass.
SCHEDULES = {
    "ot": dict(preset="tiny", epochs=4, steps_per_epoch=400, lr=1e-4, lr_step=2),
    "lcpr": dict(preset="cpu", epochs=3, steps_per_epoch=200, lr=1e-4, lr_step=2),
    "einet": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rl": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rc": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_plus": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),  # EINet's schedule
    # The rest of the paper's Table I on the fusion models' steps (their tiny presets cost 120-210 ms a step,
    # EINet's cpu one 170: equal steps are near equal minutes); images are resized from the study's cache.
    **{m: dict(preset="tiny", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2)
       for m in ("netvlad", "mrnetvlad", "cvtnet", "adafusion")},
}
# The demo's: every training tuple of the `small` world's boston-seaport (362) once an epoch; OT (tiny) sees
# each 5 times, the fusion models at their CPU presets (several times OT's cost a step) twice. A higher
# learning rate than the paper's 1e-5 for so few steps, as in the study; no decay.
DEMO_SCHEDULES = {"ot": dict(preset="tiny", epochs=5, steps_per_epoch=0, lr=1e-4, lr_step=100),
                  **{m: dict(preset="cpu", epochs=2, steps_per_epoch=0, lr=1e-4, lr_step=100)
                     for m in ("lcpr", "einet", "einet_plus")}}
# Table I trains and tests on boston-seaport alone: the `small` world's other three locations would be four
# minutes of rendering nobody reads (boston-seaport is the same city in every world that holds it).
DEMO_WORLD = {"locations": ("boston-seaport",), "logs_per_location": (12,), "scenes_per_location": (24,)}


@dataclass(frozen=True)
class Budget:
    name: str
    tables: tuple[str, ...]  # what `einet experiments` makes, among TABLES
    rows: dict  # table -> the rows it trains (registered models or VARIANTS names)
    schedules: dict  # model -> its schedule (TrainConfig fields: preset, epochs, steps_per_epoch, lr, ...)
    seeds: tuple[int, ...] = (0,)
    world: str | None = None  # the synthetic preset generated into WORK/world; None: the user's --dataroot
    world_overrides: dict = field(default_factory=dict)
    protocol: str = "strict"
    train: dict = field(default_factory=lambda: {"recipe": "paper-common", "validate": True})  # every row's
    untrained: tuple[str, ...] = ()  # rows also scored at their initialisation
    floor: tuple[str, ...] = FLOOR
    zero_shot_world: str | None = None  # Table III's locations: this preset's world, else the dataroot's own
    cache_size: ImageSize = CACHE_SIZE  # the cache the rows read their images from (EINet's at its own size)
    runtime_preset: str = "paper"  # EINet's preset Table IV times (the paper's Table IV: its full model)
    # Model config changes for every row whose model's config has the key (`einet experiments --override`), and
    # the image encoders' initialisation (imagenet, none, a file; None: each preset's default).
    overrides: dict = field(default_factory=dict)
    pretrained: str | None = None

    def __post_init__(self):
        if self.protocol not in PROTOCOLS:
            raise EINetError(f"budget {self.name}: protocol must be one of {', '.join(PROTOCOLS)}")
        bad = sorted(set(self.tables) - set(TABLES))
        if bad:
            raise EINetError(f"budget {self.name}: unknown table(s) {bad}; choose from {', '.join(TABLES)}")

    def supervised_rows(self) -> tuple[str, ...]:
        """Every row the budget's tables train on the supervised split (Tables I and II, and those Table III and
        the protocol rescoring read), once each: in the schedules' order, variants after."""
        tables = [t for t in ("I", "II", "III", "protocol") if t in self.tables]
        wanted = dict.fromkeys(r for t in tables for r in self.rows.get(t, ()))
        return tuple([m for m in self.schedules if m in wanted] + [v for v in wanted if v not in self.schedules])

    def with_tables(self, tables: tuple[str, ...]) -> Budget:
        return replace(self, tables=tuple(tables))


BUDGETS = {
    "demo": Budget("demo", tables=("I",), rows={"I": ("ot", "lcpr", "einet", "einet_plus")},
                   schedules=DEMO_SCHEDULES, world="small", world_overrides=DEMO_WORLD,
                   train={"recipe": "paper-common", "validate": False}, untrained=("einet",)),
    "study": Budget("study", tables=TABLES, seeds=(0, 1, 2), world="medium", zero_shot_world="medium-singapore",
                    schedules=SCHEDULES,
                    rows={"I": (*PAPER_TABLE1, "einet_plus"), "II": PAPER_ABLATION,
                          "fig3": (*PAPER_FUSION, "einet_plus"),
                          "III": (*PAPER_FUSION, "einet_plus", "plus_polar_dark_h"),
                          "protocol": (*PAPER_TABLE1, "einet_plus")}),
    # The paper's own settings: ImageNet-initialised paper presets, each model's recipe (optimiser, learning
    # rate, epochs: einet.models.recipe), the paper's protocol, every table on the dataroot's four locations.
    "paper": Budget("paper", tables=("I", "II", "fig3", "III", "IV"), protocol="paper",
                    schedules={m: {"preset": "paper"} for m in dict.fromkeys(PAPER_TABLE1 + PAPER_ABLATION)},
                    train={"recipe": "model", "validate": True}, cache_size=PAPER_IMAGE_SIZE,
                    rows={"I": PAPER_TABLE1, "II": PAPER_ABLATION, "fig3": PAPER_FUSION, "III": PAPER_FUSION}),
}


def budget(name: str) -> Budget:
    if name not in BUDGETS:
        raise EINetError(f"unknown budget {name!r}; choose among {', '.join(BUDGETS)}")
    return BUDGETS[name]
