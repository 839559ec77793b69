"""EINet's warm-up stage: its camera branch alone learns depth from the LiDAR before the joint training
(`einet train --warmup-steps`): it lowers the depth error on held-out frames, touches nothing but the camera
branch, runs once per run (resume stays exact) and is refused for models without one (EINet-rL, OT)."""

import pytest
import torch

from einet.benchmark import training_tuples
from einet.data import CachedFrames
from einet.errors import EINetError
from einet.models import create_model
from einet.models.einet.pseudo_depth import pseudo_depth_range_image
from einet.models.losses import depth_loss
from einet.nuscenes import NuScenesReader
from einet.runs import RunData
from einet.spec import FrameRequest
from einet.train.config import TrainConfig
from einet.train.trainer import train

from .conftest import MARGIN_SEEDS, MARGIN_THREADS, SMALLER_EINET, torch_threads

RATIO = 0.8  # held-out depth error after / before the warm-up; seeds 0-4 x threads 1, 2 reach 0.33-0.66 (slow test)


@pytest.fixture(scope="module")
def loader_and_tuples(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return CachedFrames(NuScenesReader(world), cache), training_tuples(split)


def test_lidar_depth_through_the_pseudo_depth_code_is_the_lidar_range_image(loader_and_tuples):
    """What the warm-up teaches the camera branch to predict is the LiDAR's geometry: the LiDAR depth as a pseudo
    range image (same 32 x 1056 grid as the LiDAR's here) matches the LiDAR range image wherever both have a
    point."""
    loader, tuples = loader_and_tuples
    model = create_model("einet", preset="tiny", **SMALLER_EINET)
    b = loader.batch_for(model, tuples[0], training=True)
    target = b["sparse_depth"]
    stand_in = pseudo_depth_range_image(target, b["calib"]["intrinsics"], b["calib"]["cam_to_lidar"],
                                        model.pseudo_spec, valid=target > 0)[:, 0]
    lidar = b["lidar_range"][:, 0]
    both = (stand_in > 0) & (lidar > 0)
    relative = ((stand_in - lidar).abs() / lidar)[both]
    print(f"pixels with both: {int(both.sum())} of the LiDAR's {int((lidar > 0).sum())}; "
          f"median relative difference {relative.median():.4f}")
    assert both.sum() > 0.2 * (lidar > 0).sum()
    assert relative.median() < 0.05


def _run(inputs, out, epochs, resume=False, model="einet", warmup_steps=40, lr=1e-4, seed=0):
    world, split, cache = inputs
    cfg = TrainConfig(model=model, preset="tiny", epochs=epochs, lr=lr, steps_per_epoch=1, validate=False,
                      warmup_steps=warmup_steps, seed=seed)
    overrides = SMALLER_EINET if model.startswith("einet") else {}
    data = RunData(world, "v1.0-trainval", split, cache)
    return train(data, out, cfg, resume=resume, progress=False, overrides=overrides)


def warmed_depth_ratio(inputs, loader, tuples, out, seed: int) -> tuple[float, torch.nn.Module, dict]:
    """Held-out depth L1 after 150 warm-up steps of a run seeded `seed` over the same of its initialisation;
    the warmed model and the initial weights."""
    held = [t[0] for t in tuples[-4:]]
    torch.manual_seed(seed)
    untouched = create_model("einet", preset="tiny", **SMALLER_EINET).state_dict()
    warmed = _run(inputs, out, 1, warmup_steps=150, lr=1e-12, seed=seed)["model"]
    b = loader.batch(held, FrameRequest(("images", "sparse_depth"), warmed.input_spec.image))

    def error(model) -> float:
        with torch.no_grad():
            return depth_loss(model.camera(b["images"])["depth"], b["sparse_depth"]).item()

    fresh = create_model("einet", preset="tiny", **SMALLER_EINET)
    fresh.load_state_dict(untouched)
    before, after = error(fresh), error(warmed)
    print(f"seed {seed} threads {torch.get_num_threads()}: held-out depth L1 {before:.2f} m -> {after:.2f} m after "
          f"150 warm-up steps (ratio {after / before:.3f})")
    return after / before, warmed, untouched


def test_warm_up_learns_depth_and_touches_only_the_camera_branch(tiny_train_inputs, loader_and_tuples, tmp_path):
    ratio, warmed, untouched = warmed_depth_ratio(tiny_train_inputs, *loader_and_tuples, tmp_path / "w", seed=0)
    assert ratio < RATIO
    # Outside the camera branch only the one joint step at lr 1e-12 moved the weights: by next to nothing.
    moved = {k for k, v in warmed.state_dict().items() if not torch.allclose(v, untouched[k], atol=1e-9)}
    assert moved and all(k.startswith("camera.") for k in moved)


@pytest.mark.slow
@pytest.mark.parametrize("threads", MARGIN_THREADS)
@pytest.mark.parametrize("seed", MARGIN_SEEDS)
def test_warm_up_learns_depth_on_any_seed_and_thread_count(seed, threads, tiny_train_inputs, loader_and_tuples,
                                                          tmp_path):
    with torch_threads(threads):
        assert warmed_depth_ratio(tiny_train_inputs, *loader_and_tuples, tmp_path / "w", seed=seed)[0] < RATIO


def test_train_takes_the_warm_up_once_and_resumes_exactly(tiny_train_inputs, tmp_path):
    straight = _run(tiny_train_inputs, tmp_path / "a", 2, warmup_steps=3)["model"].state_dict()
    _run(tiny_train_inputs, tmp_path / "b", 1, warmup_steps=3)
    resumed = _run(tiny_train_inputs, tmp_path / "b", 2, resume=True, warmup_steps=3)["model"].state_dict()
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)


def test_warm_up_is_refused_for_a_model_without_one(tiny_train_inputs, tmp_path):
    for model in ("ot", "einet_rl"):  # EINet-rL has no depth loss, so nothing to warm up
        with pytest.raises(EINetError, match=f"'warmup_steps' is 40, but {model}/tiny has no warm-up stage"):
            _run(tiny_train_inputs, tmp_path / model, 1, model=model)
    with pytest.raises(EINetError, match="'warmup_steps' must be >= 0 and 'warmup_lr' > 0"):
        TrainConfig(warmup_steps=-1)
