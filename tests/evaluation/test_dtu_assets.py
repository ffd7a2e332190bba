"""A scan's assets read with a cache equal those read from the files; the cached mask and plane follow
the MAT-files they came from."""
import os

import numpy as np

from dmvsnet.evaluation.dtu_assets import load_dtu_assets, write_dtu_assets


def write_scan(root, plane=(0, 0, 1.0, -1.0)):
    rng = np.random.default_rng(0)
    stl = rng.uniform(0, 10, (200, 3))
    mask = rng.random((6, 6, 6)) > 0.3
    return write_dtu_assets(root, 3, stl, mask, np.array([[0, 0, 0], [10, 10, 10.0]]), 2.0, np.array(plane))


def test_cached_assets_equal_the_files_and_follow_them(tmp_path):
    files = write_scan(tmp_path / "gt")
    plain = load_dtu_assets(tmp_path / "gt", 3)
    for _ in range(2):  # the first fills the cache, the second reads it
        cached = load_dtu_assets(tmp_path / "gt", 3, cache_dir=tmp_path / "cache")
        for name in ("stl", "obs_mask", "bb", "plane"):
            np.testing.assert_array_equal(getattr(cached, name), getattr(plain, name))
        assert cached.res == plain.res and cached.obs_mask.dtype == bool
    assert len(list((tmp_path / "cache").glob("ObsMask3_10_*.npz"))) == 1
    write_scan(tmp_path / "gt", plane=(0, 0, 1.0, -5.0))  # a new plane file: a new entry, the new plane
    stat = files["plane"].stat()
    os.utime(files["plane"], ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    again = load_dtu_assets(tmp_path / "gt", 3, cache_dir=tmp_path / "cache")
    assert again.plane[3] == -5.0
    assert len(list((tmp_path / "cache").glob("ObsMask3_10_*.npz"))) == 2
