"""The consistency round trip as compiled loops (CPU).

Computes what :func:`~dmvsnet.fusion.consistency.reproject` and the checks after it compute in one
pass over the candidate pixels per source view, with every intermediate in registers: the torch
version makes about twenty passes over ``(S, N)`` arrays per batch of source views, which on a CPU is
memory-bound. Per-pixel arithmetic is float64 here (float32 in the torch version), so a pixel whose
error lies within float32 rounding of a threshold may decide differently; nothing else differs.
Numba compiles the loop on first use and caches it on disk.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from typing import Hashable, Optional, Sequence, Tuple

import numba
import numpy as np

from dmvsnet.compiled_threads import compiled_threads

# Dynamic check levels i = 2..10 (see consistency.dynamic_levels).
_LEVELS = 9


_JIT = dict(cache=True, error_model="numpy")  # numpy error model: x / 0 -> inf, as in the torch version


@numba.njit(inline="always", **_JIT)
def _round_trip_pixel(flat, width, d, ma, mb, img, quantize):
    """Round trip of reference pixel ``flat`` (row-major index, rows of ``width`` (float)) at depth
    ``d`` through one source view -> (reprojected depth, dist^2 px^2, |depth diff|, parallax px).

    ``ma``/``mb``: the 12 coefficients of [A | a] and [B | b] (row-major); ``img``: the source depth
    map with a one-pixel zero border, so every bilinear tap of a position inside (-1, W) x (-1, H) is
    a valid load and the loop has no data-dependent branch (the compiler vectorises it). Taps on the
    border read 0, like grid_sample's zero padding.
    """
    # row and column in floating point (integer division would stop the loop vectorising); exact, as
    # (flat + 0.5) / width is at least 0.5 / width away from an integer
    f = np.float64(flat)
    y = math.floor((f + 0.5) / width)
    x = f - y * width
    h = img.shape[0] - 2
    w = img.shape[1] - 2
    ux = ma[0] * x + ma[1] * y + ma[2]
    uy = ma[4] * x + ma[5] * y + ma[6]
    uz = ma[8] * x + ma[9] * y + ma[10]
    iw = 1.0 / (uz * d + ma[11])
    xs = (ux * d + ma[3]) * iw
    ys = (uy * d + ma[7]) * iw
    # parallax: how far the source position moves per unit of log depth, |d x_src / d ln d| (pixels)
    px = (ux - xs * uz) * iw * d
    py = (uy - ys * uz) * iw * d
    if quantize:
        # OpenCV remap (how the dynamic check was defined): float32 maps, rounded to 1/32 pixel (half
        # to even); the quantised position is used for sampling only
        xq = np.rint(np.float64(np.float32(xs)) * 32) / 32
        yq = np.rint(np.float64(np.float32(ys)) * 32) / 32
    else:
        xq = xs
        yq = ys
    inside = (xq > -1.0) & (yq > -1.0) & (xq < w) & (yq < h)  # False for NaN
    xq = xq if inside else 0.0
    yq = yq if inside else 0.0
    x0 = math.floor(xq)
    y0 = math.floor(yq)
    fx = xq - x0
    fy = yq - y0
    ix = int(x0) + 1
    iy = int(y0) + 1
    top = img[iy, ix] + fx * (img[iy, ix + 1] - img[iy, ix])
    bottom = img[iy + 1, ix] + fx * (img[iy + 1, ix + 1] - img[iy + 1, ix])
    ds = top + fy * (bottom - top) if inside else 0.0
    z = (mb[8] * xs + mb[9] * ys + mb[10]) * ds + mb[11]
    iz = 1.0 / z
    dx = ((mb[0] * xs + mb[1] * ys + mb[2]) * ds + mb[3]) * iz - x
    dy = ((mb[4] * xs + mb[5] * ys + mb[6]) * ds + mb[7]) * iz - y
    return z, dx * dx + dy * dy, abs(z - d), math.sqrt(px * px + py * py)


@numba.njit(inline="always", **_JIT)
def depth_tolerance(rel, disparity, rel_max, parallax):
    """Relative depth difference a round trip may show: ``rel``, or where ``disparity`` > 0 the depth
    error a ``disparity``-pixel matching error causes through this pair's ``parallax`` (pixels per
    unit of log depth), at least ``rel`` and at most ``rel_max`` (a pair with no parallax says nothing
    about depth; NaN parallax gives ``rel_max``)."""
    if disparity <= 0.0:
        return rel
    t = disparity / parallax if parallax > 0.0 else rel_max
    return min(rel_max, max(rel, t))


@numba.njit(inline="always", **_JIT)
def _coefficients(m):
    """(3, 4) matrix -> tuple of its 12 entries, so they live in registers across the pixel loop."""
    return (m[0, 0], m[0, 1], m[0, 2], m[0, 3], m[1, 0], m[1, 1], m[1, 2], m[1, 3],
            m[2, 0], m[2, 1], m[2, 2], m[2, 3])


@numba.njit(inline="always", **_JIT)
def _source(a, b, pool, slots, s):
    """Source view s: both legs' coefficients and its padded depth map."""
    return _coefficients(a[s]), _coefficients(b[s]), pool[slots[s]]


