"""What `einet experiments` and `einet demo` run: methods per table, model preset, training budget."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from ..errors import EINetError

TRAINING_FREE = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")
MODALITY = {"netvlad": "C", "mrnetvlad": "C", "colour_layout_camera": "C", "ot": "L", "cvtnet": "L",
            "scan_context_lidar": "L", "adafusion": "L+C", "lcpr": "L+C", "einet": "L+C", "einet_rl": "L+C",
            "einet_rc": "L+C", "handcrafted_fusion": "L+C"}
TABLES = ("I", "fig3", "II", "III", "IV")


@dataclass(frozen=True)
class ExperimentConfig:
    preset: str = "paper"
    protocol: str = "paper"
    train_location: str = "boston-seaport"
    table1: tuple[str, ...] = ("netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet")
    fig3: tuple[str, ...] = ("adafusion", "lcpr", "einet")
    table2: tuple[str, ...] = ("einet", "einet_rl", "einet_rc")
    table3: tuple[str, ...] = ("adafusion", "lcpr", "einet")
    floor: tuple[str, ...] = TRAINING_FREE  # training-free rows under Table I
    untrained: tuple[str, ...] = ()  # models also scored at their initialisation (the demo's EINet)
    tables: tuple[str, ...] = TABLES
    # Training budget: the paper's 20 epochs over every tuple by default; steps_per_epoch > 0 fixes it.
    epochs: int = 20
    steps_per_epoch: int = 0
    lr: float = 1e-5
    lr_step: int = 5
    lr_gamma: float = 0.5
    negatives: str = "fixed"  # or "mined" (einet train --negatives)
    budgets: dict = field(default_factory=dict)  # model -> {"epochs", "steps_per_epoch", "lr", "negatives"}
    curve_max_n: int = 25
    validate: bool = False
    seed: int = 0
    workers: int = 2

    def __post_init__(self):
        bad = sorted(set(self.tables) - set(TABLES))
        if bad:
            raise EINetError(f"experiments: unknown table(s) {bad}; choose from {TABLES}")
        unknown = sorted({m for m in self.budgets} - {*self.table1, *self.fig3, *self.table2, *self.table3})
        if unknown:
            raise EINetError(f"experiments: budgets for model(s) {unknown} that no table trains")
        known = self._base_budget()
        keys = sorted({k for b in self.budgets.values() for k in b} - set(known))
        if keys:
            raise EINetError(f"experiments: unknown budget key(s) {keys}; known: {', '.join(known)}")

    def _base_budget(self) -> dict:
        return {"epochs": self.epochs, "steps_per_epoch": self.steps_per_epoch, "lr": self.lr,
                "negatives": self.negatives}

    def budget(self, model: str) -> dict:
        return {**self._base_budget(), **self.budgets.get(model, {})}

    def to_dict(self) -> dict:
        return asdict(self)
