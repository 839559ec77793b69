"""`einet train`: train a registered model on a NUSC-PR split (paper optimiser and schedule by default)."""

from __future__ import annotations

import json

from .common import add_dataroot_args, preset_help, workers_help
from .options import add_config_options, add_override_arg, comma_list, config_from_args, parse_overrides

# TrainConfig's fields as options (types and defaults come from the dataclass).
TRAIN_HELP = {
    "model": "registered model (`einet model list`)",
    "preset": preset_help(),
    "recipe": "model: each setting not given is the model's own (how its authors trained it; `einet model "
              "summary` shows it); paper-common: the paper's recipe for every model (Adam, lr 1e-5, x0.5 every 5 "
              "epochs, 20 epochs, the split's negatives)",
    "epochs": "training epochs",
    "optimizer": "adam, amsgrad or sgd",
    "lr": "learning rate",
    "lr_step": "epochs between learning-rate decays",
    "lr_gamma": "learning-rate factor at each decay",
    "weight_decay": "weight decay (L2) of the optimiser",
    "momentum": "SGD momentum",
    "steps_per_epoch": "fixed budget of steps per epoch (0: every training tuple once)",
    "warmup_steps": "steps of the model's warm-up stage before the first epoch, one frame each (EINet: its camera "
                    "branch learns depth from the LiDAR alone; `einet model summary` says which models have one)",
    "warmup_lr": "learning rate of the warm-up stage's own Adam",
    "seed": "random seed of the model's initialisation and the tuple order",
    "validate": "validation AR@N after every epoch",
    "locations": "locations of the split to train and validate on",
    "device": "auto (the GPU when there is one), cpu, cuda or cuda:N",
    "amp": "bfloat16 autocast on GPUs",
    "negatives": "fixed: the split's pre-sampled negatives (the paper's protocol); mined: each step's negatives "
                 "drawn among the far database frames the current model finds nearest, as LCPR's training",
    "mine_candidates": "mined: random far database frames ranked per step",
    "mine_hardest": "mined: the negatives are drawn among this many nearest candidates",
    "workers": workers_help(),
}
CHOICES = {"negatives": ("fixed", "mined"), "recipe": ("model", "paper-common"),
           "optimizer": ("adam", "amsgrad", "sgd")}


def register(sub) -> None:
    from ..train.config import TrainConfig

    p = sub.add_parser("train", help="train a model on a NUSC-PR split from the preprocessing cache",
                       description="Train with tuples of 1 query + positives + negatives (the paper's batch of "
                                   "7) and the model's own loss and, by default, its own recipe (optimiser, "
                                   "learning rate, schedule, negatives; docs/baselines.md). A checkpoint "
                                   "(safetensors + JSON) every epoch, "
                                   "RUN/log.csv, TensorBoard events, validation AR@N; --resume continues exactly. "
                                   "Several GPUs: torchrun --nproc-per-node N -m einet train ...")
    add_dataroot_args(p)
    p.add_argument("--split", required=True, help="NUSC-PR split folder (`einet benchmark build`)")
    p.add_argument("--cache", required=True, help="preprocessing cache of the split (`einet preprocess`)")
    p.add_argument("--out", required=True, help="run folder")
    add_config_options(p, TrainConfig, TRAIN_HELP, choices=CHOICES)
    add_override_arg(p, "change one field of the model's preset config")
    p.add_argument("--condition-weights", type=comma_list(), default=(), metavar="COND=W,...",
                   help="draw the training tuples whose query is at night, in rain or by day this many times as "
                        "often (e.g. night=4; the others 1; default: every tuple once an epoch, in turn)")
    p.add_argument("--pretrained", default=None, metavar="imagenet|none|PATH",
                   help="the image encoder's initialisation: imagenet (torchvision's weights from torch's cache; "
                        "never downloaded), none (random) or a state-dict file (default: the preset's, ImageNet "
                        "for the paper preset, random for tiny and cpu)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..models import pretrained_override
    from ..runs import RunData
    from ..train.config import TrainConfig
    from ..train.trainer import train

    cfg = config_from_args(TrainConfig, args, TRAIN_HELP, condition_weights=condition_weights(args.condition_weights))
    overrides = {**parse_overrides(args.overrides), **pretrained_override(cfg.model, args.pretrained)}
    result = train(RunData(args.dataroot, args.version, args.split, args.cache), args.out, cfg, resume=args.resume,
                   progress=not args.quiet, overrides=overrides)
    print(json.dumps(result["epochs"][-1] if result["epochs"] else {}))
    return 0


def condition_weights(items: tuple[str, ...]) -> dict:
    """('night=4', ...) -> {"night": 4.0, ...} (TrainConfig refuses an unknown condition or a weight <= 0)."""
    from ..errors import EINetError

    weights = {}
    for item in items:
        condition, _, value = item.partition("=")
        try:
            weights[condition.strip()] = float(value)
        except ValueError:
            raise EINetError(f"--condition-weights {item!r}: expected COND=WEIGHT, e.g. night=4") from None
    return weights
