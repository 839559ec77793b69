"""Training actually learns: a short run of tiny EINet on the tiny world lowers held-out triplet loss."""

import random

import pytest
import torch

from einet.cli import main
from einet.data import FrameLoader, training_tuples
from einet.models import create_model
from einet.models.einet.loss import einet_loss
from einet.nuscenes import NuScenesReader

SMALLER = dict(image_height=64, image_width=96, cvt_grid=(2, 3), column_pool=8, pseudo_range_height=32)


@pytest.fixture(scope="module")
def tuples_and_loader(tiny_world, tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    assert main(["benchmark", "build", "--dataroot", str(tiny_world), "--locations", "boston-seaport",
                 "--out", str(root / "split")]) == 0
    assert main(["preprocess", "--dataroot", str(tiny_world), "--split", str(root / "split"), "--out",
                 str(root / "cache"), "--image-size", "96x64", "--workers", "2", "--quiet"]) == 0
    loader = FrameLoader(NuScenesReader(tiny_world), root / "cache")
    return training_tuples(root / "split"), loader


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
