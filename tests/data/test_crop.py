"""Random training crops: windows inside the image on the coarse grid, cameras that still project the
scene onto the same pixels, source windows that follow the reference window's content, and BlendedMVS
samples cut consistently."""
import numpy as np
import pytest

from dmvsnet.data.blendedmvs import BlendedMVSDataset
from dmvsnet.data.crop import crop_views, crop_window, follow_windows
from dmvsnet.errors import DMVSNetError
from dmvsnet.training.config import TrainConfig


def test_windows_stay_inside_on_multiples_of_four_and_reach_both_ends():
    rng = np.random.default_rng(0)
    corners = {crop_window((64, 96), (32, 64), rng) for _ in range(200)}
    assert all(y % 4 == 0 and x % 4 == 0 and 0 <= y <= 32 and 0 <= x <= 32 for y, x in corners)
    assert {(0, 0), (32, 32)} <= corners
    assert crop_window((64, 96), (64, 96), rng) == (0, 0)
    with pytest.raises(ValueError, match="does not fit"):
        crop_window((64, 96), (96, 64), rng)


def test_cropped_cameras_project_points_to_the_cropped_pixels():
    k = np.array([[80.0, 0, 47.5], [0, 82.0, 31.5], [0, 0, 1]])
    image = np.random.default_rng(1).random((64, 96, 3)).astype(np.float32)
    depth = np.arange(64 * 96, dtype=np.float32).reshape(64, 96)
    images, ks, d = crop_views([image, image * 0.5], [k, k], depth, (8, 20), (32, 64))
    assert images[0].shape == (32, 64, 3) and d.shape == (32, 64)
    assert np.array_equal(images[1], image[8:40, 20:84] * 0.5) and np.array_equal(d, depth[8:40, 20:84])
    point = np.array([0.3, -0.2, 2.0])
    full, cut = k @ point, ks[0] @ point
    assert np.allclose(full[:2] / full[2] - (20, 8), cut[:2] / cut[2])
    assert k[0, 2] == 47.5  # the caller's matrices are not modified


def test_source_windows_are_centred_on_the_reference_windows_content():
    k = np.array([[100.0, 0, 63.5], [0, 100.0, 47.5], [0, 0, 1]])
    ref = np.eye(4)
    right = np.eye(4)
    right[0, 3] = -0.4  # a camera 0.4 to the right: a point at depth 2 moves 20 px left
    behind = np.diag([-1.0, 1.0, -1.0, 1.0])  # looks the other way
    windows = follow_windows((40, 48), (32, 64), 2.0, [k, k, k, k], [ref, right, ref, behind],
                             (96, 128))
    assert windows[0] == (40, 48) and windows[2] == (40, 48) and windows[3] == (40, 48)
    assert windows[1] == (40, 28)  # 48 - 20, on the grid of 4
    # near the border the window stays inside the image, on the grid
    edge = follow_windows((0, 0), (32, 64), 2.0, [k, k], [ref, right], (96, 128))
    assert edge[1] == (0, 0)
    far = follow_windows((64, 64), (32, 64), 0.5, [k, k], [ref, right], (96, 128))
    assert far[1] == (64, 0)  # 80 px of disparity at depth 0.5: clamped to the left edge
    assert all(y % 4 == 0 and x % 4 == 0 for y, x in windows + edge + far)
    with pytest.raises(ValueError, match="windows for"):
        crop_views([np.zeros((96, 128, 3))] * 2, [k, k], np.zeros((96, 128)), windows, (32, 64))


def test_blendedmvs_crops_each_view_where_the_reference_window_lands(tiny_blendedmvs):
    whole = BlendedMVSDataset(tiny_blendedmvs, "all", nviews=3, num_depth=32)
    ds = BlendedMVSDataset(tiny_blendedmvs, "all", nviews=3, num_depth=32, seed=4, crop=(32, 64))
    seen, moved = set(), 0
    for i in range(len(ds)):
        s, full = ds[i], whole[i]
        assert s["images"].shape == (3, 3, 32, 64) and s["depth"][0].shape == (8, 16)
        shift = full["intrinsics"][:, :2, 2] - s["intrinsics"][:, :2, 2]  # (x0, y0) of every view
        assert np.allclose(shift % 4, 0)
        corners = [tuple(int(round(v)) for v in c[::-1]) for c in shift]  # (y0, x0) per view
        y0, x0 = corners[0]
        seen.add((y0, x0))
        for view, (vy, vx) in enumerate(corners):
            assert np.array_equal(s["images"][view], full["images"][view][:, vy:vy + 32, vx:vx + 64])
        window = full["depth"][2][y0:y0 + 32, x0:x0 + 64]
        valid = window[full["mask"][2][y0:y0 + 32, x0:x0 + 64] > 0]
        expected = follow_windows((y0, x0), (32, 64), float(np.median(valid)), full["intrinsics"],
                                  full["extrinsics"], full["depth"][2].shape)
        assert corners == expected
        moved += corners[1:] != [corners[0]] * 2
        assert np.array_equal(s["depth"][2], window)
        assert np.array_equal(s["mask"][0], s["mask"][2][::4, ::4])
        assert np.array_equal(s["planes"], full["planes"]) and np.array_equal(ds[i]["images"], s["images"])
    assert len(seen) > 1 and moved > 0


def test_crops_that_cannot_be_cut_are_refused(tiny_blendedmvs):
    for crop in ((96, 64), (48, 64), (0, 64)):
        with pytest.raises(DMVSNetError, match="crop"):
            BlendedMVSDataset(tiny_blendedmvs, "all", nviews=3, num_depth=32, crop=crop)
    with pytest.raises(DMVSNetError, match="multiples of 32"):
        TrainConfig.photo(crop=(200, 320))
    with pytest.raises(DMVSNetError, match="blendedmvs layout"):
        TrainConfig.dtu(crop=(256, 320))
    assert TrainConfig.from_dict(TrainConfig.photo(crop=(256, 320)).to_dict()).crop == (256, 320)
