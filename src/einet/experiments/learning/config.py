"""The learning study's rows and schedules, and its config: the seed and variant axes.

A row is a registered model (its CPU preset, or OT's tiny one) or a named variant of one (config overrides and
schedule changes), trained with one recipe for every row (Adam, x0.5 decays, the split's negatives): only the
model changes. The schedules are sized from `benchmarks/train_step.py` and the cost of a validation pass, so
that three seeds of every model fit a 2-core machine in about an hour and each curve levels off
(docs/learning.md says which row answered which question).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...benchmark.metrics import DEFAULT_NS
from ...errors import EINetError
from ...machine import check_workers
from ...spec import ImageSize

VERSION = "v1.0-trainval"
LOCATION = "boston-seaport"
NS = DEFAULT_NS  # the paper's AR@1/5/10/20, defined once (einet.benchmark.metrics)
CURVE_NS = tuple(range(1, 26))  # Fig. 3's AR@N curve (the self-supervised scheme's scores)
SCHEMES = ("supervised", "self-supervised")


def scored_ns(scheme: str) -> tuple[int, ...]:
    """The N of the AR@N a scheme's scores hold: the paper's for the supervised table, 1..25 for Fig. 3."""
    return NS if scheme == "supervised" else CURVE_NS
# OT's steps are cheap, the fusion models' cost more; the last epoch or two run at half the learning rate.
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
OT_STEPS = {k: SCHEDULES["ot"][k] for k in ("epochs", "steps_per_epoch")}
POLAR_LOSSES = {"range": 0.5, "appearance": 0.5, "polar": 0.5}
# name -> (model, config overrides, schedule changes).
VARIANTS = {
    "einet_264": ("einet", {"column_pool": 4}, {}),  # the range-image columns as OT's tiny preset reads them
    "einet_clamp": ("einet", {"pseudo_outside": "clamp"}, {}),  # camera points outside the LiDAR's field of view
    "einet_wide": ("einet", {"pseudo_fov_deg": (25.0, -30.0)}, {}),
    "einet_sum": ("einet", {"depth_reduction": "sum", "reprojection_reduction": "sum"}, {}),  # as the paper prints
    "einet_warmup": ("einet", {}, {"warmup_steps": 400}),  # the camera branch learns depth first
    "einet_96x64": ("einet", {"image_height": 64, "image_width": 96, "cvt_grid": (2, 3)}, {"epochs": 2}),
    # The fusion models on OT's schedule: how they rank when each gets as many tuples as OT.
    **{f"{m}_long": (m, {}, OT_STEPS) for m in ("lcpr", "einet", "einet_rl", "einet_rc", "einet_plus")},
    **{f"einet_lr{lr}": ("einet", {}, {"lr": float(lr)}) for lr in ("3e-5", "5e-5", "3e-4", "1e-3")},
    "einet_long_warmup": ("einet", {}, {**OT_STEPS, "warmup_steps": 400}),
    # The OT module's 1x1 convolutions with biases, as this project had them before it matched OverlapTransformer.
    **{f"{m}_bias": (m, {"ot_bias": True}, {}) for m in ("ot", "einet", "einet_rl", "einet_rc")},
    # The rendered colours at the range's spread (x80), and relative to the frame's mean colour (x20: a spread
    # near the range's): do they count then?
    "einet_rgb80": ("einet", {"rgb_gain": 80.0}, {}),
    "einet_rgbrel": ("einet", {"rgb_gain": 20.0, "rgb_relative": True}, {}),
    # Twice OT's schedule: where each curve levels off.
    **{f"{m}_xlong": (m, {}, {**OT_STEPS, "epochs": 2 * OT_STEPS["epochs"]}) for m in ("ot", "lcpr", "einet")},
    # EINet+'s fusion levers (models/einet/late_fusion.py): late fusion with a triplet loss per branch (MinkLoc++,
    # MSSPlace), then the polar height branch, a brightness gate, dropping the dominant (appearance) branch,
    # and the camera at a tenth of the learning rate (MinkLoc++'s image branch).
    **{f"plus_{name}": ("einet_plus", {"fusion": "concat", **changes}, {}) for name, changes in {
        "concat": {"branch_loss_weights": {"range": 0.5, "appearance": 0.5}},
        "polar": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES},
        "polar_gate": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "fusion_gate": True},
        "polar_drop": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES,
                       "branch_dropout": {"appearance": 0.3}},
        "polar_lr": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES,
                     "lr_scale": {"camera": 0.1, "appearance_path": 0.1}},
        # The gate at 30x the learning rate (few night tuples reach it: at 1x it barely moves in 480 steps), alone
        # and with the appearance branch dropped: the two levers that came closest at night, made faster.
        "polar_gate_fast": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "fusion_gate": True,
                            "lr_scale": {"gate": 30.0}},
        "polar_gate_fast_drop": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "fusion_gate": True,
                                 "lr_scale": {"gate": 30.0}, "branch_dropout": {"appearance": 0.3}},
    }.items()},
    # Night tuples drawn four times as often (a tenth of the training queries are at night): the gate and the
    # branches see night as often as rain.
    **{f"plus_{name}_night": ("einet_plus", {"fusion": "concat", **changes}, {"condition_weights": {"night": 4.0}})
       for name, changes in {
           "polar": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES},
           "polar_gate_fast": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "fusion_gate": True,
                               "lr_scale": {"gate": 30.0}},
       }.items()},
}
# A row whose schedule starts as another's continues from that row's last checkpoint instead of training the
# shared epochs again: the epochs' tuple orders and the checkpoints' RNG states make it the same training.
CONTINUES = {"ot_xlong": "ot", **{f"{m}_xlong": f"{m}_long" for m in ("lcpr", "einet")}}
FLOOR = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")
CACHE_SIZE = ImageSize(64, 32)  # EINet's CPU preset's working resolution (the other models resize at load)


@dataclass(frozen=True)
class Row:
    name: str
    model: str
    overrides: dict
    schedule: dict

    @property
    def steps(self) -> int:
        return self.schedule["epochs"] * self.schedule["steps_per_epoch"]

    @property
    def cache_size(self) -> ImageSize:
        """The working resolution the row's cache must have: a variant's own image size, else the study's."""
        return ImageSize(self.overrides.get("image_width", CACHE_SIZE.width),
                         self.overrides.get("image_height", CACHE_SIZE.height))


