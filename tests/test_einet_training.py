"""Training actually learns: a short run of tiny EINet on the tiny world lowers held-out triplet loss."""

import random

import pytest
import torch

from einet.data import FrameLoader, training_tuples
from einet.models import create_model
from einet.models.einet.loss import einet_loss
from einet.nuscenes import NuScenesReader

from .conftest import SMALLER_EINET

SMALLER = SMALLER_EINET


@pytest.fixture(scope="module")
def tuples_and_loader(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return training_tuples(split), FrameLoader(NuScenesReader(world), cache)


def test_batches_follow_the_conventions(tuples_and_loader):
    tuples, loader = tuples_and_loader
    b = loader.batch(tuples[0])
    assert b["images"].shape == (7, 6, 3, 64, 96) and b["lidar_range"].shape == (7, 5, 32, 1056)
    assert b["sparse_depth"].shape == (7, 6, 64, 96) and (b["sparse_depth"] > 0).any()
    assert b["calib"]["intrinsics"].shape == (7, 6, 3, 3) and b["calib"]["lidar_to_ego"].shape == (7, 4, 4)


def test_short_training_lowers_held_out_triplet_loss(tuples_and_loader):
    tuples, loader = tuples_and_loader
    torch.manual_seed(0)
    rng = random.Random(0)
    tuples = list(tuples)
    rng.shuffle(tuples)
    held, train = tuples[:8], tuples[8:]
    batches = {tuple(t): loader.batch(t) for t in tuples}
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
    print(f"held-out triplet loss: {before:.3f} -> {after:.3f}")
    assert after < 0.6 * before