@numba.njit(parallel=True, **_JIT)
def _vanilla(pixels, width, d_ref, a, b, pool, slots, pix2, rel, disparity, rel_max, count, depth_sum):
    """Vanilla check of every candidate pixel (flat index ``pixels`` (N,) in rows of ``width``, depth
    ``d_ref`` (N,)) against every source view s (``a[s]``, ``b[s]`` (3, 4), padded depth
    ``pool[slots[s]]``), relative depth tolerance by :func:`depth_tolerance`; accumulates ``count``
    and ``depth_sum`` (N,) in place."""
    # Source views outermost: neighbouring pixels then read neighbouring source depths (cache-friendly).
    for s in range(a.shape[0]):
        ma, mb, img = _source(a, b, pool, slots, s)
        for k in numba.prange(pixels.shape[0]):
            d = np.float64(d_ref[k])
            z, dist2, diff, parallax = _round_trip_pixel(pixels[k], width, d, ma, mb, img, False)
            ok = (dist2 < pix2) & (diff < depth_tolerance(rel, disparity, rel_max, parallax) * d)
            count[k] += ok
            depth_sum[k] += z if ok else 0.0


@numba.njit(inline="always", **_JIT)
def _passes(dist2, diff, d, level, dist_base, rel_base):
    """Dynamic level ``level`` (2..10): dist < level * dist_base and diff < level * rel_base * d."""
    t = level * dist_base
    return (dist2 < t * t) & (diff < (level * rel_base) * d)


@numba.njit(inline="always", **_JIT)
def _tightest_level(dist2, diff, d, dist_base, rel_base):
    """The smallest passing level in 2..10, or 11 if none passes (also for NaN errors). The levels
    are nested, so it follows from the two ratios; the exact tests then correct a rounding slip."""
    if not _passes(dist2, diff, d, 10, dist_base, rel_base):
        return 11
    guess = max(math.floor(math.sqrt(dist2) / dist_base), math.floor(diff / (rel_base * d))) + 1
    level = np.int64(min(max(guess, 2.0), 10.0))
    if level > 2 and _passes(dist2, diff, d, level - 1, dist_base, rel_base):
        level -= 1
    elif not _passes(dist2, diff, d, level, dist_base, rel_base):
        level += 1
    return level


# _INCREMENT[level]: one count in the 7-bit field of every level >= ``level`` (fields i = level - 2)
_INCREMENT = np.array([0, 0] + [sum(1 << (7 * i) for i in range(j, _LEVELS)) for j in range(_LEVELS)] + [0],
                      dtype=np.int64)
