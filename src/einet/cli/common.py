"""Arguments shared by the subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import DatasetError, EINetError
from .options import LazyHelp


def add_dataroot_args(parser) -> None:
    """--dataroot and --version, the same for real nuScenes and synthetic worlds."""
    parser.add_argument("--dataroot", required=True, help="nuScenes-format dataroot (real or synthetic)")
    parser.add_argument("--version", default=None,
                        help="table folder inside the dataroot, as nuscenes-devkit's `version` (v1.0-trainval, "
                             "v1.0-mini, ...; default: the dataroot's only v1.0-* folder)")


FILE_SUFFIXES = (".png", ".jpg", ".json", ".onnx", ".npz", ".csv", ".md")


def output_in(folder: str | Path, name: str) -> Path:
    """FOLDER/NAME: `--out` names a folder in every command (this project's CLI vocabulary). A file there, or a
    name with a file's suffix (`--out frame.png`, as some commands once took it), is refused before any work."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise EINetError(f"--out {folder}: a file, not a folder; --out names the folder einet writes {name} into")
    if not folder.exists() and folder.suffix.lower() in FILE_SUFFIXES:
        raise EINetError(f"--out {folder}: a file name, but --out names a folder in every einet command (this one "
                         f"writes {name} into it): give --out {folder.parent}")
    return folder / name


def add_workers_arg(parser, pool: bool = False) -> None:
    """--workers, the same option with the same default (-1) everywhere: the data pipeline's loading processes
    (einet.data.pipeline) or, with `pool`, the processes of a command's pool (synth, preprocess)."""
    parser.add_argument("--workers", type=worker_count, default=-1, metavar="N",
                        help=workers_help(pool) + " (default: -1)")


def add_jobs_arg(parser) -> None:
    """--jobs, the same everywhere: runs trained side by side, one torch thread each (-1 one per core, as
    --workers)."""
    parser.add_argument("--jobs", type=worker_count, default=-1, metavar="N",
                        help="runs trained at once, one torch thread each (-1: one per core; 0 or 1: one at a time, "
                             "in this process; default: -1)")


def worker_count(text: str) -> int:
    """An argparse type: -1 (the default), 0, or a bounded number of processes (einet.machine.check_workers)."""
    from ..machine import check_workers

    try:
        return check_workers(int(text), "--workers")
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    except EINetError as err:
        raise argparse.ArgumentTypeError(str(err).removeprefix("--workers ")) from None


def workers_help(pool: bool = False) -> str:
    from ..machine import default_workers, pool_workers

    # --help must work with a bad $EINET_WORKERS: the help says so, a command that loads frames refuses it.
    try:
        here = f"{pool_workers() if pool else default_workers()} here"
    except EINetError as err:
        here = f"here: {err}"
    if pool:
        return (f"processes that compute frames (-1: $EINET_WORKERS, else one per core, at most 8; "
                f"{here}; 0 or 1: in this process)")
    return (f"processes that read and decode frames beside this one (-1: $EINET_WORKERS, else one per "
            f"core but this process's, at most 8; {here}; 0: read in this process)")


def preset_help(what: str = "model preset") -> LazyHelp:
    """`what`: the presets of every registered model, from the registry."""

    def make() -> str:
        from ..models import list_models, model_class

        groups: dict[tuple, list[str]] = {}
        for name in list_models():
            if model_class(name).presets:
                groups.setdefault(tuple(model_class(name).presets), []).append(name)
        shown = "; ".join(f"{', '.join(p)} ({', '.join(models)})" for p, models in groups.items())
        return f"{what}: {shown}"

    return LazyHelp(make)


def infer_version(dataroot: str) -> str:
    """The one `v1.0-*` table folder of a dataroot; an error naming the folders when there are none or several."""
    root = Path(dataroot)
    if not root.is_dir():
        raise DatasetError(f"--dataroot {dataroot}: no such folder")
    found = sorted(p.name for p in root.glob("v1.0-*") if p.is_dir())
    if len(found) != 1:
        what = "no v1.0-* table folder" if not found else f"several table folders ({', '.join(found)})"
        raise DatasetError(f"--dataroot {dataroot} has {what}; name one with --version")
    return found[0]
