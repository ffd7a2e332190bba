"""What ``sfm`` found of how well the photos determine the cameras, kept in the scene folder
(``camera_checks.json``) so that a later step, or a rerun that reuses the scene, can act on it:
``reconstruct`` predicts larger depth maps only where the focal length is pinned down."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

from dmvsnet.errors import PathLike
from dmvsnet.sfm.focal_profile import FocalProfile

CAMERA_CHECKS = "camera_checks.json"


def write_camera_checks(scene: PathLike, profile: Optional[FocalProfile]) -> Path:
    """``scene/camera_checks.json``: the focal profile's rise and verdict (null: not measured)."""
    path = Path(scene) / CAMERA_CHECKS
    body = {"focal_rise": None if profile is None else round(float(profile.rise), 4),
            "focal_determined": None if profile is None else bool(profile.determined)}
    path.write_text(json.dumps(body, indent=1) + "\n")
    return path


def focal_determined(scene: PathLike) -> Optional[bool]:
    """Whether ``sfm`` found the scene's focal length pinned down by its photos; None where it did not
    measure it (no file: another tool's scene or an earlier version's, or no profile)."""
    path = Path(scene) / CAMERA_CHECKS
    if not path.is_file():
        return None
    try:
        value = json.loads(path.read_text()).get("focal_determined")
    except (json.JSONDecodeError, AttributeError):
        return None  # (an unreadable note is not a reason to stop: the size stays the weights')
    return value if isinstance(value, bool) else None


__all__ = ["CAMERA_CHECKS", "write_camera_checks", "focal_determined"]
