"""Training settings. A setting left None comes from the recipe: the model's own (how its authors trained it,
`einet.models.recipe`) or, with recipe="paper-common", the paper's for every model (Adam, lr 1e-5, x0.5
every 5 epochs, 20 epochs, the split's negatives). `resolved()` fills them in; runs store the resolved ones.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

from ..errors import EINetError
from ..models.recipe import OPTIMIZERS, PAPER_COMMON, RECIPE_FIELDS

RECIPES = ("model", "paper-common")


@dataclass(frozen=True)
class TrainConfig:
    model: str = "einet"
    preset: str = "paper"
    recipe: str = "model"  # model: the model's own recipe; paper-common: the paper's for every model
    epochs: int | None = None
    optimizer: str | None = None  # adam, amsgrad or sgd
    lr: float | None = None
    lr_step: int | None = None
    lr_gamma: float | None = None
    weight_decay: float | None = None
    momentum: float | None = None
    seed: int = 0
    steps_per_epoch: int = 0  # 0: every training tuple once per epoch; >0: a fixed budget
    warmup_steps: int = 0  # steps of the model's warm-up stage (PlaceModel.warmup) before the first epoch
    warmup_lr: float = 1e-3  # the warm-up's own Adam: depth from a random encoder needs 1e-3 to learn in minutes
    validate: bool = True
    validate_last: bool = True  # False: the last epoch is not validated here (its caller scores it, as the study)
    locations: tuple[str, ...] = ()  # train and validate on these locations of the split (default: all)
    device: str = "auto"  # auto: the GPU when there is one
    amp: bool = True  # bfloat16 autocast on GPUs (ignored on CPUs)
    negatives: str | None = None  # fixed: the split's pre-sampled ones (the paper); mined: see mining.py
    mine_candidates: int = 100  # mined: random far database frames ranked per step
    mine_hardest: int = 16  # mined: the negatives are drawn among this many nearest of them
    workers: int = -1  # data-loading processes; -1: one per core but the training process's (at most 8)
    # condition -> weight of the training tuples whose query has that condition (day, night, rain; 1 for the
    # others): {"night": 4} draws night tuples four times as often. Empty: every tuple once an epoch, in turn.
    condition_weights: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.recipe not in RECIPES:
            raise EINetError(f"train config: 'recipe' must be one of {', '.join(RECIPES)}, got {self.recipe!r}")
        checks = {"epochs": lambda v: v >= 1, "lr": lambda v: v > 0, "lr_step": lambda v: v >= 1,
                  "lr_gamma": lambda v: 0 < v <= 1, "weight_decay": lambda v: v >= 0, "momentum": lambda v: v >= 0,
                  "optimizer": lambda v: v in OPTIMIZERS, "negatives": lambda v: v in ("fixed", "mined")}
        bad = [f"{k}={getattr(self, k)!r}" for k, ok in checks.items() if getattr(self, k) is not None
               and not ok(getattr(self, k))]
        if bad:
            raise EINetError(f"train config: {', '.join(bad)} out of range (epochs >= 1, lr > 0, lr_step >= 1, "
                             f"0 < lr_gamma <= 1, weight_decay and momentum >= 0, optimizer in {OPTIMIZERS}, "
                             "negatives fixed or mined)")
        if self.warmup_steps < 0 or not self.warmup_lr > 0:
            raise EINetError(f"train config: 'warmup_steps' must be >= 0 and 'warmup_lr' > 0, got "
                             f"{self.warmup_steps} and {self.warmup_lr}")
        if self.seed < 0:
            raise EINetError(f"train config: 'seed' must be >= 0, got {self.seed}")
        if self.workers < -1:
            raise EINetError(f"train config: 'workers' must be >= 0 (or -1, the default), got {self.workers}")
        from ..nuscenes import CONDITIONS

        bad = {k: v for k, v in self.condition_weights.items() if k not in CONDITIONS or not v > 0}
        if bad:
            raise EINetError(f"train config: 'condition_weights' takes {', '.join(CONDITIONS)} with weights > 0, "
                             f"got {bad}")
        if self.mine_candidates < 1 or self.mine_hardest < 1:
            raise EINetError("train config: 'mine_candidates' and 'mine_hardest' must be >= 1, got "
                             f"{self.mine_candidates} and {self.mine_hardest}")

    def resolved(self) -> TrainConfig:
        """Every setting left None taken from the recipe (the model's, or the paper's common one)."""
        from ..models import model_class

        base = model_class(self.model).recipe if self.recipe == "model" else PAPER_COMMON
        return replace(self, **{k: getattr(base, k) for k in RECIPE_FIELDS if getattr(self, k) is None})

    def to_dict(self) -> dict:
        return asdict(self)

