"""Point-cloud pictures by z-buffered splatting (no OpenGL needed)."""
from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """World-to-camera (4, 4) of a camera at ``eye`` looking at ``target`` (x right, y down, z forward)."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-8:
        x = np.cross(z, np.array([0.0, 1.0, 0.0]))
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    e = np.eye(4)
    e[:3, :3] = np.stack([x, y, z])
    e[:3, 3] = -e[:3, :3] @ eye
    return e


def orbit_cameras(points: np.ndarray, count: int = 3, elevation_deg: float = 35.0, distance: float = 2.2,
                  up: Optional[np.ndarray] = None) -> List[np.ndarray]:
    """``count`` extrinsics circling the cloud's centre, at ``distance`` x its robust radius."""
    centre = np.median(points, axis=0)
    radius = np.percentile(np.linalg.norm(points - centre, axis=1), 95) + 1e-9
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    a = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(a) < 1e-6:
        a = np.cross(up, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(up, a)
    el = np.radians(elevation_deg)
    cams = []
    for i in range(count):
        az = 2 * np.pi * i / count + np.pi / 6
        direction = np.cos(el) * (np.cos(az) * a + np.sin(az) * b) + np.sin(el) * up
        cams.append(look_at(centre + distance * radius * direction, centre, up))
    return cams


def render_cloud(points: np.ndarray, colors: np.ndarray, extrinsic: np.ndarray,
                 size: Tuple[int, int] = (480, 640), fov_deg: float = 40.0, point_px: int = 2,
                 background: int = 255) -> np.ndarray:
    """Render ``points`` (N, 3) with ``colors`` (N, 3) uint8 seen by ``extrinsic``: (H, W, 3) uint8.

    Nearest point wins per pixel; each point covers ``point_px`` x ``point_px`` pixels.
    """
    h, w = size
    f = 0.5 * w / np.tan(np.radians(fov_deg) / 2)
    cam = points @ extrinsic[:3, :3].T + extrinsic[:3, 3]
    front = cam[:, 2] > 1e-6
    cam, col = cam[front], colors[front]
    u = f * cam[:, 0] / cam[:, 2] + w / 2
    v = f * cam[:, 1] / cam[:, 2] + h / 2
    order = np.argsort(-cam[:, 2])  # far first: nearer points overwrite them
    u, v, col = u[order], v[order], col[order]
    image = np.full((h, w, 3), background, np.uint8)
    # shade by depth a little so shapes read without normals
    z = cam[order, 2]
    shade = 1.0 - 0.35 * (z - z.min()) / (np.ptp(z) + 1e-9)
    col = np.clip(col.astype(np.float32) * shade[:, None], 0, 255).astype(np.uint8)
    for dy in range(point_px):
        for dx in range(point_px):
            ui = np.floor(u).astype(np.int64) + dx
            vi = np.floor(v).astype(np.int64) + dy
            ok = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
            image[vi[ok], ui[ok]] = col[ok]
    return image


__all__ = ["look_at", "orbit_cameras", "render_cloud"]
