"""`einet experiments --budget NAME`: every table of a budget on one workspace, one report.

    OUT/learning.{json,md,png}                  Tables I and II (every supervised row, seeds, floor, by condition)
    OUT/learning-self-supervised.{json,md,png}  Fig. 3 (AR@1..25 curves, -recall.png)
    OUT/generalisation.{json,md,png}            Table III (zero-shot on the other locations)
    OUT/protocol.{json,md}                      the supervised runs under the paper's protocol (the leak)
    OUT/einet_runtime.json, OUT/table4.md       Table IV
    OUT/verdict.md                              the paper's claims against what was measured
    OUT/report.md                               all of them, in that order
Every run and score is reused while current, so a second call (or one stopped and started again) continues.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import EINetError
from ..io import write_bytes, write_json
from . import generalisation, protocol, runtime, verdict
from .budgets import Budget
from .config import TableConfig
from .table import run_table
from .table_report import markdown as table_markdown
from .workspace import Workspace


@dataclass(frozen=True)
class Where:
    """Where a budget runs: WORK (its folder), OUT (the report), and the data when the budget makes no world."""

    work: Path
    out: Path
    dataroot: Path | None = None
    version: str = "v1.0-trainval"
    jobs: int = -1
    workers: int = -1


def workspace(budget: Budget, where: Where) -> Workspace:
    return Workspace(where.work, protocol=budget.protocol, version=where.version, image_size=budget.cache_size,
                     dataroot=where.dataroot if budget.world is None else None)


def _table(budget: Budget, where: Where, scheme: str, models: tuple[str, ...], progress: bool) -> dict:
    cfg = TableConfig(seeds=budget.seeds, models=models, jobs=where.jobs, workers=where.workers, scheme=scheme,
                      budget=budget, world=budget.world or "",
                      untrained=tuple(m for m in budget.untrained if m in models) if scheme == "supervised" else ())
    return run_table(workspace(budget, where).with_scheme(scheme), where.out, cfg, progress)


def run_budget(budget: Budget, where: Where, progress: bool = True) -> dict:
    """Make every table of the budget; {"sections": {table: markdown}, "payloads": {table: payload},
    "minutes": {table: minutes this call}}."""
    if budget.world is None and where.dataroot is None:
        raise EINetError(f"budget {budget.name} makes no world: give the data (--dataroot)")
    check_models(budget)
    ws, tables = workspace(budget, where), set(budget.tables)
    sections, payloads, minutes = {}, {}, {}

    def timed(name: str, make) -> None:
        started = time.perf_counter()
        payloads[name], sections[name] = make()
        minutes[name] = (time.perf_counter() - started) / 60

    if tables & {"I", "II", "III", "protocol"}:
        timed("I", lambda: _with_markdown(_table(budget, where, "supervised", budget.supervised_rows(), progress)))
    if "fig3" in tables:
        timed("fig3", lambda: _with_markdown(_table(budget, where, "self-supervised", budget.rows["fig3"],
                                                    progress)))
    if "III" in tables:
        timed("III", lambda: _written(where.out, "generalisation", generalisation.generalisation_scores(
            ws, budget.rows["III"], budget.seeds, where.workers, progress, budget.zero_shot_world),
            generalisation.markdown, lambda p: generalisation.figure(p, where.out / "generalisation.png")))
    if "protocol" in tables and budget.protocol == "strict":
        timed("protocol", lambda: _written(where.out, "protocol", protocol.protocol_scores(
            ws, budget.rows["protocol"], budget.seeds, where.workers, progress), protocol.markdown))
    if "IV" in tables:
        timed("IV", lambda: _runtime(where.out, budget.runtime_preset))
    rows = verdict.verdicts(payloads.get("I"), payloads.get("fig3"), payloads.get("IV"), payloads.get("III"))
    sections["verdict"] = verdict.markdown(rows)
    write_bytes(where.out / "verdict.md", sections["verdict"].encode())
    header = f"# EINet experiments, budget `{budget.name}`\n\nData {ws.dataroot}; work folder {ws.root}.\n\n"
    write_bytes(where.out / "report.md", (header + "\n".join(sections.values())).encode())
    return {"sections": sections, "payloads": payloads, "minutes": minutes}


def check_models(budget: Budget) -> None:
    """Build each row's model with ImageNet-initialised encoders once, before any split or cache is written:
    weights missing from torch's cache stop the call here, not an hour in."""
    from ..models import create_model, model_class
    from .variants import row

    for name in dict.fromkeys(n for t in budget.tables for n in budget.rows.get(t, ())):
        r = row(name, budget)
        if model_class(r.model).pretrainable:
            create_model(r.model, preset=r.schedule["preset"], **r.overrides)


def _with_markdown(payload: dict) -> tuple[dict, str]:
    return payload, table_markdown(payload)


def _written(out: Path, name: str, payload: dict, markdown, draw=None) -> tuple[dict, str]:
    text = markdown(payload)
    write_json(out / f"{name}.json", payload)
    write_bytes(out / f"{name}.md", text.encode())
    if draw is not None:
        draw(payload)
    return payload, text


def _runtime(out: Path, preset: str) -> tuple[dict, str]:
    import torch

    device = "cuda" if torch.cuda.is_available() else "cpu"
    result = runtime.einet_runtime(preset, device, repeat=3)
    write_json(out / "einet_runtime.json", result)
    text = runtime.markdown(result)
    write_bytes(out / "table4.md", text.encode())
    return result, text
