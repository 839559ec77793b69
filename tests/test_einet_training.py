"""Training actually learns: a short run of tiny EINet on the tiny world lowers held-out triplet loss."""

import random

import pytest
import torch

from einet.benchmark import training_tuples
from einet.data import CachedFrames
from einet.models import create_model
from einet.models.einet.loss import einet_loss
from einet.nuscenes import NuScenesReader
from einet.spec import FrameRequest, ImageSize

from .conftest import MARGIN_SEEDS, MARGIN_THREADS, SMALLER_EINET, torch_threads

SMALLER = SMALLER_EINET
# Every input EINet and its loss read, at the test cache's 96 x 64.
ALL_CACHED = FrameRequest(("images", "lidar_range", "sparse_depth", "calib", "pose"), ImageSize(96, 64))
RATIO = 0.6  # held-out triplet loss after / before; the slow test checks it on every seed and thread count


@pytest.fixture(scope="module")
def tuples_and_loader(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return training_tuples(split), CachedFrames(NuScenesReader(world), cache)


def test_batches_follow_the_conventions(tuples_and_loader):
    tuples, loader = tuples_and_loader
    b = loader.batch(tuples[0], ALL_CACHED)
    assert b["images"].shape == (7, 6, 3, 64, 96) and b["lidar_range"].shape == (7, 5, 32, 1056)
    assert b["sparse_depth"].shape == (7, 6, 64, 96) and (b["sparse_depth"] > 0).any()
    assert b["calib"]["intrinsics"].shape == (7, 6, 3, 3) and b["calib"]["lidar_to_ego"].shape == (7, 4, 4)


def held_out_triplet_ratio(tuples, loader: CachedFrames, seed: int) -> float:
    """Mean held-out triplet loss after 60 steps over the same before any: 8 held-out tuples drawn by `seed`."""
    torch.manual_seed(seed)
    tuples = list(tuples)
    random.Random(seed).shuffle(tuples)
    held, train = tuples[:8], tuples[8:]
    batches = {tuple(t): loader.batch(t, ALL_CACHED) for t in tuples}
    model = create_model("einet", preset="tiny", **SMALLER)
    opt = torch.optim.Adam(model.parameters(), lr=3e-4)

    def held_out() -> float:
        model.eval()
        with torch.no_grad():
            values = [einet_loss(model, model(batches[tuple(t)]), batches[tuple(t)], 2, 4,
                                 torch.Generator().manual_seed(0))["triplet"].item() for t in held]
        model.train()
        return sum(values) / len(values)

    before = held_out()
    for step in range(60):
        b = batches[tuple(train[step % len(train)])]
        loss = einet_loss(model, model(b), b, 2, 4)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = held_out()
    print(f"einet seed {seed} threads {torch.get_num_threads()}: held-out triplet loss {before:.3f} -> {after:.3f} "
          f"(ratio {after / before:.3f})")
    return after / before


def test_short_training_lowers_held_out_triplet_loss(tuples_and_loader):
    assert held_out_triplet_ratio(*tuples_and_loader, seed=0) < RATIO


@pytest.mark.slow
@pytest.mark.parametrize("threads", MARGIN_THREADS)
@pytest.mark.parametrize("seed", MARGIN_SEEDS)
def test_short_training_lowers_held_out_triplet_loss_on_any_seed_and_thread_count(seed, threads, tuples_and_loader):
    with torch_threads(threads):
        assert held_out_triplet_ratio(*tuples_and_loader, seed=seed) < RATIO
