"""`einet export`: a model's inference graph as ONNX, checked against PyTorch with onnxruntime."""

from __future__ import annotations

from .common import output_in
from .online import model_args, recognizer_of


def register(sub) -> None:
    p = sub.add_parser("export", help="export a model's inference graph (one frame -> descriptor) to ONNX",
                       description="Exports the graph for one frame (batch size 1) with flat tensor inputs named "
                                   "after the batch keys, and checks onnxruntime's descriptor against PyTorch's "
                                   "(cosine) on an example frame. Models that read raw point lists (scan context, "
                                   "the handcrafted fusion) cannot be exported.")
    model_args(p)
    p.add_argument("--format", default="onnx", choices=("onnx",), help="export format (default: onnx)")
    p.add_argument("--out", required=True, help="folder to write the graph into (OUT/<model>.onnx)")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from ..errors import EINetError
    from ..models.summary import example_batch
    from ..online.export import export_onnx, input_names, onnx_descriptor

    output_in(args.out, "<model>.onnx")  # refused before the model is loaded
    recognizer = recognizer_of(args)
    model = recognizer.model
    out = output_in(args.out, f"{recognizer.name}.onnx")
    batch = example_batch(model)
    theirs = recognizer.describe({k: (v[:1] if not isinstance(v, dict) else {c: t[:1] for c, t in v.items()})
                                  for k, v in batch.items()}, role="database")  # the ONNX graph's output
    if not np.isfinite(theirs).all():  # checked before anything is written: an existing --out stays as it is
        raise EINetError(f"{recognizer.name}: the descriptor of the example frame is not finite (the weights may be "
                         f"NaN: a diverged run); no model was exported, {out} is unchanged")
    path = export_onnx(model, batch, out, recognizer.name)
    ours = onnx_descriptor(path, batch, model.required_inputs)
    cosine = float((ours * theirs).sum() / (np.linalg.norm(ours) * np.linalg.norm(theirs)))
    print(f"written {path} ({path.stat().st_size / 1e6:.1f} MB); inputs {', '.join(input_names(model.required_inputs))}"
          f"; onnxruntime vs torch cosine {cosine:.6f}")
    return 0
