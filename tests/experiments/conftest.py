"""A small analytic scene in the test layout with DTU evaluation assets: a sphere cap seen by five
cameras on a ring (stand-in for a synthetic scene; ground truth by exact ray-sphere intersection)."""
import numpy as np
import pytest

from dmvsnet.evaluation.dtu_assets import write_dtu_assets
from dmvsnet.io import CamFile, ViewPair, write_cam, write_pair, write_pfm

CENTER = np.array([0.0, 0.0, -100.0])
RADIUS = 150.0


def look_at(eye, target=(0.0, 0.0, 30.0), up=(0.0, 0.0, 1.0)):
    z = np.asarray(target) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.stack([x, y, z])
    e = np.eye(4)
    e[:3, :3], e[:3, 3] = r, -r @ eye
    return e


def render_depth(k, e, h, w):
    """z-depth of the first sphere hit per pixel (0 = miss)."""
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    rays_cam = np.linalg.inv(k) @ np.stack([x.ravel(), y.ravel(), np.ones(x.size)])  # z = 1 in camera
    r, t = e[:3, :3], e[:3, 3]
    origin = -r.T @ t
    dirs = (r.T @ rays_cam).T
    oc = origin - CENTER
    a = (dirs ** 2).sum(1)
    b = 2 * dirs @ oc
    c = oc @ oc - RADIUS ** 2
    disc = b ** 2 - 4 * a * c
    s = np.where(disc > 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
    return np.where((disc > 0) & (s > 0), s, 0.0).reshape(h, w).astype(np.float32)


def backproject(depth, k, e):
    y, x = np.nonzero(depth > 0)
    d = depth[y, x].astype(np.float64)
    cam = np.linalg.inv(k) @ (np.stack([x, y, np.ones_like(x)]) * d)
    return (np.linalg.inv(e) @ np.vstack([cam, np.ones_like(d)]))[:3].T


@pytest.fixture(scope="session")
def sphere_scene(tmp_path_factory):
    root = tmp_path_factory.mktemp("sphere")
    scene, gt_root = root / "data" / "scan1", root / "eval"
    h, w, n = 72, 96, 5
    k = np.array([[250.0, 0, (w - 1) / 2], [0, 250.0, (h - 1) / 2], [0, 0, 1]])
    stl = []
    for v in range(n):
        a = 2 * np.pi * v / n
        e = look_at(600 * np.array([np.cos(a) * np.cos(1.1), np.sin(a) * np.cos(1.1), np.sin(1.1)]))
        write_cam(scene / "cams" / f"{v:08d}_cam.txt", CamFile(e, k, 425.0, 2.5))
        write_pfm(scene / "depth_gt" / f"{v:08d}.pfm", render_depth(k, e, h, w))
        k2 = k.copy()
        k2[:2] *= 3  # reference points from three times the resolution
        k2[:2, 2] = k[:2, 2] * 3 + 1
        stl.append(backproject(render_depth(k2, e, 3 * h, 3 * w), k2, e))
    write_pair(scene / "pair.txt", [ViewPair(v, [s for s in range(n) if s != v], [1.0] * (n - 1))
                                    for v in range(n)])
    stl = np.concatenate(stl)
    lo, hi = stl.min(0) - 10, stl.max(0) + 10
    res = 2.0
    shape = tuple(int(s) for s in np.ceil((hi - lo) / res) + 1)
    plane = np.array([0, 0, 1.0, 1000])  # everything above
    write_dtu_assets(gt_root, 1, stl, np.ones(shape, bool), np.stack([lo, hi]), res, plane)
    return scene, gt_root
