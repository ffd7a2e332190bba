"""How far apart a scene's photos were taken, and what that means for its depth maps.

Depth from two views is triangulation: a view whose best source sees a surface point under a small
angle moves that point by few pixels per unit of depth (little parallax), so a matching error of a
fraction of a pixel becomes a large depth error; a large angle makes the views look too different to
match. Each reference view is summarised with its first source (the one it is predicted with first):
the triangulation angle at the view's typical depth and the parallax in pixels of the depth maps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

import numpy as np

from dmvsnet.errors import PathLike
from dmvsnet.evaluation.alignment import camera_center
from dmvsnet.io import read_cam, read_pair, read_pfm

# below / above these median triangulation angles (degrees) the report warns
TOO_CLOSE_DEG = 2.0
TOO_FAR_DEG = 40.0


@dataclass(frozen=True)
class BaselineSummary:
    """Medians over reference views: ``angle_deg`` (triangulation angle with the first source at the
    view's mid depth), ``parallax_px`` (its shift in pixels of an image ``width`` wide per unit of log
    depth: a 1-pixel matching error is a relative depth error of 1 / parallax_px), and the smallest
    and largest angle."""

    angle_deg: float
    parallax_px: float
    min_angle_deg: float
    max_angle_deg: float
    width: int

    def advice(self) -> Optional[str]:
        """A sentence for the report when the spacing limits the depth, else None."""
        if self.angle_deg < TOO_CLOSE_DEG:
            return (f"The photos were taken close together: neighbouring photos see the scene under a "
                    f"median angle of {self.angle_deg:.1f} degrees (a point moves {self.parallax_px:.0f} px "
                    f"per unit of log depth at {self.width} px wide), so a matching error of one pixel is a "
                    f"depth error of about {100 / max(self.parallax_px, 1e-9):.1f} %. For denser, more "
                    f"accurate depth, step further sideways between photos (5-15 degrees around the object).")
        if self.angle_deg > TOO_FAR_DEG:
            return (f"The photos were taken far apart: neighbouring photos see the scene under a median "
                    f"angle of {self.angle_deg:.0f} degrees, so they look too different to match well. Take "
                    f"more photos in between (5-15 degrees apart).")
        return None


def _typical_depth(cam, depth_map: Optional[Path]) -> float:
    """The reference's median predicted depth where its map exists, else the geometric mean of its
    depth range (sparse points that reach towards the cameras stretch that range: one SfM model's
    range put the mean at a quarter of the surface's depth)."""
    if depth_map is not None and depth_map.is_file():
        depth = read_pfm(depth_map)
        valid = depth[np.isfinite(depth) & (depth > 0)]
        if valid.size:
            return float(np.median(valid))
    return math.sqrt(max(cam.depth_min, 1e-12) * max(cam.depth_max or cam.depth_min * 2, 1e-12))


def view_angles(scene: PathLike, width: Optional[int] = None, depth_maps: Optional[PathLike] = None
                ) -> List[tuple]:
    """``(ref, src, angle_deg, parallax_px)`` for each reference view and its first source, at the
    reference's typical depth (:func:`_typical_depth`; ``depth_maps``: a folder of ``%08d.pfm`` maps);
    ``width``: of the depth maps (default the cams')."""
    scene = Path(scene)
    rows = []
    for pair in read_pair(scene / "pair.txt"):
        if not pair.srcs:
            continue
        ref, src = (read_cam(scene / "cams" / f"{v:08d}_cam.txt") for v in (pair.ref, pair.srcs[0]))
        depth = _typical_depth(ref, Path(depth_maps) / f"{pair.ref:08d}.pfm" if depth_maps else None)
        c_ref, c_src = camera_center(ref.extrinsic), camera_center(src.extrinsic)
        axis = ref.extrinsic[2, :3].astype(np.float64)  # the reference's viewing direction (world)
        point = c_ref + depth * axis
        a, b = c_ref - point, c_src - point
        cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
        angle = math.degrees(math.acos(min(1.0, max(-1.0, cos))))
        cam_w = 2.0 * float(ref.intrinsic[0, 2])
        focal = float(ref.intrinsic[0, 0]) * ((width or cam_w) / cam_w)
        # the source's shift per unit of log depth is about focal * baseline-across / depth
        parallax = focal * math.tan(math.radians(angle))
        rows.append((pair.ref, pair.srcs[0], angle, parallax))
    return rows


def baseline_summary(scene: PathLike, width: Optional[int] = None, depth_maps: Optional[PathLike] = None
                     ) -> Optional[BaselineSummary]:
    """The medians of :func:`view_angles`, or None for a scene with no view pairs."""
    rows = view_angles(scene, width, depth_maps)
    if not rows:
        return None
    angles = np.array([r[2] for r in rows])
    cam = read_cam(Path(scene) / "cams" / f"{rows[0][0]:08d}_cam.txt")
    return BaselineSummary(float(np.median(angles)), float(np.median([r[3] for r in rows])),
                           float(angles.min()), float(angles.max()),
                           int(width or round(2 * float(cam.intrinsic[0, 2]))))


__all__ = ["BaselineSummary", "view_angles", "baseline_summary", "TOO_CLOSE_DEG", "TOO_FAR_DEG"]
