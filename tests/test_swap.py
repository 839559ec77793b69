"""`einet evaluate --swap`: an input a descriptor ignores costs nothing when swapped, one it relies on ruins
it, a key the model does not read is refused, and an intermediate is replaced by its partner's."""

import json

import pytest
import torch

from einet.cli import main
from einet.data import CachedFrames
from einet.errors import EINetError
from einet.evaluate.run import Evaluation, evaluate_model
from einet.evaluate.swap import MIN_DISTANCE, IntermediateSwap, SwappedFrames, far_partners
from einet.models import create_model
from einet.models.layers.overlap import pool_columns
from einet.nuscenes import NuScenesReader
from einet.spec import request_for

from .conftest import SMALLER_EINET, train_tiny_ot


def _ar1(result) -> float:
    return result["locations"]["boston-seaport"]["recall_at"]["1"]


@pytest.fixture(scope="module")
def setting(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache), split


def test_partners_are_far_and_the_same_for_every_model(setting):
    from einet.benchmark.files import load_set

    _, split = setting
    partners = far_partners(split, ["boston-seaport"], "test")
    sets = [load_set(split, "boston-seaport", s) for s in ("database", "test")]
    where = {t: p[:2] for s in sets for t, p in zip(s.tokens, s.positions)}
    assert set(partners) == set(sets[1].tokens)
    assert all(((where[q] - where[p]) ** 2).sum() ** 0.5 >= MIN_DISTANCE for q, p in partners.items())
    assert far_partners(split, ["boston-seaport"], "test") == partners  # seeded: one choice for all models


def test_an_ignored_input_costs_nothing_and_a_used_one_ruins_the_descriptor(setting, tmp_path):
    source, split = setting
    model = create_model("scan_context_lidar")
    model.required_inputs = ("points", "calib")  # reads the calibration, never uses it
    clean = evaluate_model(model, "sc", source, split, tmp_path / "clean", Evaluation(figure=False))
    ignored = evaluate_model(model, "sc", source, split, tmp_path / "calib", Evaluation(swap=("calib",),
                                                                                          figure=False))
    assert ignored["locations"] == clean["locations"] and ignored["swap"] == ["calib"]
    ruined = evaluate_model(model, "sc", source, split, tmp_path / "points", Evaluation(swap=("points",),
                                                                                         figure=False))
    print(_ar1(clean), _ar1(ruined))
    assert _ar1(clean) >= 20 and _ar1(ruined) < _ar1(clean) / 3


def test_keys_a_model_does_not_read_are_refused(setting, tmp_path):
    source, split = setting
    with pytest.raises(EINetError, match="--swap images: ScanContextLidar does not read it; it reads points"):
        evaluate_model(create_model("scan_context_lidar"), "sc", source, split, tmp_path / "x",
                       Evaluation(swap=("images",), figure=False))
    einet_rc = create_model("einet_rc", preset="tiny", **SMALLER_EINET)  # reads the range channel alone
    only_range = "lidar_range:rgb: EINet does not read it; it reads .*pseudo_range, lidar_range:range$"
    with pytest.raises(EINetError, match=only_range):
        evaluate_model(einet_rc, "rc", source, split, tmp_path / "y", Evaluation(swap=("lidar_range:rgb",)))
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_a_channel_and_an_intermediate_take_the_partners(setting):
    source, split = setting
    torch.manual_seed(0)
    model = create_model("einet", preset="tiny", **SMALLER_EINET).eval()
    tokens = sorted(far_partners(split, ["boston-seaport"], "test"))[:2]
    request = request_for(model)
    far = far_partners(split, ["boston-seaport"], "test")
    rgb = SwappedFrames(source, ("lidar_range:rgb",), far).batch(tokens, request)
    clean, partner = source.batch(tokens, request), source.batch([far[t] for t in tokens], request)
    assert torch.equal(rgb["lidar_range"][:, 1:4], partner["lidar_range"][:, 1:4])
    assert torch.equal(rgb["lidar_range"][:, [0, 4]], clean["lidar_range"][:, [0, 4]])
    with torch.no_grad():
        plain = model(clean)["descriptor"]
        swapped_net = IntermediateSwap(model, ("pseudo_range",))
        itself = swapped_net(SwappedFrames(source, ("pseudo_range",), {t: t for t in tokens}, ("pseudo_range",))
                             .batch(tokens, request))["descriptor"]
        read = []  # what the camera branch's OT module is given: the partners' pseudo range images, pooled
        hook = model.ot_camera.register_forward_pre_hook(lambda _m, args: read.append(args[0]))
        other = swapped_net(SwappedFrames(source, ("pseudo_range",), far, ("pseudo_range",))
                            .batch(tokens, request))["descriptor"]
        hook.remove()
        partners = model(partner)["pseudo_range"]
    assert torch.allclose(itself, plain, atol=1e-6)  # a frame's own pseudo range image changes nothing
    assert torch.equal(read[-1], pool_columns(partners, model.cfg.column_pool))  # the query's pass read the partners'
    assert not torch.equal(other, plain)


def test_the_cli_writes_the_swapped_scores_beside_the_clean_ones(tiny_train_inputs, tmp_path, capsys):
    world, split, cache = tiny_train_inputs
    run = tmp_path / "run"
    train_tiny_ot(tiny_train_inputs, run)
    assert main(["evaluate", "--dataroot", str(world), "--run", str(run), "--split", str(split), "--swap",
                 "lidar_range:range"]) == 0
    result = json.loads((run / "eval-test-swap-lidar_range_range" / "results.json").read_text())
    assert result["swap"] == ["lidar_range:range"]
    assert main(["evaluate", "--dataroot", str(world), "--run", str(run), "--split", str(split), "--swap",
                 "images"]) == 2
    assert "--swap images: OverlapTransformer does not read it" in capsys.readouterr().err
