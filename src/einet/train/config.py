"""Training settings; defaults are the paper's (Adam, lr 1e-5, x0.5 every 5 epochs, 20 epochs)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..errors import EINetError


@dataclass(frozen=True)
class TrainConfig:
    model: str = "einet"
    preset: str = "paper"
    epochs: int = 20
    lr: float = 1e-5
    lr_step: int = 5
    lr_gamma: float = 0.5
    seed: int = 0
    steps_per_epoch: int = 0  # 0: every training tuple once per epoch; >0: a fixed budget
    validate: bool = True
    locations: tuple[str, ...] = ()  # train and validate on these locations of the split (default: all)
    device: str = "auto"  # auto: the GPU when there is one
    amp: bool = True  # bfloat16 autocast on GPUs (ignored on CPUs)
    negatives: str = "fixed"  # fixed: the split's pre-sampled ones (the paper); mined: see mining.py
    mine_candidates: int = 100  # mined: random far database frames ranked per step
    mine_hardest: int = 16  # mined: the negatives are drawn among this many nearest of them

    def __post_init__(self):
        if self.epochs < 1 or self.lr <= 0 or self.lr_step < 1 or not 0 < self.lr_gamma <= 1:
            raise EINetError("train config: epochs >= 1, lr > 0, lr_step >= 1 and 0 < lr_gamma <= 1 are required, "
                             f"got {asdict(self)}")
        if self.negatives not in ("fixed", "mined"):
            raise EINetError(f"train config: 'negatives' must be fixed or mined, got {self.negatives!r}")
        if self.mine_candidates < 1 or self.mine_hardest < 1:
            raise EINetError("train config: 'mine_candidates' and 'mine_hardest' must be >= 1, got "
                             f"{self.mine_candidates} and {self.mine_hardest}")

    def to_dict(self) -> dict:
        return asdict(self)
