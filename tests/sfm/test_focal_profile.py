"""How sharply the tracks pin the focal length down (dmvsnet.sfm.focal_profile)."""
import numpy as np
import pytest
from support.sweeps import K, correspondences, look_at, surface_points

from dmvsnet.sfm.epipolar_fit import CameraSet
from dmvsnet.sfm.focal_profile import MIN_RISE, FocalProfile, focal_profile


def cameras(extrinsics, refine_focal=True):
    return CameraSet([e[:3, :3] for e in extrinsics], [-e[:3, :3].T @ e[:3, 3] for e in extrinsics], [K],
                     [0] * len(extrinsics), [refine_focal])


def sweep(spread: float, n: int = 6):
    """``n`` cameras 10 units from the surface, centres within ``spread`` of the axis, all looking at it."""
    offsets = np.random.default_rng(0).uniform(-spread, spread, (n, 2))
    return [look_at(np.array([dx, dy, -10.0])) for dx, dy in offsets]


def test_photos_far_enough_apart_pin_the_focal_length_down():
    truth = sweep(2.0)  # (up to about 15 degrees between the views)
    profile = focal_profile(cameras(truth), correspondences(truth, surface_points(), noise=0.05))
    assert profile.error < 0.05 and min(profile.lower, profile.upper) > 1.2 * profile.error
    assert profile.rise > MIN_RISE and profile.determined
    assert "pin the focal length down" in profile.describe()


def test_photos_a_small_step_apart_leave_it_free_and_the_report_says_so():
    truth = sweep(0.4)  # (2-4 degrees)
    profile = focal_profile(cameras(truth), correspondences(truth, surface_points(), noise=0.05))
    assert abs(profile.rise) < MIN_RISE and not profile.determined
    assert "do not pin the focal length down" in profile.describe() and "EXIF" in profile.describe()
    # photos that carry an EXIF focal length are not asked for one
    with_exif = focal_profile(cameras(truth), correspondences(truth, surface_points(), noise=0.05), exif=True)
    assert not with_exif.determined and "EXIF" not in with_exif.describe()
    assert "further apart" in with_exif.describe()


def test_no_profile_without_a_fitted_focal_length_and_the_rise_is_relative():
    truth = sweep(2.0, 4)
    assert focal_profile(cameras(truth, refine_focal=False), correspondences(truth, surface_points())) is None
    assert FocalProfile(0.05, 0.2, 0.22, 0.26).rise == pytest.approx(0.2)
