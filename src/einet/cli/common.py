"""Arguments shared by the subcommands."""

from __future__ import annotations

from pathlib import Path

from ..errors import DatasetError


def add_dataroot_args(parser) -> None:
    """--dataroot and --version, the same for real nuScenes and synthetic worlds."""
    parser.add_argument("--dataroot", required=True, help="nuScenes-format dataroot (real or synthetic)")
    parser.add_argument("--version", default=None,
                        help="table folder inside the dataroot, as nuscenes-devkit's `version` (v1.0-trainval, "
                             "v1.0-mini, ...; default: the dataroot's only v1.0-* folder)")


def add_workers_arg(parser) -> None:
    """--workers for commands that read frames through the data pipeline (einet.data.pipeline)."""
    from ..machine import default_workers

    parser.add_argument("--workers", type=int, default=-1,
                        help=f"processes that read and decode frames beside this one (default -1: $EINET_WORKERS, "
                             f"else one per core but this process's, at most 8; {default_workers()} here; 0: read "
                             "in this process)")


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
