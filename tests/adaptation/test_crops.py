"""Random crops for the adaptation steps: the crop is the same camera with a smaller sensor, and each
source's window follows the reference window's centre at the middle of the depth range."""
import numpy as np

from dmvsnet.adaptation.crops import middle_depth, random_crop
from dmvsnet.data.mvs_folder import ViewSample

H, W, F = 96, 160, 100.0


def _sample(baseline: float = 20.0) -> ViewSample:
    k = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1]], np.float32)
    e_src = np.eye(4, dtype=np.float32)
    e_src[0, 3] = -baseline  # the source camera sits baseline to the right
    images = np.random.default_rng(0).random((2, 3, H, W), dtype=np.float32)
    planes = np.linspace(50.0, 200.0, 32, dtype=np.float32)
    return ViewSample(0, [0, 1], images, np.stack([k, k]), np.stack([np.eye(4, dtype=np.float32), e_src]),
                      planes, None)


def _corner(full: ViewSample, crop: ViewSample, v: int):
    """(y0, x0) of view v's window, from how far its principal point moved."""
    shift = full.intrinsics[v, :2, 2] - crop.intrinsics[v, :2, 2]
    return int(round(shift[1])), int(round(shift[0]))


def test_crop_is_the_same_camera_with_a_smaller_sensor():
    sample = _sample()
    crop, origin = random_crop(sample, (32, 64), np.random.default_rng(3))
    assert crop.images.shape == (2, 3, 32, 64) and crop.view_ids == [0, 1]
    assert origin == _corner(sample, crop, 0)
    for v in range(2):
        y0, x0 = _corner(sample, crop, v)
        assert y0 % 4 == 0 and x0 % 4 == 0  # (the coarse stages' grids stay aligned with the full image's)
        np.testing.assert_array_equal(crop.images[v], sample.images[v, :, y0:y0 + 32, x0:x0 + 64])
    np.testing.assert_array_equal(crop.extrinsics, sample.extrinsics)
    np.testing.assert_array_equal(crop.intrinsics[:, :, :2], sample.intrinsics[:, :, :2])


def test_the_source_window_follows_the_centre_at_the_middle_depth():
    sample = _sample()
    depth = middle_depth(sample.planes)
    assert abs(depth - 2 / (1 / 50 + 1 / 200)) < 1e-9  # (inverse-depth middle: 80, nearer than the mean)
    disparity = F * 20.0 / depth  # the source sees the reference pixels this much further left
    checked = 0
    for seed in range(20):
        crop, (y0, x0) = random_crop(sample, (32, 64), np.random.default_rng(seed))
        if x0 < disparity + 4:  # (a window pushed against the border)
            continue
        ys, xs = _corner(sample, crop, 1)
        assert ys == y0 and abs((x0 - xs) - disparity) <= 2  # (corners on multiples of 4)
        checked += 1
    assert checked >= 5


def test_views_no_larger_than_the_crop_are_taken_whole():
    sample = _sample()
    crop, origin = random_crop(sample, (128, 320), np.random.default_rng(0))
    assert crop is sample and origin == (0, 0)
