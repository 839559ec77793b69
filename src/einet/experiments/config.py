"""What `einet experiments` and `einet demo` run: methods per table, model preset, training recipe."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from ..errors import EINetError
from ..train.config import TrainConfig

TABLES = ("I", "fig3", "II", "III", "IV")
# Set per run by the experiment itself, not by a budget.
PER_RUN = ("model", "preset", "locations")


@dataclass(frozen=True)
class ExperimentConfig:
    preset: str = "paper"
    # model -> preset, for models that train at another preset than `preset` (the demo's fusion models at
    # their CPU presets)
    presets: dict = field(default_factory=dict)
    protocol: str = "paper"
    train_location: str = "boston-seaport"
    table1: tuple[str, ...] = ("netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet")
    fig3: tuple[str, ...] = ("adafusion", "lcpr", "einet")
    table2: tuple[str, ...] = ("einet", "einet_rl", "einet_rc")
    table3: tuple[str, ...] = ("adafusion", "lcpr", "einet")
    floor: tuple[str, ...] | None = None  # training-free rows under Table I (None: every registered one)
    untrained: tuple[str, ...] = ()  # models also scored at their initialisation (the demo's EINet)
    tables: tuple[str, ...] = TABLES
    # The recipe every run starts from (the paper's by default), and per-model changes to it:
    # model -> {TrainConfig field: value}.
    train: TrainConfig = TrainConfig()
    budgets: dict = field(default_factory=dict)
    # Model config changes for every model whose config has the key (`--override KEY=VALUE`), and the image
    # encoders' initialisation (imagenet, none, a file; None: each preset's default).
    overrides: dict = field(default_factory=dict)
    pretrained: str | None = None
    curve_max_n: int = 25
    workers: int = -1  # preprocessing processes (-1: einet.machine.pool_workers())

    def __post_init__(self):
        bad = sorted(set(self.tables) - set(TABLES))
        if bad:
            raise EINetError(f"experiments: unknown table(s) {bad}; choose from {TABLES}")
        listed = {*self.table1, *self.fig3, *self.table2, *self.table3, *self.untrained}
        for what, per_model in (("budgets", self.budgets), ("presets", self.presets)):
            unknown = sorted(set(per_model) - listed)
            if unknown:
                raise EINetError(f"experiments: {what} for model(s) {unknown} that no table trains")
        known = [f.name for f in fields(TrainConfig) if f.name not in PER_RUN]
        keys = sorted({k for b in self.budgets.values() for k in b} - set(known))
        if keys:
            raise EINetError(f"experiments: unknown budget key(s) {keys}; known: {', '.join(known)}")

    def model_overrides(self, model: str) -> dict:
        """The config overrides of `model`'s run: the `overrides` its config has, and `pretrained`."""
        from ..models import config_fields, model_class, pretrained_override

        mine = {k: v for k, v in self.overrides.items() if k in config_fields(model)}
        if model_class(model).pretrainable:
            mine.update(pretrained_override(model, self.pretrained))
        return mine

    def check_overrides(self) -> None:
        """EINetError for an override key that no trained model's config has."""
        from ..models import config_fields

        known = {k for m in self.trained_models() for k in config_fields(m)}
        unknown = sorted(set(self.overrides) - known)
        if unknown:
            raise EINetError(f"experiments: --override key(s) {unknown} are in no trained model's config")

    def preset_of(self, model: str) -> str:
        return self.presets.get(model, self.preset)

    def preset_note(self) -> str:
        """'preset P' and the models at another one, for the tables' notes."""
        others = ", ".join(f"{m} {p}" for m, p in self.presets.items())
        return f"preset {self.preset}" + (f" ({others})" if others else "")

    def train_config(self, model: str) -> TrainConfig:
        """The training settings of `model`'s run."""
        return replace(self.train, model=model, preset=self.preset_of(model), locations=(self.train_location,),
                       **self.budgets.get(model, {}))

    def trained_models(self) -> list[str]:
        """The models the chosen tables train (and `untrained` ones, scored at their initialisation)."""
        lists = {"I": self.table1, "fig3": self.fig3, "II": self.table2, "III": self.table3}
        return sorted({m for t in self.tables for m in lists.get(t, ())} | set(self.untrained))

    def floor_models(self) -> tuple[str, ...]:
        from ..models import training_free_models

        return tuple(training_free_models()) if self.floor is None else self.floor

    def to_dict(self) -> dict:
        return asdict(self)
