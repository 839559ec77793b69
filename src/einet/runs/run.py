"""`Run`: the one owner of a training run's folder. Nothing else reads or writes these files.

    RUN/run.json                         what was trained and how (format, model, preset, overrides, the
                                         resolved training config, split and cache with the split's hash)
    RUN/checkpoints/epoch_<e>.{safetensors,json}   one checkpoint per epoch (checkpoint.py)
    RUN/log.csv                          one row per finished epoch (loss, lr, seconds, data_wait, val AR@N)
    RUN/tensorboard/                     TensorBoard events
    RUN/eval-<tag>/                      the scores of one evaluation (a query set, a degradation, ...)
"""

from __future__ import annotations

import csv
import hashlib
import re
import shutil
from pathlib import Path

import msgspec

from ..benchmark.files import load_manifest
from ..errors import EINetError
from ..io import atomic_path, read_json, write_json
from ..models import create_model, random_init
from .checkpoint import checkpoint_paths, load_checkpoint, save_checkpoint

RUN_FORMAT = "einet-run/2"
# Settings a resumed run may change: more epochs, where it runs, whether it validates, how many processes
# load the data (none changes the weights), and which recipe named the resolved values.
RESUMABLE = ("epochs", "device", "validate", "validate_last", "workers", "recipe")
_EPOCH = re.compile(r"epoch_(\d+)\.json")


def _plain(value):
    """As stored in JSON (tuples become lists), for comparisons with what a run recorded."""
    return msgspec.json.decode(msgspec.json.encode(value))


