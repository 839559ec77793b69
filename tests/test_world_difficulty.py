"""How hard the synthetic world is: each modality alone stays ambiguous somewhere, and their fusion pays.

The `small` world is tuned so that the training-free LiDAR and camera descriptors each stay below 70 % AR@1
on NUSC-PR (supervised, strict protocol, test queries of the four locations) and the training-free fusion is
at least 10 points above the better of them (docs/synthetic-world.md gives the measured figures).
"""

import numpy as np
import pytest

from einet.benchmark import SplitConfig, build, load_set
from einet.benchmark.evaluate import evaluate_split
from einet.models import create_model
from einet.nuscenes import NuScenesReader
from einet.online.live import LiveFrames
from einet.runs import describe
from einet.synth import generate

MODELS = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")


@pytest.mark.slow
def test_single_modalities_stay_ambiguous_and_their_fusion_pays(tmp_path_factory):
    world = tmp_path_factory.mktemp("small-world")
    generate(world, "small", seed=0, workers=2, progress=False)
    reader = NuScenesReader(world)
    split = tmp_path_factory.mktemp("split") / "strict"
    manifest = build(world, reader.version, SplitConfig(protocol="strict"), split, reader=reader)
    locations = [loc for loc, counts in manifest["locations"].items() if counts["test"]]
    tokens = sorted({t for loc in locations for s in ("database", "test") for t in load_set(split, loc, s).tokens})
    overall = {}
    for name in MODELS:
        table = dict(zip(tokens, describe(create_model(name), LiveFrames(reader), tokens, batch_size=32)))
        result = evaluate_split(split, table, "test")
        per_location = [result["locations"][loc] for loc in locations]
        overall[name] = float(np.average([r["recall_at"]["1"] for r in per_location],
                                         weights=[r["queries"] for r in per_location]))
    print(overall)
    lidar, camera, fusion = (overall[m] for m in MODELS)
    assert max(lidar, camera) < 70
    assert fusion - max(lidar, camera) >= 10
