"""Zero-shot generalisation (the paper's Table III, `einet experiments --tables III`): the study's runs, trained on
boston-seaport, scored on the three Singapore locations without any training there.

    WORK/zero-shot/world           the budget's zero-shot world, `medium-singapore` for the study (each location
                                   the city it is in every world); without one, the dataroot's own locations
    WORK/zero-shot/split           NUSC-PR supervised, strict protocol, the three locations: each location's own
                                   database (frames before its date threshold) and test queries; no tuple of it
                                   is ever trained on
    WORK/zero-shot/cache-<W>x<H>   its frames, at the resolution of each run's own cache
    WORK/zero-shot/floor/<name>    the training-free descriptors' scores
    RUN/eval-test-zero-shot        a run's last checkpoint's scores there (reused while the weights are the same)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..benchmark import SplitConfig
from ..errors import EINetError
from ..evaluate.run import Evaluation
from ..io.figures import pyplot, save_figure
from ..models import create_model
from ..nuscenes import CONDITIONS, NuScenesReader
from ..nuscenes.schema import LOCATION_ABBR
from ..preprocess.cache import CacheConfig, load_cache_manifest
from ..preprocess.run import preprocess
from ..runs import RunData
from ..synth import generate
from .budgets import FLOOR
from .rows import condition_recall, floor_scores, recall, scored_run
from .scores import model_scores, run_scores
from .variants import NS
from .workspace import Workspace, ensure_split

WORLD = "medium-singapore"  # the study's
LOCATIONS = ("singapore-onenorth", "singapore-queenstown", "singapore-hollandvillage")


def zero_shot_root(ws: Workspace) -> Path:
    return ws.root / "zero-shot"


def zero_shot_data(ws: Workspace, world: str | None, workers: int = -1, progress: bool = True) -> Path:
    """The dataroot of Table III's locations: the `world` preset generated into WORK/zero-shot/world, or
    (None) the workspace's own dataroot, whose other locations the runs never trained on."""
    if world is None:
        return ws.dataroot
    root = zero_shot_root(ws) / "world"
    generate(root, world, seed=0, workers=workers, progress=progress)
    return root


def zero_shot_split(ws: Workspace, caches: list[Path], workers: int = -1, progress: bool = True,
                    world: str | None = WORLD) -> tuple[Path, Path, dict[Path, Path]]:
    """(the zero-shot dataroot, WORK/zero-shot/split, {a run's cache: the zero-shot cache of the same config}),
    each made on first use."""
    root = zero_shot_root(ws)
    world = zero_shot_data(ws, world, workers, progress)
    split = ensure_split(NuScenesReader(world, ws.version), str(world), ws.version,
                         SplitConfig(protocol=ws.protocol, locations=LOCATIONS), root / "split")
    mine = {}
    for cache in dict.fromkeys(caches):
        cfg = CacheConfig.from_manifest(load_cache_manifest(cache), cache)
        mine[cache] = root / cfg.folder_name()
        preprocess(world, ws.version, split, mine[cache], cfg, workers=workers, progress=progress)
    return world, split, mine


def location_scores(result: dict) -> dict:
    """{location: {"ar@1", "by_condition": {condition: AR@1 or None}}} of a zero-shot result."""
    out = {}
    for location in LOCATIONS:
        found = result["locations"][location]
        if not found.get("queries"):
            raise EINetError(f"zero-shot split: {location} has no test queries ({found.get('note', '')})")
        out[location] = {"ar@1": float(found["recall_at"]["1"]),
                         "by_condition": {c: condition_recall(result, c, location=location) for c in CONDITIONS}}
    return out


def generalisation_scores(ws: Workspace, models: tuple[str, ...], seeds: tuple[int, ...],
                          workers: int = -1, progress: bool = True, world: str | None = WORLD) -> dict:
    """{"runs": [{model, seed, trained (boston-seaport test AR@1), locations}], "floor": {name: {trained,
    locations}}, "summary": {model: {"trained" or location: {mean, std, per_seed}}}, "queries": {location: test
    queries}}."""
    runs = [(name, seed, *scored_run(ws, name, seed)) for name in models for seed in seeds]
    own = ws.cache()
    dataroot, split, caches = zero_shot_split(ws, [run.trained_cache() for _, _, run, _, _ in runs] + [own],
                                              workers, progress, world)
    ev = Evaluation("test", LOCATIONS, ns=NS, figure=False, workers=workers)
    rows = []
    for name, seed, run, epoch, clean in runs:
        data = RunData(dataroot, ws.version, split, caches[run.trained_cache()])
        result = run_scores(run, epoch, data, ev, "zero-shot")
        rows.append({"model": name, "seed": seed, "trained": recall(clean, 1), "locations": location_scores(result)})
    source = RunData(dataroot, ws.version, split, caches[own]).frames()
    floor, queries = {}, {}
    for name in FLOOR:
        result = model_scores(lambda name=name: create_model(name), name, source, split, ev,
                              zero_shot_root(ws) / "floor" / name)
        floor[name] = {"trained": recall(floor_scores(ws, name)["test"], 1), "locations": location_scores(result)}
        queries = {loc: int(result["locations"][loc]["queries"]) for loc in LOCATIONS}
    summary = {}
    for name in models:
        mine = [r for r in rows if r["model"] == name]
        summary[name] = {"trained": _mean_std([r["trained"] for r in mine]),
                         **{loc: _mean_std([r["locations"][loc]["ar@1"] for r in mine]) for loc in LOCATIONS}}
    return {"seeds": list(seeds), "world": world or str(dataroot), "runs": rows, "floor": floor, "summary": summary,
            "queries": queries}


