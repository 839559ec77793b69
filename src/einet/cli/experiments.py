"""`einet experiments`: the paper's Tables I-IV and Fig. 3 on any dataroot, in one report folder."""

from __future__ import annotations

from .common import add_dataroot_args, preset_help, workers_help
from .options import add_config_options, add_override_arg, config_from_args, parse_overrides
from .train import CHOICES, TRAIN_HELP

EXPERIMENT_HELP = {
    "preset": preset_help("model preset of every method that has it"),
    "protocol": "paper: as the released scripts; strict: the database only from before the date threshold",
    "tables": "the tables to make, among I, fig3, II, III, IV",
    "train_location": "the location every method trains on (Table III tests the others)",
    "workers": workers_help(pool=True),
}
# The common training recipe of every run (`einet train`'s options of the same names).
RECIPE = ("recipe", "epochs", "steps_per_epoch", "optimizer", "lr", "lr_step", "lr_gamma", "weight_decay", "momentum",
          "negatives", "validate", "seed")


def register(sub) -> None:
    from ..experiments.config import ExperimentConfig

    p = sub.add_parser("experiments", help="run the paper's experiments (Tables I-IV, Fig. 3) into a report",
                       description="Build the NUSC-PR splits, preprocess, train every method of the paper's "
                                   "tables, evaluate them and write REPORT/report.md with Table I (supervised), "
                                   "Fig. 3 (self-supervised curve, PNG), Table II (ablation), Table III (other "
                                   "locations), Table IV (runtime), each also as CSV. Runs, splits and the cache "
                                   "are reused on a second call.")
    add_dataroot_args(p)
    p.add_argument("--out", required=True, help="report folder")
    add_config_options(p, ExperimentConfig, EXPERIMENT_HELP, choices={"protocol": ("paper", "strict")})
    default = ExperimentConfig()
    add_config_options(p, type(default.train), {k: TRAIN_HELP[k] for k in RECIPE}, base=default.train,
                       choices=CHOICES)
    p.add_argument("--pretrained", default=None, metavar="imagenet|none|PATH",
                   help="initialisation of every image encoder: imagenet (torchvision's weights from torch's "
                        "cache; never downloaded), none (random) or a state-dict file (default: the preset's, "
                        "ImageNet for paper, random for tiny)")
    add_override_arg(p, "change a config field of every model that has it")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..experiments import ExperimentConfig, run_experiments

    base = ExperimentConfig()
    recipe = config_from_args(type(base.train), args, {k: TRAIN_HELP[k] for k in RECIPE}, base=base.train)
    cfg = config_from_args(ExperimentConfig, args, EXPERIMENT_HELP, train=recipe, pretrained=args.pretrained,
                           overrides=parse_overrides(args.overrides))
    result = run_experiments(args.dataroot, args.version, args.out, cfg, progress=not args.quiet)
    print(result["markdown"])
    print(f"written {result['root']}/report.md")
    return 0