_MAX_SOURCES = 127  # a 7-bit field counts at most this many source views


@numba.njit(parallel=True, **_JIT)
def _dynamic(pixels, width, d_ref, a, b, pool, slots, dist_base, rel_base, count, depth_sum, packed):
    """Dynamic check, as :func:`_vanilla`; accumulates ``count``/``depth_sum`` over the views passing
    the loosest level and, in ``packed`` (N,) int64, the passes of levels i = 2..10 as 7-bit fields
    (at most 127 source views per call)."""
    for s in range(a.shape[0]):
        ma, mb, img = _source(a, b, pool, slots, s)
        for k in numba.prange(pixels.shape[0]):
            d = np.float64(d_ref[k])
            z, dist2, diff, _ = _round_trip_pixel(pixels[k], width, d, ma, mb, img, True)
            level = _tightest_level(dist2, diff, d, dist_base, rel_base)
            packed[k] += _INCREMENT[level]
            ok = level <= 10
            count[k] += ok
            depth_sum[k] += z if ok else 0.0


class PaddedDepths:
    """Source depth maps with a one-pixel zero border, kept in one ``(capacity, H + 2, W + 2)`` float32
    array so a reference view's sources are passed to the kernels without copying them per view.

    Slots are reused least-recently-used. A slot is found by the key its view was given (a view id,
    which names the same depth for the whole of one fusion, even when a view cache has dropped and
    reloaded the view), or else by the view object's identity, in which case the slot holds the
    object so that identity cannot pass to another view while it is resident.
    """

    def __init__(self, capacity: int = 16):
        self.capacity = capacity
        self.pool: Optional[np.ndarray] = None
        self._slots: "OrderedDict[object, Tuple[object, int]]" = OrderedDict()

    def slots(self, views, keys: Optional[Sequence[Hashable]] = None) -> np.ndarray:
        """Slot index per view of ``views`` (all resident at once), loading the missing ones;
        ``keys``: one per view (default: the views' identity)."""
        views = list(views)
        keys = [("id", id(v)) for v in views] if keys is None else [("key", k) for k in keys]
        shape = views[0].depth.shape
        if self.pool is None or self.pool.shape[1:] != (shape[0] + 2, shape[1] + 2) \
                or len(self.pool) < len(views):
            self.pool = np.zeros((max(self.capacity, len(views)), shape[0] + 2, shape[1] + 2), np.float32)
            self._slots.clear()
        wanted = set(keys)
        out = np.empty(len(views), np.int64)
        for i, (v, key) in enumerate(zip(views, keys)):
            entry = self._slots.get(key)
            if entry is not None and (key[0] == "key" or entry[0] is v):
                self._slots.move_to_end(key)
                out[i] = entry[1]
                continue
            if len(self._slots) < len(self.pool):
                slot = len(self._slots)
            else:  # evict the least recently used view that this call does not need
                victim = next(k for k in self._slots if k not in wanted)
                slot = self._slots.pop(victim)[1]
            self.pool[slot, 1:-1, 1:-1] = v.depth
            self._slots[key] = (v if key[0] == "id" else None, slot)
            out[i] = slot
        return out


def pad_depths(depths) -> np.ndarray:
    """``(S, H, W)`` depth maps -> ``(S, H + 2, W + 2)`` float32 with a zero border."""
    depths = [np.asarray(d) for d in depths]
    h, w = depths[0].shape
    out = np.zeros((len(depths), h + 2, w + 2), np.float32)
    for i, d in enumerate(depths):
        out[i, 1:-1, 1:-1] = d
    return out


