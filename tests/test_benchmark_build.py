"""NUSC-PR builder: the released scripts' semantics, determinism, strictness and bad input."""

import json
import shutil

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from einet.benchmark import SplitConfig, build, load_manifest, load_set
from einet.errors import DatasetError, EINetError
from einet.nuscenes import NuScenesReader

LOC = "boston-seaport"
VERSION = "v1.0-trainval"


def _build(world, out, **kw):
    return build(world, VERSION, SplitConfig(locations=(LOC,), **kw), out)


def _sets(out):
    return {n: load_set(out, LOC, n) for n in ("database", "train", "val", "test")}


def test_supervised_paper_protocol_follows_the_released_scripts(tables_world, tmp_path):
    m = _build(tables_world, tmp_path / "s")
    s = _sets(tmp_path / "s")
    reader = NuScenesReader(tables_world, VERSION)
    days = (reader.timestamps - reader.timestamps.min()) / 86400e6
    token_day = dict(zip(reader.sample_tokens, days))
    db_xy = s["database"].positions[:, :2]
    # Greedy 1 m database: no two database frames within 1 m; every other frame within 1 m of one.
    d = cdist(db_xy, db_xy) + np.eye(len(db_xy)) * 1e9
    assert d.min() > 1.0
    all_queries = np.concatenate([s[k].positions[:, :2] for k in ("train", "val", "test")])
    assert cdist(all_queries, db_xy).min(1).max() <= 1.0
    assert len(s["database"]) + sum(len(s[k]) for k in ("train", "val", "test")) == len(reader)
    assert all(token_day[t] < 105 for t in s["train"].tokens)
    assert all(token_day[t] >= 105 for k in ("val", "test") for t in s[k].tokens)
    n_later = len(s["val"]) + len(s["test"])
    assert len(s["val"]) == int(n_later * 0.25)
    # Ground truth: exactly the database frames within 9 m (2-D).
    for q, gt in zip(s["test"].positions[:, :2], s["test"].ground_truth):
        expect = np.flatnonzero(np.linalg.norm(db_xy - q, axis=1) <= 9.0)
        assert gt.tolist() == expect.tolist()
    # Training tuples: 2 distinct positives within 9 m, 4 distinct negatives beyond 18 m.
    pos_of = {t: p for t, p in zip(s["database"].tokens, db_xy)}
    for q, pos, neg in zip(s["train"].positions[:, :2], s["train"].positives, s["train"].negatives):
        assert len(pos) == 2 and len(set(pos)) == 2 and len(neg) == 4 and len(set(neg)) == 4
        assert all(np.linalg.norm(pos_of[t] - q) <= 9 for t in pos)
        assert all(np.linalg.norm(pos_of[t] - q) > 18 for t in neg)
    assert m["locations"][LOC]["train"] == len(s["train"]) and m["config"]["seed"] == 1


def test_strict_protocol_database_is_before_the_threshold(tables_world, tmp_path):
    _build(tables_world, tmp_path / "s", protocol="strict")
    s = _sets(tmp_path / "s")
    first = NuScenesReader(tables_world, VERSION).timestamps.min()
    assert ((s["database"].timestamps - first) / 86400e6 < 105).all()
    assert ((s["test"].timestamps - first) / 86400e6 >= 105).all()
    assert ((s["train"].timestamps - first) / 86400e6 < 105).all()
    db_days = set(np.floor((s["database"].timestamps - first) / 86400e6).tolist())
    assert not db_days & set(np.floor((s["test"].timestamps - first) / 86400e6).tolist())


def test_strict_protocol_draws_training_positives_from_other_drives(tables_world, tmp_path):
    reader = NuScenesReader(tables_world, VERSION)
    log_of = {t: reader.scenes[reader.scene_index[i]].log_token for i, t in enumerate(reader.sample_tokens)}
    m = {p: _build(tables_world, tmp_path / p, protocol=p) for p in ("paper", "strict")}
    strict, paper = load_set(tmp_path / "strict", LOC, "train"), load_set(tmp_path / "paper", LOC, "train")
    assert all(log_of[p] != log_of[q] for q, pos in zip(strict.tokens, strict.positives) for p in pos)
    # Strict: the database frames are training queries too (the printed Alg. 1); the paper's are disjoint.
    assert set(load_set(tmp_path / "strict", LOC, "database").tokens) < set(strict.tokens)
    assert not set(load_set(tmp_path / "paper", LOC, "database").tokens) & set(paper.tokens)
    assert sum(len(pos) == 2 for pos in strict.positives) > 0  # revisits within 9 m exist across drives
    short = sum(len(pos) < 2 for pos in strict.positives)
    assert m["strict"]["locations"][LOC]["train_with_too_few_positives"] == short
    # The paper protocol keeps the released scripts' draw, own drive included.
    assert any(log_of[p] == log_of[q] for q, pos in zip(paper.tokens, paper.positives) for p in pos)


