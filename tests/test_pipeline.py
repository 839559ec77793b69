"""The input pipeline: the input contract (spec mismatch refused), batches read by workers equal to the
synchronous ones, the decode path's difference bounded, and each epoch's steps shared out over ranks."""

import numpy as np
import pytest
import torch
from PIL import Image

from einet.benchmark import training_tuples
from einet.data import CachedFrames, TupleDataset, default_workers
from einet.data.images import normalise_images
from einet.data.pipeline import EpochSteps, tuple_loader
from einet.errors import EINetError
from einet.models import create_model
from einet.nuscenes import NuScenesReader, read_image
from einet.spec import BATCH_KEYS, FrameRequest, ImageSize, InputSpec

from .conftest import SMALLER_EINET


@pytest.fixture(scope="module")
def source_and_tuples(tiny_train_inputs):
    world, split, cache = tiny_train_inputs
    return CachedFrames(NuScenesReader(world), cache), training_tuples(split)


def test_a_model_of_another_input_spec_is_refused_naming_both_and_the_fix(source_and_tuples):
    source, _ = source_and_tuples
    assert source.config.input_spec == InputSpec(image=ImageSize(96, 64))  # what the manifest records
    source.check_model(create_model("einet", preset="tiny", **SMALLER_EINET), "einet")  # made for it: accepted
    source.check_model(create_model("ot", preset="tiny"), "ot")  # no camera geometry: any cache will do
    with pytest.raises(EINetError) as err:
        source.check_model(create_model("einet", preset="cpu"), "einet/cpu")
    message = str(err.value)
    assert "holds inputs for [images 96x64, LiDAR range 32x1056" in message
    assert "einet/cpu reads [images 64x32, LiDAR range 32x1056" in message and "pseudo range 32x1056" in message
    assert "einet preprocess --image-size 64x32" in message


def test_the_batch_key_table_names_every_key_models_read():
    from einet.models import list_models, model_class

    read = {k for name in list_models() for k in (*model_class(name).required_inputs,
                                                  *model_class(name).training_inputs)}
    assert read <= set(BATCH_KEYS) and {v.source for v in BATCH_KEYS.values()} == {"cache", "lidar", "cameras",
                                                                                    "tables"}
    with pytest.raises(EINetError, match="unknown batch key"):
        FrameRequest(("images", "radar"))
    with pytest.raises(EINetError, match="--image-size must look like 640x352"):
        ImageSize.parse("640")


@pytest.mark.parametrize("workers", [0, 2])
def test_pipeline_batches_equal_the_synchronous_ones(workers, source_and_tuples):
    source, tuples = source_and_tuples
    model = create_model("einet", preset="tiny", **SMALLER_EINET)
    request = FrameRequest((*model.required_inputs, *model.training_inputs, "pose", "points"), ImageSize(96, 64))
    sampler = EpochSteps(len(tuples), 6, seed=3)
    sampler.set_epoch(2)
    batches = list(tuple_loader(TupleDataset(source, tuples, request), sampler, workers, torch.device("cpu")))
    assert len(batches) == 6
    for index, batch in zip(sampler, batches):
        expected = source.batch(tuples[index], request)
        assert batch.keys() == expected.keys()
        for key, value in batch.items():
            if key == "calib":
                assert all(torch.equal(value[k], expected[key][k]) for k in value)
            elif key == "points":
                assert all(torch.equal(a, b) for a, b in zip(value, expected[key]))
            else:
                assert torch.equal(value, expected[key]), key


def test_scaled_decode_stays_close_to_the_full_size_decode(source_and_tuples):
    """At 64 x 32 the tiny world's 192 x 108 views decode at half scale first; the images differ from a
    full-size decode + resize only by the DCT scaling's rounding."""
    source, tuples = source_and_tuples
    size = ImageSize(64, 32)
    tokens = tuples[0]
    fast = source.batch(tokens, FrameRequest(("images",), size))["images"]
    full = torch.stack([normalise_images(np.stack([np.asarray(Image.fromarray(read_image(source.reader.path(c)))
                                                              .resize((64, 32), Image.BILINEAR))
                                                   for c in source.frames[t].cameras])) for t in tokens])
    assert fast.shape == full.shape == (7, 6, 3, 32, 64)
    diff = ((fast - full) * torch.tensor([0.229, 0.224, 0.225]).view(3, 1, 1) * 255).abs()  # 0..255 units
    print(f"mean {diff.mean():.2f}, max {diff.max():.1f} (0..255)")
    assert diff.mean() < 2 and diff.max() < 64 and not torch.equal(fast, full)  # measured: 0.75 and 17


def test_epoch_steps_follow_seed_and_epoch_and_share_out_over_ranks():
    one = EpochSteps(10, 25, seed=1)
    one.set_epoch(3)
    order = np.random.default_rng([1, 3]).permutation(10)
    assert list(one) == [int(order[s % 10]) for s in range(25)]
    ranks = [EpochSteps(10, 25, seed=1, rank=r, world=3) for r in range(3)]
    for r in ranks:
        r.set_epoch(3)
    shares = [list(r.step_numbers()) for r in ranks]
    assert [len(s) for s in shares] == [8, 8, 8]  # the remainder (one step) dropped on every rank
    assert sorted(sum(shares, [])) == list(range(24))
    assert [list(r) for r in ranks] == [[int(order[s % 10]) for s in share] for share in shares]
    one.set_epoch(4)
    assert list(one) != [int(order[s % 10]) for s in range(25)]


