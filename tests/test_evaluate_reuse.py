"""evaluate_model reuses descriptors it is given (another query set's, same model): one database pass."""

import numpy as np
import pytest
import torch

import einet.evaluate.run as run_module
from einet.benchmark.evaluate import load_descriptors
from einet.benchmark.files import load_set
from einet.data import CachedFrames
from einet.evaluate.run import Evaluation, evaluate_model
from einet.models import create_model
from einet.nuscenes import NuScenesReader


def count_described(monkeypatch) -> list[str]:
    """The tokens evaluate_model describes from now on (a list that grows as it does)."""
    described, real_describe = [], run_module.describe

    def counting_describe(model, loader, tokens, *args, **kwargs):
        described.extend(tokens)
        return real_describe(model, loader, tokens, *args, **kwargs)

    monkeypatch.setattr(run_module, "describe", counting_describe)
    return described


def test_validation_after_test_describes_only_the_validation_queries(tiny_train_inputs, tmp_path, monkeypatch):
    world, split, cache = tiny_train_inputs
    loader = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    torch.manual_seed(0)
    model = create_model("ot", preset="tiny")
    described = count_described(monkeypatch)
    evaluate_model(model, "ot", loader, split, tmp_path / "test", Evaluation("test", figure=False))
    known = load_descriptors(tmp_path / "test" / "descriptors.npz")
    described.clear()
    reused = evaluate_model(model, "ot", loader, split, tmp_path / "val", Evaluation("val", figure=False), known=known)
    database, val = (load_set(split, "boston-seaport", s).tokens for s in ("database", "val"))
    assert len(val) and sorted(described) == sorted(set(val) - set(known))  # the database was not described again
    assert set(database) <= set(known)

    fresh = evaluate_model(model, "ot", loader, split, tmp_path / "val-fresh", Evaluation("val", figure=False))
    assert reused["locations"] == fresh["locations"]
    a, b = (load_descriptors(tmp_path / name / "descriptors.npz") for name in ("val", "val-fresh"))
    # Equal up to float rounding: a batch of other frames changes the order of a few reductions.
    assert a.keys() == b.keys() and all(np.allclose(a[t], b[t], atol=1e-5) for t in a)


def test_a_swap_after_the_clean_pass_describes_only_the_queries(tiny_train_inputs, tmp_path, monkeypatch):
    """The database stays clean under --swap, so the clean pass's descriptors serve it; the queries are not
    taken from `known` (they are changed)."""
    world, split, cache = tiny_train_inputs
    loader = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    torch.manual_seed(0)
    model = create_model("ot", preset="tiny")
    evaluate_model(model, "ot", loader, split, tmp_path / "test", Evaluation("test", figure=False))
    known = load_descriptors(tmp_path / "test" / "descriptors.npz")
    described = count_described(monkeypatch)
    ev = Evaluation("test", figure=False, swap=("lidar_range:range",))
    reused = evaluate_model(model, "ot", loader, split, tmp_path / "swap", ev, known=known)
    test = load_set(split, "boston-seaport", "test").tokens
    assert sorted(described) == sorted(test)  # the queries, swapped; no database frame
    described.clear()
    fresh = evaluate_model(model, "ot", loader, split, tmp_path / "swap-fresh", ev)
    assert len(described) > len(test)
    assert reused["locations"] == fresh["locations"]



def test_queries_are_described_as_queries_and_the_database_as_database(tiny_train_inputs, tmp_path):
    """A model whose query descriptor differs (EINet+'s dark-query rule; every frame is dark at this
    threshold): `einet evaluate` scores the queries with their query descriptors (appearance part zero) and
    the database with the full ones."""
    from einet.models.summary import example_batch

    world, split, cache = tiny_train_inputs
    loader = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    torch.manual_seed(0)
    model = create_model("einet_plus", preset="cpu", image_height=64, image_width=96, cvt_grid=(2, 3),
                         fusion="concat", polar_branch=True, dark_query_luminance=0.99).eval()
    with torch.no_grad():
        dims = [b.shape[1] for b in model(example_batch(model, 1))["branches"].values()]
    appearance = slice(dims[0], dims[0] + dims[1])
    evaluate_model(model, "plus", loader, split, tmp_path / "test", Evaluation("test", figure=False, workers=0))
    table = load_descriptors(tmp_path / "test" / "descriptors.npz")
    database, test = (load_set(split, "boston-seaport", s).tokens for s in ("database", "test"))
    assert all(np.count_nonzero(table[t][appearance]) == 0 for t in test)
    assert all(np.linalg.norm(table[t][appearance]) > 0.1 for t in database)
    assert all(np.linalg.norm(table[t]) == pytest.approx(1, abs=1e-5) for t in database)
