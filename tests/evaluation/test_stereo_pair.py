"""The real stereo pair as a 2-view scene: its cameras reproduce the true disparity, SGBM and the
metrics behave on it."""
import numpy as np

from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.evaluation.stereo_pair import (MOTORCYCLE, motorcycle, pair_metrics, scaled, sgbm_depth,
                                            write_pair_scene)
from dmvsnet.io import read_cam


def test_cams_reproject_the_true_disparity(tmp_path):
    left, right, truth = motorcycle()
    assert left.shape == right.shape == (500, 741, 3) and truth.shape == (500, 741)
    assert 0.85 < (truth > 0).mean() < 0.99 and 1500 < truth[truth > 0].min() < truth.max() < 7000
    folder = write_pair_scene(tmp_path / "pair", left, right, MOTORCYCLE, (1500.0, 7000.0))
    c0, c1 = read_cam(folder / "cams/00000000_cam.txt"), read_cam(folder / "cams/00000001_cam.txt")
    import skimage.data
    disparity = skimage.data.stereo_motorcycle()[2]
    ys, xs = np.nonzero(truth > 0)
    pick = np.random.default_rng(0).choice(len(xs), 500, replace=False)
    x, y, z = xs[pick], ys[pick], truth[ys[pick], xs[pick]].astype(np.float64)
    cam = np.linalg.inv(c0.intrinsic.astype(np.float64)) @ np.stack([x * z, y * z, z])
    world = np.linalg.inv(c0.extrinsic.astype(np.float64)) @ np.vstack([cam, np.ones(len(x))])
    p = c1.intrinsic.astype(np.float64) @ (c1.extrinsic.astype(np.float64) @ world)[:3]
    x1 = p[0] / p[2]
    np.testing.assert_allclose(x - x1, disparity[y, x], atol=1e-2)  # the right view sees it shifted by d
    np.testing.assert_allclose(p[1] / p[2], y, atol=1e-6)
    scene = MVSFolderScene(folder, num_views=2, max_h=512, max_w=768)
    assert scene.size == (480, 736) and [p.srcs for p in scene.pairs] == [[1], [0]]


def test_sgbm_is_a_fair_baseline_and_metrics_count_holes_as_misses():
    left, right, truth = motorcycle()
    grey = [np.ascontiguousarray(im.mean(axis=2).astype(np.uint8)) for im in (left, right)]
    sgbm = sgbm_depth(grey[0], grey[1], scaled(MOTORCYCLE, 1.0, 1.0))
    m = pair_metrics(sgbm, truth)
    assert m["within"] > 0.6 and m["median_rel"] < 0.02 and 0.6 < m["coverage"] < 1.0
    assert m["within"] <= m["coverage"]  # a hole is a miss
    perfect = pair_metrics(truth.copy(), truth)
    assert perfect["within"] == 1.0 and perfect["median_rel"] == 0.0
    checker = truth * np.where((np.indices(truth.shape).sum(axis=0) % 2) == 0, 1.01, 0.99)
    assert pair_metrics(checker, truth)["saddle_ratio"] > 0.8  # errors alternating in sign: saddle cells
