"""The six baselines train and evaluate through the same code as EINet, on the tiny world."""

import json
import random

import pytest
import torch

from einet.cli import main
from einet.data import FrameLoader, training_tuples
from einet.models import create_model
from einet.nuscenes import NuScenesReader
from einet.train.loop import initialise

from .test_models import BASELINES

# The camera models start from k-means centroids that already separate the tiny world's places well; a
# large step would first undo that, so they get the smaller learning rate.
LEARNING_RATE = {"netvlad": 3e-5, "mrnetvlad": 3e-5}
# LCPR's tiny preset keeps ResNet-18's widths (a few seconds a step on two cores); its CPU preset has the same
# structure at a tenth of the cost.
PRESET = {"lcpr": "cpu"}


@pytest.fixture(scope="module")
def tuples_and_loader(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    tuples = training_tuples(split)
    random.Random(0).shuffle(tuples)
    return tuples, FrameLoader(NuScenesReader(world), cache), split


@pytest.mark.parametrize("name", BASELINES)
def test_short_training_lowers_held_out_loss(name, tuples_and_loader):
    tuples, loader, split = tuples_and_loader
    held, train = tuples[:8], tuples[8:]
    torch.manual_seed(0)
    model = create_model(name, preset=PRESET.get(name, "tiny"))
    initialise(model, loader, split, seed=0)
    batches = {tuple(t): loader.batch_for(model, t) for t in held + train}
    opt = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE.get(name, 1e-3))

    def held_out() -> float:
        model.eval()
        with torch.no_grad():
            values = [model.training_loss(model(batches[tuple(t)]), batches[tuple(t)], 2, 4)["total"].item()
                      for t in held]
        model.train()
        return sum(values) / len(values)

    before = held_out()
    for step in range(30):
        b = batches[tuple(train[step % len(train)])]
        loss = model.training_loss(model(b), b, 2, 4)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = held_out()
    print(f"{name}: held-out loss {before:.4f} -> {after:.4f}")
    assert after < 0.8 * before


@pytest.mark.parametrize("name", BASELINES)
def test_einet_train_and_evaluate_run_every_baseline(name, tiny_train_inputs, tmp_path, capsys):
    world, split, cache = tiny_train_inputs
    run = tmp_path / name
    assert main(["train", "--dataroot", str(world), "--split", str(split), "--cache", str(cache), "--model", name,
                 "--preset", PRESET.get(name, "tiny"), "--epochs", "1", "--steps-per-epoch", "2", "--lr", "1e-4",
                 "--no-validate", "--quiet", "--out", str(run)]) == 0
    assert (run / "checkpoints" / "epoch_001.safetensors").is_file()
    assert any((run / "tensorboard").iterdir())
    capsys.readouterr()
    assert main(["evaluate", "--dataroot", str(world), "--run", str(run), "--split", str(split)]) == 0
    r = json.loads((run / "eval-test" / "results.json").read_text())["locations"]["boston-seaport"]
    assert r["queries"] > 0 and 0 <= r["recall_at"]["1"] <= r["recall_at"]["20"] <= 100
