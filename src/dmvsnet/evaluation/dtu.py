"""The DTU point-cloud protocol (accuracy, completeness, overall), computed as the official scripts do.

Steps for one scan (``BaseEvalMain_web`` / ``PointCompareMain`` / ``MaxDistCP`` / ``ComputeStat_web``):

1. Reduce the cloud greedily to ``min_dist`` = 0.2 mm spacing (:mod:`dmvsnet.evaluation.downsample`).
2. Nearest-neighbour distances, data to STL and STL to data. The scripts search in 60 mm blocks tiled
   from ``BB`` min: a point outside ``[BB_min, BB_min + (floor((BB_max - BB_min) / 60) + 1) * 60)`` on
   any axis keeps the initial distance 60, and any distance beyond 60 is at least 60. Both are
   reproduced. Only distances below 20 are ever used, so only points that count (masked data, STL
   above the plane) are searched, and only within 20 mm (:mod:`~dmvsnet.evaluation.bounded_nn`);
   the others are capped at 20. Error clouds search every point, within 20 mm.
3. Data points in the observation mask: voxel ``round((p - BB_min) / Res) + 1`` (MATLAB rounding, half
   away from zero; 1-based) inside the mask array and set.
4. STL points above the ground plane: ``P . [x y z 1] > 0``.
5. Accuracy = mean data-to-STL distance over masked data points with distance < 20 mm; completeness =
   mean STL-to-data distance over STL points above the plane with distance < 20 mm; overall = their
   mean. Over several scans the means of the per-scan values are reported (overall = mean of the two).
"""
from __future__ import annotations

import logging
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numba
import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.evaluation.bounded_nn import bounded_nearest
from dmvsnet.evaluation.downsample import reduce_points, visiting_order
from dmvsnet.evaluation.dtu_assets import DTUAssets, dtu_asset_files, load_dtu_assets
from dmvsnet.evaluation.reference_index import ReferenceIndex, cached_reference_index
from dmvsnet.io.ply import read_ply, write_ply
from dmvsnet.options import Options
from dmvsnet.compiled_threads import compiled_threads

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DTUEvalOptions(Options):
    """Settings of the DTU protocol; :meth:`dtu` is the official one (the defaults)."""

    PREFIX = "evaluate dtu"

    min_dist: float = 0.2     # reduction spacing (mm)
    patch: float = 60.0       # block size and distance cap of the NN search (mm)
    max_dist: float = 20.0    # outlier threshold: distances >= this are ignored (mm)
    margin: int = 10          # the mask file ObsMask{scan}_{margin}.mat
    seed: Optional[int] = 0   # visiting order of the reduction (seeded permutation); None = file order

    @classmethod
    def dtu(cls, **changes) -> "DTUEvalOptions":
        return cls(**changes)

    def check(self) -> "DTUEvalOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        for name in ("min_dist", "patch", "max_dist"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                self.fail(f"{name} must be a positive distance in mm, got {value!r}")
        if self.max_dist > self.patch:
            self.fail(f"max_dist ({self.max_dist}) cannot exceed patch ({self.patch})")
        self.require_int("seed", at_least=0, optional=True)
        return self


@dataclass
class DTUDistances:
    """Per-point results of one scan (for error clouds): reduced data points and both distance sets."""

    data: np.ndarray          # (N, 3) reduced data points
    data_dist: np.ndarray     # (N,) distance to the STL (capped at ``max_dist``)
    data_in_mask: np.ndarray  # (N,) bool
    stl: np.ndarray           # (M, 3)
    stl_dist: np.ndarray      # (M,) distance to the reduced data (capped at ``max_dist``)
    stl_above: np.ndarray     # (M,) bool


@dataclass
class DTUScanResult:
    """Accuracy, completeness and overall (mm) of one scan, with the point counts behind them."""

    scan: int
    accuracy: float
    completeness: float
    overall: float
    accuracy_median: float
    completeness_median: float
    num_points: int        # input points
    num_reduced: int       # after the 0.2 mm reduction
    num_accuracy: int      # reduced points in the mask and within max_dist of the STL
    num_completeness: int  # STL points above the plane and within max_dist of the data
    ply: str = ""
    details: Optional[DTUDistances] = field(default=None, repr=False)

    def row(self) -> dict:
        """Scalar fields only (for tables, CSV and JSON)."""
        d = asdict(self)
        d.pop("details")
        return d


@numba.njit(inline="always", cache=True)
def _round_half_away(x):
    lower = np.floor(x)
    frac = x - lower  # exact in binary floating point
    return lower + 1.0 if (frac > 0.5 or (frac == 0.5 and x > 0)) else lower


