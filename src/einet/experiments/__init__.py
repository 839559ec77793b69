"""The paper's experiments (`einet experiments`) and the demo (`einet demo`) on top of train and evaluate."""

from .config import ExperimentConfig
from .report import run_experiments

__all__ = ["ExperimentConfig", "run_experiments"]