def test_self_supervised_tuples_are_temporal(tables_world, tmp_path):
    m = _build(tables_world, tmp_path / "ss", scheme="self-supervised")
    s = _sets(tmp_path / "ss")
    reader = NuScenesReader(tables_world, VERSION)
    scene_of = {t: reader.scene_index[i] for i, t in enumerate(reader.sample_tokens)}
    order = {t: i for i, t in enumerate(reader.sample_tokens)}
    for q, pos, neg in zip(s["train"].tokens, s["train"].positives, s["train"].negatives):
        j = order[q]
        assert [order[p] for p in pos] == [j - 1, j - 2]
        assert len(set(neg)) == 4 and all(scene_of[n] == scene_of[q] for n in neg)
        assert all(order[n] <= j - 9 for n in neg)  # the released range(0, j - 2 - 6)
    assert len(s["val"]) == 0 and "no validation set" in " ".join(m["locations"][LOC]["flags"])
    db3 = s["database"].positions
    for q, gt in zip(s["test"].positions, s["test"].ground_truth):  # 3-D radius
        assert gt.tolist() == np.flatnonzero(np.linalg.norm(db3 - q, axis=1) <= 9.0).tolist()
    # Random scene split (the released default), seeded: 150/850 of the scenes are new.
    _build(tables_world, tmp_path / "ssr", scheme="self-supervised", ss_split="random")
    n_scenes = len(reader.scenes)
    test_scenes = {scene_of[t] for t in load_set(tmp_path / "ssr", LOC, "test").tokens}
    assert len(test_scenes) == round(n_scenes * 150 / 850)


def test_same_seed_same_bytes_other_seed_only_other_draws(tables_world, tmp_path):
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        _build(tables_world, tmp_path / name, seed=seed)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.json"))
    assert all((tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in files)
    a, c = _sets(tmp_path / "a"), _sets(tmp_path / "c")
    assert a["database"].tokens == c["database"].tokens and a["train"].tokens == c["train"].tokens
    assert sorted(a["val"].tokens + a["test"].tokens) == sorted(c["val"].tokens + c["test"].tokens)
    assert a["val"].tokens != c["val"].tokens or a["train"].negatives != c["train"].negatives
    assert load_manifest(tmp_path / "a")["content_sha256"] != load_manifest(tmp_path / "c")["content_sha256"]


def test_empty_sets_are_flagged_not_fatal(tables_world, tmp_path):
    thresholds = dict(SplitConfig().date_thresholds, **{LOC: 1000.0})
    m = _build(tables_world, tmp_path / "late", date_thresholds=thresholds)
    c = m["locations"][LOC]
    assert c["val"] == 0 and c["test"] == 0 and any("no frames on or after" in f for f in c["flags"])
    other = build(tables_world, VERSION, SplitConfig(locations=("singapore-onenorth",)), tmp_path / "none")
    assert other["locations"]["singapore-onenorth"]["frames"] == 0
    assert "no frames at this location" in other["locations"]["singapore-onenorth"]["flags"]


def test_bad_input_is_named(tables_world, tmp_path):
    with pytest.raises(EINetError, match="locations"):
        SplitConfig(locations=("atlantis",))
    with pytest.raises(EINetError, match="scheme"):
        SplitConfig(scheme="weakly")
    bad = tmp_path / "dup"
    shutil.copytree(tables_world / VERSION, bad / VERSION)
    samples = json.loads((bad / VERSION / "sample.json").read_text())
    samples.append(dict(samples[3]))
    (bad / VERSION / "sample.json").write_text(json.dumps(samples))
    with pytest.raises(DatasetError, match=f"duplicate token '{samples[3]['token']}'"):
        _build(bad, tmp_path / "x")


def test_scene_of_one_sample(tables_world, tmp_path):
    one = tmp_path / "one"
    shutil.copytree(tables_world / VERSION, one / VERSION)
    scenes = json.loads((one / VERSION / "scene.json").read_text())
    samples = json.loads((one / VERSION / "sample.json").read_text())
    first = scenes[0]["first_sample_token"]
    for s in samples:
        if s["token"] == first:
            s["next"] = ""
    scenes[0].update(nbr_samples=1, last_sample_token=first)
    (one / VERSION / "scene.json").write_text(json.dumps(scenes))
    (one / VERSION / "sample.json").write_text(json.dumps(samples))
    for scheme in ("supervised", "self-supervised"):
        m = _build(one, tmp_path / scheme, scheme=scheme)
        assert m["locations"][LOC]["frames"] == len(NuScenesReader(one, VERSION))
