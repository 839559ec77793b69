"""einet train: exact resume, refusal of foreign or damaged checkpoints."""

import pytest
import torch

from einet.cli import main
from einet.errors import EINetError
from einet.runs import RunData
from einet.train.config import TrainConfig
from einet.train.trainer import train

from .conftest import SMALLER_EINET

SMALLER = SMALLER_EINET


@pytest.fixture()
def inputs(tiny_train_inputs):
    return tiny_train_inputs


def _data(inputs, split=None) -> RunData:
    world, own, cache = inputs
    return RunData(world, "v1.0-trainval", split or own, cache)


def _run(inputs, out, epochs, resume=False, **kw):
    cfg = TrainConfig(preset="tiny", epochs=epochs, lr=1e-4, steps_per_epoch=2, validate=False, **kw)
    return train(_data(inputs), out, cfg, resume=resume, progress=False, overrides=SMALLER)


def test_resume_continues_exactly(inputs, tmp_path):
    """In the training process alone, or resumed with two loading workers: the same weights to the bit."""
    straight = _run(inputs, tmp_path / "a", 2, workers=0)["model"].state_dict()
    _run(inputs, tmp_path / "b", 1, workers=2)
    resumed = _run(inputs, tmp_path / "b", 2, resume=True, workers=2)["model"].state_dict()
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)
    log = (tmp_path / "b" / "log.csv").read_text().splitlines()
    assert log[0].startswith("epoch,loss,lr") and len(log) == 3


def test_foreign_and_damaged_checkpoints_are_refused(inputs, tmp_path):
    _run(inputs, tmp_path / "r", 1)
    with pytest.raises(EINetError, match="already holds checkpoints"):
        _run(inputs, tmp_path / "r", 2)
    other = TrainConfig(model="einet_rc", preset="tiny", epochs=2, steps_per_epoch=1, validate=False)
    with pytest.raises(EINetError, match="trained with other settings \\(model: 'einet' -> 'einet_rc'"):
        train(_data(inputs), tmp_path / "r", other, resume=True, progress=False, overrides=SMALLER)
    weights = tmp_path / "r" / "checkpoints" / "epoch_001.safetensors"
    weights.write_bytes(weights.read_bytes()[:1000])
    with pytest.raises(EINetError, match="damaged or truncated"):
        _run(inputs, tmp_path / "r", 2, resume=True)


def test_resume_on_other_training_tuples_is_refused(inputs, tmp_path):
    from einet.cli import main as cli

    world, split, cache = inputs
    _run(inputs, tmp_path / "r", 1)
    other = tmp_path / "split-seed2"  # the same frames, other draws of positives and negatives
    assert cli(["benchmark", "build", "--dataroot", str(world), "--locations", "boston-seaport", "--split-seed", "2",
                "--out", str(other)]) == 0
    cfg = TrainConfig(preset="tiny", epochs=2, lr=1e-4, steps_per_epoch=2, validate=False)
    with pytest.raises(EINetError, match="trained on a split with content sha256 .* but .*split-seed2"):
        train(_data(inputs, other), tmp_path / "r", cfg, resume=True, progress=False, overrides=SMALLER)


def test_cli_trains_validates_and_refuses_a_cache_of_another_resolution(inputs, tmp_path, capsys):
    world, split, cache = inputs
    args = ["train", "--dataroot", str(world), "--split", str(split), "--cache", str(cache), "--preset", "tiny",
            "--epochs", "1", "--steps-per-epoch", "1", "--quiet", "--out", str(tmp_path / "run")]
    assert main(args) == 2
    assert "run einet preprocess --image-size 160x96" in capsys.readouterr().err
    result = _run(inputs, tmp_path / "v", 1)
    assert result["epochs"][0]["loss"] > 0
    cfg = TrainConfig(preset="tiny", epochs=1, steps_per_epoch=1, validate=True)
    validated = train(_data(inputs), tmp_path / "w", cfg, progress=False, overrides=SMALLER)
    row = validated["epochs"][0]
    assert 0 <= row["val_ar@1"] <= row["val_ar@20"] <= 100
    # validate_last=False (the learning study, which scores the last epoch itself): one training call, every
    # epoch but the last validated.
    cfg = TrainConfig(preset="tiny", epochs=2, steps_per_epoch=1, validate=True, validate_last=False)
    rows = train(_data(inputs), tmp_path / "x", cfg, progress=False, overrides=SMALLER)["epochs"]
    assert "val_ar@1" in rows[0] and "val_ar@1" not in rows[1]


