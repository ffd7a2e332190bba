"""predict resumes only what is complete and current: a manifest per output scene, complete PFMs,
leftover temporary files removed, one writer at a time."""
import fcntl
import shutil

import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.manifest import LOCK, MANIFEST, pfm_complete
from dmvsnet.inference.model import build_model

SMALL = dict(num_views=3, max_h=64, max_w=64)  # 32x64 at inference: quick


@pytest.fixture(scope="module")
def model(parity_dir):
    return build_model(parity_dir / "checkpoint.ckpt", PredictOptions(**SMALL), "cpu")


def _run(model, parity_dir, out, **changes):
    net, opts = model
    return predict_scene(net, parity_dir / "data/scan1", out, opts.with_(**changes), progress=False)


def test_rerun_skips_complete_views_and_redoes_a_truncated_one(model, parity_dir, tmp_path):
    first = _run(model, parity_dir, tmp_path)
    assert (first.predicted, first.skipped) == (4, 0) and (tmp_path / "scan1" / MANIFEST).is_file()
    depth = tmp_path / "scan1/depth_est/00000002.pfm"
    depth.write_bytes(depth.read_bytes()[:1000])  # a file cut short
    assert not pfm_complete(depth)
    (tmp_path / "scan1/confidence/.00000001.abcd.tmp.pfm").write_bytes(b"partial")
    again = _run(model, parity_dir, tmp_path)
    assert (again.predicted, again.skipped) == (1, 3) and pfm_complete(depth)
    assert not list((tmp_path / "scan1").rglob(".*.tmp*"))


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
