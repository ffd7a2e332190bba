"""Corners tracked by optical flow between two photos (dmvsnet.sfm.flow_matches)."""
import cv2
import numpy as np

from support.textures import shifted, texture

from dmvsnet.sfm.flow_matches import (FlowSettings, affine_guess, covisible_pairs, detect_corners,
                                      pair_correspondences, shrink_for_flow, track)


def test_tracked_corners_move_by_the_shift():
    a = texture()
    b = shifted(a, 3.3, -1.7)
    corners = detect_corners(a, FlowSettings())
    assert len(corners) > 500
    kept, there = track(a, b, corners, FlowSettings())
    x, y = corners[kept, 0], corners[kept, 1]
    inner = (x > 10) & (x < 310) & (y > 10) & (y < 230)
    motion = there[inner] - corners[kept][inner]
    assert len(kept) > 0.8 * len(corners)
    np.testing.assert_allclose(np.median(motion, axis=0), [3.3, -1.7], atol=0.06)


def test_faint_texture_gives_no_corners_since_its_tracks_land_off():
    rng = np.random.default_rng(5)
    a = texture().astype(np.float32)
    a[:, 160:] = 128 + 0.03 * (a[:, 160:] - 128)  # the right half's texture at 3 % of the contrast
    b = shifted(a, 2.3, 0.8)

    def noisy(image):
        return np.clip(image + rng.normal(0, 1.0, image.shape), 0, 255).astype(np.uint8)

    a, b = noisy(a), noisy(b)
    errors = {}
    for quality in (0.001, FlowSettings.quality):
        settings = FlowSettings(quality=quality)
        corners = detect_corners(a, settings)
        kept, there = track(a, b, corners, settings)
        error = np.linalg.norm(there - corners[kept] - [2.3, 0.8], axis=1)
        errors[quality] = (corners[:, 0] > 160, error[corners[kept, 0] > 170], error[corners[kept, 0] < 150])
    faint, faint_error, strong_error = errors[0.001]
    assert faint.mean() > 0.05 and np.median(faint_error) > 3 * np.median(strong_error)  # what it avoids
    assert errors[FlowSettings.quality][0].mean() < 0.01


def test_tracks_into_other_content_are_dropped():
    a = texture()
    b = shifted(a, 2.0, 0.0)
    b[60:180, 80:240] = texture(seed=1)[60:180, 80:240]  # something else in front: no true match there
    corners = detect_corners(a, FlowSettings())
    kept, _ = track(a, b, corners, FlowSettings())
    hidden = (corners[:, 0] > 95) & (corners[:, 0] < 225) & (corners[:, 1] > 75) & (corners[:, 1] < 165)
    visible = (corners[:, 0] < 60) | (corners[:, 0] > 260)
    survived = np.isin(np.arange(len(corners)), kept)
    assert survived[hidden].mean() < 0.1
    assert survived[visible].mean() > 0.7


def test_a_large_motion_is_tracked_from_the_sparse_points_guess():
    a = texture(seed=2)
    b = shifted(a, 60.0, 25.0)
    corners = detect_corners(a, FlowSettings(levels=0))
    kept_blind, _ = track(a, b, corners, FlowSettings(levels=0))
    matrix = affine_guess(corners[:20], corners[:20] + [60.0, 25.0])
    guess = corners @ matrix[:, :2].T + matrix[:, 2]
    kept, there = track(a, b, corners, FlowSettings(levels=0), guess)
    assert len(kept) > 0.6 * len(corners) and len(kept_blind) < 0.25 * len(corners)
    np.testing.assert_allclose(np.median(there - corners[kept], axis=0), [60.0, 25.0], atol=0.06)
    assert affine_guess(corners[:5], corners[:5]) is None  # too few points to fit


def test_shrunk_photos_give_coordinates_of_the_photo_in_colmap_convention():
    a = cv2.resize(texture(seed=3), (640, 480), interpolation=cv2.INTER_CUBIC)
    b = shifted(a, 4.0, 2.0)
    small_a, factor = shrink_for_flow(a, 320)
    small_b, _ = shrink_for_flow(b, 320)
    assert small_a.shape == (240, 320) and factor == 2.0
    same, one = shrink_for_flow(a, 1000)
    assert same is a and one == 1.0
    out = pair_correspondences([small_a, small_b], factor, [(0, 1)], {}, FlowSettings())
    points_a, points_b = out[(0, 1)]
    np.testing.assert_allclose(np.median(points_b - points_a, axis=0), [4.0, 2.0], atol=0.1)
    # COLMAP's convention: the photo's pixel centres at k + 0.5, so coordinates lie in (0, size)
    assert points_a.min() > 0 and points_a[:, 0].max() < 640 and points_a[:, 1].max() < 480


def test_each_photo_is_paired_with_those_it_shares_most_points_with():
    observed = [set(range(0, 100)), set(range(10, 110)), set(range(80, 180)), set(range(500, 510))]
    assert covisible_pairs(observed, per_photo=1) == [(0, 1), (1, 2)]
    assert covisible_pairs(observed, per_photo=3) == [(0, 1), (0, 2), (1, 2)]  # (photo 3 shares nothing)
