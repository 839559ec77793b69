"""The paper's experiments (`einet experiments`) and the demo (`einet demo`) on top of train and evaluate."""

from .config import ExperimentConfig

__all__ = ["ExperimentConfig", "run_experiments"]


def __getattr__(name):
    # run_experiments pulls in torch and every model: only when it is used (the CLI's parser reads the config).
    if name == "run_experiments":
        from .report import run_experiments

        return run_experiments
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
