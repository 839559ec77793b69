"""NUSC-PR metrics against a brute-force NumPy reference and hand-made cases."""

import numpy as np
import pytest

from einet.benchmark.metrics import evaluate_descriptors, precision_recall, recall_at_n, retrieve


def brute_force_recall(db, q, gt, ns):
    d = ((q[:, None, :] - db[None, :, :]) ** 2).sum(-1)
    order = np.lexsort((np.broadcast_to(np.arange(len(db)), d.shape), d), axis=1)
    out = {}
    for n in ns:
        hits = [len(g) > 0 and np.isin(order[i, :n], g).any() for i, g in enumerate(gt)]
        out[n] = 100.0 * np.mean(hits)
    return out


def test_recall_matches_brute_force_on_random_descriptors():
    rng = np.random.default_rng(0)
    db = rng.normal(size=(300, 16)).astype(np.float32)
    q = rng.normal(size=(120, 16)).astype(np.float32)
    gt = [np.sort(rng.choice(300, size=rng.integers(0, 6), replace=False)) for _ in range(120)]
    ns = (1, 5, 10, 20, 50)
    _, idx = retrieve(db, q, max(ns))
    ours = recall_at_n(idx, gt, ns)
    ref = brute_force_recall(db, q, gt, ns)
    for n in ns:
        assert ours[n] == pytest.approx(ref[n])
    assert ours[1] <= ours[5] <= ours[10] <= ours[20] <= ours[50]


def test_hand_made_cases():
    db = np.array([[0.0, 0], [1, 0], [1, 0], [5, 5]], np.float32)  # entries 1 and 2 tie for a query at (1, 0)
    q = np.array([[1.0, 0], [0.1, 0], [9, 9]], np.float32)
    gt = [np.array([2]), np.array([0]), np.array([], np.int64)]
    r = evaluate_descriptors(db, q, gt, ns=(1, 2, 10))
    # Query 0: tie between 1 and 2 is broken by database order, so the right one (2) comes second.
    assert r.recall_at[1] == pytest.approx(100 / 3)
    assert r.recall_at[2] == pytest.approx(200 / 3)
    # N larger than the database: the whole ranking; the query without ground truth still counts.
    assert r.recall_at[10] == pytest.approx(200 / 3)
    assert r.queries_without_ground_truth == 1 and r.queries == 3


def test_database_of_one_and_empty_queries():
    r = evaluate_descriptors(np.ones((1, 4), np.float32), np.zeros((2, 4), np.float32),
                             [np.array([0]), np.array([], np.int64)], ns=(1, 5))
    assert r.recall_at == {1: 50.0, 5: 50.0}
    d, i = retrieve(np.ones((1, 4)), np.zeros((0, 4)), 5)
    assert d.shape == (0, 0) and i.shape == (0, 0)
    with pytest.raises(ValueError, match="shapes do not match"):
        retrieve(np.ones((3, 4)), np.ones((2, 5)), 1)


def test_precision_recall_and_f1max_by_hand():
    # Sorted by distance: correct, wrong, correct, (no ground truth) -> TP 1,1,2,2 of 3 with ground truth.
    p, r, f1 = precision_recall(np.array([0.1, 0.2, 0.3, 0.4]), np.array([True, False, True, False]),
                                np.array([True, True, True, False]))
    np.testing.assert_allclose(p, [1, 0.5, 2 / 3, 0.5])
    np.testing.assert_allclose(r, [1 / 3, 1 / 3, 2 / 3, 2 / 3])
    assert f1 == pytest.approx(2 / 3)