def test_default_workers_from_the_cores_or_einet_workers(monkeypatch):
    from einet.machine import usable_cores

    monkeypatch.delenv("EINET_WORKERS")
    assert default_workers() == max(1, min(8, usable_cores() - 1))
    monkeypatch.setenv("EINET_WORKERS", "3")
    assert default_workers() == 3
    monkeypatch.setenv("EINET_WORKERS", "-2")
    with pytest.raises(EINetError, match="EINET_WORKERS='-2': expected a number"):
        default_workers()


def test_live_sensor_files_give_the_cached_frames_inputs_bit_for_bit(source_and_tuples):
    """What a map is built from (LiveFrames) is what the model was trained on (CachedFrames), images too."""
    from einet.online.live import LiveFrames

    source, tuples = source_and_tuples
    model = create_model("einet", preset="tiny", **SMALLER_EINET)
    live, cached = LiveFrames(source.reader).batch_for(model, tuples[0]), source.batch_for(model, tuples[0])
    assert live.keys() == cached.keys() == {"images", "lidar_range", "calib"}
    assert torch.equal(live["images"], cached["images"]) and torch.equal(live["lidar_range"], cached["lidar_range"])
    assert all(torch.equal(live["calib"][k], cached["calib"][k]) for k in cached["calib"])


def test_inputs_at_the_cache_size_read_the_cached_views(source_and_tuples, micro_world, micro_split, tmp_path):
    """EINet's images come from the cache's working-size JPEGs, within a JPEG's rounding of a full-size decode
    + resize; a cache made with --no-images holds none, and the same request decodes the original JPEGs."""
    from einet.preprocess.cache import CacheConfig, load_record, views_from_record
    from einet.preprocess.run import preprocess

    source, tuples = source_and_tuples
    token = tuples[0][0]
    images = source.batch([token], FrameRequest(("images", "calib"), ImageSize(96, 64)))["images"][0]
    assert torch.equal(images, normalise_images(views_from_record(load_record(source.cache, token))))
    full = normalise_images(np.stack([np.asarray(Image.fromarray(read_image(source.reader.path(c)))
                                                 .resize((96, 64), Image.BILINEAR))
                                      for c in source.frames[token].cameras]))
    diff = ((images - full) * torch.tensor([0.229, 0.224, 0.225]).view(3, 1, 1) * 255).abs()
    print(f"cached views - full decode: mean {diff.mean():.2f}, max {diff.max():.1f} (0..255)")
    assert 0 < diff.mean() < 5  # noisy (night) views round more in a JPEG than clean ones
    bare = tmp_path / "bare"
    preprocess(micro_world, "v1.0-trainval", micro_split, bare, CacheConfig(ImageSize(64, 32), images=False),
               progress=False)
    other = CachedFrames(NuScenesReader(micro_world), bare)
    first = next(iter(other.frames))
    assert "jpeg" not in load_record(bare, first)
    batch = other.batch([first], FrameRequest(("images", "calib"), ImageSize(64, 32)))
    assert batch["images"].shape == (1, 6, 3, 32, 64)


def test_weighted_epoch_steps_draw_tuples_in_proportion_to_their_weights():
    weights = np.array([4.0] + [1.0] * 9)  # tuple 0 four times as likely as each other one
    sampler = EpochSteps(10, 13_000, seed=2, weights=weights)
    sampler.set_epoch(1)
    counts = np.bincount(list(sampler), minlength=10)
    assert abs(counts[0] / counts[1:].mean() - 4) < 0.4  # binomial noise at 13,000 draws is about 0.15
    again = EpochSteps(10, 13_000, seed=2, weights=weights)
    again.set_epoch(1)
    assert list(again) == list(sampler)  # seeded by (seed, epoch), as the unweighted order


def test_condition_weights_weigh_each_tuple_by_its_querys_condition(micro_split):
    from einet.benchmark.files import load_set
    from einet.train.trainer import complete_tuples, tuple_weights

    tuples = complete_tuples(micro_split, ())
    assert tuple_weights(micro_split, tuples, {}) is None
    s = load_set(micro_split, "boston-seaport", "train")
    condition = dict(zip(s.tokens, s.conditions))
    weights = tuple_weights(micro_split, tuples, {"night": 4.0, "rain": 2.0})
    expected = [{"night": 4.0, "rain": 2.0}.get(condition[t[0]], 1.0) for t in tuples]
    assert weights.tolist() == expected


def test_bad_condition_weights_are_refused_naming_the_field():
    from einet.errors import EINetError
    from einet.train.config import TrainConfig

    for bad in ({"dusk": 2.0}, {"night": 0.0}):
        with pytest.raises(EINetError, match="condition_weights"):
            TrainConfig(condition_weights=bad)
