"""Cameras fitted to dense correspondences by their Sampson distance (dmvsnet.sfm.epipolar_fit,
dmvsnet.sfm.flow_refinement)."""
import itertools

import numpy as np
import pycolmap
from scipy.spatial.transform import Rotation

from dmvsnet.evaluation.camera_bound import camera_limited_depth, project
from support.colmap_models import ModelSpec, build_model, ring_cameras
from support.sweeps import K, correspondences, sweep, surface_points

from dmvsnet.sfm.epipolar_fit import CameraSet, fit_cameras, pair_residuals, sampson_distance
from dmvsnet.sfm.flow_refinement import Tracks, _model_cameras, refine_either, refine_on_tracks


def test_sampson_distance_is_zero_on_exact_matches_and_grows_with_an_offset_across_the_line():
    ea, eb = sweep(2)
    points = surface_points()
    pa, pb = project((K, ea), points), project((K, eb), points)
    b_from_a = eb[:3, :3] @ ea[:3, :3].T
    t = eb[:3, 3] - b_from_a @ ea[:3, 3]
    assert np.abs(sampson_distance(K, K, b_from_a, t, pa, pb)).max() < 1e-6
    assert np.abs(sampson_distance(K, K, b_from_a, 7.0 * t, pa, pb)).max() < 1e-6  # only t's direction
    # moved across its epipolar line: the distance is linear in the offset and changes sign with it
    cross = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    line = np.linalg.inv(K).T @ cross @ b_from_a @ np.linalg.inv(K) @ np.append(pa[0], 1)
    normal = line[:2] / np.linalg.norm(line[:2])
    d1 = sampson_distance(K, K, b_from_a, t, pa[:1], pb[:1] + normal)
    d2 = sampson_distance(K, K, b_from_a, t, pa[:1], pb[:1] - 2 * normal)
    assert 0.5 < abs(d1[0]) <= 1.0 + 1e-9 and np.isclose(d2[0], -2 * d1[0], rtol=1e-3)


def camera_set(extrinsics, focal_scale=1.0):
    k = K.copy()
    k[0, 0] *= focal_scale
    k[1, 1] *= focal_scale
    rotations = [e[:3, :3] for e in extrinsics]
    centres = [-e[:3, :3].T @ e[:3, 3] for e in extrinsics]
    return CameraSet(rotations, centres, [k], [0] * len(extrinsics), [True])


def perturbed(extrinsics, seed=1):
    """The sweep with each camera but the first turned by about 0.1 degree and moved by about 1 % of the
    baseline: an SfM model's kind of error."""
    rng = np.random.default_rng(seed)
    out = [extrinsics[0]]
    for e in extrinsics[1:]:
        turn = Rotation.from_rotvec(rng.normal(0, np.radians(0.1) / np.sqrt(3), 3)).as_matrix()
        rotation = turn @ e[:3, :3]
        centre = -e[:3, :3].T @ e[:3, 3] + rng.normal(0, 0.005, 3)
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = rotation, -rotation @ centre
        out.append(m)
    return out


def test_fit_recovers_the_cameras_and_the_depth_they_give():
    truth = sweep()
    points = surface_points()
    matches = correspondences(truth, points, noise=0.1)
    start = camera_set(perturbed(truth), focal_scale=1.03)
    x = fit_cameras(start, matches)
    rotations, centres, calibrations = start.moved(x)
    assert np.allclose(x[:6], 0)  # photo 0 holds the frame
    assert abs(calibrations[0, 0, 0] / K[0, 0] - 1) < 0.01  # 3 % off before
    assert np.median(np.abs(pair_residuals(start, x, matches))) < 0.1
    # the depth a perfect matcher gets with them: the truth's up to the model's scale (a plane at 10)
    depth = np.full((48, 64), 10.0)
    tenth = np.diag([0.1, 0.1, 1.0])  # (the cameras at a tenth of the size: quick)
    fitted = [np.vstack([np.column_stack([r, -r @ c]), [0, 0, 0, 1]]) for r, c in zip(rotations, centres)]
    before = perturbed(truth)
    k_before = tenth @ start.calibrations[0]
    k_after = tenth @ calibrations[0]
    for view in range(1, len(truth)):
        true_pair = (tenth @ K, truth[0]), (tenth @ K, truth[view])
        a = camera_limited_depth(depth, *true_pair, (k_before, before[0]), (k_before, before[view]))
        b = camera_limited_depth(depth, *true_pair, (k_after, fitted[0]), (k_after, fitted[view]))
        assert np.ptp(b / np.median(b)) < 0.001 < 0.003 < np.ptp(a / np.median(a))


def test_without_a_focal_to_fit_the_calibration_stays():
    truth = sweep(4)
    matches = correspondences(truth, surface_points())
    start = CameraSet([e[:3, :3] for e in truth], [-e[:3, :3].T @ e[:3, 3] for e in truth], [K], [0] * 4,
                      [False])
    assert start.size == 24
    x = fit_cameras(start, matches)
    assert np.array_equal(start.moved(x)[2][0], K)
    assert np.median(np.abs(pair_residuals(start, x, matches))) < 1e-4


