"""Structure from motion on rendered photos with known cameras.

The photos come from a small ray-cast renderer kept in this file (a box textured with scikit-image
sample pictures) until the synthetic scene generator is available to the tests.
"""
import dataclasses
import shutil

import numpy as np
import pytest
import skimage.data
import trimesh
from colmap_models import look_at
from PIL import Image

from dmvsnet.cli.main import main
from dmvsnet.data.colmap_import import read_image_names
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.data.sfm import SfmOptions, run_sfm
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.geometry.similarity import apply_similarity, rotation_angle_deg, umeyama
from dmvsnet.io import read_cam, read_ply, write_cam, write_pfm

H, W, F = 480, 640, 700.0
BOX = 200.0  # mm
NUM_VIEWS = 10


def render_box_views(folder, num_views=NUM_VIEWS, arc_deg=90.0, radius=550.0, elevation_deg=25.0):
    """Render ``num_views`` PNGs of a textured box from an arc.

    Returns poses (V, 3, 4) world-to-camera and depth maps (V, H, W), 0 off the box.
    """
    box = trimesh.creation.box(extents=(BOX, BOX, BOX))
    pictures = [skimage.data.astronaut(), skimage.data.coffee(), skimage.data.chelsea()]
    textures = pictures + [p[::-1, ::-1] for p in pictures]
    caster = trimesh.ray.ray_pyembree.RayMeshIntersector(box)
    ys, xs = np.mgrid[0:H, 0:W]
    rays_cam = np.stack([(xs - (W - 1) / 2) / F, (ys - (H - 1) / 2) / F, np.ones((H, W))], -1).reshape(-1, 3)
    folder.mkdir(parents=True)
    poses, depths = [], []
    for i in range(num_views):
        az, el = np.radians(arc_deg * i / (num_views - 1)), np.radians(elevation_deg)
        center = radius * np.array([np.cos(el) * np.cos(az), -np.sin(el), np.cos(el) * np.sin(az)])
        pose = look_at(center)
        dirs = rays_cam @ pose[:, :3]  # camera rays in world coordinates
        hits, ray, tri = caster.intersects_location(np.broadcast_to(center, dirs.shape), dirs,
                                                    multiple_hits=False)
        image = np.full((H * W, 3), 128, np.uint8)
        depth = np.zeros(H * W)
        depth[ray] = (hits - center) @ pose[2, :3]
        normal = box.face_normals[tri]
        axis = np.abs(normal).argmax(1)
        face = 2 * axis + (normal[np.arange(len(tri)), axis] > 0)
        for f in range(6):
            m = face == f
            uv = (np.delete(hits[m], f // 2, axis=1) + BOX / 2) / BOX  # in-face coordinates in [0, 1]
            tex = textures[f]
            px = np.clip((uv * [tex.shape[1] - 1, tex.shape[0] - 1]).astype(int), 0, None)
            image[ray[m]] = tex[px[:, 1], px[:, 0]]
        Image.fromarray(image.reshape(H, W, 3)).save(folder / f"view_{i:02d}.png")
        poses.append(pose)
        depths.append(depth.reshape(H, W))
    return np.array(poses), np.array(depths)


@pytest.fixture(scope="module")
def box_photos(tmp_path_factory):
    folder = tmp_path_factory.mktemp("box") / "photos"
    poses, depths = render_box_views(folder)
    return folder, poses, depths


@pytest.fixture(scope="module")
def box_scene(box_photos, tmp_path_factory):
    """``dmvsnet sfm`` (synthetic preset, one thread) on the rendered photos."""
    scene = tmp_path_factory.mktemp("sfm") / "box"
    result = run_sfm(box_photos[0], scene, dataclasses.replace(SfmOptions.synthetic(), num_threads=1))
    return scene, result


def scene_cameras(scene):
    names = read_image_names(scene)
    cams = [read_cam(scene / "cams" / f"{v:08d}_cam.txt", require_depth_range=True)
            for v in range(len(names))]
    return names, cams


def centre(cam):
    return -np.float64(cam.extrinsic[:3, :3]).T @ np.float64(cam.extrinsic[:3, 3])


def align_to_truth(scene, poses):
    """Scene cameras, the true poses in the same order, and ``(s, R, t)`` with true = s R est + t."""
    names, cams = scene_cameras(scene)
    truth = [poses[int(n[5:7])] for n in names]
    s, R, t = umeyama(np.array([centre(c) for c in cams]), np.array([-p[:, :3].T @ p[:, 3] for p in truth]))
    return names, cams, truth, (s, R, t)


def box_distance(points):
    """Unsigned distance (N,) of points to the surface of the rendered box."""
    q = np.abs(points) - BOX / 2
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    return np.abs(outside + np.minimum(q.max(axis=1), 0))


def test_recovered_cameras_match_the_true_ones(box_photos, box_scene):
    folder, poses, depths = box_photos
    scene, result = box_scene
    assert result.unregistered == [] and result.matcher == "exhaustive"
    names, cams, truth, (s, R, t) = align_to_truth(scene, poses)
    assert names == [f"view_{i:02d}.png" for i in range(NUM_VIEWS)]
    true_c = np.array([-p[:, :3].T @ p[:, 3] for p in truth])
    scene_size = np.linalg.norm(np.ptp(np.vstack([true_c, [[-BOX / 2] * 3, [BOX / 2] * 3]]), axis=0))
    est_c = np.array([centre(c) for c in cams])
    centre_err = np.linalg.norm(apply_similarity(s, R, t, est_c) - true_c, axis=1)
    assert centre_err.max() < 0.01 * scene_size, (centre_err, scene_size)
    # world_true = s R world_est + t, so cam_from_world_true = cam_from_world_est R^T
    angles = [rotation_angle_deg(np.float64(c.extrinsic[:3, :3]) @ R.T @ p[:, :3].T)
              for c, p in zip(cams, truth)]
    assert max(angles) < 1.0, angles
    print(f"max centre error {centre_err.max():.2f} of scene size {scene_size:.0f}, max rotation error "
          f"{max(angles):.3f} deg, focal {cams[0].intrinsic[0, 0]:.1f}")
    # Focal length: one shared pinhole camera, within 3% of the renderer's.
    assert abs(cams[0].intrinsic[0, 0] / F - 1) < 0.03
    for v, (c, n) in enumerate(zip(cams, names)):
        z = depths[int(n[5:7])]
        z_true = z[z > 0]
        d_min, d_max = (np.array([c.depth_min, c.depth_min + 191 * c.depth_interval]) * s)
        assert d_min <= np.percentile(z_true, 1) and np.percentile(z_true, 99) <= d_max, (v, d_min, d_max)


def test_true_depths_fuse_onto_the_true_surface(box_photos, box_scene, tmp_path):
    """The scene's cams and pairs are consistent with fusion: the rendered depths, in the scene's units,
    fuse into a cloud on the box once mapped back by the similarity."""
    _, poses, depths = box_photos
    scene, _ = box_scene
    names, cams, _, (s, R, t) = align_to_truth(scene, poses)
    pred = tmp_path / "depths" / "box"
    for sub in ("depth_est", "confidence", "cams", "images"):
        (pred / sub).mkdir(parents=True)
    for v, n in enumerate(names):
        z = depths[int(n[5:7])] / s
        write_pfm(pred / "depth_est" / f"{v:08d}.pfm", z.astype(np.float32))
        write_pfm(pred / "confidence" / f"{v:08d}.pfm", (z > 0).astype(np.float32))
        write_cam(pred / "cams" / f"{v:08d}_cam.txt", cams[v])
        shutil.copy(scene / "images" / f"{v:08d}.jpg", pred / "images" / f"{v:08d}.jpg")
    result = fuse_scene(scene / "pair.txt", pred, None,
                        FusionOptions.dtu(conf=(0.0, 0.0, 0.5), min_views=2), progress=False)
    dist = box_distance(apply_similarity(s, R, t, result.cloud.points.astype(np.float64)))
    print(f"{len(dist)} fused points, distance to the box: median {np.median(dist):.3f}, "
          f"95% {np.percentile(dist, 95):.3f} mm")
    assert len(dist) > 0.5 * NUM_VIEWS * np.count_nonzero(depths[0] > 0)
    assert np.median(dist) < 0.5 and np.percentile(dist, 95) < 2.0


def test_predict_and_fuse_run_on_the_scene(box_scene, parity_dir, tmp_path):
    """`dmvsnet predict` and `dmvsnet fuse` take the scene unchanged (random weights: no accuracy)."""
    scene, _ = box_scene
    assert main(["-q", "predict", "--data", str(scene), "--out", str(tmp_path / "out"), "--checkpoint",
                 str(parity_dir / "checkpoint.ckpt"), "--num-views", "3", "--max-h", "128", "--max-w", "160",
                 "--threads", "1"]) == 0
    assert len(list((tmp_path / "out" / "box" / "depth_est").glob("*.pfm"))) == NUM_VIEWS
    assert main(["-q", "fuse", "--data", str(scene.parent), "--depths", str(tmp_path / "out"), "--out",
                 str(tmp_path / "ply"), "--conf", "0.0", "--min-views", "1"]) == 0
    assert len(read_ply(tmp_path / "ply" / "box.ply")) > 0


def test_cli_photos_preset_undistorts_and_the_scene_loads(box_photos, tmp_path, capsys):
    folder, _, _ = box_photos
    assert main(["sfm", "--images", str(folder), "--out", str(tmp_path / "scene"), "--threads", "1",
                 "--max-size", "320"]) == 0
    out = capsys.readouterr().out
    assert f"{NUM_VIEWS} of {NUM_VIEWS} placed" in out and "(undistorted)" in out
    names, cams = scene_cameras(tmp_path / "scene")
    assert len(names) == NUM_VIEWS
    assert (tmp_path / "scene" / "sparse" / "points3D.bin").is_file()
    # SfM units are arbitrary: scaled so the median point depth is DTU-like (the box is ~550 away).
    assert 300 < np.median([c.depth_min for c in cams]) < 600
    loaded = MVSFolderScene(tmp_path / "scene", num_views=3, max_h=256, max_w=320)
    sample = loaded.load(loaded.pairs[0])
    assert sample.images.shape[0] == 3 and np.isfinite(sample.planes).all()
