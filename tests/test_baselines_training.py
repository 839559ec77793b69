"""The six baselines train and evaluate through the same code as EINet, on the tiny world."""

import json
import random

import pytest
import torch

from einet.benchmark import training_tuples
from einet.cli import main
from einet.data import CachedFrames
from einet.models import create_model
from einet.nuscenes import NuScenesReader
from einet.train.initialise import initialise

from .conftest import MARGIN_SEEDS, MARGIN_THREADS, torch_threads
from .test_models import BASELINES

# The camera models' k-means centroids already separate the tiny world's held-out places (held-out loss
# 0.0003 to 0.018 for seeds 0-4, where the ratio below compares noise: 0.0 to 2.7): here they learn from
# random centroids instead, at a smaller learning rate than the others (1e-3 makes their curves jagged).
# OT without the biases in its 1x1 convolutions (OverlapTransformer's) collapses at 1e-3 (held-out loss 1.94
# -> 2.00 for seed 0); at 1e-4, the learning study's rate, its worst ratio over 5 seeds x 2 thread counts is 0.24.
RANDOM_START = {"netvlad", "mrnetvlad"}
LEARNING_RATE = {"netvlad": 1e-4, "mrnetvlad": 1e-4, "ot": 1e-4}
# LCPR's tiny preset keeps ResNet-18's widths (a few seconds a step on two cores); its CPU preset has the same
# structure at a tenth of the cost.
PRESET = {"lcpr": "cpu"}
# LCPR starts with its descriptors nearly collapsed (held-out loss at the margin, 0.49 of 0.5) and leaves
# that plateau after 15 to 45 steps, depending on the seed and the float order: 30 steps, which this test
# took before, ended on the plateau's edge (0.88 for seed 0, 0.19 for seed 4). 60 steps are past it.
STEPS = 60
RATIO = 0.85  # held-out loss after / before; the slow test below checks it on every seed and thread count


@pytest.fixture(scope="module")
def loader_and_split(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return CachedFrames(NuScenesReader(world), cache), split


def held_out_ratio(name: str, loader: CachedFrames, split, seed: int) -> float:
    """Mean held-out loss after STEPS steps over the same before any: 8 held-out tuples drawn by `seed`."""
    tuples = training_tuples(split)
    random.Random(seed).shuffle(tuples)
    held, train = tuples[:8], tuples[8:]
    torch.manual_seed(seed)
    model = create_model(name, preset=PRESET.get(name, "tiny"))
    if name not in RANDOM_START:
        initialise(model, loader, split, seed=seed)
    batches = {tuple(t): loader.batch_for(model, t) for t in held + train[:STEPS]}
    opt = torch.optim.Adam(model.parameters(), lr=LEARNING_RATE.get(name, 1e-3))

    def held_out() -> float:
        model.eval()
        with torch.no_grad():
            values = [model.training_loss(model(batches[tuple(t)]), batches[tuple(t)], 2, 4)["total"].item()
                      for t in held]
        model.train()
        return sum(values) / len(values)

    before = held_out()
    for step in range(STEPS):
        b = batches[tuple(train[step % len(train)])]
        loss = model.training_loss(model(b), b, 2, 4)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = held_out()
    print(f"{name} seed {seed} threads {torch.get_num_threads()}: held-out loss {before:.4f} -> {after:.4f} "
          f"(ratio {after / before:.3f})")
    return after / before


@pytest.mark.parametrize("name", BASELINES)
def test_short_training_lowers_held_out_loss(name, loader_and_split):
    assert held_out_ratio(name, *loader_and_split, seed=0) < RATIO


@pytest.mark.slow
@pytest.mark.parametrize("threads", MARGIN_THREADS)
@pytest.mark.parametrize("seed", MARGIN_SEEDS)
@pytest.mark.parametrize("name", BASELINES)
def test_short_training_lowers_held_out_loss_on_any_seed_and_thread_count(name, seed, threads, loader_and_split):
    with torch_threads(threads):
        assert held_out_ratio(name, *loader_and_split, seed=seed) < RATIO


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