def matlab_round(x) -> np.ndarray:
    """MATLAB ``round``: to the nearest integer, halves away from zero (NumPy rounds halves to even).

    The compiled passes inline :func:`_round_half_away`; this NumPy twin (same floating-point steps)
    serves the rest, since a compiled ufunc is built eagerly at import, which costs the command more
    than it ever saves.
    """
    x = np.asarray(x, dtype=np.float64)
    lower = np.floor(x)
    frac = x - lower
    return np.where((frac > 0.5) | ((frac == 0.5) & (x > 0)), lower + 1.0, lower)


def patch_cover(points: np.ndarray, bb: np.ndarray, patch: float) -> np.ndarray:
    """(N,) bool: points inside the union of the ``patch``-sized search blocks tiled from ``bb[0]``.

    Per axis the blocks are ``[lo_k, lo_k + patch)`` with ``lo_k = bb_min + k * patch`` for
    ``k = 0 .. floor((bb_max - bb_min) / patch)``, computed in the same floating-point steps as the
    official script so that points on block borders fall the same way.
    """
    limits = []
    for axis in range(3):
        count = int(np.floor((bb[1, axis] - bb[0, axis]) / patch)) + 1
        lows = bb[0, axis] + np.arange(count) * patch
        limits.append((lows, lows + patch))
    points = np.ascontiguousarray(points, dtype=np.float64)
    with compiled_threads():
        return _in_blocks(points, *limits[0], *limits[1], *limits[2])


@numba.njit(inline="always", cache=True)
def _in_axis_blocks(coord, lows, highs):
    k = -1  # the last block starting at or below coord (NaN: none)
    while k + 1 < lows.shape[0] and lows[k + 1] <= coord:
        k += 1
    return k >= 0 and coord < highs[k]


@numba.njit(parallel=True, cache=True)
def _in_blocks(points, lx, hx, ly, hy, lz, hz):
    inside = np.zeros(points.shape[0], np.bool_)
    for p in numba.prange(points.shape[0]):
        inside[p] = (_in_axis_blocks(points[p, 0], lx, hx) and _in_axis_blocks(points[p, 1], ly, hy)
                     and _in_axis_blocks(points[p, 2], lz, hz))
    return inside


def search_bound(options: DTUEvalOptions) -> float:
    """The distance within which the protocol's searches need exact answers: ``min(patch, max_dist)``."""
    return float(min(options.patch, options.max_dist))


def nearest_distances(query: np.ndarray, reference: np.ndarray, bb: np.ndarray, patch: float,
                      bound: Optional[float] = None, select: Optional[np.ndarray] = None,
                      index: Optional[ReferenceIndex] = None) -> np.ndarray:
    """Distance of each ``query`` point (N, 3) to its nearest ``reference`` point (M, 3), as the
    official block search returns it for values below the cap ``min(patch, bound)``: the cap outside
    the block cover (:func:`patch_cover`), for distances beyond it, and for points not in ``select``
    ((N,) bool; default all). ``index``: the reference's search structures for the cap, if built
    before. Returns (N,) float64."""
    cap = float(patch if bound is None else min(patch, bound))
    dist = np.full(len(query), cap, dtype=np.float64)
    todo = patch_cover(query, bb, patch)
    if select is not None:
        todo &= select
    dist[todo] = bounded_nearest(query[todo], reference, cap, index)
    return dist


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _mask_lookup(points, obs_mask, low, res):
    n = points.shape[0]
    nx, ny, nz = obs_mask.shape
    out = np.zeros(n, np.bool_)
    for p in numba.prange(n):
        i = _round_half_away((points[p, 0] - low[0]) / res + 1.0)
        j = _round_half_away((points[p, 1] - low[1]) / res + 1.0)
        k = _round_half_away((points[p, 2] - low[2]) / res + 1.0)
        if 1 <= i <= nx and 1 <= j <= ny and 1 <= k <= nz:  # False for NaN
            out[p] = obs_mask[np.int64(i) - 1, np.int64(j) - 1, np.int64(k) - 1]
    return out


def in_obs_mask(points: np.ndarray, obs_mask: np.ndarray, bb: np.ndarray, res: float) -> np.ndarray:
    """(N,) bool: the observation-mask voxel of each point exists and is set (1-based voxel
    ``round((p - bb_min) / res) + 1`` along each MATLAB array dimension x, y, z, rounded as
    :func:`matlab_round`; compiled, since the NumPy form's temporaries cost as much as a KD-tree
    search)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    low = np.ascontiguousarray(bb[0], dtype=np.float64)
    with compiled_threads():
        return _mask_lookup(points, np.ascontiguousarray(obs_mask, dtype=np.bool_), low, float(res))


def above_plane(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N,) bool: ``plane . [x y z 1] > 0``."""
    return points @ plane[:3] + plane[3] > 0


