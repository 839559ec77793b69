"""Arguments shared by the subcommands."""

from __future__ import annotations


def add_dataroot_args(parser) -> None:
    """--dataroot and --version, the same for real nuScenes and synthetic worlds."""
    parser.add_argument("--dataroot", required=True, help="nuScenes-format dataroot (real or synthetic)")
    parser.add_argument("--version", default="v1.0-trainval", help="table folder name (default: v1.0-trainval)")
