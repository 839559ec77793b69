"""One table of variants: every row an experiment trains is a registered model or a named variant of one.

A row is a registered model (the paper's methods and ablations, our EINet+) at a budget's schedule for it
(experiments/budgets.py), or a VARIANTS entry: a registered model, config overrides and schedule changes on top
of that schedule. Every row of a budget trains with the same recipe, so only the model changes. The N of AR@N a
scheme scores are defined here (the paper's from einet.benchmark.metrics).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..benchmark.metrics import DEFAULT_NS
from ..errors import EINetError
from ..spec import ImageSize
from .budgets import CACHE_SIZE, SCHEDULES, Budget, budget

NS = DEFAULT_NS  # the paper's AR@1/5/10/20, defined once (einet.benchmark.metrics)
CURVE_NS = tuple(range(1, 26))  # Fig. 3's AR@N curve (the self-supervised scheme's scores)


def scored_ns(scheme: str) -> tuple[int, ...]:
    """The N of the AR@N a scheme's scores hold: the paper's for the supervised table, 1..25 for Fig. 3."""
    return NS if scheme == "supervised" else CURVE_NS


OT_STEPS = {k: SCHEDULES["ot"][k] for k in ("epochs", "steps_per_epoch")}
POLAR_LOSSES = {"range": 0.5, "appearance": 0.5, "polar": 0.5}
# The dark-query threshold, from the study's training split (medium world, 64 x 32 images): its night frames'
# mean luminance is at most 0.21, its day and rain frames' at least 0.37; this is about midway.
DARK = 0.29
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
        # The gate with its own loss: pulled towards the branches that place each tuple (late_fusion.py).
        "polar_gate_loss": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "fusion_gate": True,
                            "lr_scale": {"gate": 30.0}, "gate_loss_weight": 1.0},
        # A night query leaves its appearance part out (late_fusion.py::dark_query): ranked by its LiDAR parts.
        "polar_dark": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "dark_query_luminance": DARK},
        "polar_drop_dark": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES,
                            "branch_dropout": {"appearance": 0.3}, "dark_query_luminance": DARK},
        # What a dark query rests on, made stronger: the polar branch's own loss at 1 (not 0.5), or twice its
        # learned channels.
        "polar_dark_p1": {"polar_branch": True, "branch_loss_weights": {**POLAR_LOSSES, "polar": 1.0},
                          "dark_query_luminance": DARK},
        "polar_dark_c32": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "polar_channels": 32,
                           "dark_query_luminance": DARK},
        # The polar branch's parameter-free part as the training-free scan context has it, the heights' spectrum
        # alone (the fill's beside it scores below scan context: docs/learning.md).
        "polar_dark_h": {"polar_branch": True, "branch_loss_weights": POLAR_LOSSES, "polar_fixed_channels": ("height",),
                         "dark_query_luminance": DARK},
    }.items()},
    # The kept dark-query row on OT's 1,600 steps: does more training lift the LiDAR parts a dark query rests on?
    "plus_polar_dark_long": ("einet_plus", {"fusion": "concat", "polar_branch": True,
                                            "branch_loss_weights": POLAR_LOSSES, "dark_query_luminance": DARK},
                             OT_STEPS),
    "plus_polar_dark_h_long": ("einet_plus", {"fusion": "concat", "polar_branch": True,
                                              "branch_loss_weights": POLAR_LOSSES, "polar_fixed_channels": ("height",),
                                              "dark_query_luminance": DARK}, OT_STEPS),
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


@dataclass(frozen=True)
class Row:
    name: str
    model: str
    overrides: dict
    schedule: dict
    budget_cache: ImageSize = CACHE_SIZE  # the cache the budget's models resize their images from

    @property
    def steps(self) -> int | None:
        """Training steps of the row (None where the schedule leaves the epochs or their length to the recipe)."""
        epochs, steps = self.schedule.get("epochs"), self.schedule.get("steps_per_epoch", 0)
        return epochs * steps if epochs and steps else None

    @property
    def cache_size(self) -> ImageSize:
        """The working resolution the row's cache must have: EINet's own (its depth targets are made at its
        image size: its preset's, or a variant's), else the budget's, which the other models resize from."""
        from ..models import model_class
        from ..models.einet import EINet, einet_config

        if not issubclass(model_class(self.model), EINet):
            return self.budget_cache
        size = {k: v for k, v in self.overrides.items() if k in ("image_width", "image_height")}
        cfg = einet_config(self.schedule["preset"], **size)
        return ImageSize(cfg.image_width, cfg.image_height)


def row(name: str, at: Budget | None = None) -> Row:
    """A registered model's row or a variant's, at its model's schedule in the budget `at` (the study's by
    default) after the budget's common recipe; EINetError naming the choices otherwise."""
    at = at or budget("study")
    schedules = at.schedules
    model, overrides, changes = VARIANTS.get(name, (name, {}, {}))
    if model not in schedules:
        variants = [v for v, (m, _, _) in VARIANTS.items() if m in schedules]
        raise EINetError(f"unknown model or variant {name!r} for this budget; choose among "
                         f"{', '.join([*schedules, *variants])}")
    from ..models import config_fields, model_class, pretrained_override

    common = {k: v for k, v in at.overrides.items() if k in config_fields(model)}
    if model_class(model).pretrainable:
        common.update(pretrained_override(model, at.pretrained))
    return Row(name, model, {**common, **overrides}, {**at.train, **schedules[model], **changes}, at.cache_size)


