"""``reconstruct --video``: the video's chosen frames (:mod:`dmvsnet.sfm.video_frames`) as the photos of
the run, in ``OUT/images``.

The frames are chosen before the output folder is touched, so a bad video is refused with nothing
written. A stamp in that folder (``.video_frames.json``, hidden: SfM does not list it among the
photos) records the video (its resolved path, size and modification time), the settings and the
frames chosen; a rerun on the same video with the same settings, finding every frame, reuses them
without reading the video again. Frames chosen anew replace the run's own earlier frames, and the
camera poses and depth maps made from those are redone.
"""
from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional

from dmvsnet.io.atomic import atomic_open
from dmvsnet.pipeline.out_folder import OutFolder
from dmvsnet.sfm.video_frames import ChosenFrame, FrameOptions, FrameSelection, select_frames, write_frames

logger = logging.getLogger(__name__)

IMAGES = "images"  # OUT/images: the frames, as the photos SfM reads
STAMP = ".video_frames.json"


@dataclass
class VideoFrames:
    """The frames of a run: the ``selection``, and whether they must be written (``stale``: none of
    this video and settings are in the folder yet)."""

    selection: FrameSelection
    stale: bool

    def folder(self, out: Path) -> Path:
        return Path(out) / IMAGES


def _fingerprint(video: Path, options: FrameOptions) -> Dict:
    st = video.stat()
    return {"video": str(video.resolve()), "bytes": st.st_size, "mtime_ns": st.st_mtime_ns,
            "options": dataclasses.asdict(options)}


def _reused(video: Path, out: Path, options: FrameOptions) -> Optional[FrameSelection]:
    """The selection an earlier run wrote into ``out`` from the same video and settings, where every
    frame of it is still there (else None)."""
    folder = Path(out) / IMAGES
    try:
        data = json.loads((folder / STAMP).read_text())
        if data.get("source") != _fingerprint(video, options):
            return None
        chosen = [ChosenFrame(**c) for c in data["chosen"]]
        selection = FrameSelection(video, **data["selection"], chosen=chosen)
        selection.size = tuple(selection.size)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not all((folder / c.name).is_file() for c in chosen):
        return None
    return selection


def plan_frames(video: Path, out: Path, options: FrameOptions, progress: bool = True) -> VideoFrames:
    """The frames of ``video`` for a run into ``out``: those of an earlier run where they are current,
    else chosen anew (reading the video; nothing is written).

    Raises:
        DMVSNetError: the video is missing, unreadable, a still image or without two usable frames.
    """
    video = Path(video)
    earlier = _reused(video, out, options) if video.is_file() else None
    if earlier is not None:
        logger.info("frames: reusing the %d frames of %s in %s", len(earlier.chosen), video.name,
                    Path(out) / IMAGES)
        return VideoFrames(earlier, stale=False)
    return VideoFrames(select_frames(video, options, progress), stale=True)


def put_frames(frames: VideoFrames, folder: OutFolder, options: FrameOptions, progress: bool = True) -> None:
    """Write stale frames into ``OUT/images`` (the run's earlier frames removed first), then the stamp."""
    if not frames.stale:
        return
    removed = folder.remove_owned(IMAGES)
    if removed:
        logger.info("%s: removed the %d frames chosen before", folder.root / IMAGES, removed)
    sel = frames.selection
    write_frames(sel, folder.root / IMAGES, progress)
    kept = ("fps", "frames", "size", "motion", "spacing", "blurred", "blank")
    settings = {k: getattr(sel, k) for k in kept}
    with atomic_open(folder.root / IMAGES / STAMP, "w") as f:
        json.dump({"source": _fingerprint(sel.video, options), "selection": settings,
                   "chosen": [dataclasses.asdict(c) for c in sel.chosen]}, f, indent=1)
    folder.record()


__all__ = ["IMAGES", "STAMP", "VideoFrames", "plan_frames", "put_frames"]
