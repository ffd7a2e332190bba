import numpy as np
import pytest

from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.evaluation.dtu import (evaluate_dtu, evaluate_dtu_points, find_dtu_clouds, in_obs_mask,
                                    matlab_round, mean_result, nearest_distances, patch_cover,
                                    scan_id_from_name)
from dmvsnet.evaluation.dtu_assets import load_dtu_assets, write_dtu_assets
from dmvsnet.evaluation.mat import write_mat
from dmvsnet.io.ply import read_ply, write_ply

STEP = 0.25  # grid spacing above the 0.2 mm reduction distance: nothing is removed
BB = np.array([[-5.0, -5.0, -5.0], [55.0, 55.0, 30.0]])


def plane_grid(x_max=50.0, y_min=0.0, z=0.0):
    x, y = np.meshgrid(np.arange(0, x_max, STEP), np.arange(y_min, 50.0, STEP), indexing="ij")
    return np.c_[x.ravel(), y.ravel(), np.full(x.size, z)]


def make_root(tmp_path, scan=1, mask_x_max=None, plane=(0, 0, 1, 1), version="5"):
    """STL: the plane z = 0 on [0, 50)^2. Mask: 1 mm voxels over BB, optionally only x < mask_x_max."""
    shape = tuple(int(v) for v in (BB[1] - BB[0]) + 1)
    mask = np.ones(shape, bool)
    if mask_x_max is not None:
        mask[int(mask_x_max - BB[0, 0]):] = False
    write_dtu_assets(tmp_path, scan, plane_grid(), mask, BB, 1.0, np.array(plane, float), mat_version=version)
    return load_dtu_assets(tmp_path, scan)


def test_shifted_copy_gives_the_shift(tmp_path):
    assets = make_root(tmp_path)
    r = evaluate_dtu_points(plane_grid(z=1.5), assets)
    assert r.num_reduced == r.num_points == len(assets.stl)
    assert r.accuracy == pytest.approx(1.5, abs=1e-9)
    assert r.completeness == pytest.approx(1.5, abs=1e-9)
    assert r.overall == pytest.approx(1.5, abs=1e-9)


def test_mask_and_outlier_cap(tmp_path):
    assets = make_root(tmp_path, mask_x_max=40)
    base = plane_grid(z=1.5)
    centres = np.arange(0.5, 50, 1.0)
    g = np.stack(np.meshgrid(centres, centres, indexing="ij"), -1).reshape(-1, 2)
    outside = np.c_[g[g[:, 0] > 45], np.full((g[:, 0] > 45).sum(), 10.0)]   # not in the mask
    mid = np.c_[g[g[:, 0] < 30], np.full((g[:, 0] < 30).sum(), 12.0)]       # in the mask, counted
    far = np.c_[g[g[:, 0] < 30], np.full((g[:, 0] < 30).sum(), 25.0)]       # in the mask, beyond 20 mm
    r = evaluate_dtu_points(np.concatenate([base, outside, mid, far]), assets)
    base_in = (base[:, 0] < 39.5).sum()  # voxel round(x + 5) + 1 <= 45  <=>  x < 39.5
    expected = (base_in * 1.5 + len(mid) * 12.0) / (base_in + len(mid))
    assert r.num_accuracy == base_in + len(mid)
    assert r.accuracy == pytest.approx(expected, rel=1e-12)
    assert r.completeness == pytest.approx(1.5, abs=1e-9)


def test_plane_filters_completeness(tmp_path):
    half = plane_grid(y_min=25.0, z=1.5)  # the cloud only covers y >= 25
    above = make_root(tmp_path / "a", plane=(0, 1, 0, -25.1))
    assert evaluate_dtu_points(half, above).completeness == pytest.approx(1.5, abs=1e-9)
    everything = make_root(tmp_path / "b", plane=(0, 0, 1, 1))
    r = evaluate_dtu_points(half, everything)
    y = everything.stl[:, 1]
    d = np.where(y >= 25, 1.5, np.sqrt(1.5 ** 2 + (25 - y) ** 2))
    assert r.completeness == pytest.approx(d[d < 20].mean(), rel=1e-9)
    assert r.num_completeness == (d < 20).sum()


