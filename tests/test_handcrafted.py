"""Training-free descriptors in the registry: interface, invariances, and that they find places."""

import math

import pytest
import torch

from einet.data import frame_batch
from einet.errors import EINetError
from einet.models import create_model, list_models
from einet.nuscenes import NuScenesReader

HANDCRAFTED = ["scan_context_lidar", "colour_layout_camera", "handcrafted_fusion"]


def _rotz(points, angle):
    c, s = math.cos(angle), math.sin(angle)
    rot = torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1.0]], dtype=points.dtype)
    return torch.cat([points[:, :3] @ rot.T, points[:, 3:]], 1)


@pytest.fixture(scope="module")
def batch(micro_world):
    reader = NuScenesReader(micro_world)
    return frame_batch(reader, reader.frames()[:4])


@pytest.mark.parametrize("name", HANDCRAFTED)
def test_interface(name, batch):
    assert name in list_models()
    model = create_model(name)
    out = model(batch)["descriptor"]
    assert out.shape[0] == 4 and torch.allclose(out.norm(dim=1), torch.ones(4), atol=1e-5)
    assert set(model.required_inputs) <= set(batch)


def test_scan_context_is_yaw_invariant(batch):
    model = create_model("scan_context_lidar")
    pts = batch["points"][0]
    base = model({"points": [pts]})["descriptor"]
    turned = model({"points": [_rotz(pts.double(), 2 * math.pi / 60 * 17).float()]})["descriptor"]
    assert float(base @ turned.T) > 0.99
    other = model({"points": [batch["points"][3]]})["descriptor"]
    assert float(base @ other.T) < float(base @ turned.T)


def test_colour_layout_ignores_exposure(batch):
    model = create_model("colour_layout_camera")
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 1, 3, 1, 1)
    darker = ((batch["images"] * std + mean) * 0.7 - mean) / std
    a = model({"images": batch["images"]})["descriptor"]
    b = model({"images": darker})["descriptor"]
    assert torch.allclose(a, b, atol=1e-4)


def test_colour_layout_keeps_the_hue_of_a_facade_that_fills_a_view():
    model = create_model("colour_layout_camera")
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 1, 3, 1, 1)
    grey = torch.full((1, 6, 3, 16, 32), 0.5)
    red, blue = grey.clone(), grey.clone()
    red[0, 0] = torch.tensor([0.7, 0.4, 0.4]).view(3, 1, 1)  # the front view filled by one facade
    blue[0, 0] = torch.tensor([0.4, 0.4, 0.7]).view(3, 1, 1)  # the same brightness, another hue
    a, b = (model({"images": (x - mean) / std})["descriptor"] for x in (red, blue))
    assert float(a @ b.T) < 0.5


def test_colour_layout_is_the_same_for_a_street_driven_the_other_way(batch):
    # A half turn of the vehicle moves each view to the opposite camera of the ring.
    model = create_model("colour_layout_camera")
    images = batch["images"]
    base = model({"images": images})["descriptor"]
    reversed_drive = model({"images": images.roll(3, dims=1)})["descriptor"]
    assert torch.allclose(base, reversed_drive, atol=1e-5)
    quarter_turn = model({"images": images.roll(1, dims=1)})["descriptor"]  # not a symmetry of the ring
    assert not torch.allclose(base, quarter_turn, atol=1e-3)
    with pytest.raises(ValueError, match="5 views"):
        model({"images": images[:, :5]})


def test_unknown_model_is_named():
    with pytest.raises(EINetError, match="unknown model 'nope'; registered: "):
        create_model("nope")
