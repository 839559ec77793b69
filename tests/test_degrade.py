"""Degraded sensors at query time: every fusion model still describes every frame (finite, changed)."""

import numpy as np
import pytest
import torch

from einet.data import CachedFrames
from einet.errors import EINetError
from einet.evaluate.degrade import DegradedFrames, degrade, parse_degradations
from einet.evaluate.run import Evaluation, evaluate_model
from einet.models import create_model
from einet.nuscenes import NuScenesReader

from .conftest import AT_TEST_CACHE

ITEMS = ("no-lidar", "no-cameras", "no-camera:CAM_FRONT", "dark:0.2", "noise:0.1")
FUSION = {"einet": "cpu", "lcpr": "tiny", "adafusion": "tiny", "handcrafted_fusion": None}
CACHE_SIZE = {"einet": AT_TEST_CACHE}


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n in ("einet", "handcrafted_fusion") else
                                               pytest.mark.slow) for n in FUSION])
def test_fusion_models_describe_degraded_frames(name, tiny_train_inputs):
    world, _, cache = tiny_train_inputs
    torch.manual_seed(0)
    model = (create_model(name, preset=FUSION[name], **CACHE_SIZE.get(name, {})) if FUSION[name]
             else create_model(name)).eval()
    reader = NuScenesReader(world, "v1.0-trainval")
    loader = CachedFrames(reader, cache)
    tokens = [f.sample_token for f in reader.frames()[:2]]
    with torch.no_grad():
        clean = model(loader.batch_for(model, tokens))["descriptor"]
        for item in ITEMS:
            out = model(DegradedFrames(loader, parse_degradations(item)).batch_for(model, tokens))["descriptor"]
            assert out.shape == clean.shape and torch.isfinite(out).all(), (name, item)
            assert not torch.allclose(out, clean), (name, item)  # the model saw the change


def test_degradations_by_hand_and_bad_items():
    images = torch.zeros(6, 3, 4, 4)  # one frame's ImageNet-normalised zeros: the mean colour
    batch = {"images": images, "lidar_range": torch.rand(5, 32, 1056) + 1,
             "points": torch.ones(10, 4), "range_bev": torch.rand(10, 32, 1056) + 1}
    dark = degrade(batch, parse_degradations("dark:0"))["images"]
    assert torch.allclose(dark, degrade(batch, parse_degradations("no-cameras"))["images"])
    one = degrade(batch, parse_degradations("no-camera:CAM_BACK"))["images"]
    assert torch.equal(one[0], images[0]) and not torch.equal(one[3], images[3])
    gone = degrade(batch, parse_degradations("no-lidar"))
    assert (gone["lidar_range"] == -1).all() and len(gone["points"]) == 0
    assert (gone["range_bev"][:5] == -1).all() and (gone["range_bev"][5:] == 0).all()
    assert torch.equal(batch["lidar_range"] > 0, torch.ones_like(batch["lidar_range"], dtype=torch.bool))  # a copy
    for bad in ("no-camera:CAM_TOP", "dark:2", "noise:x", "fog"):
        with pytest.raises(EINetError, match="--degrade"):
            parse_degradations(bad)


@pytest.mark.slow  # describes the whole split twice (about 3 minutes here)
def test_evaluation_with_a_degraded_query_set(tiny_train_inputs, tmp_path):
    world, split, cache = tiny_train_inputs
    loader = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    model = create_model("handcrafted_fusion")
    clean = evaluate_model(model, "handcrafted_fusion", loader, split, tmp_path / "clean", Evaluation(figure=False))
    blind = evaluate_model(model, "handcrafted_fusion", loader, split, tmp_path / "blind",
                           Evaluation(figure=False, degrade="no-cameras"))
    assert blind["degrade"] == "no-cameras"
    assert all(0 <= v <= 100 for v in blind["locations"]["boston-seaport"]["recall_at"].values())
    vectors = {}
    for name in ("clean", "blind"):
        with np.load(tmp_path / name / "descriptors.npz") as data:
            vectors[name] = dict(zip(data["tokens"].tolist(), data["descriptors"]))
    from einet.benchmark.files import load_set

    database, queries = (load_set(split, "boston-seaport", s).tokens for s in ("database", "test"))
    assert all(np.array_equal(vectors["clean"][t], vectors["blind"][t]) for t in database)  # the map: clean
    assert all(not np.array_equal(vectors["clean"][t], vectors["blind"][t]) for t in queries)
    assert clean["locations"]["boston-seaport"]["queries"] == blind["locations"]["boston-seaport"]["queries"]
