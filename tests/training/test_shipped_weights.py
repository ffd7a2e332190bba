"""The weights in the package: small, documented, and far better than an untrained network on a
synthetic scene no training set contained."""
import numpy as np
import pytest
import torch

from dmvsnet.data.blendedmvs import BlendedMVSDataset
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.synthetic.photo.dataset import write_photo_dataset
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.synthetic import SynthOptions, write_dtu_test_scene
from dmvsnet.errors import FormatError
from dmvsnet.inference import PredictOptions
from dmvsnet.inference.model import build_model
from dmvsnet.io import read_pfm
from dmvsnet.model import DMVSNet, ModelOptions, load_network
from dmvsnet.model.checkpoint import read_checkpoint
from dmvsnet.weights import SHIPPED_WEIGHTS, checkpoint_or_shipped


def test_shipped_weights_are_small_and_say_how_they_were_made():
    path = SHIPPED_WEIGHTS
    assert checkpoint_or_shipped(None) == path and path.is_file() and path.stat().st_size < 10e6
    ckpt = read_checkpoint(path)
    assert ckpt["variant"] == "full" and "dmvsnet train" in ckpt["training"]["command"]
    assert "synthetic" in ckpt["training"]["data"]
    model, _ = load_network()  # no path: the shipped weights
    assert model.variant == "full" and model.options == ModelOptions.synthetic()


def test_missing_shipped_weights_are_named_by_every_loader(tmp_path, monkeypatch):
    import dmvsnet.weights

    monkeypatch.setattr(dmvsnet.weights, "SHIPPED_WEIGHTS", tmp_path / "gone.pt")
    for load in (lambda: load_network(), lambda: build_model(None, PredictOptions(), "cpu")):
        with pytest.raises(FormatError, match="gone.pt: the weights shipped with dmvsnet are missing"):
            load()


def _mean_error(model, scene, views):
    errors = []
    for pair in scene.pairs[:views]:
        s = scene.load(pair)
        t = [torch.from_numpy(np.asarray(a))[None].float() for a in (s.images, s.intrinsics, s.extrinsics,
                                                                     s.planes)]
        with torch.no_grad():
            depth = model(*t).depth[0].numpy()
        gt = read_pfm(scene.dir / "depth_gt" / f"{pair.ref:08d}.pfm")
        errors.append(np.abs(depth - gt)[gt > 0])
    return float(np.concatenate(errors).mean())


def test_shipped_weights_beat_an_untrained_network_on_a_new_scene(tmp_path):
    """On an object scene of the old generator (not what the weights were last trained on, so a loose
    bar: measured 0.54x)."""
    scan = write_dtu_test_scene(tmp_path, SynthOptions.tiny(eval_assets=False), seed=424242)
    scene = MVSFolderScene(scan, num_views=5, max_h=128, max_w=160)
    trained, _ = load_network()
    torch.manual_seed(0)
    untrained = DMVSNet(ModelOptions.synthetic())
    a = _mean_error(trained.eval(), scene, 3)
    b = _mean_error(untrained.eval(), scene, 3)
    assert a < 0.7 * b, (a, b)


def test_shipped_weights_beat_an_untrained_network_on_new_photographic_scenes(tmp_path):
    """On photographic scenes of a seed no training set used, rescaled as training and SfM scale."""
    out = write_photo_dataset(tmp_path / "photo", PhotoOptions.train(), 3, seed=31337, progress=False)
    data = BlendedMVSDataset(out, "all", 5, 192, 1.06, min_views=2, median_depth=600.0, inverse_depth=True)
    trained, _ = load_network()
    torch.manual_seed(0)
    untrained = DMVSNet(ModelOptions.synthetic())
    errors = []
    for model in (trained.eval(), untrained.eval()):
        total = []
        for i in range(0, len(data), 2):
            s = data[i]
            t = [torch.from_numpy(s[k])[None] for k in ("images", "intrinsics", "extrinsics", "planes")]
            with torch.no_grad():
                depth = model(*t).depth[0].numpy()
            valid = s["mask"][2] > 0
            total.append(np.abs(depth - s["depth"][2])[valid])
        errors.append(float(np.concatenate(total).mean()))
    assert errors[0] < 0.75 * errors[1], errors
