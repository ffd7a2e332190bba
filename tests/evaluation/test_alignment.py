import numpy as np
import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.evaluation.alignment import camera_center, similarity_from_cameras


def _rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _camera(rotation, center):
    e = np.eye(4)
    e[:3, :3] = rotation
    e[:3, 3] = -rotation @ center
    return e


def _moved(e, s, r, t):
    """The same camera in the frame x' = s r x + t (its camera frame scaled by s too)."""
    out = np.eye(4)
    out[:3, :3] = e[:3, :3] @ r.T
    out[:3, 3] = s * e[:3, 3] - e[:3, :3] @ r.T @ t
    return out


@pytest.mark.parametrize("spread", [10.0, 0.01])  # a wide orbit, and a tiny hand-held sweep
def test_recovers_a_similarity_from_cameras(spread):
    rng = np.random.default_rng(0)
    source = [_camera(_rotation(rng), rng.normal(size=3) * spread) for _ in range(5)]
    s, r, t = 3.7, _rotation(rng), rng.normal(size=3) * 20
    target = [_moved(e, s, r, t) for e in source]
    m = similarity_from_cameras(source, target)
    np.testing.assert_allclose(m[:3, :3], s * r, atol=1e-9)
    np.testing.assert_allclose(m[:3, 3], t, atol=1e-6 * max(1, spread))
    # a world point maps to the point the target cameras see at the same place
    x = rng.normal(size=3)
    y = m[:3, :3] @ x + m[:3, 3]
    cam_s = source[0][:3, :3] @ x + source[0][:3, 3]
    cam_t = target[0][:3, :3] @ y + target[0][:3, 3]
    np.testing.assert_allclose(cam_t, s * cam_s, atol=1e-6)


def test_noisy_rotations_average():
    rng = np.random.default_rng(1)
    source = [_camera(_rotation(rng), rng.normal(size=3)) for _ in range(20)]
    r = _rotation(rng)
    target = [_moved(e, 1.0, r, np.zeros(3)) for e in source]
    for e in target:  # 0.5 degrees of noise in each orientation, the centre kept
        center = camera_center(e)
        axis = rng.normal(size=3)
        axis *= np.radians(0.5) / np.linalg.norm(axis)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        e[:3, :3] = (np.eye(3) + k) @ e[:3, :3]
        u, _, vt = np.linalg.svd(e[:3, :3])
        e[:3, :3] = u @ vt
        e[:3, 3] = -e[:3, :3] @ center
    m = similarity_from_cameras(source, target)
    scale = np.cbrt(np.linalg.det(m[:3, :3]))
    assert abs(scale - 1) < 1e-3
    angle = np.degrees(np.arccos(np.clip((np.trace(m[:3, :3] / scale @ r.T) - 1) / 2, -1, 1)))
    assert angle < 0.3


def test_refuses_one_centre_and_mismatched_lists():
    e = _camera(np.eye(3), np.ones(3))
    with pytest.raises(DMVSNetError, match="one centre"):
        similarity_from_cameras([e, e.copy()], [e, e.copy()])
    with pytest.raises(DMVSNetError, match="same 2 or more"):
        similarity_from_cameras([e], [e])
    np.testing.assert_allclose(camera_center(e), np.ones(3))


def test_umeyama_recovers_a_similarity_and_icp_refines_a_rough_one():
    from dmvsnet.evaluation.alignment import refine_similarity, umeyama

    rng = np.random.default_rng(2)
    # a surface: a wavy sheet, so ICP has shape to lock onto
    u, v = rng.uniform(-1, 1, (2, 20000))
    surface = np.stack([u, v, 0.2 * np.sin(3 * u) * np.cos(2 * v)], 1)
    s, r, t = 2.5, _rotation(rng), np.array([1.0, -2.0, 0.5])
    truth = np.eye(4)
    truth[:3, :3], truth[:3, 3] = s * r, t
    moved = surface @ truth[:3, :3].T + t
    np.testing.assert_allclose(umeyama(surface[:100], moved[:100]), truth, atol=1e-9)
    rough = truth.copy()
    rough[:3, :3] *= 1.02  # a 2 % scale error, as a few close camera centres leave
    rough[:3, 3] += 0.01
    refined = refine_similarity(surface[::2], moved[1::2], rough, max_distance=0.1, iterations=50)

    def scale(m):
        return np.cbrt(np.linalg.det(m[:3, :3]))

    # the 2 % scale error drops below 0.3 % (the points are about 0.014 apart: ICP's floor), and the
    # surface lands on itself
    assert abs(scale(refined) / s - 1) < 3e-3
    residual = np.linalg.norm(surface @ refined[:3, :3].T + refined[:3, 3] - moved, axis=1)
    assert np.median(residual) < 0.01 < np.median(np.linalg.norm(surface @ rough[:3, :3].T + rough[:3, 3]
                                                                  - moved, axis=1))
