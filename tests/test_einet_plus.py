"""EINet+ (`einet_plus`): EINet with a learned appearance path. Its ablation is EINet parameter for parameter,
the path is invariant to a half turn of the camera ring, and `--swap appearance` replaces the path alone."""

import pytest
import torch

from einet.errors import EINetError
from einet.evaluate.swap import PARTNER, IntermediateSwap, check_swaps
from einet.models import create_model
from einet.models.summary import example_batch


def build(name, preset="tiny", seed=0, **overrides):
    torch.manual_seed(seed)
    return create_model(name, preset=preset, **overrides)


@pytest.mark.parametrize("preset", ["tiny", "cpu"])
def test_the_ablation_is_einet_and_einet_plus_adds_only_the_path(preset):
    # The path switched off (appearance_path=False) is EINet itself: no registered ablation is needed.
    einet, plus = (build(n, preset) for n in ("einet", "einet_plus"))
    ablation = build("einet_plus", preset, appearance_path=False)
    base = einet.state_dict()
    assert ablation.state_dict().keys() == base.keys()
    assert all(torch.equal(ablation.state_dict()[k], v) for k, v in base.items())
    added = set(plus.state_dict()) - set(base)
    assert set(base) <= set(plus.state_dict()) and added
    assert all(k.startswith(("appearance_path.", "appearance_combine.")) for k in added)
    assert all(torch.equal(plus.state_dict()[k], v) for k, v in base.items())  # the path is created last
    batch = example_batch(einet.eval(), 2)
    with torch.no_grad():
        assert torch.allclose(einet(batch)["descriptor"], ablation.eval()(batch)["descriptor"])
        assert not torch.allclose(einet(batch)["descriptor"], plus.eval()(batch)["descriptor"], atol=1e-3)


def test_the_descriptor_reads_the_images_through_the_path():
    """With the camera branch's pseudo range held fixed, other images still move EINet+'s descriptor (and
    not EINet's): the path is the images' second way in."""
    plus, einet = build("einet_plus").eval(), build("einet").eval()
    batch = example_batch(plus, 2)
    other = dict(batch, images=batch["images"].flip(0))  # each frame gets the other's images
    for model, moves in ((plus, True), (einet, False)):
        with torch.no_grad():
            held = IntermediateSwap(model, ("pseudo_range",))
            same_pseudo = held({**other, PARTNER: batch})["descriptor"]
            clean = model(batch)["descriptor"]
        assert (not torch.allclose(same_pseudo, clean, atol=1e-4)) is moves


def test_the_appearance_path_is_invariant_to_a_half_turn_of_the_ring():
    """Driving a street the other way, each view sees what the opposite one saw."""
    plus = build("einet_plus").eval()
    batch = example_batch(plus, 2)
    turned = batch["images"].roll(3, dims=1)
    scale = plus.cfg.appearance_level
    with torch.no_grad():
        features = [plus.camera(images)["levels"][scale] for images in (batch["images"], turned)]
        a, b = (plus.appearance_path(f) for f in features)
    assert torch.allclose(a, b, atol=1e-5) and torch.allclose(a.norm(dim=1), torch.ones(2))


def test_swap_names_the_path_for_einet_plus_only():
    check_swaps(build("einet_plus"), ("appearance", "pseudo_range", "images"))
    with pytest.raises(EINetError, match="does not read it; it reads .*pseudo_range"):
        check_swaps(build("einet"), ("appearance",))


def test_a_bad_appearance_setting_is_refused_by_name():
    with pytest.raises(EINetError, match="'appearance_level' must be 0"):
        build("einet_plus", appearance_level=5)
    with pytest.raises(EINetError, match="'appearance_grid'"):
        build("einet_plus", appearance_grid=(0, 8))


def test_the_colour_options_scale_the_seen_colours_and_cancel_exposure():
    """rgb_gain scales R, G, B where a point was rendered; rgb_relative makes a brighter exposure of the same
    colours read the same; the range, visibility and empty pixels (-1) are untouched."""
    from einet.models.einet.model import coloured

    plain = build("einet").cfg
    lidar = example_batch(build("einet").eval(), 2)["lidar_range"]
    lidar[:, 4] = (lidar[:, 4] > 0.3).float()  # seen by a camera or not
    lidar[:, 1:4] *= lidar[:, 4:5]  # unseen points have no colour
    lidar[:, :, :, :100] = -1  # no point in the first 100 columns
    assert coloured(lidar, plain) is lidar
    gained = coloured(lidar, build("einet", rgb_gain=80.0).cfg)
    empty = (lidar[:, 4:5] < 0).expand(-1, 3, -1, -1)
    assert torch.equal(gained[:, [0, 4]], lidar[:, [0, 4]]) and torch.equal(gained[:, 1:4][empty], lidar[:, 1:4][empty])
    assert torch.allclose(gained[:, 1:4][~empty], 80 * lidar[:, 1:4][~empty])
    relative = build("einet", rgb_relative=True).cfg
    brighter = lidar.clone()
    brighter[:, 1:4] = torch.where(empty, lidar[:, 1:4], 1.5 * lidar[:, 1:4])
    assert torch.allclose(coloured(lidar, relative), coloured(brighter, relative), atol=1e-5)
    with pytest.raises(EINetError, match="'rgb_gain' must be a positive number"):
        build("einet", rgb_gain=0.0)
