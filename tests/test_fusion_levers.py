"""EINet+'s fusion levers (models/einet/late_fusion.py, bev.py): the polar height branch reads the scan as the
training-free scan context does and is yaw-invariant; late fusion concatenates the unit branches (a gate
starting at 1, one branch dropped at a time); each branch has its own triplet loss; submodules train at
their own learning rate; a branch can be scored alone; bad settings are refused naming the field."""

import pytest
import torch

from einet.data import frame_batch
from einet.errors import EINetError
from einet.experiments.learning.attribution import markdown, payload
from einet.geometry import LIDAR_RANGE_SPEC, range_image
from einet.models import create_model
from einet.models.einet.bev import PolarHeightBranch, polar_grid
from einet.models.einet.late_fusion import drop_one_branch
from einet.models.handcrafted import ScanContextLidar
from einet.models.summary import example_batch
from einet.nuscenes import NuScenesReader
from einet.spec import IMAGENET_MEAN, IMAGENET_STD
from einet.train.config import TrainConfig
from einet.train.trainer import make_optimizer

LEVERS = dict(fusion="concat", polar_branch=True, fusion_gate=True,
              branch_loss_weights={"range": 0.5, "appearance": 0.25, "polar": 0.5})


def build(seed=0, **overrides):
    torch.manual_seed(seed)
    return create_model("einet_plus", preset="cpu", **{**LEVERS, **overrides})


@pytest.fixture(scope="module")
def frames(micro_world):
    reader = NuScenesReader(micro_world)
    batch = frame_batch(reader, reader.frames()[:3])
    ranges = torch.stack([range_image(p[:, :3], LIDAR_RANGE_SPEC)[0] for p in batch["points"]])
    return {"points": batch["points"], "ranges": ranges}


def test_the_polar_grid_of_the_range_image_is_the_scan_contexts_grid(frames):
    """Binned from the range image, the highest point per cell is the one the training-free descriptor finds
    from the points (the range image keeps one return per pixel: a few cells differ, by little)."""
    ours = polar_grid(frames["ranges"], LIDAR_RANGE_SPEC, 20, 60, 60.0)[:, 0]
    for i, points in enumerate(frames["points"]):
        theirs = ScanContextLidar().polar_grid(points)
        occupied = (theirs > 0) | (ours[i] > 0)
        close = ((ours[i] - theirs).abs() < 0.5)[occupied].float().mean()
        assert occupied.sum() > 100 and close > 0.8, float(close)


def test_the_polar_branch_does_not_change_when_the_vehicle_turns(frames):
    """A yaw rotation by one sector is a roll of the range image's columns by 1056 / 66: the branch's
    descriptor (its learned convolutions wrap around the sectors) stays, a roll of half a sector moves it."""
    torch.manual_seed(0)
    branch = PolarHeightBranch(LIDAR_RANGE_SPEC, (20, 66), 6, 8, 32).eval()
    ranges = frames["ranges"]
    with torch.no_grad():
        base, turned = branch(ranges), branch(ranges.roll(3 * 16, dims=-1))
        half = branch(ranges.roll(8, dims=-1))
    assert base.shape == (3, 2 * 20 * 6 + 32)
    assert torch.allclose(base, turned, atol=1e-5)
    assert not torch.allclose(base, half, atol=1e-3)
    assert torch.allclose(base.norm(dim=1), torch.ones(3), atol=1e-5)


def test_the_polar_branch_can_start_as_the_training_free_scan_context(frames):
    """With the heights' spectrum alone as its parameter-free part, half of the branch's weight is the training-free
    scan context's descriptor of the same scan (from the range image: a few cells differ, so nearly equal)."""
    torch.manual_seed(0)
    branch = PolarHeightBranch(LIDAR_RANGE_SPEC, (20, 60), 6, 8, 32, fixed_channels=("height",)).eval()
    with torch.no_grad():
        out = branch(frames["ranges"])
    fixed = 20 * 6
    assert out.shape == (3, fixed + 32) and branch.dim == fixed + 32
    assert torch.allclose(out[:, :fixed].norm(dim=1), torch.full((3,), 0.5 ** 0.5), atol=1e-5)
    theirs = ScanContextLidar()({"points": frames["points"]})["descriptor"]
    cosine = (torch.nn.functional.normalize(out[:, :fixed], dim=1) * theirs).sum(1)
    assert (cosine > 0.97).all(), cosine
    both = PolarHeightBranch(LIDAR_RANGE_SPEC, (20, 60), 6, 8, 32).eval()
    with torch.no_grad():
        assert both(frames["ranges"]).shape == (3, 2 * fixed + 32)