class Run:
    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r})"

    # -- the record -----------------------------------------------------------------------------------

    def exists(self) -> bool:
        return (self.path / "run.json").is_file()

    def info(self) -> dict:
        """run.json; EINetError naming the folder when it is not a run, or one of another format."""
        if not self.path.is_dir():
            raise EINetError(f"{self.path}: no such run folder")
        if not self.exists():
            raise EINetError(f"{self.path}: not a training run (no run.json; `einet train --out` makes one)")
        info = read_json(self.path / "run.json", "run record", "train the run again into a new --out")
        if info.get("format") != RUN_FORMAT:
            raise EINetError(f"{self.path}/run.json: run format {info.get('format', 'einet-run/1')!r}, this einet "
                             f"reads {RUN_FORMAT!r}; train the run again into a new --out")
        return info

    def write_info(self, meta: dict) -> None:
        write_json(self.path / "run.json", {"format": RUN_FORMAT, **meta})

    def check_matches(self, train: dict, overrides: dict, defaults: dict | None = None) -> None:
        """Refuse to continue the run with another resolved training config (`TrainConfig.to_dict()`, which
        names the model and preset) or other model overrides, naming each difference; only the RESUMABLE
        settings may change. `defaults`: the config's defaults, for settings the run predates."""
        stored, train, overrides = self.info(), _plain(train), _plain(overrides)
        changed = [f"overrides: {stored.get('overrides', {})!r} -> {overrides!r}"] \
            if stored.get("overrides", {}) != overrides else []
        # A setting added to the training config after the run was made has its default (`defaults`) there.
        defaults = _plain(defaults or {})
        before = {k: stored["train"].get(k, defaults.get(k)) for k in train}
        changed += [f"{k}: {before[k]!r} -> {v!r}" for k, v in train.items()
                    if k not in RESUMABLE and before[k] != v]
        if changed:
            raise EINetError(f"{self.path} was trained with other settings ({'; '.join(changed)}); use the same "
                             "ones, or another --out")

    def trained_on(self, split: str | Path) -> bool:
        """Whether the run's epochs were trained on the training tuples `split` holds now."""
        return self.info().get("split_sha256") == load_manifest(split)["content_sha256"]

    def check_trained_on(self, split: str | Path) -> None:
        stored, current = self.info().get("split_sha256"), load_manifest(split)["content_sha256"]
        if stored != current:
            raise EINetError(f"{self.path} was trained on a split with content sha256 {str(stored)[:16]}, but "
                             f"{split} has {current[:16]} (rebuilt or another split); delete the run or use "
                             "another --out")

    # -- checkpoints ----------------------------------------------------------------------------------

    def epochs(self) -> list[int]:
        """The epochs with a checkpoint record, in numeric order (other files in checkpoints/ are ignored)."""
        found = [_EPOCH.fullmatch(p.name) for p in (self.path / "checkpoints").glob("epoch_*.json")]
        return sorted(int(m.group(1)) for m in found if m)

    def latest_epoch(self) -> int | None:
        epochs = self.epochs()
        return epochs[-1] if epochs else None

    def epoch_or_latest(self, epoch: int | None) -> int:
        """`epoch` (>= 1, with a checkpoint) or, for None, the latest; EINetError otherwise."""
        if epoch is not None and epoch < 1:
            raise EINetError(f"{self.path}: epoch {epoch}: epochs count from 1 (leave it out for the latest)")
        chosen = epoch or self.latest_epoch()
        if chosen is None:
            raise EINetError(f"{self.path}: no checkpoint (the run has not finished an epoch)")
        if chosen not in self.epochs():
            raise EINetError(f"{self.path}: no checkpoint of epoch {chosen} (it has {self.epochs()})")
        return chosen

    def save_checkpoint(self, epoch: int, step: int, model, optimizer, scheduler) -> Path:
        return save_checkpoint(self.path, epoch, step, model, optimizer, scheduler, self.info())

    def load_checkpoint(self, epoch: int, model, optimizer=None, scheduler=None) -> dict:
        """Restore epoch's weights (and optimiser, schedule, RNG) into `model`; refuses another model."""
        info = self.info()
        expect = {k: info.get(k, {}) if k == "overrides" else info[k] for k in ("model", "preset", "overrides")}
        return load_checkpoint(self.path, epoch, model, optimizer, scheduler, expect)

    def load_model(self, epoch: int | None = None):
        """(the run's model with the weights of `epoch` (default: the latest), that epoch)."""
        info = self.info()
        epoch = self.epoch_or_latest(epoch)
        # The checkpoint replaces every weight: no ImageNet initialisation first.
        model = create_model(info["model"], preset=info["preset"],
                             **{**info.get("overrides", {}), **random_init(info["model"])})
        self.load_checkpoint(epoch, model)
        return model, epoch

    def checkpoint_files(self, epoch: int) -> tuple[Path, Path]:
        return checkpoint_paths(self.path, epoch)

    def trained_cache(self) -> Path:
        """The cache the run was trained from (its frames are what the run is evaluated on by default);
        EINetError naming it when it is not there."""
        cache = Path(self.info()["cache"])
        if not cache.is_dir():
            raise EINetError(f"{self.path}: the cache it was trained from, {cache}, is not there (moved or "
                             "deleted); preprocess the split into that folder again (the run itself is fine)")
        return cache

    def weights_sha256(self, epoch: int) -> str:
        """The sha256 of the epoch's weights file: which weights made a score (experiments reuse scores by it)."""
        digest = hashlib.sha256()
        with open(self.checkpoint_files(epoch)[0], "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        return digest.hexdigest()

    # -- the log and the evaluations ------------------------------------------------------------------

    @property
    def tensorboard_dir(self) -> Path:
        return self.path / "tensorboard"

    def append_log(self, row: dict) -> None:
        """Add a row to log.csv, rewritten atomically (a few rows: one per epoch): the header grows to cover
        every row's keys (an epoch without validation has fewer), and a link planted at log.csv is replaced,
        never written through."""
        self._write_log([*self.log(), {k: str(v) for k, v in row.items()}])

    def complete_last_row(self, values: dict) -> None:
        """Fill columns of log.csv's last row: its epoch's validation when it was scored after training (a
        study's policy, `TrainConfig.validate_last=False`), so that the whole curve is read from the log."""
        rows = self.log()
        if not rows:
            raise EINetError(f"{self.path / 'log.csv'}: no epoch logged yet, nothing to complete")
        rows[-1].update({k: str(v) for k, v in values.items()})
        self._write_log(rows)

    def _write_log(self, rows: list[dict]) -> None:
        header = list(dict.fromkeys(k for r in rows for k in r))
        with atomic_path(self.path / "log.csv") as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=header, restval="")
            writer.writeheader()
            writer.writerows(rows)

    def log(self) -> list[dict]:
        """log.csv's rows (values as text, "" where a row has no value), oldest first; [] before the first
        epoch ends. EINetError naming the file when it is not a table einet wrote."""
        path = self.path / "log.csv"
        if not path.exists():
            return []
        if path.is_symlink() or not path.is_file():
            raise EINetError(f"{path}: not a regular file (einet writes log.csv itself); remove it")
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        # A row shorter than the header (an epoch without validation) lacks the last columns; a longer one
        # has values under no column: which column they belong to is lost.
        if any(None in r for r in rows) or (rows and "epoch" not in rows[0]):
            raise EINetError(f"{path}: the training log is damaged (values under no column, or no epoch column); "
                             "the checkpoints are not affected: delete log.csv to go on (its rows are lost)")
        return [{k: "" if v is None else v for k, v in r.items()} for r in rows]

    def drop_log_after(self, epoch: int) -> None:
        """Keep log.csv's rows up to `epoch` (atomically rewritten): rows of an epoch that died before its
        checkpoint."""
        path = self.path / "log.csv"
        if not path.exists():
            return
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        kept = rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= epoch]
        if len(kept) < len(rows):
            with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
                csv.writer(f).writerows(kept)

    def fork(self, dest: str | Path, last_row: dict | None = None) -> Run:
        """A new run at `dest` that continues this one: its record, checkpoints and log (the log's last row
        updated with `last_row`), written into a temporary folder renamed at the end; its evaluations stay."""
        dest = Path(dest)
        tmp = Run(dest.with_name(dest.name + ".tmp"))
        shutil.rmtree(tmp.path, ignore_errors=True)
        shutil.copytree(self.path / "checkpoints", tmp.path / "checkpoints")
        shutil.copyfile(self.path / "run.json", tmp.path / "run.json")
        rows = self.log()  # read as a table einet wrote (a link or a damaged log is refused)
        if rows:
            tmp._write_log(rows)
        if rows and last_row:
            tmp.complete_last_row(last_row)
        tmp.path.rename(dest)
        return Run(dest)

    def eval_dir(self, tag: str) -> Path:
        """Where the evaluation named `tag` (a query set, with its degradation or split) is written."""
        return self.path / f"eval-{tag}"