def _ring_model(camera_model: str, params, seed: int = 0):
    """A COLMAP model of five ring cameras (tests/support) and exact dense tracks of 3000 surface points
    between every pair, as the ``params`` camera (its distortion included) sees them."""
    poses = ring_cameras(radius=600.0, ring_deg=4.0)
    spec = ModelSpec([f"{v}.png" for v in range(5)], poses, [(camera_model, 640, 480, params)] * 5,
                     seen_counts=[400] * 5, seed=seed)
    rec = build_model(spec)
    points = np.random.default_rng(seed).uniform(-120, 120, (3000, 3))
    camera = rec.cameras[rec.images[1].camera_id]
    pix = [camera.img_from_cam(points @ pose[:, :3].T + pose[:, 3]) for pose in poses]
    matches = {(a, b): (pix[a], pix[b]) for a, b in itertools.combinations(range(5), 2)}
    return rec, Tracks(sorted(rec.images), matches)


def _with_camera(rec, model: str, params):
    out = pycolmap.Reconstruction(rec)
    for camera_id, camera in list(out.cameras.items()):
        new = pycolmap.Camera.create_from_model_name(camera_id, model, 1.0, camera.width, camera.height)
        new.params = list(params)
        out.cameras[camera_id].model, out.cameras[camera_id].params = new.model, new.params
    return out


def test_a_distortion_traded_against_the_focal_length_is_dropped_where_the_tracks_fit_a_pinhole():
    truth, tracks = _ring_model("SIMPLE_RADIAL", (800.0, 320.0, 240.0, 0.0))
    # as COLMAP may build it from sparse points: the focal length 8 % long, a distortion to make up
    built = _with_camera(truth, "SIMPLE_RADIAL", (864.0, 320.0, 240.0, 0.06))
    pinhole = _with_camera(truth, "SIMPLE_RADIAL", (864.0, 320.0, 240.0, 0.0))
    model, flow = refine_either(built, pinhole, tracks, max_focal_change=0.25)
    assert flow.distortion_dropped and flow.kept
    camera = next(iter(model.cameras.values()))
    assert camera.params[3] == 0.0 and abs(camera.params[0] / 800.0 - 1) < 0.01
    assert flow.error_after < 1e-4 < flow.error_before
    assert "lens distortion dropped" in flow.describe()


def test_a_real_distortion_is_kept_and_its_tracks_are_fitted_undistorted():
    truth, tracks = _ring_model("SIMPLE_RADIAL", (800.0, 320.0, 240.0, 0.08))
    pinhole = _with_camera(truth, "SIMPLE_RADIAL", (800.0, 320.0, 240.0, 0.0))
    model, flow = refine_either(truth, pinhole, tracks)
    assert not flow.distortion_dropped
    assert next(iter(model.cameras.values())).params[3] == 0.08
    assert flow.error_before < 1e-3  # the distortion taken out, the true cameras fit exactly


def _turned(rec, degrees: float, shift: float, seed: int):
    """``rec`` with every pose but the first turned by about ``degrees`` and moved by about ``shift``."""
    out = pycolmap.Reconstruction(rec)
    rng = np.random.default_rng(seed)
    for i in sorted(out.images)[1:]:
        pose = out.images[i].cam_from_world().matrix()
        turn = Rotation.from_rotvec(rng.normal(0, np.radians(degrees), 3)).as_matrix()
        out.frames[out.images[i].frame_id].rig_from_world = pycolmap.Rigid3d(
            pycolmap.Rotation3d(turn @ pose[:, :3]), pose[:, 3] + rng.normal(0, shift, 3))
    return out


def _worst_turn(model, truth) -> float:
    """The largest angle (degrees) between a pose of ``model`` and the same photo's in ``truth``."""
    def rotation(rec, i):
        return rec.images[i].cam_from_world().matrix()[:, :3]
    return max(np.degrees(np.linalg.norm(Rotation.from_matrix(rotation(model, i) @ rotation(truth, i).T)
                                         .as_rotvec())) for i in truth.images)


def test_a_second_fit_takes_back_the_correspondences_the_first_cameras_put_too_far_off():
    truth, tracks = _ring_model("SIMPLE_PINHOLE", (800.0, 320.0, 240.0))
    start = _turned(truth, 0.05, 3.0, seed=3)
    _, cameras = _model_cameras(start, tracks.image_ids)
    residuals = pair_residuals(cameras, np.zeros(cameras.size), tracks.matches)
    assert np.mean(np.abs(residuals) > 2.0) > 0.3  # left out of the first fit (max_error 2 px)
    once, flow_once = refine_on_tracks(start, tracks, rounds=1)
    twice, flow_twice = refine_on_tracks(start, tracks, rounds=2)
    assert flow_once.kept and flow_twice.kept
    # exact tracks: the first fit, on the correspondences its start let in, ends off; the second has them all
    assert _worst_turn(once, truth) > 0.1 and abs(flow_once.focal_after[0] / 800.0 - 1) > 0.05
    assert _worst_turn(twice, truth) < 1e-4 and abs(flow_twice.focal_after[0] / 800.0 - 1) < 1e-4
