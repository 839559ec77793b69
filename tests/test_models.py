"""Every registered model: forward and backward on tiny inputs, descriptor shape and norm; the baselines'
structural properties (yaw invariance of the range-image models, NetVLAD's k-means initialisation) and
their losses on hand-computed cases."""

import math

import numpy as np
import pytest
import torch

from einet.cli import main
from einet.models import create_model, has_presets, list_models, model_class
from einet.models.layers.netvlad import NetVLAD
from einet.models.losses import pairwise_margin_loss, split_tuples, triplet_margin_loss
from einet.models.summary import example_batch

BASELINES = ["netvlad", "mrnetvlad", "ot", "cvtnet", "adafusion", "lcpr"]


def tiny(name):
    torch.manual_seed(0)
    return create_model(name, preset="tiny") if has_presets(name) else create_model(name)


def test_registry_holds_the_paper_methods():
    assert set(BASELINES + ["einet", "einet_rl", "einet_rc"]) <= set(list_models())
    assert {"einet", "einet_rl", "einet_rc", "lcpr"} <= set(CPU_PRESETS)  # the learning study's models


CPU_PRESETS = [name for name in list_models() if "cpu" in model_class(name).presets]


@pytest.mark.parametrize("name,preset", [(name, "tiny") for name in list_models()] + [(n, "cpu") for n in CPU_PRESETS])
def test_forward_backward_shape_and_norm(name, preset):
    torch.manual_seed(0)
    model = create_model(name, preset=preset) if has_presets(name) else create_model(name)
    batch = example_batch(model, 7)
    out = model(batch)
    d = out["descriptor"]
    assert d.ndim == 2 and d.shape[0] == 7 and torch.isfinite(d).all()
    norms = d.norm(dim=1)
    if model.descriptor_norm is None:
        assert (norms > 0).all()
    else:
        assert torch.allclose(norms, torch.full((7,), model.descriptor_norm), atol=1e-4)
    if not list(model.parameters()):
        return  # training-free descriptor
    loss = model.training_loss(out, batch, 2, 4, torch.Generator().manual_seed(0))["total"]
    assert torch.isfinite(loss)
    loss.backward()
    # The loss reaches every trainable parameter, and every top-level module learns from it.
    unreached = [n for n, p in model.named_parameters() if p.requires_grad and p.grad is None]
    assert not unreached, unreached
    still = [name for name, child in model.named_children() if any(p.requires_grad for p in child.parameters())
             and not any(p.grad.abs().sum() > 0 for p in child.parameters() if p.requires_grad)]
    assert not still, still


@pytest.mark.parametrize("name,key", [("ot", "lidar_range"), ("cvtnet", "range_bev")])
def test_range_image_models_are_yaw_invariant(name, key):
    """A yaw rotation is a circular shift of the columns; the descriptor must not change."""
    model = tiny(name).eval()
    batch = example_batch(model, 2)
    shifted = dict(batch, **{key: torch.roll(batch[key], 4 * 37, dims=-1)})
    with torch.no_grad():
        assert torch.allclose(model(batch)["descriptor"], model(shifted)["descriptor"], atol=1e-5)


def test_cvtnet_descriptor_is_three_unit_parts():
    model = tiny("cvtnet").eval()
    with torch.no_grad():
        d = model(example_batch(model, 2))["descriptor"]
    parts = d.reshape(2, 3, -1).norm(dim=-1)
    assert torch.allclose(parts, torch.ones(2, 3), atol=1e-5)


def test_adafusion_modality_weights_and_original_detach_quirk():
    model = tiny("adafusion")
    batch = example_batch(model, 7)
    out = model(batch)
    w = out["modality_weights"]
    assert w.shape == (7, 2) and ((w > 0) & (w < 1)).all()
    model.training_loss(out, batch, 2, 4)["total"].backward()
    assert model.image.stages[0][0].weight.grad.abs().sum() > 0  # our default: the CNNs train
    quirk = create_model("adafusion", preset="tiny", detach_features=True)
    quirk.training_loss(quirk(batch), batch, 2, 4)["total"].backward()
    assert quirk.image.stages[0][0].weight.grad is None  # the released code: no gradient reaches them