def _mean_below(dist: np.ndarray, selected: np.ndarray, max_dist: float):
    used = dist[selected & (dist < max_dist)]
    if used.size == 0:
        return float("nan"), float("nan"), 0
    return float(used.mean()), float(np.median(used)), int(used.size)


def evaluate_dtu_points(points: np.ndarray, assets: DTUAssets, options: Optional[DTUEvalOptions] = None,
                        source: PathLike = "<points>", keep_details: bool = False,
                        stl_index: Optional[ReferenceIndex] = None) -> DTUScanResult:
    """Run the protocol on a cloud ``points`` (N, 3) in DTU coordinates (mm) against ``assets``
    (``stl_index``: the STL's search structures for :func:`search_bound`, e.g. from the cache).

    Raises:
        FormatError (naming ``source``): empty cloud, no point inside the observation mask, no masked
            point within ``max_dist`` of the STL, or no STL point above the plane within ``max_dist``.
    """
    options = options or DTUEvalOptions.dtu()
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        raise FormatError(source, "point cloud has no points")
    kept = reduce_points(points, options.min_dist, visiting_order(len(points), options.seed))
    data = points[kept]
    logger.info("scan %d: %d points reduced to %d (factor %.2f)", assets.scan, len(points), len(data),
                len(points) / len(data))
    in_mask = in_obs_mask(data, assets.obs_mask, assets.bb, assets.res)
    if not in_mask.any():
        raise FormatError(source, f"none of the {len(data)} reduced points lies inside the observation "
                                  f"mask {assets.files['obs_mask']} (BB {assets.bb.tolist()}); is the cloud "
                                  f"scan {assets.scan} in DTU coordinates (mm)?")
    stl_above = above_plane(assets.stl, assets.plane)
    # error clouds colour every point; the protocol's numbers need the masked / above-plane ones only
    bound = search_bound(options)
    data_dist = nearest_distances(data, assets.stl, assets.bb, options.patch, bound,
                                  None if keep_details else in_mask, stl_index)
    stl_dist = nearest_distances(assets.stl, data, assets.bb, options.patch, bound,
                                 None if keep_details else stl_above)
    acc, acc_med, n_acc = _mean_below(data_dist, in_mask, options.max_dist)
    comp, comp_med, n_comp = _mean_below(stl_dist, stl_above, options.max_dist)
    if n_acc == 0:
        raise FormatError(source, f"no point inside the observation mask lies within {options.max_dist} mm "
                                  f"of the reference {assets.files['stl']}: accuracy is undefined")
    if n_comp == 0:
        raise FormatError(source, f"no reference point above the plane {assets.files['plane']} lies within "
                                  f"{options.max_dist} mm of the cloud: completeness is undefined")
    details = None
    if keep_details:
        details = DTUDistances(data, data_dist, in_mask, assets.stl, stl_dist, stl_above)
    return DTUScanResult(assets.scan, acc, comp, (acc + comp) / 2, acc_med, comp_med, len(points), len(data),
                         n_acc, n_comp, str(source), details)


def mean_result(results: Sequence[DTUScanResult]) -> dict:
    """The summary row over scans: means of per-scan accuracy and completeness, overall their mean."""
    if not results:
        raise DMVSNetError("no scans were evaluated")
    acc = float(np.mean([r.accuracy for r in results]))
    comp = float(np.mean([r.completeness for r in results]))
    return {"scan": "mean", "accuracy": acc, "completeness": comp, "overall": (acc + comp) / 2,
            "num_points": int(sum(r.num_points for r in results)),
            "num_reduced": int(sum(r.num_reduced for r in results))}


def error_colors(dist: np.ndarray, used: np.ndarray, threshold: float = 10.0) -> np.ndarray:
    """The official error colouring, (N, 3) uint8: used points white (0 mm) to red (>= ``threshold``),
    ignored points (outside mask / below plane) blue to green."""
    alpha = (np.minimum(dist, threshold) / threshold)[:, None]
    red_white = np.array([1.0, 0.0, 0.0]) * alpha + np.array([1.0, 1.0, 1.0]) * (1 - alpha)
    green_blue = np.array([0.0, 1.0, 0.0]) * alpha + np.array([0.0, 0.0, 1.0]) * (1 - alpha)
    rgb = np.where(used[:, None], red_white, green_blue)
    return np.round(rgb * 255).astype(np.uint8)