def test_block_cover_of_the_search():
    bb = np.array([[0.0, 0.0, 0.0], [100.0, 30.0, 59.0]])
    pts = np.array([[110, 10, 10], [119.99, 10, 10], [120, 10, 10], [-1e-9, 10, 10], [10, 59.9, 10],
                    [10, 60, 10], [10, 10, 59.99], [10, 10, 60]], float)
    np.testing.assert_array_equal(patch_cover(pts, bb, 60.0), [1, 1, 0, 0, 1, 0, 1, 0])
    ref = pts + np.array([0, 0, 0.5])
    np.testing.assert_allclose(nearest_distances(pts, ref, bb, 60.0), [.5, .5, 60, 60, .5, 60, .5, 60])
    # Distances beyond the 60 mm block reach are capped.
    assert nearest_distances(pts[:1], pts[:1] + 70, bb, 60.0)[0] == 60.0


def test_compiled_block_cover_equals_the_sorted_search():
    rng = np.random.default_rng(2)
    bb = np.array([[-10.1, 3.3, 0.7], [170.0, 90.0, 241.3]])
    pts = rng.uniform(-80, 320, (5000, 3))
    pts[:600] = bb[0] + 60.0 * rng.integers(-1, 5, (600, 3))  # exactly on block borders
    expected = np.ones(len(pts), bool)
    for axis in range(3):
        lows = bb[0, axis] + np.arange(int(np.floor((bb[1, axis] - bb[0, axis]) / 60.0)) + 1) * 60.0
        k = np.searchsorted(lows, pts[:, axis], side="right") - 1
        expected &= (k >= 0) & (pts[:, axis] < (lows + 60.0)[np.clip(k, 0, None)])
    np.testing.assert_array_equal(patch_cover(pts, bb, 60.0), expected)
    assert expected.any() and (~expected).any()


def test_matlab_rounding_and_mask_voxels():
    x = np.array([0.5, 1.5, 2.5, -0.5, -1.5, 0.49999999999999994, 2.4])
    np.testing.assert_array_equal(matlab_round(x), [1, 2, 3, -1, -2, 0, 2])
    mask = np.zeros((5, 6, 7), bool)
    mask[2, 3, 4] = True  # centre at bb_min + res * (2, 3, 4)
    bb = np.array([[10.0, 20.0, 30.0], [14.0, 25.0, 36.0]])
    pts = np.array([[12.4, 23, 34], [12.6, 23, 34], [11.5, 23, 34], [11.4999, 23, 34], [12, 23.5, 33.5],
                    [-100, 23, 34]])
    np.testing.assert_array_equal(in_obs_mask(pts, mask, bb, 1.0), [1, 0, 1, 0, 0, 0])


