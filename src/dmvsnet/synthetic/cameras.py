"""Pinhole cameras and the rigs that place them (DTU-like cap, walk-around ring, dome).

Conventions (the project's): x = column, y = row, pixel centres at integers; the extrinsic maps world to
camera (x_cam = R x_world + t), camera x right, y down, z forward; depth = z in the camera frame.
World: z up, the ground plane is z = 0, the objects stand around the origin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.synthetic.options import SynthOptions


@dataclass
class Camera:
    """``intrinsic`` (3, 3) and ``extrinsic`` (4, 4, world-to-camera), both float64, for an image of
    ``height`` x ``width`` pixels."""

    intrinsic: np.ndarray
    extrinsic: np.ndarray
    height: int
    width: int

    @property
    def rotation(self) -> np.ndarray:
        return self.extrinsic[:3, :3]

    @property
    def translation(self) -> np.ndarray:
        return self.extrinsic[:3, 3]

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates."""
        return -self.rotation.T @ self.translation

    def pixel_directions(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """World ray directions (N, 3) through pixel coordinates ``xs``, ``ys`` (N,), scaled so that their
        camera-frame z is 1: a hit at ray parameter t then has depth t."""
        # Element-wise arithmetic only (no BLAS): the same pixel gives bit-identical rays whatever the
        # batch, which keeps the raw DTU depth and the image-resolution depth exactly consistent.
        xs = np.asarray(xs, dtype=np.float64).ravel()
        ys = np.asarray(ys, dtype=np.float64).ravel()
        K, R = self.intrinsic, self.rotation
        yc = (ys - K[1, 2]) / K[1, 1]
        xc = (xs - K[0, 2] - K[0, 1] * yc) / K[0, 0]
        return xc[:, None] * R[0] + yc[:, None] * R[1] + R[2]

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """World points (N, 3) of the valid (> 0) pixels of a z-depth map (H, W), in row-major order."""
        ys, xs = np.nonzero(depth > 0)
        return self.center + depth[ys, xs, None].astype(np.float64) * self.pixel_directions(xs, ys)

    def grid_directions(self) -> np.ndarray:
        """(H*W, 3) directions through every pixel centre, row-major."""
        ys, xs = np.mgrid[0:self.height, 0:self.width]
        return self.pixel_directions(xs, ys)

    def project(self, points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project world points (N, 3): ``(x, y, z)`` pixel coordinates and depths, each (N,)."""
        p = np.asarray(points, dtype=np.float64)
        R, t, K = self.rotation, self.translation, self.intrinsic
        # Explicit per-row arithmetic: numpy's (N, 3) @ (3, 3) with a transposed operand is ~10x slower.
        xc, yc, z = (p[:, 0] * R[i, 0] + p[:, 1] * R[i, 1] + p[:, 2] * R[i, 2] + t[i] for i in range(3))
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (K[0, 0] * xc + K[0, 1] * yc) / z + K[0, 2]
            y = K[1, 1] * yc / z + K[1, 2]
        return x, y, z

    def depth_along(self, directions: np.ndarray) -> np.ndarray:
        """Camera-frame z (N,) of world ``directions`` (N, 3)."""
        d = np.asarray(directions, dtype=np.float64)
        r = self.rotation[2]
        return d[:, 0] * r[0] + d[:, 1] * r[1] + d[:, 2] * r[2]

    def in_image(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        """True where projections fall inside the image (pixel cells around the integer centres)."""
        return (z > 0) & (x >= -0.5) & (y >= -0.5) & (x < self.width - 0.5) & (y < self.height - 0.5)


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0), roll_deg: float = 0.0) -> np.ndarray:
    """World-to-camera (4, 4) for a camera at ``eye`` looking at ``target`` with image up towards ``up``."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(right) < 1e-9:  # looking straight along `up`: any perpendicular will do
        right = np.cross(forward, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    c, s = math.cos(math.radians(roll_deg)), math.sin(math.radians(roll_deg))
    right, down = c * right + s * down, -s * right + c * down
    E = np.eye(4)
    E[:3, :3] = np.stack([right, down, forward])
    E[:3, 3] = -E[:3, :3] @ eye
    return E


def intrinsics(height: int, width: int, focal_scale: float, principal_offset=(0.0, 0.0)) -> np.ndarray:
    """(3, 3) K with fx = fy = focal_scale * width and the principal point near the image centre."""
    f = focal_scale * width
    cx = (width - 1) / 2.0 + principal_offset[0] * width
    cy = (height - 1) / 2.0 + principal_offset[1] * height
    return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])


def _row_counts(num_views: int, elevations: np.ndarray) -> List[int]:
    """Split ``num_views`` over rows in proportion to the circumference of each row (cos elevation)."""
    rows = len(elevations)
    weights = np.cos(np.radians(elevations))
    share = weights / weights.sum() * (num_views - rows)
    counts = np.floor(share).astype(int) + 1  # every row gets at least one view
    rest = num_views - counts.sum()
    for i in np.argsort(-(share - np.floor(share)), kind="stable")[:rest]:
        counts[i] += 1
    return counts.tolist()


def rig_angles(options: SynthOptions) -> Tuple[np.ndarray, np.ndarray]:
    """Nominal (azimuth, elevation) in degrees for each view, in acquisition order (serpentine rows)."""
    v = options.num_views
    lo, hi = options.elevation
    if options.rig == "ring":
        k = np.arange(v)
        azimuth = 360.0 * k / v
        elevation = (lo + hi) / 2 + (hi - lo) / 2 * np.sin(4 * np.pi * k / v)  # two gentle waves per loop
        return azimuth, elevation
    num_rows = max(1, min(v, round(math.sqrt(v / 1.4)) if options.rig == "cap" else round(v / 12)))
    row_elev = np.linspace(lo, hi, num_rows) if num_rows > 1 else np.array([(lo + hi) / 2])
    az, el = [], []
    for r, (e, c) in enumerate(zip(row_elev, _row_counts(v, row_elev))):
        if options.rig == "cap":
            span = options.azimuth_span * math.cos(math.radians(e)) / math.cos(math.radians(lo))
            a = np.linspace(-span / 2, span / 2, c) if c > 1 else np.zeros(1)
            a = a[::-1] if r % 2 else a  # serpentine, like a robot arm sweeping rows
        else:
            a = 360.0 * (np.arange(c) + 0.5 * (r % 2)) / c
        az.append(a - 90.0 if options.rig == "cap" else a)
        el.append(np.full(c, e))
    return np.concatenate(az), np.concatenate(el)


def make_rig(options: SynthOptions, rng: np.random.Generator) -> List[Camera]:
    """Cameras of the rig in ``options`` with small pose jitter drawn from ``rng`` (scaled by rig_jitter)."""
    azimuth, elevation = rig_angles(options)
    j = options.rig_jitter
    n = len(azimuth)
    azimuth = azimuth + rng.normal(0.0, 1.0 * j, n)
    elevation = elevation + rng.normal(0.0, 1.0 * j, n)
    distance = options.distance * (1.0 + np.clip(rng.normal(0.0, 0.03 * j, n), -0.08, 0.08))
    target = np.array([0.0, 0.0, 0.35 * options.object_size[1]])
    targets = target + rng.normal(0.0, 4.0 * j, (n, 3))
    rolls = rng.normal(0.0, 1.0 * j, n)
    K = intrinsics(options.height, options.width, options.focal_scale, options.principal_offset)
    cams = []
    for a, e, d, t, roll in zip(np.radians(azimuth), np.radians(elevation), distance, targets, rolls):
        eye = t + d * np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        cams.append(Camera(K.copy(), look_at(eye, t, roll_deg=roll), options.height, options.width))
    return cams


@dataclass(frozen=True)
class RawLayout:
    """DTU's "raw" depth resolution and the crop the reference loader takes from it.

    The loader halves the raw map with nearest-neighbour sampling (keeping raw pixel (2y, 2x)) and crops
    ``height`` x ``width`` starting at (start_h, start_w); DTU: 1200x1600 raw for 512x640 images.
    """

    raw_height: int
    raw_width: int
    start_h: int
    start_w: int


def dtu_raw_layout(height: int, width: int) -> RawLayout:
    """Raw size in DTU's proportions: raw/2 = image + 2 * round(44 * H / 512) (rows), 80 * W / 640 (cols)."""
    pad_h = math.floor(44.0 * height / 512.0 + 0.5)
    pad_w = math.floor(80.0 * width / 640.0 + 0.5)
    return RawLayout(2 * (height + 2 * pad_h), 2 * (width + 2 * pad_w), pad_h, pad_w)


def dtu_raw_intrinsic(intrinsic: np.ndarray, layout: RawLayout) -> np.ndarray:
    """K_raw = diag(2, 2, 1) @ (K shifted by the crop): raw pixel (2(x + start_w), 2(y + start_h)) sees
    along image pixel (x, y)'s ray."""
    shifted = np.array(intrinsic, dtype=np.float64)
    shifted[0, 2] += layout.start_w
    shifted[1, 2] += layout.start_h
    return scaled_intrinsics(shifted, 2.0)


def raw_pixel_coordinates(layout: RawLayout) -> Tuple[np.ndarray, np.ndarray]:
    """Image-frame coordinates (x, y) of every raw pixel, row-major (H_raw*W_raw,) each.

    Raw pixel (u, v) is image point (u / 2 - start_w, v / 2 - start_h); evaluated through the image camera,
    the raw pixels the loader keeps get bit-identical rays to the image pixels.
    """
    v, u = np.mgrid[0:layout.raw_height, 0:layout.raw_width]
    return (u / 2.0 - layout.start_w).ravel(), (v / 2.0 - layout.start_h).ravel()


__all__ = ["Camera", "look_at", "intrinsics", "rig_angles", "make_rig", "RawLayout", "dtu_raw_layout",
           "dtu_raw_intrinsic", "raw_pixel_coordinates"]