def write_error_clouds(result: DTUScanResult, out_dir: PathLike, threshold: float = 10.0) -> List[Path]:
    """Write ``scan{N}_data2stl.ply`` and ``scan{N}_stl2data.ply`` coloured by :func:`error_colors`."""
    if result.details is None:
        raise ValueError("evaluate with keep_details=True to write error clouds")
    d = result.details
    out_dir = Path(out_dir)
    paths = [out_dir / f"scan{result.scan}_data2stl.ply", out_dir / f"scan{result.scan}_stl2data.ply"]
    write_ply(paths[0], d.data, error_colors(d.data_dist, d.data_in_mask, threshold))
    write_ply(paths[1], d.stl, error_colors(d.stl_dist, d.stl_above, threshold))
    return paths


# ``mvsnet001_l3.ply`` (the field's naming), ``scan1.ply`` (ours), ``anything12.ply``.
_SCAN_NAME = re.compile(r"^[A-Za-z_]*?(\d+)(?:_l\d+)?$")


def scan_id_from_name(path: PathLike) -> Optional[int]:
    """The scan number in a cloud's file name (``mvsnet001_l3.ply`` -> 1, ``scan1.ply`` -> 1), or None."""
    match = _SCAN_NAME.match(Path(path).stem)
    return int(match.group(1)) if match else None


def find_dtu_clouds(ply: PathLike, scans: Optional[Sequence[int]] = None) -> Dict[int, Path]:
    """Map scan numbers to cloud files: ``ply`` is one file or a folder of ``*.ply``.

    Scan numbers come from ``scans`` or, when not given, from the file names. A file given with
    ``scans`` must come with exactly one scan.
    """
    ply = Path(ply)
    if ply.is_file():
        if scans:
            if len(scans) != 1:
                raise DMVSNetError(f"{ply}: one cloud file but {len(scans)} scans given")
            return {int(scans[0]): ply}
        scan = scan_id_from_name(ply)
        if scan is None:
            raise DMVSNetError(f"{ply}: cannot tell the scan number from the file name; pass --scans")
        return {scan: ply}
    if not ply.is_dir():
        raise DMVSNetError(f"{ply}: no such file or folder")
    found: Dict[int, Path] = {}
    for path in sorted(ply.glob("*.ply")):
        scan = scan_id_from_name(path)
        if scan is None or (scans and scan not in scans):
            continue
        if scan in found:
            raise DMVSNetError(f"{ply}: two clouds for scan {scan}: {found[scan].name} and {path.name}")
        found[scan] = path
    wanted = list(scans) if scans else sorted(found)
    missing = [s for s in wanted if s not in found]
    if missing:
        raise DMVSNetError(f"{ply}: no cloud for scan(s) {', '.join(map(str, missing))} "
                           f"(expected e.g. mvsnet{missing[0]:03d}_l3.ply or scan{missing[0]}.ply)")
    if not wanted:
        raise DMVSNetError(f"{ply}: no cloud named like mvsnetNNN_l3.ply or scanN.ply")
    return {s: found[s] for s in wanted}


def evaluate_dtu(clouds: Dict[int, Path], gt_root: PathLike, options: Optional[DTUEvalOptions] = None,
                 error_cloud_dir: Optional[PathLike] = None,
                 cache_dir: Optional[PathLike] = None) -> List[DTUScanResult]:
    """Evaluate each scan's cloud file with the DTU protocol (optionally writing error clouds).

    All evaluation files are checked to exist before the first scan is evaluated. ``cache_dir``: where
    the STL's search structures are kept between evaluations
    (:func:`~dmvsnet.evaluation.reference_index.cached_reference_index`), and the scan's mask and plane
    as read from their MAT-files; None reads and builds them each time.
    """
    options = options or DTUEvalOptions.dtu()
    for scan in clouds:
        dtu_asset_files(gt_root, scan, options.margin)
    results = []
    for scan, path in clouds.items():
        assets = load_dtu_assets(gt_root, scan, options.margin, cache_dir)
        keep = error_cloud_dir is not None
        index = cached_reference_index(assets.stl, assets.files["stl"], search_bound(options), cache_dir)
        result = evaluate_dtu_points(read_ply(path).points, assets, options, source=path, keep_details=keep,
                                     stl_index=index)
        if keep:
            write_error_clouds(result, error_cloud_dir)
            result.details = None
        logger.info("scan %d: accuracy %.4f, completeness %.4f, overall %.4f", scan, result.accuracy,
                    result.completeness, result.overall)
        results.append(result)
    return results


__all__ = ["DTUEvalOptions", "DTUDistances", "DTUScanResult", "matlab_round", "patch_cover",
           "search_bound", "nearest_distances", "in_obs_mask", "above_plane", "evaluate_dtu_points",
           "mean_result",
           "error_colors", "write_error_clouds", "scan_id_from_name", "find_dtu_clouds", "evaluate_dtu"]
