"""Training recipes: how a model's authors trained it (optimiser, learning rate, schedule, negatives).

The paper trains every baseline with "their default training settings"; each model class declares its own
`recipe` next to its architecture (the sources are in docs/baselines.md). `einet train` uses the model's
recipe for every setting not given; `--recipe paper-common` uses EINet's (the paper's) for every model
instead, for comparisons where only the model changes. The margin, the distance and the choice of positive
are part of each model's loss, not of the recipe.
"""

from __future__ import annotations

from dataclasses import dataclass

OPTIMIZERS = ("adam", "amsgrad", "sgd")


@dataclass(frozen=True)
class Recipe:
    optimizer: str = "adam"  # adam, amsgrad (Adam with AMSGrad) or sgd
    lr: float = 1e-5
    lr_step: int = 5  # epochs between learning-rate decays (StepLR)
    lr_gamma: float = 0.5
    epochs: int = 20
    weight_decay: float = 0.0
    momentum: float = 0.0  # sgd only
    negatives: str = "fixed"  # fixed: the split's; mined: the nearest far frames in feature space
    source: str = "EINet paper Sec. IV-A: Adam, lr 1e-5, x0.5 every 5 epochs, 20 epochs"


PAPER_COMMON = Recipe()
RECIPE_FIELDS = ("optimizer", "lr", "lr_step", "lr_gamma", "epochs", "weight_decay", "momentum", "negatives")
