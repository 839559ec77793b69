"""One table's config: which rows (the variant axis) and seeds train, at which budget, on which scheme."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import EINetError
from ..machine import check_workers
from .budgets import SCHEMES, Budget, budget
from .variants import Row, row


@dataclass(frozen=True)
class TableConfig:
    seeds: tuple[int, ...] = (0, 1, 2)  # the seed axis: every row is trained once per seed
    models: tuple[str, ...] = ()  # the variant axis: models or VARIANTS names (default: the budget's Tables I, II)
    jobs: int = -1  # runs trained at once, one torch thread each (-1: one per core; 0 or 1: in this process)
    workers: int = -1  # processes for the world and the caches (-1: einet.machine.pool_workers())
    tag: str = ""  # the report's name: learning-TAG (a comparison of variants) instead of learning
    # The synthetic world's preset generated into WORK/world (None: the budget's; "": none, the workspace's
    # dataroot is the user's; the tests run the study on `tiny`).
    world: str | None = None
    scheme: str = "supervised"  # the split the rows train on: supervised (Table I) or self-supervised (Fig. 3)
    budget: Budget = field(default_factory=lambda: budget("study"))
    untrained: tuple[str, ...] = ()  # rows also scored at their initialisation (with the first seed)
    rows: tuple[Row, ...] = field(init=False)

    def __post_init__(self):
        if not self.models:
            object.__setattr__(self, "models", self.budget.supervised_rows())
        if self.world is None:
            object.__setattr__(self, "world", self.budget.world or "")
        if not self.seeds or not self.models:
            raise EINetError("experiments: give at least one seed and one model")
        if self.scheme not in SCHEMES:
            raise EINetError(f"experiments: scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if min(self.seeds) < 0:
            raise EINetError(f"experiments: seeds are >= 0, got {self.seeds}")
        for axis in ("seeds", "models"):  # one run counted twice would pass any seed-spread target
            values = getattr(self, axis)
            twice = sorted({str(v) for v in values if values.count(v) > 1})
            if twice:
                raise EINetError(f"experiments: {axis} {', '.join(twice)} given more than once")
        # Checked here, before the work folder is prepared (a whole world may be generated first).
        check_workers(self.jobs, "experiments: jobs")  # -1 one per core, as every count of processes
        check_workers(self.workers, "experiments: workers")
        object.__setattr__(self, "rows", tuple(row(name, self.budget) for name in self.models))
        unused = sorted(k for k in self.budget.overrides if not any(k in r.overrides for r in self.rows))
        if unused:
            raise EINetError(f"experiments: override key(s) {unused} are in no row's model config")
        missing = sorted(set(self.untrained) - set(self.models))
        if missing:
            raise EINetError(f"experiments: untrained row(s) {missing} are not among the models")

    @property
    def name(self) -> str:
        name = "learning" if self.scheme == "supervised" else f"learning-{self.scheme}"
        return f"{name}-{self.tag}" if self.tag else name
