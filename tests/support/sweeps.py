"""Hand-held sweeps built in code for the camera-fit tests: cameras a small step apart looking at a
bumpy surface, and their exact (or noisy) correspondences."""
from __future__ import annotations

import itertools

import numpy as np
import pycolmap

from dmvsnet.evaluation.camera_bound import project
from dmvsnet.sfm.star_tracks import StarTracks

K = np.array([[1000.0, 0, 320], [0, 1000.0, 240], [0, 0, 1]])


def look_at(centre, target=np.zeros(3)):
    z = target - centre
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    rotation = np.stack([x, np.cross(z, x), z])
    e = np.eye(4)
    e[:3, :3], e[:3, 3] = rotation, -rotation @ centre
    return e


def sweep(n=5, seed=0):
    """A hand-held sweep: centres within 4 % of the distance, all looking at the origin."""
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(-0.4, 0.4, (n, 2))
    return [look_at(np.array([dx, dy, -10.0])) for dx, dy in offsets]


def surface_points(seed=0, n=2500):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-3, 3, (n, 2))
    return np.column_stack([xy, np.sin(xy[:, 0]) + 0.5 * xy[:, 1] + rng.uniform(0, 2, n)])


def correspondences(extrinsics, points, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    pix = [project((K, e), points) for e in extrinsics]
    def seen(p):
        return p + rng.normal(0, noise, p.shape)

    pairs = itertools.combinations(range(len(extrinsics)), 2)
    return {(a, b): (seen(pix[a]), seen(pix[b])) for a, b in pairs}


def sweep_model(extrinsics, focal=K[0, 0], names=None, radial=None):
    """A model of pinhole cameras at ``extrinsics`` (no sparse points); ``radial``: a SIMPLE_RADIAL
    camera with this distortion instead."""
    rec = pycolmap.Reconstruction()
    model = "SIMPLE_PINHOLE" if radial is None else "SIMPLE_RADIAL"
    camera = pycolmap.Camera.create_from_model_name(1, model, focal, 640, 480)
    camera.params = [focal, K[0, 2], K[1, 2]] + ([] if radial is None else [radial])
    rec.add_camera_with_trivial_rig(camera)
    for i, e in enumerate(extrinsics):
        name = names[i] if names else f"{i}.jpg"
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=1, image_id=i + 1),
                                         pycolmap.Rigid3d(e[:3]))
    return rec


def exact_tracks(rec, points, noise=0.0, seed=0):
    """Each point seen in every photo of ``rec``, where its camera puts it (plus ``noise`` px)."""
    rng = np.random.default_rng(seed)
    names = [rec.images[i].name for i in sorted(rec.images)]
    track, view, xy = [], [], []
    for v, i in enumerate(sorted(rec.images)):
        pose = rec.images[i].cam_from_world().matrix()
        seen = rec.cameras[1].img_from_cam(points @ pose[:, :3].T + pose[:, 3])
        track.append(np.arange(len(points)))
        view.append(np.full(len(points), v))
        xy.append(seen + rng.normal(0, noise, seen.shape))
    return StarTracks(names, np.concatenate(track), np.concatenate(view), np.concatenate(xy))
