"""ONNX export: onnxruntime's descriptor equals PyTorch's on a frame of the tiny world, for every model that
can be exported; the others are refused with the reason."""

import numpy as np
import pytest

from einet.data import CachedFrames
from einet.errors import EINetError
from einet.models import create_model, list_models, model_class
from einet.nuscenes import NuScenesReader
from einet.online.export import export_onnx, onnx_descriptor, why_not_exportable

from .conftest import AT_TEST_CACHE

FAST = ("einet", "ot")  # the others (slow): export takes 10-40 s each on this machine


def _model(name):
    if model_class(name).training_free():
        return create_model(name)
    if name.startswith("einet"):  # the cpu preset at the test cache's 96 x 64
        return create_model(name, preset="cpu", **AT_TEST_CACHE)
    return create_model(name, preset="tiny")


@pytest.mark.parametrize("name", [pytest.param(n, marks=() if n in FAST else pytest.mark.slow)
                                  for n in list_models()])
def test_onnx_descriptor_matches_torch_on_the_tiny_world(name, tiny_train_inputs, tmp_path):
    import torch

    world, split, cache = tiny_train_inputs
    torch.manual_seed(0)
    model = _model(name).eval()
    reader = NuScenesReader(world, "v1.0-trainval")
    loader = CachedFrames(reader, cache)
    if why_not_exportable(model):
        with pytest.raises(EINetError, match="cannot be exported to ONNX: it reads `points`"):
            export_onnx(model, {}, tmp_path / "m.onnx", name)
        return
    token = reader.frames()[0].sample_token
    batch = loader.batch_for(model, [token])
    path = export_onnx(model, batch, tmp_path / f"{name}.onnx", name)
    ours = onnx_descriptor(path, batch, model.required_inputs)[0]
    with torch.no_grad():
        theirs = model(batch)["descriptor"][0].numpy()
    cosine = float(ours @ theirs / (np.linalg.norm(ours) * np.linalg.norm(theirs)))
    assert cosine >= 0.9999, (name, cosine)
