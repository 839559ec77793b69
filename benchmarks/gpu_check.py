"""The prepared GPU check: one command, a few minutes on one GPU, a JSON of what the paper's Table IV and a
user's training need.

1. Table IV: EINet's inference time per module (forward hooks on the real forward pass), fp32 and bf16
   autocast, beside the paper's A100 figures. Target on a GPU: <= 25 ms a frame (the paper: 186 ms).
2. The pseudo-depth transform alone (6 x 352 x 640 depth maps -> 352 x 1056). Target on a GPU: <= 1 ms.
3. One training step (1 query + 2 positives + 4 negatives, the model's own loss, bf16 autocast on a GPU) of
   every trainable model: time and peak GPU memory.
4. torch.compile of EINet's forward, where it helps: compiled against eager time.

On a machine without a GPU it runs the same steps on the CPU at the tiny preset (--small), which is what the
test suite does; the JSON says which device and preset each figure comes from.

    python benchmarks/gpu_check.py [--small] [--repeat 10] [--no-compile] [--out benchmarks/results/gpu_check.json]
"""

from __future__ import annotations

import argparse
import contextlib
import time
from pathlib import Path

import torch
from harness import RESULTS, median_ms, print_table, save

TRAINABLE = ("netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr", "einet", "einet_rl", "einet_rc")


def timed(fn, device: torch.device, repeat: int) -> float:
    """Median milliseconds of fn() after one warm-up, the GPU synchronised around each call."""
    return median_ms(fn, repeat, sync=torch.cuda.synchronize if device.type == "cuda" else None)


def table4(preset: str, device: torch.device, repeat: int) -> dict:
    from einet.models import create_model, random_init
    from einet.models.summary import example_batch
    from einet.report.runtime import PAPER_MS, module_times
    from einet.runs import to_device

    model = create_model("einet", preset=preset, **random_init("einet")).to(device).eval()
    batch = to_device(example_batch(model), device)
    runs = {"fp32": module_times(model, batch, repeat)}
    runs["bf16"] = module_times(model, batch, repeat, autocast=True)
    return {"preset": preset, "paper_a100_ms": PAPER_MS, **runs}


def pseudo_depth(preset: str, device: torch.device, repeat: int) -> float:
    from einet.models import create_model, random_init
    from einet.models.summary import example_batch
    from einet.runs import to_device

    model = create_model("einet", preset=preset, **random_init("einet")).to(device).eval()
    batch = to_device(example_batch(model), device)
    h, w = model.cfg.image_height, model.cfg.image_width
    depth = torch.rand(1, 6, h, w, device=device) * 40 + 1
    with torch.no_grad():
        return timed(lambda: model.pseudo_depth(depth, batch["calib"]["intrinsics"], batch["calib"]["cam_to_lidar"]),
                     device, repeat)


def training_step(name: str, preset: str, device: torch.device, repeat: int) -> dict:
    from einet.models import create_model, random_init
    from einet.models.summary import example_batch
    from einet.runs import to_device

    torch.manual_seed(0)
    model = create_model(name, preset=preset, **random_init(name)).to(device).train()
    batch = to_device(example_batch(model, frames=7), device)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=1e-5)
    autocast = torch.autocast("cuda", dtype=torch.bfloat16) if device.type == "cuda" else contextlib.nullcontext()

    def step():
        with autocast:
            loss = model.training_loss(model(batch), batch, 2, 4, torch.Generator().manual_seed(0))["total"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    ms = timed(step, device, repeat)
    peak = torch.cuda.max_memory_allocated(device) / 2**20 if device.type == "cuda" else None
    return {"model": name, "preset": preset, "ms": ms, "peak_mib": peak}


def compiled_forward(preset: str, device: torch.device, repeat: int) -> dict:
    from einet.models import create_model, random_init
    from einet.models.summary import example_batch
    from einet.runs import to_device

    model = create_model("einet", preset=preset, **random_init("einet")).to(device).eval()
    batch = to_device(example_batch(model), device)
    with torch.no_grad():
        eager = timed(lambda: model(batch), device, repeat)
        try:
            compiled = torch.compile(model)
            t = time.perf_counter()
            compiled(batch)
            compile_s = time.perf_counter() - t
            fast = timed(lambda: compiled(batch), device, repeat)
        except Exception as err:  # a backend missing on this machine: say so, keep the other figures
            return {"eager_ms": eager, "error": f"{type(err).__name__}: {err}"[:300]}
    return {"eager_ms": eager, "compiled_ms": fast, "compile_s": compile_s, "speed_up": eager / fast}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--small", action="store_true", help="tiny presets (the default without a GPU)")
    parser.add_argument("--repeat", type=int, default=10, help="timed repetitions of each figure")
    parser.add_argument("--no-compile", action="store_true", help="skip torch.compile (minutes on a CPU)")
    parser.add_argument("--models", default=",".join(TRAINABLE), help="models whose training step is timed")
    parser.add_argument("--out", type=Path, default=RESULTS / "gpu_check.json", help="JSON to write")
    args = parser.parse_args(argv)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    preset = "tiny" if args.small or device.type == "cpu" else "paper"
    started = time.perf_counter()
    result = {"device": torch.cuda.get_device_name(0) if device.type == "cuda" else "cpu", "preset": preset,
              "torch": str(torch.__version__)}
    result["table4"] = table4(preset, device, args.repeat)
    result["pseudo_depth_ms"] = pseudo_depth(preset, device, args.repeat)
    result["training_steps"] = [training_step(m, preset, device, max(2, args.repeat // 3))
                                for m in args.models.split(",") if m]
    if not args.no_compile:
        result["compile"] = compiled_forward(preset, device, args.repeat)
    result["seconds"] = time.perf_counter() - started
    t4 = result["table4"]
    print_table(f"Table IV, EINet {preset} preset on {result['device']} (ms per frame)",
                ["module", "fp32", "bf16", "paper (A100)"],
                [[k, f"{t4['fp32'][k]:.2f}", f"{t4['bf16'][k]:.2f}", f"{t4['paper_a100_ms'][k]:.2f}"]
                 for k in t4["fp32"]])
    print_table("Training step, 7 frames", ["model", "ms", "peak MiB"],
                [[r["model"], f"{r['ms']:.1f}", "" if r["peak_mib"] is None else f"{r['peak_mib']:.0f}"]
                 for r in result["training_steps"]])
    print(f"\npseudo-depth transform: {result['pseudo_depth_ms']:.2f} ms (target on a GPU: <= 1 ms)")
    print(f"EINet inference: {t4['bf16']['total']:.1f} ms bf16, {t4['fp32']['total']:.1f} ms fp32 "
          "(target on a GPU: <= 25 ms)")
    if "compile" in result:
        print(f"torch.compile: {result['compile']}")
    print(f"written {save('gpu_check', result, args.out)} in {result['seconds']:.0f} s")
    return result


if __name__ == "__main__":
    main()
