"""Surface normals of fused points from the local geometry of the reference depth map.

At a kept pixel ``(x, y)`` the depth map is back-projected at its neighbours ``step`` pixels away;
the normal is the cross product of the horizontal and the vertical difference
``(X(x + s, y) - X(x - s, y)) x (X(x, y + s) - X(x, y - s))``, turned to face the camera that saw the
point (a depth map only shows surfaces facing its camera, and Poisson reconstruction needs normals
oriented consistently, not only lines).

Central differences skip the pixel itself, so both ends of a difference lie on the same square of
DMVSNet's checkerboard of dual depths (minimum where ``x % 2 == y % 2``, maximum elsewhere, the
depth oscillating around the surface): the oscillation cancels instead of tilting every normal. A
neighbour that is missing (no depth) or across a depth edge (its depth differs by more than
``max_jump`` of the centre's per pixel of step) is replaced by the centre (a one-sided difference);
with neither, the step is halved; with no neighbour on an axis even 1 pixel away the normal is the
direction to the camera, the one thing known.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from dmvsnet.compiled_threads import compiled_threads

# 4 px: on the demo's scene, against the normals of its exact depth maps (docs/mesh.md), the median
# angle error is 16.5 deg at 1 px, 10.7 at 2, 6.8 at 4, 5.1 at 8, while the mean and the share within
# 30 deg are best at 4 (12.7 deg, 90 %): wider steps average noise but round off edges
NORMAL_STEP = 4
# relative depth change per pixel of step beyond which a neighbour is across an edge: a surface seen
# at 80 degrees changes depth by tan(80) / f per pixel, 2 % at f = 300 px; 5 % leaves margin for that
MAX_JUMP = 0.05

_JIT = dict(cache=True, error_model="numpy")


@numba.njit(inline="always", **_JIT)
def _neighbour(depth, x, y, dc, max_jump, step):
    """Depth at ``(x, y)``, or 0 when outside the map, missing, or across an edge from ``dc``."""
    h, w = depth.shape
    if x < 0 or y < 0 or x >= w or y >= h:
        return 0.0
    d = np.float64(depth[y, x])
    if d <= 0.0 or abs(d - dc) > max_jump * step * dc:
        return 0.0
    return d


@numba.njit(inline="always", **_JIT)
def _tangent(depth, m, x, y, dx, dy, dc, step, max_jump):
    """Difference of the back-projected neighbours along (dx, dy) -> (tx, ty, tz, ok); with neither
    neighbour ``step`` pixels away (a border, a hole), the step is halved down to 1."""
    dp = dm = 0.0
    while step >= 1:
        dp = _neighbour(depth, x + dx * step, y + dy * step, dc, max_jump, step)
        dm = _neighbour(depth, x - dx * step, y - dy * step, dc, max_jump, step)
        if dp > 0.0 or dm > 0.0:
            break
        step //= 2
    if dp == 0.0 and dm == 0.0:
        return 0.0, 0.0, 0.0, False
    # the two ends: a neighbour's pixel offset and depth, or the centre's where it is missing
    op = np.float64(step) if dp > 0.0 else 0.0
    om = -np.float64(step) if dm > 0.0 else 0.0
    d_plus = dp if dp > 0.0 else dc
    d_minus = dm if dm > 0.0 else dc
    # X = M (x, y, 1) d + t; the translation cancels in the difference
    r0 = m[0, 0] * x + m[0, 1] * y + m[0, 2]
    r1 = m[1, 0] * x + m[1, 1] * y + m[1, 2]
    r2 = m[2, 0] * x + m[2, 1] * y + m[2, 2]
    s0 = m[0, 0] * dx + m[0, 1] * dy
    s1 = m[1, 0] * dx + m[1, 1] * dy
    s2 = m[2, 0] * dx + m[2, 1] * dy
    return ((r0 + s0 * op) * d_plus - (r0 + s0 * om) * d_minus,
            (r1 + s1 * op) * d_plus - (r1 + s1 * om) * d_minus,
            (r2 + s2 * op) * d_plus - (r2 + s2 * om) * d_minus, True)


@numba.njit(parallel=True, **_JIT)
def _normals(kept, width, depth, m, centre, points, step, max_jump, out):
    for i in numba.prange(kept.shape[0]):
        y = kept[i] // width
        x = kept[i] - y * width
        vx = centre[0] - points[i, 0]
        vy = centre[1] - points[i, 1]
        vz = centre[2] - points[i, 2]
        dc = np.float64(depth[y, x])
        ax, ay, az, ok_x = _tangent(depth, m, x, y, 1, 0, dc, step, max_jump)
        bx, by, bz, ok_y = _tangent(depth, m, x, y, 0, 1, dc, step, max_jump)
        nx = ay * bz - az * by
        ny = az * bx - ax * bz
        nz = ax * by - ay * bx
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not (ok_x and ok_y and dc > 0.0 and norm > 0.0):
            nx, ny, nz = vx, vy, vz  # no surface around it: the direction it was seen from
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        elif nx * vx + ny * vy + nz * vz < 0.0:
            norm = -norm  # towards the camera
        norm = norm if norm != 0.0 else 1.0
        out[i, 0] = nx / norm
        out[i, 1] = ny / norm
        out[i, 2] = nz / norm


def depth_normals(kept: np.ndarray, depth: np.ndarray, pixel_to_world: np.ndarray, centre: np.ndarray,
                  points: np.ndarray, step: int = NORMAL_STEP, max_jump: float = MAX_JUMP) -> np.ndarray:
    """Unit normals ``(M, 3)`` float32 of the pixels ``kept`` (flat indices, row-major) of ``depth``.

    Args:
        kept: ``(M,)`` flat pixel indices into ``depth`` ``(H, W)`` (0: no depth).
        pixel_to_world: ``(3, 4)``, ``X = M[:, :3] (x, y, 1) d + M[:, 3]`` (as
            :func:`~dmvsnet.fusion.round_trip.lift_pixels`).
        centre: ``(3,)`` the camera centre in world coordinates; every normal faces it.
        points: ``(M, 3)`` the world points of ``kept`` (the direction to the camera is taken from them).
        step: pixels between the centre and each neighbour; max_jump: the edge test (module docstring).
    """
    depth = np.ascontiguousarray(depth, np.float32)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    if points.shape != (len(kept), 3):
        raise ValueError(f"points must be ({len(kept)}, 3), got {points.shape}")
    out = np.empty((len(kept), 3), np.float32)
    if len(kept):
        with compiled_threads(None):
            _normals(np.ascontiguousarray(kept, np.int64), int(depth.shape[1]), depth,
                     np.ascontiguousarray(pixel_to_world, np.float64), np.asarray(centre, np.float64),
                     np.ascontiguousarray(points, np.float64), int(step), float(max_jump), out)
    return out


__all__ = ["depth_normals", "NORMAL_STEP", "MAX_JUMP"]
