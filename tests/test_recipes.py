"""Each model's own training recipe, the common one, and the image encoders' ImageNet initialisation."""

import json
import re
from pathlib import Path

import pytest
import torch
import torchvision

from einet.cli import main
from einet.errors import EINetError
from einet.models import create_model, list_models, model_class, pretrained_override
from einet.models.layers.backbones import imagenet_weights_file
from einet.train.config import TrainConfig
from einet.train.trainer import make_optimizer

DOCS = Path(__file__).resolve().parents[1] / "docs" / "baselines.md"


def test_runs_take_the_models_recipe_unless_told_otherwise():
    lcpr = TrainConfig(model="lcpr").resolved()
    assert (lcpr.lr, lcpr.lr_step, lcpr.lr_gamma, lcpr.negatives, lcpr.epochs) == (1e-5, 6, 0.5, "mined", 119)
    ot = TrainConfig(model="ot").resolved()
    assert (ot.lr, ot.lr_step, ot.lr_gamma, ot.negatives) == (5e-6, 5, 0.9, "fixed")
    common = TrainConfig(model="lcpr", recipe="paper-common").resolved()
    assert (common.lr, common.lr_step, common.lr_gamma, common.negatives, common.epochs) == (1e-5, 5, 0.5, "fixed", 20)
    given = TrainConfig(model="lcpr", lr=3e-4, negatives="fixed").resolved()
    assert (given.lr, given.negatives, given.lr_step) == (3e-4, "fixed", 6)  # what is given wins
    with pytest.raises(EINetError, match="recipe"):
        TrainConfig(recipe="mine")
    with pytest.raises(EINetError, match="optimizer='rmsprop'"):
        TrainConfig(optimizer="rmsprop")


def test_the_recipes_optimisers():
    params = [torch.nn.Parameter(torch.zeros(2))]
    sgd = make_optimizer(params, TrainConfig(model="netvlad").resolved())
    assert isinstance(sgd, torch.optim.SGD)
    assert sgd.defaults["momentum"] == 0.9 and sgd.defaults["weight_decay"] == 1e-3 and sgd.defaults["lr"] == 1e-4
    ada = make_optimizer(params, TrainConfig(model="adafusion").resolved())
    assert isinstance(ada, torch.optim.Adam) and ada.defaults["amsgrad"] and ada.defaults["lr"] == 1e-3


def test_docs_table_states_every_recipe():
    names = {"adam": "Adam", "amsgrad": "Adam (AMSGrad)", "sgd": "SGD"}
    rows = {line.split("|")[1].strip(): line.split("|") for line in DOCS.read_text().splitlines()
            if line.startswith("| ")}
    for name in list_models():
        recipe = model_class(name).recipe
        if model_class(name).training_free():
            continue
        assert name in rows, f"docs/baselines.md has no recipe row for {name}"
        ours = rows[name][3]
        found = re.search(r"(Adam \(AMSGrad\)|Adam|SGD) lr ([0-9.e-]+)", ours)
        assert found and found[1] == names[recipe.optimizer] and float(found[2]) == recipe.lr, (name, ours)


@pytest.fixture()
def torch_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path / "hub"))
    return tmp_path / "hub" / "checkpoints"


def test_imagenet_weights_come_from_torchs_cache_never_a_download(torch_cache):
    call = "torchvision.models.resnet18(weights='ResNet18_Weights.IMAGENET1K_V1')"
    with pytest.raises(EINetError, match=re.escape(call)):
        create_model("lcpr", preset="paper")  # the paper preset starts from ImageNet; the cache is empty
    torch.manual_seed(3)
    state = torchvision.models.resnet18(weights=None).state_dict()  # made here, saved where torchvision keeps it
    torch_cache.mkdir(parents=True)
    torch.save(state, torch_cache / Path(torchvision.models.ResNet18_Weights.DEFAULT.url).name)
    model = create_model("lcpr", preset="paper")
    assert model.initialisation == "imagenet"
    assert torch.equal(model.image_stem[0].weight, state["conv1.weight"])
    assert torch.equal(model.image_layers[2][1].conv2.weight, state["layer4.1.conv2.weight"])
    assert imagenet_weights_file("resnet18").parent == torch_cache
    assert create_model("lcpr", preset="paper", pretrained=False).initialisation == "random"
    assert create_model("lcpr", preset="tiny").initialisation == "random"  # tiny presets: random


def test_pretrained_option_applies_to_image_encoders_only():
    assert pretrained_override("einet", "imagenet") == {"pretrained": True}
    assert pretrained_override("einet", "none") == {"pretrained": False}
    assert pretrained_override("lcpr", "w.pth") == {"pretrained": "w.pth"}
    assert pretrained_override("ot", "none") == {} and pretrained_override("ot", None) == {}
    with pytest.raises(EINetError, match="'ot' has no ImageNet image encoder"):
        pretrained_override("ot", "imagenet")


def test_train_records_the_initialisation_and_the_resolved_recipe(tiny_train_inputs, tmp_path):
    world, split, cache = tiny_train_inputs
    torch.manual_seed(4)
    weights = tmp_path / "resnet18.pth"
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), weights)
    out = tmp_path / "run"
    assert main(["train", "--dataroot", str(world), "--split", str(split), "--cache", str(cache), "--out", str(out),
                 "--model", "lcpr", "--preset", "tiny", "--epochs", "1", "--steps-per-epoch", "1", "--no-validate",
                 "--pretrained", str(weights), "--quiet"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["initialisation"] == str(weights) and info["overrides"] == {"pretrained": str(weights)}
    assert info["train"]["lr"] == 1e-5 and info["train"]["negatives"] == "mined" and info["train"]["lr_step"] == 6


def test_experiments_stop_before_any_work_without_the_weights(tiny_world, tmp_path, torch_cache, capsys):
    out = tmp_path / "report"
    code = main(["experiments", "--budget", "paper", "--dataroot", str(tiny_world), "--work", str(out),
                 "--pretrained", "imagenet", "--tables", "I", "--quiet"])
    assert code == 2 and "--pretrained none" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
    code = main(["experiments", "--budget", "paper", "--dataroot", str(tiny_world), "--work", str(out),
                 "--pretrained", "none", "--override", "no_such_key=1", "--tables", "I", "--quiet"])
    assert code == 2 and "no_such_key" in capsys.readouterr().err


def test_map_build_takes_the_initialisation_of_a_model(tiny_world, tmp_path, torch_cache, capsys):
    from einet.nuscenes import NuScenesReader

    token = NuScenesReader(tiny_world).frames()[0].sample_token
    code = main(["map", "build", "--model", "einet", "--preset", "paper", "--dataroot", str(tiny_world),
                 "--tokens", token, "--map", str(tmp_path / "paper"), "--quiet"])
    assert code == 2 and "--pretrained none" in capsys.readouterr().err  # the paper preset wants ImageNet
    torch.manual_seed(5)
    weights = tmp_path / "resnet18.pth"
    torch.save(torchvision.models.resnet18(weights=None).state_dict(), weights)
    out = tmp_path / "map"
    assert main(["map", "build", "--model", "lcpr", "--preset", "tiny", "--pretrained", str(weights),
                 "--dataroot", str(tiny_world), "--tokens", token, "--map", str(out), "--quiet"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["model"]["overrides"] == {"pretrained": str(weights)}
    code = main(["map", "build", "--run", str(tmp_path / "run"), "--pretrained", "none", "--dataroot",
                 str(tiny_world), "--tokens", token, "--map", str(tmp_path / "other"), "--quiet"])
    assert code == 2 and "--pretrained goes with --model" in capsys.readouterr().err