def round_trip(pixels: np.ndarray, width: int, d_ref: np.ndarray, a: np.ndarray, b: np.ndarray,
               pool: np.ndarray, slots: Optional[np.ndarray] = None, *, dynamic: bool, pix_thresh: float,
               rel_thresh: float, dist_base: float, rel_base: float, disparity_px: float = 0.0,
               max_rel_thresh: float = 1.0, threads: Optional[int] = None
               ) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """Consistency of N reference pixels against S source views.

    Args:
        pixels: ``(N,)`` flat indices (row-major, rows of ``width``) of the candidate reference pixels;
        d_ref: ``(N,)`` their depths.
        a: ``(S, 3, 4)`` reference pixel * depth -> source homogeneous pixel (``[A | a]``);
        b: ``(S, 3, 4)`` the way back.
        pool: ``(P, H + 2, W + 2)`` zero-bordered source depths (:func:`pad_depths` or
            :class:`PaddedDepths`); slots: ``(S,)`` the pool entry of each source view (default 0..S-1).
        dynamic: the dynamic check (with OpenCV's 1/32-pixel sampling), else vanilla.
        disparity_px, max_rel_thresh: the vanilla check's depth tolerance follows each pair's parallax
            (:func:`depth_tolerance`); 0: the fixed ``rel_thresh``.
        threads: worker threads (default: :func:`~dmvsnet.compiled_threads.compiled_threads`).
    Returns:
        ``count`` (N,) int32, ``depth_sum`` (N,) float64 over the consistent views, and ``level_counts``
        (9, N) int32 for the dynamic check (else None).
    """
    n = len(pixels)
    count = np.zeros(n, np.int32)
    depth_sum = np.zeros(n, np.float64)
    levels = np.zeros((_LEVELS, n), np.int32) if dynamic else None
    slots = np.arange(len(a), dtype=np.int64) if slots is None else np.ascontiguousarray(slots, np.int64)
    if n and len(a):
        pixels, d_ref = np.ascontiguousarray(pixels, np.int64), np.ascontiguousarray(d_ref, np.float32)
        a, b = np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64)
        pool = np.ascontiguousarray(pool, np.float32)
        with compiled_threads(threads):
            if dynamic:
                for s0 in range(0, len(a), _MAX_SOURCES):
                    packed = np.zeros(n, np.int64)
                    part = slice(s0, s0 + _MAX_SOURCES)
                    _dynamic(pixels, float(width), d_ref, a[part], b[part], pool, slots[part],
                             float(dist_base), float(rel_base), count, depth_sum, packed)
                    for i in range(_LEVELS):
                        levels[i] += ((packed >> (7 * i)) & 127).astype(np.int32)
            else:
                _vanilla(pixels, float(width), d_ref, a, b, pool, slots, float(pix_thresh) ** 2,
                         float(rel_thresh), float(disparity_px), float(max_rel_thresh), count, depth_sum)
    return count, depth_sum, levels


@numba.njit(parallel=True, **_JIT)
def _lift(kept, width, depth, m, out):
    for i in numba.prange(kept.shape[0]):
        y = kept[i] // width
        x = kept[i] - y * width
        d = np.float64(depth[i])
        for j in range(3):
            out[i, j] = (m[j, 0] * x + m[j, 1] * y + m[j, 2]) * d + m[j, 3]


def lift_pixels(kept: np.ndarray, width: int, depth: np.ndarray, pixel_to_world: np.ndarray) -> np.ndarray:
    """World points ``(M, 3)`` of pixels ``kept`` (flat indices, row-major with ``width``) at ``depth``
    (M,), with ``pixel_to_world`` (3, 4): ``X = M[:, :3] (x, y, 1) d + M[:, 3]``; computed in float64,
    stored as float32 (the precision of the PLY written, and of the reference's clouds)."""
    out = np.empty((len(kept), 3), np.float32)
    if len(kept):
        _lift(np.ascontiguousarray(kept, np.int64), int(width), np.ascontiguousarray(depth, np.float32),
              np.ascontiguousarray(pixel_to_world, np.float64), out)
    return out


__all__ = ["round_trip", "pad_depths", "PaddedDepths", "lift_pixels"]