def test_compiled_mask_lookup_equals_the_rounding_formula():
    rng = np.random.default_rng(5)
    mask = rng.random((9, 8, 7)) < 0.5
    bb = np.array([[-3.0, 1.0, 2.0], [13.0, 15.0, 14.0]])
    # points on half-voxel borders (where rounding differs between MATLAB and NumPy) and beyond the mask
    halves = bb[0] + 2.0 * (rng.integers(-2, 12, (2000, 3)) + 0.5)
    pts = np.concatenate([rng.uniform(-6, 18, (4000, 3)), halves])
    voxel = matlab_round((pts - bb[0]) / 2.0 + 1).astype(np.int64)
    valid = ((voxel >= 1) & (voxel <= mask.shape)).all(1)
    expected = np.zeros(len(pts), bool)
    v = voxel[valid] - 1
    expected[valid] = mask[v[:, 0], v[:, 1], v[:, 2]]
    np.testing.assert_array_equal(in_obs_mask(pts, mask, bb, 2.0), expected)
    assert expected.any() and (~expected).any() and (~valid).any()


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_files_end_to_end_and_bad_input(tmp_path, version):
    make_root(tmp_path / "gt", scan=3, version=version)
    make_root(tmp_path / "gt", scan=4, version=version)
    write_ply(tmp_path / "plys" / "mvsnet003_l3.ply", plane_grid(z=1.0))
    write_ply(tmp_path / "plys" / "scan4.ply", plane_grid(z=2.0))
    clouds = find_dtu_clouds(tmp_path / "plys")
    assert sorted(clouds) == [3, 4]
    results = evaluate_dtu(clouds, tmp_path / "gt", error_cloud_dir=tmp_path / "err")
    assert [round(r.overall, 6) for r in results] == [1.0, 2.0]
    assert mean_result(results)["overall"] == pytest.approx(1.5)
    colored = read_ply(tmp_path / "err" / "scan3_data2stl.ply")
    assert len(colored) == results[0].num_reduced
    np.testing.assert_array_equal(colored.colors[0], [255, 230, 230])  # 1 mm of 10: near white
    # A cloud far from the scan: error names the cloud.
    far = tmp_path / "plys" / "scan9.ply"
    write_ply(far, plane_grid() + 500)
    make_root(tmp_path / "gt", scan=9, version=version)
    with pytest.raises(FormatError, match="observation mask") as e:
        evaluate_dtu({9: far}, tmp_path / "gt")
    assert str(far) in str(e.value)
    # A mask file without the expected fields: error names the mask file.
    bad = tmp_path / "gt" / "ObsMask" / "ObsMask4_10.mat"
    write_mat(bad, {"ObsMask": np.ones((2, 2, 2), bool)}, version=version)
    with pytest.raises(FormatError, match="ObsMask4_10.mat"):
        evaluate_dtu(clouds, tmp_path / "gt")


def test_cloud_names():
    assert scan_id_from_name("x/mvsnet001_l3.ply") == 1
    assert scan_id_from_name("scan12.ply") == 12
    assert scan_id_from_name("fused.ply") is None


def test_missing_assets_and_clouds(tmp_path):
    write_ply(tmp_path / "scan1.ply", plane_grid())
    with pytest.raises(FormatError, match="stl001_total.ply"):
        evaluate_dtu(find_dtu_clouds(tmp_path), tmp_path / "gt")
    with pytest.raises(DMVSNetError, match="scan\\(s\\) 2"):
        find_dtu_clouds(tmp_path, [1, 2])


def test_cli_dtu(tmp_path, capsys):
    import json

    from dmvsnet.cli.main import main
    make_root(tmp_path / "gt", scan=1)
    write_ply(tmp_path / "plys" / "scan1.ply", plane_grid(z=0.5))
    args = ["evaluate", "dtu", "--ply", str(tmp_path / "plys"), "--gt-root", str(tmp_path / "gt"),
            "--json", str(tmp_path / "r.json"), "--csv", str(tmp_path / "r.csv")]
    assert main(args) == 0
    assert "completeness" in capsys.readouterr().out
    row = json.loads((tmp_path / "r.json").read_text())["rows"][0]
    assert row["scan"] == 1 and row["overall"] == pytest.approx(0.5)
    assert (tmp_path / "r.csv").read_text().startswith("scan,accuracy,completeness,overall")
    assert main(args[:4] + ["--gt-root", str(tmp_path / "nowhere")]) == 2
    # the STL's structures are kept in --cache and give the same numbers when read back; --no-cache
    # writes nothing
    cached = args + ["--cache", str(tmp_path / "cache")]
    assert main(cached) == 0 and len(list((tmp_path / "cache").glob("stl001_total_*.npz"))) == 1
    assert main(cached) == 0
    assert json.loads((tmp_path / "r.json").read_text())["rows"][0] == row
    assert main(args + ["--no-cache", "--cache", str(tmp_path / "none")]) == 0
    assert not (tmp_path / "none").exists()


