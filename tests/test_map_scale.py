"""The map-scale benchmark at its smallest size: every index answers, the approximate ones agree with exact."""

import json

from .conftest import import_benchmark


def test_map_scale_at_ten_thousand_entries(tmp_path):
    map_scale = import_benchmark("map_scale")
    out = tmp_path / "scale.json"
    map_scale.main(["--sizes", "1e4", "--queries", "30", "--work", str(tmp_path / "w"), "--out", str(out)])
    result = json.loads(out.read_text())
    rows = {r["index"]: r for r in result["results"]}
    assert set(rows) == {"exact", "ivfpq", "hnsw", "numpy"}
    assert rows["numpy"]["recall_at_1_vs_exact"] == 1.0  # two exact searches agree
    assert rows["ivfpq"]["recall_at_1_vs_exact"] >= 0.9 and rows["hnsw"]["recall_at_1_vs_exact"] >= 0.9
    assert all(0 < r["p50_ms"] <= r["p99_ms"] for r in rows.values())
    assert rows["hnsw"]["bytes_per_entry"] > rows["exact"]["bytes_per_entry"] == 1024
    assert 1.0 < result["neighbour_ratio"]["synthetic"] < 1.5  # near-ties, as trained descriptors have
