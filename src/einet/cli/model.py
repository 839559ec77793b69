"""`einet model list|summary`: what the registry holds, and each model's modules."""

from __future__ import annotations

from .common import preset_help


def register(sub) -> None:
    p = sub.add_parser("model", help="list registered models; parameter counts and output shapes per module",
                       description="Inspect the model registry.")
    cmds = p.add_subparsers(dest="model_command", metavar="STEP", required=True)
    cmds.add_parser("list", help="registered model names").set_defaults(func=run_list)
    s = cmds.add_parser("summary", help="parameters and output shape of each module, from one forward pass")
    s.add_argument("name", help="registered model name, e.g. einet")
    s.add_argument("--preset", default=None, help=preset_help("model preset (default: paper)"))
    s.set_defaults(func=run_summary)


def run_list(args) -> int:
    from ..models import list_models

    print("\n".join(list_models()))
    return 0


def run_summary(args) -> int:
    from ..models import create_model, random_init
    from ..models.summary import summarize

    model = create_model(args.name, **({"preset": args.preset} if args.preset else {}), **random_init(args.name))
    rows = summarize(model)
    width = max(len(r[0]) for r in rows)
    from ..models import has_presets

    preset = args.preset or ("paper" if has_presets(args.name) else "no")
    print(f"{args.name} ({preset} preset)\n")
    out_dim = rows[-1][2].split("x")[-1]
    norm = "free" if model.descriptor_norm is None else f"{model.descriptor_norm:.4g}"
    original = getattr(model, "original", {})
    line = f"descriptor: {out_dim}-d, L2 norm {norm}"
    if original:
        line += f"; original: {original.get('descriptor_dim', '?')}-d"
        line += f" ({original['note']})" if "note" in original else ""
    if not model.training_free():
        r = model.recipe
        line += (f"\ntraining recipe (`einet train` default): {r.optimizer}, lr {r.lr:g}, x{r.lr_gamma:g} every "
                 f"{r.lr_step} epochs, {r.epochs} epochs, {r.negatives} negatives"
                 + (f", weight decay {r.weight_decay:g}" if r.weight_decay else "")
                 + (f", momentum {r.momentum:g}" if r.momentum else "") + f"\n  source: {r.source}")
        if model.warmup:
            line += f"\nwarm-up stage (`einet train --warmup-steps N`): {model.warmup}"
    print(line + "\n")
    print(f"{'module':<{width}}  {'parameters':>12}  output")
    for name, n, shape in rows:
        print(f"{name:<{width}}  {n:>12,}  {shape}")
    return 0
