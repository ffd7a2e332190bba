"""Real photos with small baselines: the Middlebury 2014 motorcycle pair scikit-image ships, and views
in between made from the left photo by its true disparity."""
from pathlib import Path

import cv2
import numpy as np

from dmvsnet.evaluation.stereo_pair import motorcycle


def _between(left: np.ndarray, disparity: np.ndarray, alpha: float) -> np.ndarray:
    """The view a fraction ``alpha`` of the baseline to the right: left pixels shifted by alpha x d."""
    d = np.where(np.isfinite(disparity), disparity, 0).astype(np.float32)
    d = cv2.dilate(d, np.ones((5, 5), np.uint8))  # nearer surfaces win at edges, roughly
    h, w = d.shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    return cv2.remap(left, xs + alpha * d, ys, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def write_motorcycle_photos(folder: Path) -> Path:
    """Five PNG photos, left to right (view0 the left photo, view4 the right one), in ``folder``."""
    import skimage.data

    folder.mkdir(parents=True, exist_ok=True)
    left, right, _ = motorcycle()
    disparity = skimage.data.stereo_motorcycle()[2]
    for i, alpha in enumerate((0.0, 0.3, 0.6, 0.8)):
        cv2.imwrite(str(folder / f"view{i}.png"), _between(left, disparity, alpha)[..., ::-1])
    cv2.imwrite(str(folder / "view4.png"), right[..., ::-1])
    return folder


def write_motorcycle_video(path: Path, frames: int = 30, fps: float = 10.0) -> Path:
    """A video sweeping from the left photo to twice as far as the right one (views made as above),
    written with OpenCV (mp4v) at ``path``."""
    import skimage.data

    left, _, _ = motorcycle()
    disparity = skimage.data.stereo_motorcycle()[2]
    h, w = (s - s % 2 for s in left.shape[:2])  # (codecs want even sides)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for alpha in np.linspace(0.0, 2.0, frames):  # (past the right photo: its views made up alike)
        writer.write(np.ascontiguousarray(_between(left, disparity, float(alpha))[:h, :w, ::-1]))
    writer.release()
    return path
