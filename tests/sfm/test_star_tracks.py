"""Dense multi-view tracks and how well a model's cameras explain them (dmvsnet.sfm.star_tracks)."""
import numpy as np
import pycolmap
from PIL import Image
from scipy.spatial.transform import Rotation

from support.sweeps import exact_tracks, surface_points, sweep, sweep_model
from support.textures import shifted, texture

from dmvsnet.sfm.star_tracks import (OUTLIER_PX, StarTracks, observation_errors, star_tracks, track_errors,
                                      tracks_cost)


def turned(extrinsics, view, degrees):
    """``extrinsics`` with camera ``view`` turned about its own centre by ``degrees`` (about y)."""
    out = [e.copy() for e in extrinsics]
    turn = Rotation.from_rotvec([0, np.radians(degrees), 0]).as_matrix()
    out[view][:3] = turn @ out[view][:3]
    return out


def test_the_true_cameras_explain_exact_tracks_and_a_turned_one_does_not():
    truth = sweep()
    tracks = exact_tracks(sweep_model(truth), surface_points(n=500))
    assert tracks.count == 500
    assert track_errors(sweep_model(truth), tracks).max() < 1e-6
    assert tracks_cost(sweep_model(truth), tracks) < 1e-9
    # one photo's camera turned by a fifth of a degree (3.5 px at this focal length): the tracks no
    # longer meet, though triangulation moves each point to where it fits best
    assert np.median(track_errors(sweep_model(turned(truth, 2, 0.2)), tracks)) > 1.0
    costs = [tracks_cost(sweep_model(turned(truth, 2, d)), tracks) for d in (0.0, 0.02, 0.05, 0.2, 1.0)]
    assert costs == sorted(costs) and costs[-1] == OUTLIER_PX ** 2


def test_noise_sets_the_floor_and_outliers_cost_their_cap():
    truth = sweep_model(sweep())
    tracks = exact_tracks(truth, surface_points(n=500), noise=0.3)
    errors = track_errors(truth, tracks)
    assert 0.1 < np.median(errors) < 0.4
    # one photo's observations of a fifth of the tracks thrown 30 px off: those tracks cost the cap
    moved = tracks.xy.copy()
    bad = (tracks.view == 2) & (tracks.track < 100)
    moved[bad] += 30.0
    thrown = StarTracks(tracks.names, tracks.track, tracks.view, moved)
    e = track_errors(truth, thrown)
    assert (e[:100] > OUTLIER_PX).all() and np.median(e[100:]) < 0.4
    assert np.isclose(tracks_cost(truth, thrown),
                      (100 * OUTLIER_PX ** 2 + np.sum(np.minimum(e[100:], OUTLIER_PX) ** 2)) / 500)


def test_tracks_in_photos_the_model_does_not_place_are_left_out_and_one_view_is_no_track():
    extrinsics = sweep()
    tracks = exact_tracks(sweep_model(extrinsics), surface_points(n=200))
    # a model placing photos 0 and 3 only: every track keeps those two views and is still exact
    two = sweep_model([extrinsics[0], extrinsics[3]], names=["0.jpg", "3.jpg"])
    assert track_errors(two, tracks).max() < 1e-6
    # placing one photo: nothing can be triangulated, every track costs the cap
    one = sweep_model([extrinsics[1]], names=["1.jpg"])
    assert np.isinf(track_errors(one, tracks)).all()
    assert tracks_cost(one, tracks) == OUTLIER_PX ** 2


def test_a_camera_turned_round_explains_none_of_its_tracks():
    extrinsics = sweep()
    rec = sweep_model(extrinsics)
    tracks = exact_tracks(rec, surface_points(n=50))
    # the second photo's camera turned round: its observations are rays behind it, which no point in
    # front of the other cameras fits
    flipped = extrinsics[1].copy()
    flipped[:3, :3] = np.diag([-1.0, 1.0, -1.0]) @ flipped[:3, :3]
    flipped[:3, 3] = np.diag([-1.0, 1.0, -1.0]) @ flipped[:3, 3]
    round_ = sweep_model([extrinsics[0], flipped, *extrinsics[2:]])
    assert (track_errors(round_, tracks) > 10 * OUTLIER_PX).all()
    assert tracks_cost(round_, tracks) == OUTLIER_PX ** 2


def shifted_photos(folder):
    """Three photos of one texture, the second moved by (3.3, -1.7) px and the third by (-2.2, 1.4), and
    a model whose sparse points (at the same moves) tell which photos overlap."""
    moves = [(0.0, 0.0), (3.3, -1.7), (-2.2, 1.4)]
    base = texture(240, 320, seed=3)
    rng = np.random.default_rng(0)
    sparse = rng.uniform(20, 220, (60, 2)) * [300 / 220, 1]
    rec = pycolmap.Reconstruction()
    camera = pycolmap.Camera.create_from_model_name(1, "SIMPLE_PINHOLE", 300.0, 320, 240)
    rec.add_camera_with_trivial_rig(camera)
    for i, (dx, dy) in enumerate(moves):
        Image.fromarray(shifted(base, dx, dy)).save(folder / f"{i}.png")
        rec.add_image_with_trivial_frame(
            pycolmap.Image(name=f"{i}.png", keypoints=sparse + [dx, dy], camera_id=1, image_id=i + 1),
            pycolmap.Rigid3d())
    for k in range(len(sparse)):
        rec.add_point3D(np.array([0.0, 0.0, 1.0]), pycolmap.Track([pycolmap.TrackElement(i + 1, k)
                                                                  for i in range(3)]))
    return rec, np.array(moves)


def test_corners_are_followed_into_each_partner_and_keep_one_track(tmp_path):
    rec, moves = shifted_photos(tmp_path)
    tracks = star_tracks(rec, tmp_path, corners=800, partners=2)
    assert tracks.names == ["0.png", "1.png", "2.png"]
    assert tracks.count > 3 * 500  # each photo's corners, tracked into both others
    lengths = np.bincount(tracks.track)
    assert np.mean(lengths == 3) > 0.8 and lengths.min() >= 2
    # within a track, every observation moved by the difference of the photos' moves
    first, off = {}, []
    for t, v, xy in zip(tracks.track, tracks.view, tracks.xy):
        if t not in first:
            first[t] = (v, xy)
        elif 12 < first[t][1][0] < 308 and 12 < first[t][1][1] < 228:
            v0, xy0 = first[t]
            off.append(np.abs(xy - xy0 - (moves[v] - moves[v0])).max())
    assert len(off) > 1000 and np.median(off) < 0.05 and np.percentile(off, 99) < 0.3


def test_observations_a_distortion_cannot_undistort_are_left_out_not_fatal():
    extrinsics = sweep()
    tracks = exact_tracks(sweep_model(extrinsics), surface_points(n=300))
    # a wild distortion (as a failed mapping can leave): far from the centre no ray can be found
    wild = sweep_model(extrinsics, radial=-3.0)
    rays = wild.cameras[1].cam_from_img(tracks.xy)
    lost = ~np.isfinite(rays).all(axis=1)
    assert 0.1 < lost.mean() < 0.9
    errors = observation_errors(wild, tracks)
    assert np.isinf(errors[lost]).all() and np.isfinite(errors[~lost]).any()
    assert OUTLIER_PX ** 2 * lost.mean() <= tracks_cost(wild, tracks) <= OUTLIER_PX ** 2
