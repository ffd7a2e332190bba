"""Scenes for the viewer tests: a flat, asymmetric "F" of points at depth 5 seen by three cameras side
by side (world up is +y), so a flipped, mirrored or misplaced view cannot pass for the right one."""
import numpy as np
import pytest

from dmvsnet.io import write_image, write_pfm, write_ply
from dmvsnet.io.cams import CamFile, write_cam
from dmvsnet.io.image_names import write_image_names
from dmvsnet.report.cloud_render import look_at
from dmvsnet.report.cloud_viewer import ViewerCamera
from support.f_shape import f_grid_mesh, in_f

K = np.array([[220.0, 0, 160], [0, 220, 120], [0, 0, 1]])
SIZE = (240, 320)
BLUE = (30, 90, 200)


@pytest.fixture
def cameras():
    return [ViewerCamera(f"photo_{i}.jpg", look_at(np.array([x, 0.0, 0.0]), np.array([x * 0.5, 0.0, 5.0]),
                                                   np.array([0.0, 1.0, 0.0])), K, SIZE)
            for i, x in enumerate([-1.5, 0.0, 1.5])]


@pytest.fixture
def f_cloud():
    rng = np.random.default_rng(1)
    p = rng.uniform([-1, -1], [1, 1], size=(240_000, 2))
    p = p[in_f(p[:, 0], p[:, 1])][:60_000]
    pts = np.column_stack([p, np.full(len(p), 5.0)])
    return pts, np.tile(np.array([BLUE], np.uint8), (len(pts), 1))


@pytest.fixture
def f_mesh():
    return f_grid_mesh()


@pytest.fixture
def run_folder(tmp_path, cameras, f_cloud):
    """A `dmvsnet reconstruct`-like output: report/scene.ply, depths/scene (the plane's exact depth,
    confidence 1 on the F and 0 elsewhere, grey photos) and scene/image_names.json."""
    out = tmp_path / "run"
    depth_scene = out / "depths" / "scene"
    for sub in ("depth_est", "confidence", "cams", "images"):
        (depth_scene / sub).mkdir(parents=True)
    (out / "scene").mkdir()
    ys, xs = np.mgrid[0:SIZE[0], 0:SIZE[1]].astype(np.float64)
    for v, cam in enumerate(cameras):
        r, t = cam.extrinsic[:3, :3], cam.extrinsic[:3, 3]
        rays = np.stack([xs, ys, np.ones_like(xs)], -1) @ np.linalg.inv(K).T @ r  # world directions
        centre = cam.centre
        s = (5.0 - centre[2]) / rays[..., 2]  # ray parameter reaching z = 5
        world = centre + rays * s[..., None]
        depth = (world - centre) @ r[2]  # camera z of the hit
        write_pfm(depth_scene / "depth_est" / f"{v:08d}.pfm", depth.astype(np.float32))
        write_pfm(depth_scene / "confidence" / f"{v:08d}.pfm",
                  in_f(world[..., 0], world[..., 1]).astype(np.float32))
        write_cam(depth_scene / "cams" / f"{v:08d}_cam.txt", CamFile(cam.extrinsic.astype(np.float32),
                                                                     K.astype(np.float32), 4.0, 0.01))
        write_image(depth_scene / "images" / f"{v:08d}.jpg", np.full(SIZE + (3,), 0.5))
        del t
    write_image_names(out / "scene", [c.name for c in cameras])
    (out / "report").mkdir()
    write_ply(out / "report" / "scene.ply", *f_cloud)
    return out
