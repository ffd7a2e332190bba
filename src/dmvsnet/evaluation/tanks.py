"""Tanks and Temples: precision, recall and F-score at a distance threshold tau.

The benchmark's toolkit (``EvaluateHisto``) does, in this order:

1. transform the reconstruction with the 4x4 alignment to the ground-truth frame;
2. crop reconstruction and ground truth with the scene's crop volume (a ``SelectionPolygonVolume``:
   ``axis_min <= p[axis] <= axis_max`` and the other two coordinates inside ``bounding_polygon``,
   even-odd rule);
3. voxel-downsample both with voxel size tau / 2 (centroid of the points in each voxel, voxels
   anchored at the cloud's minimum corner minus half a voxel);
4. precision = share of reconstruction points whose nearest ground-truth point is closer than tau,
   recall = share of ground-truth points whose nearest reconstruction point is closer than tau
   (strict ``<``), F = 2PR / (P + R).

The toolkit's own registration refinement (trajectory alignment and ICP) is not repeated here:
``--align`` must already map the reconstruction into the ground-truth frame (e.g. the refined
transformation, or the scene's ``_trans.txt`` for a reconstruction in the toolkit's reference frame).
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple

import numpy as np
from scipy.spatial import cKDTree

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.options import Options

logger = logging.getLogger(__name__)

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class CropVolume:
    """A prism: a polygon in the plane of two axes, extruded along ``orthogonal_axis`` between
    ``axis_min`` and ``axis_max``. ``polygon`` is (K, 3); its ``orthogonal_axis`` coordinate is unused."""

    orthogonal_axis: str
    axis_min: float
    axis_max: float
    polygon: np.ndarray

    @classmethod
    def from_json(cls, path: PathLike) -> "CropVolume":
        """Read the toolkit's crop file (``class_name`` ``SelectionPolygonVolume``)."""
        try:
            with open(path) as f:
                data = json.load(f)
        except OSError as e:
            raise FormatError(path, f"cannot read crop volume: {e.strerror}") from None
        except json.JSONDecodeError as e:
            raise FormatError(path, f"not JSON: {e.msg}", e.lineno) from None
        if not isinstance(data, dict) or data.get("class_name", "SelectionPolygonVolume") != \
                "SelectionPolygonVolume":
            raise FormatError(path, "not a SelectionPolygonVolume crop file")
        needed = ("axis_min", "axis_max", "bounding_polygon", "orthogonal_axis")
        missing = [k for k in needed if k not in data]
        if missing:
            raise FormatError(path, f"crop volume lacks {', '.join(missing)}")
        axis = str(data["orthogonal_axis"]).lower()
        if axis not in _AXES:
            raise FormatError(path, f"orthogonal_axis must be X, Y or Z, got {data['orthogonal_axis']!r}")
        try:
            polygon = np.asarray(data["bounding_polygon"], dtype=np.float64)
            lo, hi = float(data["axis_min"]), float(data["axis_max"])
        except (TypeError, ValueError):
            raise FormatError(path, "axis_min, axis_max and bounding_polygon must be numbers") from None
        if polygon.ndim != 2 or polygon.shape[1] != 3 or len(polygon) < 3:
            raise FormatError(path, "bounding_polygon must be at least 3 points [x, y, z], "
                                    f"got shape {polygon.shape}")
        return cls(axis, lo, hi, polygon)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: inside the prism (axis range inclusive; polygon by the even-odd crossing rule,
        a crossing counted when it lies strictly left of the point, as the toolkit's crop does)."""
        w = _AXES[self.orthogonal_axis]
        u, v = [a for a in range(3) if a != w]
        inside = (points[:, w] >= self.axis_min) & (points[:, w] <= self.axis_max)
        pu, pv = points[:, u], points[:, v]
        crossings = np.zeros(len(points), dtype=np.int64)
        poly = self.polygon
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            spans = ((a[v] < pv) & (b[v] >= pv)) | ((b[v] < pv) & (a[v] >= pv))
            with np.errstate(divide="ignore", invalid="ignore"):
                cross_u = a[u] + (pv - a[v]) / (b[v] - a[v]) * (b[u] - a[u])
            crossings += spans & (cross_u < pu)
        return inside & (crossings % 2 == 1)


def read_alignment(path: PathLike) -> np.ndarray:
    """A 4x4 transformation: whitespace text (the toolkit's ``_trans.txt``) or JSON with
    ``"transformation"``: 16 numbers in column-major order (the toolkit's alignment JSON)."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError as e:
        raise FormatError(path, f"cannot read alignment: {e.strerror}") from None
    try:
        if text.lstrip().startswith("{"):
            values = np.asarray(json.loads(text)["transformation"], dtype=np.float64).reshape(4, 4).T
        else:
            values = np.asarray(text.split(), dtype=np.float64).reshape(4, 4)
    except (ValueError, KeyError, TypeError, json.JSONDecodeError):
        raise FormatError(path, "expected a 4x4 matrix (16 numbers)") from None
    if not np.isfinite(values).all() or not np.allclose(values[3], [0, 0, 0, 1]):
        raise FormatError(path, f"not a 4x4 rigid/similarity transform: last row {values[3].tolist()}")
    return values


def voxel_downsample(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Centroid of the points in each occupied voxel (voxels anchored at ``min - voxel_size / 2``).

    Args:
        points: (N, 3). Returns (M, 3), M <= N, in voxel-key order.
    """
    if len(points) == 0:
        return points.reshape(0, 3)
    origin = points.min(axis=0) - voxel_size * 0.5
    index = np.floor((points - origin) / voxel_size).astype(np.int64)
    span = index.max(axis=0) + 1
    if float(np.prod(span.astype(np.float64))) < 2.0 ** 62:
        key = (index[:, 0] * span[1] + index[:, 1]) * span[2] + index[:, 2]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(index, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    sums = np.stack([np.bincount(inverse, weights=points[:, k], minlength=len(counts)) for k in range(3)], 1)
    return sums / counts[:, None]


def f_score(precision, recall):
    """F = 2PR / (P + R), 0 where both are 0 (scalars or arrays)."""
    p, r = np.asarray(precision, dtype=np.float64), np.asarray(recall, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.where(p + r > 0, 2 * p * r / (p + r), 0.0)
    return f if f.ndim else float(f)


@dataclass(frozen=True)
class TanksOptions(Options):
    """``tau`` (scene units, e.g. metres); ``voxel_size`` defaults to tau / 2 as in the toolkit;
    curves run from 0 to ``plot_stretch`` * tau."""

    PREFIX = "evaluate tanks"

    tau: float
    voxel_size: Optional[float] = None
    plot_stretch: float = 5.0

    @classmethod
    def tanks(cls, tau: float) -> "TanksOptions":
        return cls(tau)

    def check(self) -> "TanksOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        self.require_positive("tau", "plot_stretch")
        if self.voxel_size is not None:  # (None: tau / 2)
            self.require_positive("voxel_size")
        return self

    @property
    def voxel(self) -> float:
        return self.tau / 2 if self.voxel_size is None else self.voxel_size


@dataclass
class TanksResult:
    """Scores at ``tau`` and the distances behind them (for curves)."""

    tau: float
    precision: float
    recall: float
    fscore: float
    num_reconstruction: int
    num_ground_truth: int
    dist_reconstruction: np.ndarray = field(repr=False)  # reconstruction -> GT
    dist_ground_truth: np.ndarray = field(repr=False)    # GT -> reconstruction

    def row(self) -> dict:
        return {"tau": self.tau, "precision": self.precision, "recall": self.recall, "fscore": self.fscore,
                "num_reconstruction": self.num_reconstruction, "num_ground_truth": self.num_ground_truth}

    def curves(self, taus: Sequence[float]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Precision, recall and F-score at each threshold in ``taus``, each (T,)."""
        taus = np.asarray(taus, dtype=np.float64)
        def share_below(dist):
            return np.searchsorted(np.sort(dist), taus, side="left") / len(dist)
        p, r = share_below(self.dist_reconstruction), share_below(self.dist_ground_truth)
        return p, r, f_score(p, r)


def evaluate_tanks(reconstruction: np.ndarray, ground_truth: np.ndarray, options: TanksOptions,
                   crop: Optional[CropVolume] = None, alignment: Optional[np.ndarray] = None,
                   sources: Tuple[PathLike, PathLike] = ("<reconstruction>", "<ground truth>"),
                   ) -> TanksResult:
    """Precision, recall and F-score of ``reconstruction`` (N, 3) against ``ground_truth`` (M, 3).

    Raises:
        FormatError (naming the cloud's file from ``sources``): a cloud with no point left after
            cropping.
    """
    if options.tau <= 0 or options.voxel <= 0:
        raise DMVSNetError(f"tau and the voxel size must be positive, got {options.tau}, {options.voxel}")
    recon = np.asarray(reconstruction, dtype=np.float64)
    gt = np.asarray(ground_truth, dtype=np.float64)
    if alignment is not None:
        recon = recon @ alignment[:3, :3].T + alignment[:3, 3]
    clouds = []
    for cloud, source in zip((recon, gt), sources):
        if crop is not None:
            cloud = cloud[crop.contains(cloud)]
        if len(cloud) == 0:
            raise FormatError(source, "no point left after aligning and cropping" if crop is not None
                              else "point cloud has no points")
        clouds.append(voxel_downsample(cloud, options.voxel))
    recon, gt = clouds
    d_recon, _ = cKDTree(gt).query(recon, k=1, workers=-1)
    d_gt, _ = cKDTree(recon).query(gt, k=1, workers=-1)
    precision = float(np.mean(d_recon < options.tau))
    recall = float(np.mean(d_gt < options.tau))
    logger.info("tau %g: precision %.4f, recall %.4f (%d / %d points after crop and voxel %g)", options.tau,
                precision, recall, len(recon), len(gt), options.voxel)
    return TanksResult(options.tau, precision, recall, f_score(precision, recall), len(recon), len(gt),
                       d_recon, d_gt)


__all__ = ["CropVolume", "read_alignment", "voxel_downsample", "f_score", "TanksOptions", "TanksResult",
           "evaluate_tanks"]
