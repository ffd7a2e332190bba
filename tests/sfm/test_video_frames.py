"""Frames chosen from a video: sharp beside their neighbours, far enough apart, at most --max-frames,
named by time; and every bad input refused with one message naming the file. The videos are written
here with OpenCV: a textured picture panned under a 160x120 window, some frames blurred."""
import re

import cv2
import numpy as np
import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.sfm.video_frames import FrameOptions, frame_name, select_frames, write_frames

W, H, FPS, FRAMES, PAN = 160, 120, 25, 60, 2  # the window moves 2 px a frame
BLURRED = {10, 11, 12, 31, 45}


def _texture(seed=0):
    rng = np.random.default_rng(seed)
    canvas = np.zeros((H, W + PAN * FRAMES, 3), np.float32)
    for sigma in (1.0, 3.0, 8.0):  # detail at several scales, as a photo has
        noise = rng.uniform(0, 255, canvas.shape).astype(np.float32)
        canvas += cv2.GaussianBlur(noise, (0, 0), sigma) * sigma
    canvas -= canvas.min()
    return (255 * canvas / canvas.max()).astype(np.uint8)


def _write(path, frames, fps=FPS):
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (W, H))
    assert writer.isOpened()
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def _panned(blurred=BLURRED):
    canvas = _texture()
    for i in range(FRAMES):
        frame = np.ascontiguousarray(canvas[:, PAN * i:PAN * i + W])
        yield cv2.GaussianBlur(frame, (0, 0), 3.0) if i in blurred else frame


@pytest.fixture(scope="module")
def pan_video(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("video") / "clip.mp4", _panned())


def test_sharp_frames_far_enough_apart_are_chosen_and_named_by_time(pan_video):
    sel = select_frames(pan_video, FrameOptions(min_step=0.1), progress=False)
    assert (sel.frames, sel.size, sel.fps) == (FRAMES, (W, H), FPS)
    # the window moved 118 px, 0.59 of its 200 px diagonal
    assert sel.motion == pytest.approx(PAN * (FRAMES - 1) / np.hypot(W, H), rel=0.1)
    index = [c.index for c in sel.chosen]
    assert not set(index) & BLURRED and sel.blurred >= len(BLURRED)
    steps = np.diff(index) * PAN / np.hypot(W, H)  # the true motion between chosen frames
    assert len(index) >= 4 and steps.min() >= 0.9 * 0.1 and steps.max() <= 1.6 * 0.1
    assert [c.name for c in sel.chosen] == [frame_name(i / FPS) for i in index]
    assert all(re.fullmatch(r"t\d{6}\.\d{3}\.jpg", c.name) for c in sel.chosen)
    assert sorted(c.name for c in sel.chosen) == [c.name for c in sel.chosen]  # name order is time order
    assert frame_name(12.345) == "t000012.345.jpg"


def test_max_frames_spreads_the_frames_over_the_whole_video(pan_video):
    sel = select_frames(pan_video, FrameOptions(max_frames=4, min_step=0.01), progress=False)
    index = [c.index for c in sel.chosen]
    assert sel.spacing == pytest.approx(sel.motion / 3, rel=0.35)  # 4 frames over the whole motion
    first, last = (np.array([index[0], FRAMES - 1 - index[-1]]) * PAN / np.hypot(W, H))
    assert 3 <= len(index) <= 4 and first <= 0.55 * sel.spacing and last <= 1.6 * sel.spacing


def test_the_chosen_frames_are_written_as_they_are_in_the_video(pan_video, tmp_path):
    sel = select_frames(pan_video, FrameOptions(max_frames=3, min_step=0.01), progress=False)
    written = write_frames(sel, tmp_path / "images", progress=False)
    assert [p.name for p in written] == [c.name for c in sel.chosen]
    capture = cv2.VideoCapture(str(pan_video))
    frames = [capture.read()[1].astype(int) for _ in range(FRAMES)]
    for path, chosen in zip(written, sel.chosen):
        image = cv2.imread(str(path)).astype(int)
        assert np.abs(image - frames[chosen.index]).mean() < 8  # that frame, as JPEG (colour noise: 4.7)
        neighbour = frames[chosen.index + (3 if chosen.index < 3 else -3)]
        assert np.abs(image - neighbour).mean() > 12  # (and not a neighbour: 18.6)
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == [c.name for c in sel.chosen]


def _refused(path, match):
    with pytest.raises(DMVSNetError, match=match) as e:
        select_frames(path, progress=False)
    assert str(path) in str(e.value)
    return str(e.value)


def test_bad_videos_are_refused_with_one_message_naming_the_file(tmp_path):
    _refused(tmp_path / "none.mp4", "no such video file")
    _refused(tmp_path, "is a folder")
    cv2.imwrite(str(tmp_path / "photo.jpg"), _texture()[:, :W])
    _refused(tmp_path / "photo.jpg", r"still image \(JPEG\)")
    cv2.imwrite(str(tmp_path / "photo.png"), _texture()[:, :W])
    (tmp_path / "photo.png").rename(tmp_path / "renamed.mp4")  # a photo, whatever its name says
    _refused(tmp_path / "renamed.mp4", r"still image \(PNG\)")
    (tmp_path / "notes.mp4").write_text("not a video")
    _refused(tmp_path / "notes.mp4", "cannot be read as a video")
    _refused(_write(tmp_path / "empty.mp4", []), "cannot be read as a video|no frames")


def test_videos_with_fewer_than_two_usable_frames_say_why(tmp_path):
    still = _texture()[:, :W]
    message = _refused(_write(tmp_path / "tripod.mp4", [still] * 30), "fewer than 2 usable frames")
    assert "the camera has to move" in message
    grey = np.full((H, W, 3), 128, np.uint8)
    assert "blank or blurred" in _refused(_write(tmp_path / "grey.mp4", [grey] * 30), "fewer than 2 usable")


def test_options_are_checked():
    with pytest.raises(DMVSNetError, match="max_frames"):
        FrameOptions(max_frames=1)
    with pytest.raises(DMVSNetError, match="max_step"):
        FrameOptions(min_step=0.2, max_step=0.1)