def test_netvlad_kmeans_initialisation_assigns_descriptors_to_their_cluster():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(8, 16))
    features = (centres[rng.integers(0, 8, 4000)] + 0.05 * rng.normal(size=(4000, 16))).astype(np.float32)
    layer = NetVLAD(16, 8)
    layer.init_from_features(features)
    unit = features / np.linalg.norm(features, axis=1, keepdims=True)
    c = layer.centroids.detach().numpy().T
    nearest = np.argmax(unit @ (c / np.linalg.norm(c, axis=1, keepdims=True)).T, axis=1)
    with torch.no_grad():
        soft = torch.softmax(layer.assign(torch.from_numpy(unit)), dim=-1).numpy()
    assert (soft.argmax(1) == nearest).mean() > 0.99
    assert np.median(soft.max(1)) > 0.9  # alpha makes the assignment nearly hard, as the original
    # k-means centroids: each is the mean of the unit descriptors nearest to it
    by_distance = np.argmin(((unit[:, None] - c[None]) ** 2).sum(-1), axis=1)
    for k in np.unique(by_distance):
        assert np.abs(unit[by_distance == k].mean(0) - c[k]).max() < 0.02


def test_triplet_margin_loss_by_hand():
    q = torch.tensor([[0.0, 0.0]])
    pos = torch.tensor([[[3.0, 4.0], [1.0, 0.0]]])  # distances 5 and 1: the closest (1) counts
    neg = torch.tensor([[[0.0, 1.2], [0.0, 3.0]]])  # distances 1.2 and 3
    # [0.5 + 1 - 1.2]_+ = 0.3, [0.5 + 1 - 3]_+ = 0 -> mean 0.15
    assert triplet_margin_loss(q, pos, neg, 0.5).item() == pytest.approx(0.15)


def test_pairwise_margin_loss_by_hand():
    q = torch.tensor([[0.0, 0.0]])
    pos = torch.tensor([[[20.0, 6.0]]])  # L1 26: [1 + 26 - 25]_+ = 2
    neg = torch.tensor([[[10.0, 10.0], [30.0, 0.0]]])  # L1 20: [1 - 20 + 25]_+ = 6; L1 30: 0
    assert pairwise_margin_loss(q, pos, neg, 25.0, 1.0).item() == pytest.approx((2 + 6 + 0) / 3)


def test_split_tuples_layout():
    d = torch.arange(14.0)[:, None].repeat(1, 3)
    q, p, n = split_tuples(d, 2, 4)
    assert q[:, 0].tolist() == [0, 7] and p[1, :, 0].tolist() == [8, 9] and n[0, :, 0].tolist() == [3, 4, 5, 6]


def test_summary_prints_paper_sizes_beside_the_originals(capsys):
    expected = {"netvlad": (32768, 14_780_224), "mrnetvlad": (32768, 14_780_224), "ot": (256, None),
                "cvtnet": (768, None), "adafusion": (256, None), "lcpr": (256, None)}
    for name, (dim, params) in expected.items():
        assert main(["model", "summary", name]) == 0
        out = capsys.readouterr().out
        assert f"descriptor: {dim}-d" in out and f"original: {dim}-d" in out
        total = int(out.strip().splitlines()[-1].split()[1].replace(",", ""))
        # VGG16 to conv5_3 (14,714,688) + NetVLAD 2 x 64 x 512: the original's layers exactly
        assert total == params if params else total > 1e5
    assert math.isclose(create_model("cvtnet").descriptor_norm, math.sqrt(3))


def test_forward_names_a_missing_input_and_einet_reads_sparse_depth_only_to_train():
    from einet.errors import EINetError

    model = tiny("einet")
    batch = example_batch(model, 1)
    assert "sparse_depth" not in model.required_inputs and model.training_inputs == ("sparse_depth",)
    model.eval()(batch)  # inference needs no depth targets
    del batch["calib"]
    with pytest.raises(EINetError, match=r"EINet needs batch key\(s\) \['calib'\]"):
        model(batch)
    with pytest.raises(EINetError, match="takes a batch dict"):
        model(torch.zeros(1))
