"""Frames of a video for structure from motion: sharp ones, far enough apart, at most ``max_frames``.

A video has far more frames than SfM needs, many of them blurred by the camera's motion, and frames a
fraction of a pixel apart add matching time and no parallax. So the video is read once (OpenCV) at a
small analysis size, and for every frame two things are measured:

* sharpness: the variance of its Laplacian, divided by the median of its neighbours' (``window``
  frames either side). A blurred frame scores low beside the sharp frames around it whatever the
  scene's own texture; a frame below ``min_sharpness`` of its neighbours is not used, nor one with
  hardly any texture at all (``min_texture``: a black or uniform frame).
* motion: how far the image has moved, as the median displacement of corners tracked with
  pyramidal Lucas-Kanade optical flow, as a share of the image diagonal. Corners are tracked from an
  anchor frame (a new one once the image has moved :data:`ANCHOR_STEP` or lost half of them), so the
  motion along the video adds up without the flow's noise accumulating frame by frame.

Frames are then chosen along that motion: the first usable frame, then each time the image has moved
``spacing`` (``min_step`` of the diagonal, or more where ``max_frames`` would be exceeded) the
sharpest usable frame within the next half step. Neighbours are thus 1 to 1.5 steps apart, and SfM's
sequential matcher matches each with the next ones; a spacing past ``max_step`` (a long walk in few
frames) is warned of, as its frames may overlap too little. They are named by their time stamp,
``tSSSSSS.mmm.jpg``, so that name order is time order.

Everything is checked while reading, before anything is written: a missing, unreadable or empty
video, a still image given as a video, and a video with fewer than two usable frames are one
:class:`~dmvsnet.errors.DMVSNetError` naming the file.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, List, Optional, Tuple

import numpy as np
from tqdm import tqdm

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.options import Options

logger = logging.getLogger(__name__)

# FFmpeg's own messages ("moov atom not found") go to the terminal past logging; the errors here say it
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

ANCHOR_STEP = 0.02  # of the diagonal: corners are re-detected once the image moved this far (LK lost
#                     track of many corners 5 % away, and the median then fell back towards 0)
MIN_CORNERS = 12  # fewer tracked corners than this: the motion is not measured (a cut, a blank frame)
JPEG_QUALITY = 95


@dataclass(frozen=True)
class FrameOptions(Options):
    """How frames are chosen (module doc): ``max_frames`` at most; ``min_step`` / ``max_step``: the
    image motion between chosen frames, as shares of the image diagonal; ``min_sharpness``: a frame's
    sharpness against its neighbours' median (``window`` frames either side); ``min_texture``: the
    Laplacian variance (grey levels squared) below which a frame is blank; ``analysis_size``: the
    longer side frames are analysed at."""

    PREFIX = "video"

    max_frames: int = 40
    min_step: float = 0.02
    max_step: float = 0.3
    min_sharpness: float = 0.75
    window: int = 6
    min_texture: float = 4.0
    analysis_size: int = 480

    def check(self) -> "FrameOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        self.require_int("max_frames", at_least=2, why=" (SfM needs two views)")
        self.require_in_range("min_step", 0.0, 1.0)
        self.require_in_range("max_step", 0.0, 1.0)
        if self.max_step < self.min_step:
            self.fail(f"max_step ({self.max_step}) must be at least min_step ({self.min_step})")
        self.require_in_range("min_sharpness", 0.0, 1.0)
        self.require_int("window", at_least=1)
        self.require_non_negative("min_texture")
        self.require_int("analysis_size", at_least=64)
        return self


@dataclass(frozen=True)
class ChosenFrame:
    """One frame used: its ``index`` in the video, ``time`` (seconds), file ``name``, and
    ``sharpness`` against its neighbours' median."""

    index: int
    time: float
    name: str
    sharpness: float


@dataclass
class FrameSelection:
    """What was read and chosen: the ``video``, its ``fps`` (0 where it states none), ``frames``
    read, ``size`` (width, height), the ``chosen`` frames in time order, the image ``motion`` along
    the whole video (diagonals) and the ``spacing`` the frames were chosen at, and how many frames
    were too blurred (``blurred``) or blank (``blank``) to use."""

    video: Path
    fps: float
    frames: int
    size: Tuple[int, int]
    chosen: List[ChosenFrame] = field(default_factory=list)
    motion: float = 0.0
    spacing: float = 0.0
    blurred: int = 0
    blank: int = 0

    @property
    def duration(self) -> float:
        return self.frames / self.fps if self.fps > 0 else 0.0

    def describe(self) -> str:
        """A sentence for the report."""
        rate = f"{self.duration:.1f} s at {self.fps:g} frames/s, " if self.fps > 0 else ""
        return (f"{len(self.chosen)} of the {self.frames} frames of {self.video.name} ({rate}"
                f"{self.size[0]}x{self.size[1]}) were used, about {100 * self.spacing:.0f} % of the image "
                f"diagonal apart ({self.blurred} frames left out as blurred beside their neighbours, "
                f"{self.blank} as blank).")


