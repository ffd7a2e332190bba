import numpy as np
import pytest
from scipy.spatial import cKDTree

from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.io import read_ply, write_pfm


@pytest.mark.parametrize("backend", ["compiled", "torch"])
def test_vanilla_matches_release_pcd(parity_dir, tmp_path, backend):
    opts = FusionOptions(conf=(0.0, 0.0, 0.3), min_views=2, backend=backend)
    fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", tmp_path / "s.ply", opts,
               progress=False)
    got, exp = read_ply(tmp_path / "s.ply"), read_ply(parity_dir / "fusion/expected.ply")
    assert abs(len(got) / len(exp) - 1) < 0.005
    d, _ = cKDTree(exp.points).query(got.points)
    assert d.mean() < 1e-3 and np.median(d) < 1e-4   # scene units are mm
    d2, idx = cKDTree(got.points).query(exp.points)
    assert d2.mean() < 1e-3
    assert (np.abs(got.colors[idx].astype(int) - exp.colors.astype(int)) <= 1).mean() > 0.99


@pytest.mark.parametrize("backend", ["compiled", "torch"])
def test_dynamic_matches_release_dypcd(parity_dir, tmp_path, backend):
    """The release's 'dypcd' on the same input (its README gives the settings): same points within
    0.5 % in number (measured +0.12 %), nearest neighbours a hundredth of a millimetre apart."""
    opts = FusionOptions(method="dynamic", conf=(0.0, 0.0, 0.3), backend=backend)
    fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", tmp_path / "d.ply", opts,
               progress=False)
    got, exp = read_ply(tmp_path / "d.ply"), read_ply(parity_dir / "fusion/expected_dypcd.ply")
    assert len(exp) == 33295
    assert abs(len(got) / len(exp) - 1) < 0.005
    d, _ = cKDTree(exp.points).query(got.points)
    assert np.median(d) < 0.05 and np.quantile(d, 0.99) < 2.0  # measured: 0.01 and 1.24 mm
    d2, _ = cKDTree(got.points).query(exp.points)
    assert np.median(d2) < 0.05


def test_dynamic_runs_and_is_looser_than_strict_vanilla(parity_dir, tmp_path):
    strict = fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", None,
                        FusionOptions(conf=(0, 0, 0.3), min_views=3), progress=False)
    dyn = fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", None,
                     FusionOptions(method="dynamic", conf=(0, 0, 0.3)), progress=False)
    assert len(dyn.cloud) > 0.5 * len(strict.cloud)
    d, _ = cKDTree(strict.cloud.points).query(dyn.cloud.points)
    assert np.median(d) < 1.0


def _copy_input(parity_dir, dst):
    import shutil
    shutil.copytree(parity_dir / "fusion/input", dst)
    return dst


def test_negative_depth_rejected_nothing_written(parity_dir, tmp_path):
    scene = _copy_input(parity_dir, tmp_path / "scan1")
    d = np.ones((128, 160), np.float32)
    d[3, 4] = -1
    write_pfm(scene / "depth_est/00000002.pfm", d)
    with pytest.raises(FormatError, match=r"00000002.pfm: negative depth"):
        fuse_scene(parity_dir / "data/scan1/pair.txt", scene, tmp_path / "out.ply", FusionOptions(),
                   progress=False)
    assert not (tmp_path / "out.ply").exists()


def test_missing_view_reported_before_work(parity_dir, tmp_path):
    scene = _copy_input(parity_dir, tmp_path / "scan1")
    (scene / "depth_est/00000003.pfm").unlink()
    with pytest.raises(DMVSNetError, match=r"no depth map for view\(s\) \[3\]"):
        fuse_scene(parity_dir / "data/scan1/pair.txt", scene, tmp_path / "out.ply", FusionOptions(),
                   progress=False)
    assert not (tmp_path / "out.ply").exists()
