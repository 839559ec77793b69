"""Mined negatives (einet train --negatives mined): far in space, near in descriptor space, resumable."""

import numpy as np
import pytest
import torch

from einet.benchmark.files import load_manifest, load_set
from einet.cli import main
from einet.data import CachedFrames
from einet.errors import EINetError
from einet.models import create_model
from einet.nuscenes import NuScenesReader
from einet.runs import RunData, describe
from einet.train.config import TrainConfig
from einet.train.mining import NegativeMiner
from einet.train.trainer import train

LOCATION = "boston-seaport"


def test_mined_negatives_are_beyond_the_negative_distance_and_nearest_in_descriptor_space(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    loader = CachedFrames(NuScenesReader(world, "v1.0-trainval"), cache)
    torch.manual_seed(0)
    model = create_model("ot", preset="tiny")
    db, queries = load_set(split, LOCATION, "database"), load_set(split, LOCATION, "train")
    radius = load_manifest(split)["config"]["negative_distance"]
    # Every far frame is a candidate and exactly 4 are kept: the mined set must be the 4 nearest far frames.
    miner = NegativeMiner(split, [LOCATION], negatives=4, candidates=len(db), hardest=4)
    miner.refresh(model, loader)
    cached = describe(model, loader, db.tokens)
    assert np.array_equal(miner.cache[LOCATION], cached)
    for k in (0, len(queries) // 2, len(queries) - 1):
        query = queries.tokens[k]
        far = np.flatnonzero(np.linalg.norm(db.positions[:, :2] - queries.positions[k, :2], axis=1) > radius)
        q = describe(model, loader, [query])[0]
        nearest = far[np.argsort(((cached[far] - q) ** 2).sum(1), kind="stable")[:4]]
        mined = miner.mine(model, loader.batch_for(model, [query]), query, np.random.default_rng(k))
        assert sorted(mined) == sorted(db.tokens[i] for i in nearest)
    # Drawn among more than it keeps: still far, distinct, and reproducible from the generator's seed.
    loose = NegativeMiner(split, [LOCATION], negatives=4, candidates=20, hardest=8)
    loose.refresh(model, loader)
    query = queries.tokens[0]
    query_batch = loader.batch_for(model, [query])
    first = loose.mine(model, query_batch, query, np.random.default_rng(7))
    assert first == loose.mine(model, query_batch, query, np.random.default_rng(7)) and len(set(first)) == 4
    where = {t: xy for t, xy in zip(db.tokens, db.positions[:, :2])}
    assert all(np.linalg.norm(where[t] - queries.positions[0, :2]) > radius for t in first)
    with pytest.raises(EINetError, match="not a training query"):
        loose.mine(model, query_batch, "no-such-token", np.random.default_rng(0))


def test_mined_training_resumes_exactly(tiny_train_inputs, tmp_path):
    world, split, cache = tiny_train_inputs
    data = RunData(world, "v1.0-trainval", split, cache)

    def run(out, epochs, resume=False):
        cfg = TrainConfig(model="ot", preset="tiny", epochs=epochs, lr=1e-4, steps_per_epoch=3, validate=False,
                          negatives="mined", mine_candidates=30, mine_hardest=6)
        return train(data, out, cfg, resume=resume, progress=False)

    straight = run(tmp_path / "a", 2)["model"].state_dict()
    run(tmp_path / "b", 1)
    resumed = run(tmp_path / "b", 2, resume=True)["model"].state_dict()
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)
    fixed = TrainConfig(model="ot", preset="tiny", epochs=2, lr=1e-4, steps_per_epoch=3, validate=False)
    other = train(data, tmp_path / "c", fixed, progress=False)["model"].state_dict()
    assert not all(torch.equal(straight[k], other[k]) for k in straight)  # the mined negatives were used


def test_mining_needs_a_supervised_split_and_known_settings(tiny_train_inputs, tmp_path):
    world, _, cache = tiny_train_inputs
    ss = tmp_path / "ss"
    assert main(["benchmark", "build", "--dataroot", str(world), "--locations", LOCATION, "--scheme",
                 "self-supervised", "--out", str(ss)]) == 0
    with pytest.raises(EINetError, match="mined negatives need the positions of a supervised split"):
        NegativeMiner(ss, [LOCATION], 4, 100, 16)
    with pytest.raises(EINetError, match="negatives='hard' out of range"):
        TrainConfig(negatives="hard")
