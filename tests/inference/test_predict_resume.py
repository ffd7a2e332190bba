"""predict resumes only what is complete and current: a manifest per output scene, complete PFMs,
leftover temporary files removed, one writer at a time."""
import fcntl
import shutil

import numpy as np
import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.manifest import LOCK, MANIFEST, pfm_complete
from dmvsnet.inference.model import build_estimator

SMALL = dict(num_views=3, max_h=64, max_w=64)  # 32x64 at inference: quick


@pytest.fixture(scope="module")
def model(parity_dir):
    return build_estimator(parity_dir / "checkpoint.ckpt", PredictOptions(**SMALL), "cpu")


def _run(model, parity_dir, out, **changes):
    estimator, opts = model
    return predict_scene(estimator, parity_dir / "data/scan1", out, opts.with_(**changes), progress=False)


def test_rerun_skips_complete_views_and_redoes_a_truncated_one(model, parity_dir, tmp_path):
    first = _run(model, parity_dir, tmp_path)
    assert (first.predicted, first.skipped) == (4, 0) and (tmp_path / "scan1" / MANIFEST).is_file()
    depth = tmp_path / "scan1/depth_est/00000002.pfm"
    depth.write_bytes(depth.read_bytes()[:1000])  # a file cut short
    assert not pfm_complete(depth)
    (tmp_path / "scan1/confidence/.00000001.abcd1234.tmp.pfm").write_bytes(b"partial")
    mine = [tmp_path / "scan1/confidence/.notes.tmp.txt", tmp_path / "scan1/.my.plan.tmp"]
    for p in mine:  # a user's hidden files are not an interrupted run's
        p.write_text("keep")
    again = _run(model, parity_dir, tmp_path)
    assert (again.predicted, again.skipped) == (1, 3) and pfm_complete(depth)
    assert not list((tmp_path / "scan1").rglob(".*.????????.tmp.*"))
    assert all(p.read_text() == "keep" for p in mine)


def test_other_settings_are_refused_not_mixed_and_overwrite_redoes_all(model, parity_dir, tmp_path):
    _run(model, parity_dir, tmp_path)
    with pytest.raises(DMVSNetError, match=r"other settings \(size: \[32, 64\] there, \[64, 64\] now"):
        _run(model, parity_dir, tmp_path, max_h=64, max_w=80)
    with pytest.raises(DMVSNetError, match="weights_sha256"):
        _run(model, parity_dir, tmp_path, weights="0" * 64)
    redone = _run(model, parity_dir, tmp_path, max_h=64, max_w=80, overwrite=True)
    assert (redone.predicted, redone.size) == (4, (64, 64))


def test_a_second_writer_is_refused(model, parity_dir, tmp_path):
    (tmp_path / "scan1").mkdir(parents=True)
    with open(tmp_path / "scan1" / LOCK, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(DMVSNetError, match="another dmvsnet process is writing"):
            _run(model, parity_dir, tmp_path)
    assert not (tmp_path / "scan1/depth_est").exists()


def test_outputs_without_a_manifest_are_redone(model, parity_dir, tmp_path):
    _run(model, parity_dir, tmp_path)
    (tmp_path / "scan1" / MANIFEST).unlink()
    assert _run(model, parity_dir, tmp_path).predicted == 4
    shutil.rmtree(tmp_path / "scan1")


def test_depths_at_or_behind_the_camera_become_no_depth():
    from dmvsnet.inference.runner import drop_depths_behind_camera

    depth = np.array([[5.0, -3.0], [0.0, 2.0]], np.float32)
    conf = np.array([[0.9, 0.8], [0.7, 0.6]], np.float32)
    d, c, count = drop_depths_behind_camera(depth, conf)
    assert count == 2
    np.testing.assert_array_equal(d, np.float32([[5.0, 0.0], [0.0, 2.0]]))
    np.testing.assert_array_equal(c, np.float32([[0.9, 0.0], [0.0, 0.6]]))
    assert d.dtype == np.float32 and c.dtype == np.float32
