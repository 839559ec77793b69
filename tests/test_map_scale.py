"""The scale and latency benchmarks at their smallest sizes: every index answers, the approximate ones agree
with exact; live localization times each stage against its reference model."""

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


def test_localize_latency_benchmark_against_its_reference(tiny_world, tmp_path):
    bench = import_benchmark("localize_latency")
    out = tmp_path / "latency.json"
    bench.main(["--models", "ot:tiny,lcpr:tiny", "--world", str(tiny_world), "--work", str(tmp_path),
                "--map-scenes", "1", "--out", str(out)])
    result = json.loads(out.read_text())
    assert [r["model"] for r in result["results"]] == ["ot", "lcpr"]
    for row in result["results"]:
        assert row["frames"] == 40 and row["map_entries"] == 40
        lat = row["latency_ms"]
        assert all(0 < lat[s]["p50"] <= lat[s]["p99"] for s in ("decode", "model", "search", "total"))
        assert lat["total"]["p50"] >= lat["model"]["p50"]
    # LCPR decodes the six JPEGs OT skips (it reads the range channel alone).
    assert result["results"][1]["latency_ms"]["decode"]["p50"] > result["results"][0]["latency_ms"]["decode"]["p50"]