def row(name: str) -> Row:
    """A registered model's row or a variant's; EINetError naming the choices otherwise."""
    model, overrides, changes = VARIANTS.get(name, (name, {}, {}))
    if model not in SCHEDULES:
        raise EINetError(f"learning study: unknown model or variant {name!r}; choose among "
                         f"{', '.join([*SCHEDULES, *VARIANTS])}")
    return Row(name, model, overrides, {**SCHEDULES[model], **changes})


@dataclass(frozen=True)
class LearningConfig:
    seeds: tuple[int, ...] = (0, 1, 2)  # the seed axis: every row is trained once per seed
    models: tuple[str, ...] = tuple(SCHEDULES)  # the variant axis: models or VARIANTS names
    jobs: int = -1  # runs trained at once, one torch thread each (-1: one per core; 0 or 1: in this process)
    workers: int = -1  # processes for the world and the caches (-1: einet.machine.pool_workers())
    tag: str = ""  # the report's name: learning-TAG (a comparison of variants) instead of learning
    world: str = "medium"  # the synthetic world's preset (the tests run the study on `tiny`)
    scheme: str = "supervised"  # the split the rows train on: supervised (Table I) or self-supervised (Fig. 3)
    rows: tuple[Row, ...] = field(init=False)

    def __post_init__(self):
        if not self.seeds or not self.models:
            raise EINetError("learning study: give at least one seed and one model")
        if self.scheme not in SCHEMES:
            raise EINetError(f"learning study: scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if min(self.seeds) < 0:
            raise EINetError(f"learning study: seeds are >= 0, got {self.seeds}")
        for axis in ("seeds", "models"):  # one run counted twice would pass any seed-spread target
            values = getattr(self, axis)
            twice = sorted({str(v) for v in values if values.count(v) > 1})
            if twice:
                raise EINetError(f"learning study: {axis} {', '.join(twice)} given more than once")
        # Checked here, before the work folder is prepared (a whole world may be generated first).
        check_workers(self.jobs, "learning study: jobs")  # -1 one per core, as every count of processes
        check_workers(self.workers, "learning study: workers")
        object.__setattr__(self, "rows", tuple(row(name) for name in self.models))

    @property
    def name(self) -> str:
        name = "learning" if self.scheme == "supervised" else f"learning-{self.scheme}"
        return f"{name}-{self.tag}" if self.tag else name