def _mean_std(values: list[float]) -> dict:
    """Mean, the sample standard deviation (as the study's tables give it) and the values."""
    std = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    return {"mean": float(np.mean(values)), "std": std, "per_seed": [float(v) for v in values]}


def markdown(payload: dict) -> str:
    """Table III's layout: the training location's test AR@1, then each unseen location's."""
    short = {loc: LOCATION_ABBR[loc].upper() for loc in LOCATIONS}
    header = ["method", "BS (trained)", *(f"{short[loc]} ({payload['queries'][loc]} queries)" for loc in LOCATIONS)]
    lines = [f"Test AR@1 (%), trained on boston-seaport (the `medium` world), zero-shot on the `{payload['world']}` "
             f"world's locations (strict protocol); mean ± std over seeds {payload['seeds']}", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, s in payload["summary"].items():
        lines.append(f"| {name} | " + " | ".join(f"{s[k]['mean']:.1f} ± {s[k]['std']:.1f}"
                                                  for k in ("trained", *LOCATIONS)) + " |")
    for name, f in payload["floor"].items():
        lines.append(f"| {name} (training-free) | {f['trained']:.1f} | "
                     + " | ".join(f"{f['locations'][loc]['ar@1']:.1f}" for loc in LOCATIONS) + " |")
    lines += ["", "AR@1 by condition (day / night / rain) on the unseen locations, mean over seeds:", "",
              "| method | " + " | ".join(short.values()) + " |", "|---|" + "---|" * len(LOCATIONS)]
    for name in payload["summary"]:
        mine = [r["locations"] for r in payload["runs"] if r["model"] == name]
        lines.append(f"| {name} | " + " | ".join(_conditions([m[loc]["by_condition"] for m in mine])
                                                 for loc in LOCATIONS) + " |")
    for name, f in payload["floor"].items():
        lines.append(f"| {name} | " + " | ".join(_conditions([f["locations"][loc]["by_condition"]])
                                                 for loc in LOCATIONS) + " |")
    return "\n".join(lines) + "\n"


def figure(payload: dict, out: Path) -> Path:
    """Table III as grouped bars: each method's test AR@1 on the training location and on each unseen one (the
    mean over seeds, the whiskers its min and max), the training-free rows hatched."""
    plt = pyplot()
    columns = ["trained", *LOCATIONS]
    labels = ["BS (trained)", *(LOCATION_ABBR[loc].upper() for loc in LOCATIONS)]
    rows = [(name, [s[c]["mean"] for c in columns], [s[c]["per_seed"] for c in columns], False)
            for name, s in payload["summary"].items()]
    rows += [(f"{name} (training-free)", [f["trained"], *(f["locations"][loc]["ar@1"] for loc in LOCATIONS)], None,
              True) for name, f in payload["floor"].items()]
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / len(rows)
    for i, (name, means, seeds, free) in enumerate(rows):
        x = np.arange(len(columns)) + (i - (len(rows) - 1) / 2) * width
        err = None if seeds is None else [[m - min(s) for m, s in zip(means, seeds)],
                                          [max(s) - m for m, s in zip(means, seeds)]]
        ax.bar(x, means, width, yerr=err, capsize=2, label=name, hatch="//" if free else None,
               edgecolor="white" if free else None)
    ax.set_xticks(np.arange(len(columns)), labels)
    ax.set_ylabel("test AR@1 (%)")
    ax.set_ylim(0, 100)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"Table III: trained on boston-seaport, zero-shot on the {payload['world']} world "
                 f"(whiskers: min-max over seeds {payload['seeds']})", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, out)


def _conditions(per_seed: list[dict]) -> str:
    cells = []
    for c in CONDITIONS:
        values = [p[c] for p in per_seed if p[c] is not None]
        cells.append(f"{np.mean(values):.1f}" if values else "-")
    return " / ".join(cells)
