"""predict with --adapt: a copy of the network adapted to the scene predicts it, the outputs say so in
their manifest, and a rerun (or a resumed run) gives the same depth maps."""
import numpy as np
import pytest

import dmvsnet.inference.adapted as adapted_module
from dmvsnet.adaptation import AdaptOptions
from dmvsnet.errors import DMVSNetError
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.manifest import read_manifest
from dmvsnet.inference.estimator import DepthEstimator
from dmvsnet.inference.model import build_estimator
from dmvsnet.io import read_pfm

SMALL = dict(num_views=3, max_h=64, max_w=64)
ADAPT = AdaptOptions(steps=3, lr=1e-4)


@pytest.fixture(scope="module")
def plain(parity_dir):
    return build_estimator(parity_dir / "checkpoint.ckpt", PredictOptions(adapt=ADAPT, **SMALL), "cpu")


def _run(model, parity_dir, out, **changes):
    estimator, opts = model
    return predict_scene(estimator, parity_dir / "data/scan1", out, opts.with_(**changes), progress=False)


def _depths(out):
    return [read_pfm(out / f"scan1/depth_est/{v:08d}.pfm") for v in range(4)]


def test_build_model_leaves_the_network_plain_for_adaptation(plain):
    estimator, opts = plain
    assert estimator.adaptable and opts.adapt == ADAPT
    assert not getattr(estimator.network, "fast_inference", False)


def test_adapted_outputs_differ_from_the_plain_ones_and_the_manifest_records_the_setting(
        plain, parity_dir, tmp_path):
    net, opts = plain
    _run(plain, parity_dir, tmp_path / "adapted")
    _run(plain, parity_dir, tmp_path / "plain", adapt=AdaptOptions.off())
    adapted, unadapted = _depths(tmp_path / "adapted"), _depths(tmp_path / "plain")
    # (3 small steps move the depth by about 1e-4 of itself; the fast path alone by under 1e-6)
    changed = np.mean([np.mean(np.abs(a - b) > 1e-5 * np.abs(b)) for a, b in zip(adapted, unadapted)])
    assert changed > 0.5
    settings = read_manifest(tmp_path / "adapted/scan1")
    assert settings["adapt"] == {"steps": 3, "lr": 1e-4, "ssim_weight": 0.85,
                                 "stage_weights": [0.5, 1.0, 2.0], "smooth_weight": 0.0, "seed": 0}
    assert "adapt" not in read_manifest(tmp_path / "plain/scan1")
    with pytest.raises(DMVSNetError, match="other settings"):
        _run(plain, parity_dir, tmp_path / "plain")  # never adapted views beside plain ones
    with pytest.raises(DMVSNetError, match="other settings"):
        _run(plain, parity_dir, tmp_path / "adapted", adapt=ADAPT.with_(steps=4))
    # and the other way: a plain run is refused over adapted maps (it was taken as current: "0 views")
    with pytest.raises(DMVSNetError, match="adapt: .* there, not set now"):
        _run(plain, parity_dir, tmp_path / "adapted", adapt=AdaptOptions.off())


def test_a_rerun_skips_without_adapting_and_a_resumed_run_gives_the_same_maps(
        plain, parity_dir, tmp_path, monkeypatch):
    first = _run(plain, parity_dir, tmp_path)
    before = _depths(tmp_path)
    calls = []
    original = adapted_module.adapted_model
    monkeypatch.setattr(adapted_module, "adapted_model", lambda *a, **k: calls.append(1) or original(*a, **k))
    again = _run(plain, parity_dir, tmp_path)
    assert (first.predicted, again.predicted, again.skipped, len(calls)) == (4, 0, 4, 0)
    (tmp_path / "scan1/depth_est/00000002.pfm").unlink()
    resumed = _run(plain, parity_dir, tmp_path)
    assert (resumed.predicted, len(calls)) == (1, 1)
    np.testing.assert_array_equal(_depths(tmp_path)[2], before[2])  # the same adapted network


def test_an_exported_model_cannot_be_adapted(plain, parity_dir, tmp_path):
    class Exported(DepthEstimator):  # what an ONNX Runtime session declares
        def estimate(self, sample):
            raise AssertionError("nothing is predicted when adaptation is refused")

    _, opts = plain
    with pytest.raises(DMVSNetError, match="Exported cannot be adapted"):
        predict_scene(Exported(), parity_dir / "data/scan1", tmp_path, opts, progress=False)
    assert not list((tmp_path / "scan1").glob("depth_est/*.pfm"))


def test_adapting_at_a_smaller_size_steps_on_smaller_views_and_is_recorded(plain, parity_dir, tmp_path,
                                                                           monkeypatch):
    seen = []
    real = adapted_module.adapt_to_views

    def spy(model, samples, options, device, progress=True):
        seen.extend(s.images.shape[-2:] for s in samples)
        return real(model, samples, options, device, progress)

    monkeypatch.setattr(adapted_module, "adapt_to_views", spy)
    small = ADAPT.with_(max_h=64, max_w=40)  # 160x128 -> 40x32 -> 32x32 (multiples of 32)
    _run(plain, parity_dir, tmp_path / "small", adapt=small)
    assert seen and all(tuple(s) == (32, 32) for s in seen)
    # predicted at the inference size: 160x128 into 64x64 -> 64x51 -> 64x32
    assert read_pfm(tmp_path / "small/scan1/depth_est/00000000.pfm").shape == (32, 64)
    assert read_manifest(tmp_path / "small/scan1")["adapt"]["size"] == [64, 40]
