"""DDP: two CPU processes (gloo) train a few steps and end with the same weights on both ranks."""

import os

import torch
import torch.multiprocessing as mp
from safetensors.torch import load_file, save_file

from einet.train.config import TrainConfig


def _rank(rank: int, world: int, port: int, inputs, out: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), LOCAL_RANK=str(rank),
                      WORLD_SIZE=str(world))
    torch.set_num_threads(1)
    from einet.runs import RunData
    from einet.train.trainer import train

    world_root, split, cache = inputs
    cfg = TrainConfig(model="ot", preset="tiny", epochs=1, lr=1e-3, steps_per_epoch=4, validate=False, device="cpu",
                      workers=1)  # each rank's share of the steps read by a loading process of its own
    model = train(RunData(world_root, "v1.0-trainval", split, cache), f"{out}/run", cfg, progress=False)["model"]
    save_file({k: v.contiguous() for k, v in model.state_dict().items()}, f"{out}/rank{rank}.safetensors")
    torch.distributed.destroy_process_group()


def test_two_processes_end_with_identical_weights(tiny_train_inputs, tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mp.spawn(_rank, args=(2, port, tiny_train_inputs, str(tmp_path)), nprocs=2, join=True)
    a, b = load_file(tmp_path / "rank0.safetensors"), load_file(tmp_path / "rank1.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    # Training moved the weights: rank 0's checkpoint is the trained model, not the initialisation.
    written = load_file(tmp_path / "run" / "checkpoints" / "epoch_001.safetensors")
    assert all(torch.equal(written[f"model.{k}"], a[k]) for k in a)
    torch.manual_seed(0)
    from einet.models import create_model

    fresh = create_model("ot", preset="tiny").state_dict()
    assert any(not torch.equal(fresh[k], a[k]) for k in a)
