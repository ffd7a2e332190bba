"""Normals from the depth map: perpendicular to a known plane, facing the camera, robust to the dual
depths' checkerboard and to depth edges; the fused cloud carries them."""
import numpy as np
import pytest

from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.fusion.round_trip import lift_pixels
from dmvsnet.fusion.normals import depth_normals
from dmvsnet.io import read_cam, read_ply

H, W, F = 48, 64, 60.0
K = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1]])


def _camera(angle_deg: float, centre):
    """cam_to_world (4, 4): rotated about the world y axis by ``angle_deg``, at ``centre``."""
    a = np.radians(angle_deg)
    c2w = np.eye(4)
    c2w[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
    c2w[:3, 3] = centre
    return c2w


def _plane_depth(c2w, normal, offset):
    """Depth map (H, W) of the world plane ``normal . X = offset`` seen by camera ``c2w``."""
    ys, xs = np.mgrid[0:H, 0:W]
    rays_cam = np.linalg.inv(K) @ np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    rays = c2w[:3, :3] @ rays_cam  # world direction per unit of depth
    depth = (offset - normal @ c2w[:3, 3]) / (normal @ rays)
    return depth.reshape(H, W).astype(np.float32)


def _normals(depth, c2w, kept=None):
    kept = np.flatnonzero(depth.reshape(-1) > 0) if kept is None else kept
    m = np.c_[c2w[:3, :3] @ np.linalg.inv(K), c2w[:3, 3]]
    points = lift_pixels(kept, W, depth.reshape(-1)[kept], m)
    return kept, points, depth_normals(kept, depth, m, c2w[:3, 3], points)


@pytest.mark.parametrize("flip", [1.0, -1.0])  # the plane's normal given either way round
def test_perpendicular_to_a_tilted_plane_and_facing_the_camera(flip):
    c2w = _camera(25.0, [100.0, -20.0, -300.0])
    normal = flip * np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])
    depth = _plane_depth(c2w, normal, flip * 40.0)
    assert (depth > 0).all()
    _, points, n = _normals(depth, c2w)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    facing = np.einsum("ij,ij->i", n, c2w[:3, 3] - points)
    assert (facing > 0).all()
    towards = normal if normal @ (c2w[:3, 3] - points[0]) > 0 else -normal
    assert np.degrees(np.arccos(np.clip(n @ towards, -1, 1))).max() < 0.05  # float32 points


def test_the_checkerboard_of_dual_depths_does_not_tilt_the_normals():
    c2w = _camera(0.0, [0.0, 0.0, -500.0])
    normal = np.array([0.0, 0.0, -1.0])
    depth = _plane_depth(c2w, normal, 0.0)
    ys, xs = np.mgrid[0:H, 0:W]
    board = np.where((xs + ys) % 2 == 0, -1.0, 1.0)  # minimum where x % 2 == y % 2, maximum elsewhere
    _, _, n = _normals((depth * (1 + 0.004 * board)).astype(np.float32), c2w)
    # one-sided differences would tilt them by atan(2 mm / 8.3 mm) = 13 degrees; central ones cancel
    assert np.degrees(np.arccos(np.clip(n @ normal, -1, 1))).max() < 0.5


def test_depth_edges_and_missing_depth():
    c2w = _camera(0.0, [0.0, 0.0, 0.0])
    depth = np.full((H, W), 400.0, np.float32)
    depth[:, W // 2:] = 200.0  # a step: both halves are planes facing the camera
    depth[5, 5] = 0.0  # a hole 4 px from the border: (5, 1) has no neighbour 4 px away along x
    kept, points, n = _normals(depth, c2w)
    # across the edge and beside the hole the neighbours on the far side are ignored, not averaged in
    assert np.degrees(np.arccos(np.clip(n @ [0, 0, -1.0], -1, 1))).max() < 0.05
    isolated = np.zeros((H, W), np.float32)
    isolated[10, 20] = 300.0
    kept, points, n = _normals(isolated, c2w)
    to_camera = -points[0] / np.linalg.norm(points[0])
    np.testing.assert_allclose(n[0], to_camera, atol=1e-6)  # no surface around it: where it was seen from


def test_fused_cloud_carries_unit_normals_facing_its_cameras(parity_dir, tmp_path):
    fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", tmp_path / "s.ply",
               FusionOptions(conf=(0.0, 0.0, 0.3), min_views=2), progress=False)
    cloud = read_ply(tmp_path / "s.ply")
    assert cloud.normals is not None and cloud.normals.shape == cloud.points.shape
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-4)
    centres = [np.linalg.inv(read_cam(cam).extrinsic)[:3, 3]
               for cam in sorted((parity_dir / "fusion/input/cams").glob("*_cam.txt"))]
    to_rig = np.mean(centres, axis=0) - cloud.points
    # each normal faces the camera of its own view; all cameras sit on one side of the object
    assert (np.einsum("ij,ij->i", cloud.normals, to_rig) > 0).mean() > 0.95
