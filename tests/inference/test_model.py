"""Building the inference network: the size its weights declare they are meant for caps the default."""
import logging

import pytest
import torch
from support.tiny_model import TINY

from dmvsnet.cli.main import build_parser
from dmvsnet.cli.predict import options_from_args
from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.inference import PredictOptions
from dmvsnet.inference.model import build_model
from dmvsnet.model import DMVSNet
from dmvsnet.model.checkpoint import read_checkpoint
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.state import Progress, save_training_state
from dmvsnet.weights import export_weights


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    """A tiny network's exported weights declaring 64x96 as their largest inference size."""
    root = tmp_path_factory.mktemp("w")
    torch.manual_seed(0)
    model = DMVSNet(TINY)
    opt = torch.optim.Adam(model.parameters())
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: 1.0)
    save_training_state(root / "last.ckpt", model, opt, sched, TrainConfig.synthetic(model=TINY),
                        Progress(1, 0, 1), 1)
    export_weights(root / "last.ckpt", root / "w.pt", inference_size=(64, 96))
    return root


def test_declared_size_caps_the_default_and_is_kept_on_reexport(weights, tmp_path, caplog):
    assert read_checkpoint(weights / "w.pt")["inference_size"] == [64, 96]
    with caplog.at_level(logging.INFO):
        _, opts = build_model(weights / "w.pt", PredictOptions(model=TINY, per_scene_size=True), "cpu")
    assert (opts.max_h, opts.max_w, opts.per_scene_size) == (64, 96, False)
    assert "meant for images up to 96x64" in caplog.text
    export_weights(weights / "w.pt", tmp_path / "again.pt")  # re-exported: the declaration stays
    assert read_checkpoint(tmp_path / "again.pt")["inference_size"] == [64, 96]
    # nothing declared (a training checkpoint): the preset's size
    _, opts = build_model(weights / "last.ckpt", PredictOptions(model=TINY), "cpu")
    assert (opts.max_h, opts.max_w) == (864, 1152)


def test_a_size_the_user_sets_or_a_smaller_one_is_kept(weights):
    _, opts = build_model(weights / "w.pt", PredictOptions(model=TINY, size_from_weights=False), "cpu")
    assert (opts.max_h, opts.max_w) == (864, 1152)
    _, opts = build_model(weights / "w.pt", PredictOptions(model=TINY, max_h=32, max_w=64), "cpu")
    assert (opts.max_h, opts.max_w) == (32, 64)
    _, opts = build_model(weights / "w.pt", PredictOptions(model=TINY, max_h=32, max_w=640), "cpu")
    assert (opts.max_h, opts.max_w) == (32, 96)  # each side capped on its own
    def from_cli(*flags):
        return options_from_args(build_parser().parse_args(["predict", "--data", "d", "--out", "o", *flags]))
    assert from_cli("--max-h", "512").size_from_weights is False and from_cli().size_from_weights is True


def test_a_malformed_declaration_names_the_file(weights, tmp_path):
    state = read_checkpoint(weights / "w.pt")
    state["inference_size"] = "large"
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(FormatError, match="bad.pt.*inference_size"):
        build_model(tmp_path / "bad.pt", PredictOptions(model=TINY), "cpu")
    state["inference_size"] = [16, 96]  # read back as the export refuses to write it
    torch.save(state, tmp_path / "small.pt")
    with pytest.raises(FormatError, match="small.pt: inference_size must be .* at least 32"):
        build_model(tmp_path / "small.pt", PredictOptions(model=TINY), "cpu")
    with pytest.raises(FormatError, match="small.pt: inference_size"):
        export_weights(tmp_path / "small.pt", tmp_path / "x.pt")  # (a re-export keeps the declaration)
    with pytest.raises(DMVSNetError, match="inference_size must be"):
        export_weights(weights / "last.ckpt", tmp_path / "x.pt", inference_size=(16, 96))
    assert not (tmp_path / "x.pt").exists()


def test_the_photo_preset_predicts_larger_maps_than_the_weights_declare(weights):
    # photos: 1024x768 measured better than the weights' size with SfM's cameras (docs/photos.md)
    _, opts = build_model(weights / "w.pt", PredictOptions.photos(model=TINY), "cpu")
    assert (opts.max_h, opts.max_w) == (768, 1024)
    _, opts = build_model(weights / "w.pt", PredictOptions.photos(model=TINY, max_h=480), "cpu")
    assert (opts.max_h, opts.max_w) == (480, 1024)  # a side the user sets; the other stays the preset's