def test_late_fusion_concatenates_the_unit_branches_and_the_gate_starts_at_one():
    model = build().eval()
    batch = example_batch(model, 2)
    with torch.no_grad():
        out = model(batch)
    branches = out["branches"]
    assert list(branches) == ["range", "appearance", "polar"]
    joined = torch.nn.functional.normalize(torch.cat(list(branches.values()), 1), dim=1)
    assert torch.allclose(out["descriptor"], joined, atol=1e-6)
    model.cfg = model.cfg.__class__(**{**model.cfg.__dict__, "output_branch": "polar"})
    with torch.no_grad():
        assert torch.allclose(model(batch)["descriptor"], branches["polar"], atol=1e-6)


def test_a_dark_query_is_ranked_by_its_lidar_parts_alone_and_a_bright_one_as_the_database():
    """The dark-query rule: a frame whose images are dark has its appearance part zeroed in its query
    descriptor (not renormalised), so against unit database descriptors its L2 ranking is the ranking by the
    range and polar parts alone; a bright frame's query descriptor is its database descriptor."""
    from einet.runs.describe import descriptor_of

    model = build(fusion_gate=False, dark_query_luminance=0.29).eval()
    batch = example_batch(model, 4)
    mean = torch.tensor(IMAGENET_MEAN).view(1, 1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(1, 1, 3, 1, 1)
    level = torch.tensor([0.1, 0.45, 0.2, 0.6]).view(4, 1, 1, 1, 1)  # frames 0 and 2 dark, 1 and 3 not
    batch["images"] = ((level + 0.05 * torch.randn_like(batch["images"])).clamp(0, 1) - mean) / std
    with torch.no_grad():
        out = model(batch)
    assert torch.equal(descriptor_of(out, "database"), out["descriptor"])
    query, full = descriptor_of(out, "query"), out["descriptor"]
    r, a = (out["branches"][b].shape[1] for b in ("range", "appearance"))
    assert torch.equal(query[[1, 3]], full[[1, 3]])
    assert torch.count_nonzero(query[[0, 2], r:r + a]) == 0
    assert torch.equal(query[[0, 2], :r], full[[0, 2], :r]) and torch.equal(query[[0, 2], r + a:], full[[0, 2], r + a:])
    database = torch.nn.functional.normalize(torch.randn(50, full.shape[1]), dim=1)
    def lidar(d):
        return torch.cat([d[:, :r], d[:, r + a:]], 1)

    lidar_parts = lidar(query) @ lidar(database).T
    l2 = torch.cdist(query, database)
    assert torch.equal(l2[[0, 2]].argsort(1), (-lidar_parts[[0, 2]]).argsort(1))
    with pytest.raises(EINetError, match="role"):
        descriptor_of(out, "map")


def test_dropout_zeroes_one_whole_branch_at_its_rate():
    branches = {"range": torch.ones(4, 3), "appearance": torch.ones(4, 2)}
    generator = torch.Generator().manual_seed(0)
    dropped = [drop_one_branch(branches, {"appearance": 0.3}, generator) for _ in range(2000)]
    gone = [d["appearance"].abs().sum() == 0 for d in dropped]
    assert all(d["range"].abs().sum() == 12 for d in dropped)  # the other branch is never touched
    assert all(d["appearance"].abs().sum() in (0, 8) for d in dropped)  # the whole batch's branch, or none
    assert 0.25 < sum(gone) / len(gone) < 0.35
    assert drop_one_branch(branches, {"appearance": 1.0})["appearance"].abs().sum() == 0


def test_each_branch_has_its_own_triplet_loss_in_the_total():
    model = build().train()
    batch = example_batch(model, 7)
    torch.manual_seed(1)
    out = model(batch)
    losses = model.training_loss(out, batch, 2, 4, torch.Generator().manual_seed(0))
    assert {"triplet_range", "triplet_appearance", "triplet_polar"} <= set(losses)
    weights = {**model.cfg.loss_weights, "triplet_range": 0.5, "triplet_appearance": 0.25, "triplet_polar": 0.5}
    expected = sum(weights[k] * v for k, v in losses.items() if k != "total")
    assert torch.allclose(losses["total"], expected)
    losses["triplet_polar"].backward()  # the polar loss trains the polar branch's convolutions
    assert model.polar.features[0].conv.weight.grad.abs().sum() > 0


def test_the_gate_loss_pulls_the_gate_towards_the_branch_that_places_the_tuple():
    """With one branch placing every tuple and the others not, the gate's own loss trains only the gate and
    moves the query frames' weights towards that branch."""
    from einet.models.einet.loss import gate_loss

    model = build(gate_loss_weight=1.0).train()
    batch = example_batch(model, 14)  # two tuples of 1 + 2 + 4
    out = model(batch)
    losses = model.training_loss(out, batch, 2, 4, torch.Generator().manual_seed(0))
    assert "gate" in losses and torch.allclose(
        losses["total"], sum({**model.cfg.loss_weights, **{f"triplet_{b}": w for b, w in
                                                         model.cfg.branch_loss_weights.items()}, "gate": 1.0}[k] * v
                             for k, v in losses.items() if k != "total"))
    # A made-up outcome: the polar descriptors place each query with its positives, the others are noise.
    branches = {b: torch.nn.functional.normalize(torch.randn_like(d), dim=-1) for b, d in out["branches"].items()}
    places = torch.zeros_like(branches["polar"])
    places[:, 0] = 1.0
    places[[3, 4, 5, 6, 10, 11, 12, 13], 1] = 2.0  # negatives far from their queries and positives
    branches["polar"] = torch.nn.functional.normalize(places, dim=-1)
    weights = torch.ones(14, 3, requires_grad=True)
    loss = gate_loss({"branches": branches, "gate": weights}, 2, 4, model.cfg)
    loss.backward()
    polar = model.cfg.branches.index("polar")
    # descending the loss raises the polar weight of the query frames (rows 0 and 7) against the others
    assert all(weights.grad[q, polar] < weights.grad[q, i] for q in (0, 7) for i in range(3) if i != polar)
    assert weights.grad[[1, 2, 3, 8], :].abs().sum() == 0  # only the queries' weights are read
    with pytest.raises(EINetError, match="gate_loss_weight"):
        build(fusion_gate=False, gate_loss_weight=1.0)


def test_submodules_train_at_their_own_learning_rate():
    model = build(lr_scale={"camera": 0.1})
    groups = model.parameter_groups()
    optimizer = make_optimizer(groups, TrainConfig(model="einet_plus", lr=1e-4).resolved())
    rates = sorted(g["lr"] for g in optimizer.param_groups)
    assert rates == pytest.approx([1e-5, 1e-4])
    camera = {id(p) for p in model.camera.parameters()}
    slow = next(g for g in optimizer.param_groups if g["lr"] == pytest.approx(1e-5))
    assert {id(p) for p in slow["params"]} == camera
    assert sum(len(g["params"]) for g in optimizer.param_groups) == len(list(model.parameters()))


@pytest.mark.parametrize("overrides, field", [
    (dict(fusion="project"), "polar_branch"),
    (dict(fusion="sum"), "fusion"),
    (dict(branch_loss_weights={"lidar": 1.0}), "branch_loss_weights"),
    (dict(branch_dropout={"appearance": 0.7, "range": 0.6}), "branch_dropout"),
    (dict(branch_dropout={"range": -0.1}), "branch_dropout"),
    (dict(lr_scale={"camera": 0}), "lr_scale"),
    (dict(lr_scale={"cameras": 0.1}), "lr_scale"),
    (dict(output_branch="bev"), "output_branch"),
    (dict(polar_harmonics=40), "polar_harmonics"),
    (dict(polar_fixed_channels=("height", "colour")), "polar_fixed_channels"),
    (dict(polar_fixed_channels=()), "polar_fixed_channels"),
    (dict(dark_query_luminance=1.5), "dark_query_luminance"),
    (dict(dark_query_luminance=0.3, fusion="project", polar_branch=False, fusion_gate=False, branch_loss_weights={}),
     "dark_query_luminance"),
])
def test_bad_lever_settings_are_refused_naming_the_field(overrides, field):
    with pytest.raises(EINetError, match=field):
        build(**overrides)


def test_the_attribution_table_scores_each_branch_alone():
    rows = [{"model": "plus_polar", "seed": s, "clean": 60.0 + s, "swapped": {"LiDAR range": 40.0},
             "branches": {"range": 30.0, "appearance": 50.0 + s, "polar": 55.0}} for s in (0, 1)]
    table = payload(rows, (0, 1))
    assert table["summary"]["plus_polar"]["appearance alone"] == {"mean": 50.5, "min": 50.0, "max": 51.0}
    text = markdown(table)
    header = text.splitlines()[2]
    assert header.endswith("| range alone | appearance alone | polar alone |")
    assert "55.0 [55.0, 55.0]" in text and "Gated models" not in text
    gates = [{"night": {"range": 1.0, "appearance": 0.4 + 0.2 * s, "polar": 1.5}} for s in (0, 1)]
    text = markdown(payload([{**r, "gate": g} for r, g in zip(rows, gates)], (0, 1)))
    assert "| plus_polar | night | range 1.00, appearance 0.50, polar 1.50 |" in text
