"""Training runs: the folder a run lives in (`Run`), and the helpers every user of a model shares: its
descriptors of a list of frames (`describe`) and batches moved to its device (`to_device`)."""

from .data import RunData, check_same_data
from .describe import describe
from .device import to_device
from .run import RESUMABLE, RUN_FORMAT, Run

__all__ = ["RESUMABLE", "RUN_FORMAT", "Run", "RunData", "check_same_data", "describe", "to_device"]
