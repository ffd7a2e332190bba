"""The DTU evaluation assets of one scan: reference STL points, observation mask and ground plane.

Layout of the evaluation root (as distributed with the DTU MVS benchmark)::

    Points/stl/stl{scan:03d}_total.ply     reference points (already reduced to 0.2 mm)
    ObsMask/ObsMask{scan}_10.mat           ObsMask (X, Y, Z logical), BB (2, 3) [min; max], Res (scalar)
    ObsMask/Plane{scan}.mat                P (4,): ground plane; points with P . [x y z 1] > 0 are used
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.evaluation.file_cache import file_key, read_entry, write_entry
from dmvsnet.evaluation.mat import read_mat, write_mat
from dmvsnet.io.ply import read_ply, write_ply


def stl_path(gt_root: PathLike, scan: int) -> Path:
    return Path(gt_root) / "Points" / "stl" / f"stl{scan:03d}_total.ply"


def obs_mask_path(gt_root: PathLike, scan: int, margin: int = 10) -> Path:
    return Path(gt_root) / "ObsMask" / f"ObsMask{scan}_{margin}.mat"


def plane_path(gt_root: PathLike, scan: int) -> Path:
    return Path(gt_root) / "ObsMask" / f"Plane{scan}.mat"


@dataclass
class DTUAssets:
    """Evaluation assets of one scan.

    Attributes:
        scan: scan number.
        stl: (M, 3) float64 reference points.
        obs_mask: (X, Y, Z) bool observation mask in MATLAB index order (voxel ``(i, j, k)``, 0-based,
            has its centre at ``bb[0] + res * (i, j, k)``).
        bb: (2, 3) float64 bounding box, rows min and max.
        res: voxel size of ``obs_mask`` (mm).
        plane: (4,) float64 ground plane.
        files: the files these came from (for error messages).
    """

    scan: int
    stl: np.ndarray
    obs_mask: np.ndarray
    bb: np.ndarray
    res: float
    plane: np.ndarray
    files: dict


def read_obs_mask(path: PathLike):
    """Read ``ObsMask{scan}_{margin}.mat``. Returns ``(obs_mask (X,Y,Z) bool, bb (2,3), res float)``."""
    data = read_mat(path, ["ObsMask", "BB", "Res"])
    mask, bb, res = data["ObsMask"], np.asarray(data["BB"], dtype=np.float64), data["Res"]
    if mask.ndim != 3:
        raise FormatError(path, f"ObsMask must be a 3-D array, got shape {mask.shape}")
    if bb.shape != (2, 3):
        raise FormatError(path, f"BB must be 2x3 ([min; max] per axis), got shape {bb.shape}")
    if not np.isfinite(bb).all() or (bb[1] < bb[0]).any():
        raise FormatError(path, f"BB is not a valid box: {bb.tolist()}")
    if res.size != 1 or not np.isfinite(res).all() or float(res.ravel()[0]) <= 0:
        raise FormatError(path, f"Res must be one positive number, got {res.ravel()[:4].tolist()}")
    return mask != 0, bb, float(res.ravel()[0])


def read_plane(path: PathLike) -> np.ndarray:
    """Read ``Plane{scan}.mat``. Returns the (4,) plane ``P`` (``P . [x y z 1] > 0`` is above)."""
    p = np.asarray(read_mat(path, ["P"])["P"], dtype=np.float64)
    if p.size != 4 or not np.isfinite(p).all():
        raise FormatError(path, f"P must hold 4 finite numbers, got shape {p.shape}")
    return p.ravel()


def dtu_asset_files(gt_root: PathLike, scan: int, margin: int = 10) -> dict:
    """The three evaluation files of ``scan`` (keys stl, obs_mask, plane); raises if one is missing."""
    files = {"stl": stl_path(gt_root, scan), "obs_mask": obs_mask_path(gt_root, scan, margin),
             "plane": plane_path(gt_root, scan)}
    for kind, path in files.items():
        if not path.is_file():
            raise FormatError(path, f"DTU evaluation file ({kind}) of scan {scan} not found "
                                    f"under the evaluation root {gt_root}")
    return files


# Bump when the cached mask entry changes what it stores.
_MASK_ENTRY_VERSION = 1


def _mask_and_plane(files: dict, cache_dir: Optional[PathLike]):
    """``(obs_mask, bb, res, plane)`` from the MAT-files, or from ``cache_dir`` where an entry of these
    two files is (reading it costs no SciPy import, which takes longer than the files themselves)."""
    if cache_dir is None:
        return (*read_obs_mask(files["obs_mask"]), read_plane(files["plane"]))
    key = file_key([files["obs_mask"], files["plane"]], version=_MASK_ENTRY_VERSION)
    path = Path(cache_dir) / f"{files['obs_mask'].stem}_{key}.npz"
    entry = read_entry(path, key, "mask entry")
    if entry is not None:
        return entry["obs_mask"].astype(bool), entry["bb"], float(entry["res"]), entry["plane"]
    mask, bb, res = read_obs_mask(files["obs_mask"])  # checked here, before the entry is written
    plane = read_plane(files["plane"])
    write_entry(path, key, {"obs_mask": mask, "bb": bb, "res": np.float64(res), "plane": plane}, "mask entry")
    return mask, bb, res, plane


def load_dtu_assets(gt_root: PathLike, scan: int, margin: int = 10,
                    cache_dir: Optional[PathLike] = None) -> DTUAssets:
    """Load the STL points, observation mask and plane of ``scan`` from the DTU evaluation root
    (``cache_dir``: keep the mask and plane there, :mod:`~dmvsnet.evaluation.file_cache`)."""
    files = dtu_asset_files(gt_root, scan, margin)
    mask, bb, res, plane = _mask_and_plane(files, cache_dir)
    stl = read_ply(files["stl"]).points
    if len(stl) == 0:
        raise FormatError(files["stl"], "reference point cloud has no points")
    return DTUAssets(scan, stl, mask, bb, res, plane, files)


def write_dtu_assets(gt_root: PathLike, scan: int, stl: np.ndarray, obs_mask: np.ndarray, bb: np.ndarray,
                     res: float, plane: np.ndarray, margin: int = 10, mat_version: str = "5") -> dict:
    """Write the evaluation files of ``scan`` in the DTU layout (see :class:`DTUAssets` for the
    arrays; ``mat_version`` '5' or '7.3'). Returns the written paths like :func:`dtu_asset_files`."""
    bb = np.asarray(bb, dtype=np.float64)
    if np.asarray(obs_mask).ndim != 3 or bb.shape != (2, 3) or np.asarray(plane).size != 4:
        raise ValueError("obs_mask must be 3-D, bb (2, 3) and plane 4 numbers")
    files = {"stl": stl_path(gt_root, scan), "obs_mask": obs_mask_path(gt_root, scan, margin),
             "plane": plane_path(gt_root, scan)}
    write_ply(files["stl"], np.asarray(stl, dtype=np.float32))
    write_mat(files["obs_mask"], {"ObsMask": np.asarray(obs_mask, dtype=bool), "BB": bb,
                                  "Res": np.array([[float(res)]])}, version=mat_version)
    write_mat(files["plane"], {"P": np.asarray(plane, dtype=np.float64).reshape(4, 1)}, version=mat_version)
    return files


__all__ = ["DTUAssets", "write_dtu_assets", "dtu_asset_files", "load_dtu_assets", "read_obs_mask",
           "read_plane", "stl_path", "obs_mask_path", "plane_path"]