def test_evaluate_a_run_end_to_end(inputs, tmp_path, capsys):
    """train -> evaluate on the strict protocol writes metrics, descriptors and the retrieval figure."""
    import json

    import numpy as np

    world, _, cache = inputs
    strict = tmp_path / "strict"
    assert main(["benchmark", "build", "--dataroot", str(world), "--locations", "boston-seaport", "--protocol",
                 "strict", "--out", str(strict)]) == 0
    cfg = TrainConfig(preset="tiny", epochs=1, lr=3e-4, steps_per_epoch=2, validate=False)
    train(_data(inputs, strict), tmp_path / "run", cfg, progress=False, overrides=SMALLER)
    assert main(["evaluate", "--dataroot", str(world), "--run", str(tmp_path / "run"), "--split", str(strict)]) == 0
    assert "AR@1" in capsys.readouterr().out
    out = tmp_path / "run" / "eval-test"
    assert {p.name for p in out.iterdir()} >= {"results.json", "results.md", "descriptors.npz", "retrievals.png"}
    r = json.loads((out / "results.json").read_text())["locations"]["boston-seaport"]
    ar = [r["recall_at"][n] for n in ("1", "5", "10", "20")]
    assert ar == sorted(ar) and 0 <= ar[0] and ar[-1] <= 100 and r["queries"] > 0
    # The exported descriptors evaluate to the same numbers through `einet benchmark evaluate`.
    assert main(["benchmark", "evaluate", "--split", str(strict), "--descriptors", str(out / "descriptors.npz"),
                 "--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "results.json").read_text())["locations"]["boston-seaport"]
    assert np.allclose([again["recall_at"][n] for n in ("1", "5", "10", "20")], ar)
    # --out keeps another evaluation (here of the same epoch) beside the default folder.
    assert main(["evaluate", "--dataroot", str(world), "--run", str(tmp_path / "run"), "--split", str(strict),
                 "--epoch", "1", "--out", str(tmp_path / "epoch1")]) == 0
    assert f"written {tmp_path / 'epoch1'}/" in capsys.readouterr().out
    other = json.loads((tmp_path / "epoch1" / "results.json").read_text())["locations"]["boston-seaport"]
    assert other["recall_at"] == r["recall_at"] and (out / "results.json").is_file()


def test_split_and_cache_of_other_data_are_refused(inputs, micro_world, tmp_path):
    world, split, cache = inputs
    other = tmp_path / "other-split"
    assert main(["benchmark", "build", "--dataroot", str(micro_world), "--locations", "boston-seaport",
                 "--out", str(other)]) == 0
    cfg = TrainConfig(model="ot", preset="tiny", epochs=1, steps_per_epoch=1, validate=False)
    with pytest.raises(EINetError, match=f"split {other} .* and cache {cache} .* come from different data"):
        train(_data(inputs, other), tmp_path / "run", cfg, progress=False)


def test_checkpoint_of_another_preset_is_refused(inputs, tmp_path):
    cfg = TrainConfig(model="ot", preset="tiny", epochs=1, steps_per_epoch=1, validate=False)
    train(_data(inputs), tmp_path / "run", cfg, progress=False)
    paper = TrainConfig(model="ot", preset="paper", epochs=2, steps_per_epoch=1, validate=False)
    with pytest.raises(EINetError, match="trained with other settings \\(preset: 'tiny' -> 'paper'\\)"):
        train(_data(inputs), tmp_path / "run", paper, resume=True, progress=False)
    # The checkpoint itself names its model and preset too, for whoever loads it (einet evaluate).
    from einet.models import create_model
    from einet.runs.checkpoint import load_checkpoint

    with pytest.raises(EINetError, match="checkpoint of preset 'tiny', but this run uses 'paper'"):
        load_checkpoint(tmp_path / "run", 1, create_model("ot", preset="paper"),
                        expect={"model": "ot", "preset": "paper"})

