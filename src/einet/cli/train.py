"""`einet train`: train a registered model on a NUSC-PR split (paper optimiser and schedule by default)."""

from __future__ import annotations

import json

from .common import add_dataroot_args


def register(sub) -> None:
    p = sub.add_parser("train", help="train a model on a NUSC-PR split from the preprocessing cache",
                       description="Train with tuples of 1 query + positives + negatives (the paper's batch of "
                                   "7) and the model's own loss. Defaults are the paper's: Adam, lr 1e-5, x0.5 "
                                   "every 5 epochs, 20 epochs. A checkpoint (safetensors + JSON) every epoch, "
                                   "RUN/log.csv, TensorBoard events, validation AR@N; --resume continues exactly. "
                                   "Several GPUs: torchrun --nproc-per-node N -m einet train ...")
    add_dataroot_args(p)
    p.add_argument("--model", default="einet", help="registered model: einet, einet_rl, einet_rc, netvlad, "
                   "mrnetvlad, ot, cvtnet, adafusion, lcpr (`einet model list`)")
    p.add_argument("--preset", default="paper", help="model preset: paper or tiny")
    p.add_argument("--split", required=True)
    p.add_argument("--cache", required=True)
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--lr", type=float, default=1e-5)
    p.add_argument("--lr-step", type=int, default=5)
    p.add_argument("--lr-gamma", type=float, default=0.5)
    p.add_argument("--steps-per-epoch", type=int, default=0, help="fixed budget per epoch (default: every tuple)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-validate", action="store_true")
    p.add_argument("--locations", default="", help="comma-separated locations of the split to train on "
                   "(default: all)")
    p.add_argument("--device", default="auto", help="auto (the GPU when there is one), cpu, cuda")
    p.add_argument("--no-amp", action="store_true", help="no bfloat16 autocast on GPUs")
    p.add_argument("--negatives", choices=("fixed", "mined"), default="fixed",
                   help="fixed: the split's pre-sampled negatives (the paper's protocol); mined: each step's "
                   "negatives drawn among the database frames beyond the negative distance that the current "
                   "model finds nearest, as LCPR's training does (supervised splits)")
    p.add_argument("--mine-candidates", type=int, default=100,
                   help="mined: random far database frames ranked per step (default 100)")
    p.add_argument("--mine-hardest", type=int, default=16,
                   help="mined: the negatives are drawn among this many nearest candidates (default 16)")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..train.config import TrainConfig
    from ..train.loop import train

    cfg = TrainConfig(model=args.model, preset=args.preset, epochs=args.epochs, lr=args.lr, lr_step=args.lr_step,
                      lr_gamma=args.lr_gamma, seed=args.seed, steps_per_epoch=args.steps_per_epoch,
                      validate=not args.no_validate, device=args.device, amp=not args.no_amp,
                      locations=tuple(x for x in args.locations.split(",") if x), negatives=args.negatives,
                      mine_candidates=args.mine_candidates, mine_hardest=args.mine_hardest)
    result = train(args.dataroot, args.version, args.split, args.cache, args.out, cfg, resume=args.resume,
                   progress=not args.quiet)
    print(json.dumps(result["epochs"][-1] if result["epochs"] else {}))
    return 0
