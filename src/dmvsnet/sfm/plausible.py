"""Whether an SfM model's cameras are ones a real camera could have.

Photos a small step apart let COLMAP's incremental mapper, started from a first pair of a fraction of a
degree, settle on a model whose focal length and radial distortion trade against each other far past
any lens: on a rendered sweep of 8 photos (1024x768, true focal length 1582 px) it placed 7 of them
with a focal length of 5463 px, a distortion coefficient of 1.86 and 88 sparse points, and every depth
map made with those cameras failed the fusion check (docs/photos.md). :func:`implausible` names what is
wrong with such a model, so that `sfm` prefers another and refuses it when none is left.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
import pycolmap

# Focal lengths from a fisheye's to a 4x telephoto's, as a share of the photo's longer side (phones:
# 0.7-1.1 for the main camera, COLMAP's prior without EXIF 1.2).
FOCAL_RANGE = (0.25, 4.0)
# COLMAP's own bound on a distortion parameter (its mapper's max_extra_param); a real lens with a
# simple radial model stays well inside it.
MAX_EXTRA_PARAM = 1.0


def implausible(rec: pycolmap.Reconstruction) -> Optional[str]:
    """What no real camera would have in ``rec``'s cameras (focal length, distortion), or None."""
    for camera in rec.cameras.values():
        side = max(camera.width, camera.height)
        focal = float(np.mean([camera.params[i] for i in camera.focal_length_idxs()]))
        if not FOCAL_RANGE[0] <= focal / side <= FOCAL_RANGE[1]:
            return (f"a focal length of {focal:.0f} px for photos {side} px long ({focal / side:.2f} times, "
                    f"where lenses give {FOCAL_RANGE[0]:g}-{FOCAL_RANGE[1]:g})")
        extra = np.abs(np.asarray(camera.params)[list(camera.extra_params_idxs())])
        if extra.size and extra.max() > MAX_EXTRA_PARAM:
            return f"a lens distortion of {extra.max():.2f} (a real lens stays under {MAX_EXTRA_PARAM:g})"
    return None


__all__ = ["implausible", "FOCAL_RANGE", "MAX_EXTRA_PARAM"]