def frame_name(seconds: float) -> str:
    """``t000012.345.jpg`` for 12.345 s: sorting the names sorts by time."""
    return f"t{seconds:010.3f}.jpg"


def check_not_still(path: Path) -> None:
    """Refuse a still photo (FFmpeg opens one as a one-frame video)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            kind, frames = img.format, getattr(img, "n_frames", 1)
    except (UnidentifiedImageError, OSError, ValueError):
        return
    if frames <= 1:
        raise DMVSNetError(f"{path}: is a still image ({kind}), not a video; put photos in a folder and "
                           "give it as --images")


def open_video(path: PathLike):
    """An opened ``cv2.VideoCapture`` of ``path``, after refusing a missing file, a folder, a still
    image and a file OpenCV cannot open."""
    import cv2

    path = Path(path)
    if not path.exists():
        raise DMVSNetError(f"{path}: no such video file")
    if path.is_dir():
        raise DMVSNetError(f"{path}: is a folder, not a video; a folder of photos goes to --images")
    check_not_still(path)
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise DMVSNetError(f"{path}: cannot be read as a video (empty, damaged, or in a format OpenCV's "
                           "FFmpeg does not read)")
    return capture


def read_frames(path: PathLike) -> Iterator[Tuple[int, np.ndarray]]:
    """``(index, BGR frame (H, W, 3) uint8)`` of every frame of the video at ``path``."""
    capture = open_video(path)
    try:
        index = 0
        while True:
            ok, frame = capture.read()
            if not ok:
                return
            yield index, frame
            index += 1
    finally:
        capture.release()


def _analysis_grey(frame: np.ndarray, longest: int) -> np.ndarray:
    import cv2

    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    scale = longest / max(grey.shape)
    if scale < 1:
        grey = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return grey


def laplacian_variance(grey: np.ndarray) -> float:
    """The variance of the Laplacian of a grey image (H, W): high where edges are sharp."""
    import cv2

    return float(cv2.Laplacian(grey, cv2.CV_64F).var())


class MotionTracker:
    """The image motion since the first frame, in diagonals, from corners tracked off anchor frames."""

    def __init__(self, grey: np.ndarray, lost_step: float):
        """``lost_step``: what a step that cannot be measured counts (a cut, a blank frame)."""
        self.diagonal = float(np.hypot(*grey.shape))
        self.lost_step = lost_step
        self.base = 0.0  # motion up to the current anchor
        self._anchor(grey)

    def _anchor(self, grey: np.ndarray) -> None:
        import cv2

        self.grey = grey
        self.corners = cv2.goodFeaturesToTrack(grey, maxCorners=300, qualityLevel=0.01, minDistance=7)
        self.found = 0 if self.corners is None else len(self.corners)

    def _step(self, grey: np.ndarray) -> Tuple[Optional[float], int]:
        """Median corner displacement from the anchor to ``grey`` (diagonals; None: too few tracked)
        and the count of corners tracked."""
        import cv2

        if self.found < MIN_CORNERS:
            return None, 0
        moved, status, _ = cv2.calcOpticalFlowPyrLK(self.grey, grey, self.corners, None, winSize=(21, 21),
                                                    maxLevel=3)
        ok = status.ravel() == 1
        if ok.sum() < MIN_CORNERS:
            return None, int(ok.sum())
        shift = np.linalg.norm((moved - self.corners).reshape(-1, 2)[ok], axis=1)
        return float(np.median(shift)) / self.diagonal, int(ok.sum())

    def update(self, grey: np.ndarray) -> float:
        """The motion from the first frame to ``grey``; the anchor moves to ``grey`` once it has moved
        :data:`ANCHOR_STEP`, lost half its corners, or could not be tracked."""
        step, tracked = self._step(grey)
        if step is not None and step < ANCHOR_STEP and tracked >= self.found / 2:
            return self.base + step
        self.base += self.lost_step if step is None else step
        self._anchor(grey)
        return self.base


def _relative(sharpness: np.ndarray, window: int) -> np.ndarray:
    """Each frame's sharpness over the median of the frames within ``window`` of it (itself too)."""
    out = np.zeros(len(sharpness))
    for i in range(len(sharpness)):
        near = sharpness[max(0, i - window):i + window + 1]
        median = float(np.median(near))
        out[i] = sharpness[i] / median if median > 0 else 0.0
    return out


def choose(motion: np.ndarray, usable: np.ndarray, score: np.ndarray, spacing: float) -> List[int]:
    """Indices of the frames chosen along ``motion`` (N,) (cumulative, diagonals): the best ``score``
    among the usable frames within half a ``spacing`` of the first one, then repeatedly the best among
    those between ``spacing`` and 1.5 ``spacing`` past the last one chosen (where none is, the first
    usable one beyond)."""
    todo = np.flatnonzero(usable)
    if len(todo) == 0:
        return []
    start = todo[motion[todo] <= motion[todo[0]] + 0.5 * spacing]
    chosen = [int(start[np.argmax(score[start])])]
    while True:
        ahead = todo[(todo > chosen[-1]) & (motion[todo] >= motion[chosen[-1]] + spacing)]
        if len(ahead) == 0:
            return chosen
        near = ahead[motion[ahead] <= motion[chosen[-1]] + 1.5 * spacing]
        chosen.append(int(near[np.argmax(score[near])]) if len(near) else int(ahead[0]))