def test_synthetic_generator_assets(tmp_path):
    """The generator's evaluation assets read back consistently: its own STL points lie in the mask and
    score zero accuracy (completeness below the 0.2 mm reduction spacing); shifted by 1 mm along z they
    score at most 1 mm."""
    from dmvsnet.synthetic import SynthOptions, write_dtu_test_scene
    write_dtu_test_scene(tmp_path, SynthOptions.tiny(), seed=0)
    assets = load_dtu_assets(tmp_path, 1)
    r = evaluate_dtu_points(assets.stl, assets)
    assert r.num_accuracy > 0.9 * r.num_reduced
    assert r.accuracy == 0.0 and 0.0 <= r.completeness < 0.2
    shifted = evaluate_dtu_points(assets.stl + [0, 0, 1.0], assets)
    assert 0.5 < shifted.accuracy <= 1.0 + 1e-6


def test_bounded_search_gives_the_unbounded_protocols_numbers(tmp_path):
    """Searching only the points that count, only within max_dist, changes no number: the protocol
    computed here with full, unbounded searches of every point agrees to the last bit."""
    from scipy.spatial import cKDTree

    from dmvsnet.evaluation.downsample import reduce_points, visiting_order
    from dmvsnet.evaluation.dtu import DTUEvalOptions, above_plane
    assets = make_root(tmp_path, mask_x_max=42, plane=(0, 1, 0, -3.0))
    rng = np.random.default_rng(3)
    cloud = plane_grid(z=0.0)
    cloud = cloud[(cloud[:, 0] < 20) | (cloud[:, 0] > 28)] + rng.normal(0, 0.3, (1, 3)) * [0, 0, 1]  # a hole
    cloud = cloud + rng.normal(0, 0.2, cloud.shape)
    floaters = rng.uniform(BB[0] - 30, BB[1] + 30, (3000, 3))
    points = np.concatenate([cloud, floaters])
    got = evaluate_dtu_points(points, assets)
    o = DTUEvalOptions.dtu()
    data = points[reduce_points(points, o.min_dist, visiting_order(len(points), o.seed))]

    def full(query, ref):
        d = np.minimum(cKDTree(ref).query(query, k=1)[0], o.patch)
        return np.where(patch_cover(query, assets.bb, o.patch), d, o.patch)

    d2s, s2d = full(data, assets.stl), full(assets.stl, data)
    used_d = in_obs_mask(data, assets.obs_mask, assets.bb, assets.res) & (d2s < o.max_dist)
    used_s = above_plane(assets.stl, assets.plane) & (s2d < o.max_dist)
    assert got.accuracy == d2s[used_d].mean() and got.num_accuracy == used_d.sum()
    assert got.completeness == s2d[used_s].mean() and got.num_completeness == used_s.sum()
    assert 0 < used_d.sum() < len(data) and used_s.sum() < len(assets.stl)


def test_options_are_frozen_and_check_themselves():
    import dataclasses

    from dmvsnet.evaluation.depth_eval import DepthEvalOptions
    from dmvsnet.evaluation.dtu import DTUEvalOptions
    from dmvsnet.evaluation.tanks import TanksOptions
    o = DTUEvalOptions.dtu()
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.seed = 3
    assert o.with_(seed=None).seed is None and o.seed == 0
    for bad, fragment in [(dict(max_dist=-1.0), "max_dist must be a positive"),
                          (dict(max_dist=80.0), "cannot exceed patch"), (dict(seed=-2), "seed must be")]:
        with pytest.raises(DMVSNetError, match=fragment):
            o.with_(**bad)
    with pytest.raises(DMVSNetError, match="tau must be positive"):
        TanksOptions(-0.01).check()
    with pytest.raises(DMVSNetError, match="min_confidence is a probability"):
        DepthEvalOptions(min_confidence=2.0).check()