def select_frames(path: PathLike, options: Optional[FrameOptions] = None,
                  progress: bool = True) -> FrameSelection:
    """Read the video at ``path`` and choose its frames (module doc); writes nothing.

    Raises:
        DMVSNetError: no such file, a folder, a still image, a file OpenCV cannot read, a video
            without frames, or fewer than two usable frames (saying why: blurred, blank, no motion).
    """
    import cv2

    options = options or FrameOptions()
    path = Path(path)
    capture = open_video(path)
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    capture.release()
    sharpness: List[float] = []
    motion: List[float] = []
    size = (0, 0)
    tracker = None
    with tqdm(total=total or None, desc="reading the video", unit="frame", disable=not progress) as bar:
        for index, frame in read_frames(path):
            grey = _analysis_grey(frame, options.analysis_size)
            sharpness.append(laplacian_variance(grey))
            if tracker is None:
                size = (frame.shape[1], frame.shape[0])
                # (a step that cannot be measured, at a cut, counts as max_step)
                tracker = MotionTracker(grey, options.max_step)
                motion.append(0.0)
            else:
                motion.append(tracker.update(grey))
            bar.update(1)
    if not sharpness:
        raise DMVSNetError(f"{path}: the video holds no frames (empty or damaged)")
    # (the motion from an anchor can dip where tracking slips: the chosen frames follow its running maximum)
    s, m = np.asarray(sharpness), np.maximum.accumulate(np.asarray(motion))
    blank = s < options.min_texture
    relative = _relative(s, options.window)
    blurred = ~blank & (relative < options.min_sharpness)
    usable = ~blank & ~blurred
    spacing = max(options.min_step, m[-1] / (options.max_frames - 1))
    picked = choose(m, usable, relative, spacing)
    while len(picked) > options.max_frames:  # (the half-step windows can leave a few too many)
        spacing *= len(picked) / options.max_frames
        picked = choose(m, usable, relative, spacing)
    if spacing > options.max_step:
        logger.warning("%s: the image moves %.0f %% of its diagonal between the %d frames chosen; "
                       "neighbouring frames may overlap too little to match: raise --max-frames",
                       path, 100 * spacing, len(picked))
    # time stamps from the frame rate (a video states one; without it, frames are named by index)
    names = [frame_name(i / fps) if fps > 0 else f"f{i:08d}.jpg" for i in picked]
    result = FrameSelection(path, fps, len(s), size, motion=float(m[-1]), spacing=spacing,
                            blurred=int(blurred.sum()), blank=int(blank.sum()))
    result.chosen = [ChosenFrame(i, i / fps if fps > 0 else 0.0, name, float(relative[i]))
                     for i, name in zip(picked, names)]
    if len(result.chosen) < 2:
        raise DMVSNetError(f"{path}: fewer than 2 usable frames ({_why_few(result, usable)}); SfM needs "
                           "frames of the scene seen from places at least a step apart")
    logger.info("%s", result.describe())
    return result


def _why_few(result: FrameSelection, usable: np.ndarray) -> str:
    if not usable.any():
        return (f"all {result.frames} are blank or blurred" if result.frames > 1
                else "it holds a single frame")
    return (f"the image moves {100 * result.motion:.1f} % of its diagonal over the whole video, and frames "
            f"must be {100 * result.spacing:.0f} % apart: the camera has to move")


def write_frames(selection: FrameSelection, folder: PathLike, progress: bool = True) -> List[Path]:
    """Read the video again and write its chosen frames into ``folder`` as JPEGs (each atomically)."""
    import cv2

    from dmvsnet.io.atomic import atomic_path

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    wanted = {c.index: c.name for c in selection.chosen}
    written: List[Path] = []
    with tqdm(total=len(wanted), desc="writing frames", unit="frame", disable=not progress) as bar:
        for index, frame in read_frames(selection.video):
            if index in wanted:
                ok, data = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
                if not ok:
                    raise DMVSNetError(f"{selection.video}: frame {index} could not be encoded as JPEG")
                with atomic_path(folder / wanted[index]) as tmp:
                    tmp.write_bytes(data.tobytes())
                written.append(folder / wanted[index])
                bar.update(1)
                if len(written) == len(wanted):
                    break
    if len(written) < len(wanted):
        raise DMVSNetError(f"{selection.video}: read {len(written)} of the {len(wanted)} chosen frames on "
                           "the second pass (the file changed while it was read?)")
    return written


__all__ = ["FrameOptions", "ChosenFrame", "FrameSelection", "frame_name", "open_video", "read_frames",
           "laplacian_variance", "MotionTracker", "choose", "select_frames", "write_frames"]
