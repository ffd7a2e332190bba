"""`dmvsnet reconstruct --video`: frames chosen from a video written here (a sweep over the Middlebury
motorcycle), named by time in OUT/images, matched in order, listed in the report; a rerun reuses them;
a bad video is refused with one message, exit 2 and nothing written; the Python API does the same."""
import logging

import cv2
import numpy as np
import pytest
from support.photos import write_motorcycle_video

import dmvsnet
from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.io import read_ply
from dmvsnet.pipeline.out_record import read_record
from dmvsnet.pipeline.video_input import STAMP
from dmvsnet.sfm.video_frames import FrameOptions, select_frames


def test_a_video_to_cloud_and_report(tmp_path):
    video = write_motorcycle_video(tmp_path / "clip.mp4")
    out = tmp_path / "out"
    args = ["-q", "reconstruct", "--video", str(video), "--out", str(out), "--max-size", "512",
            "--threads", "1", "--max-features", "1500", "--adapt", "0", "--no-mesh"]
    assert main(args) == 0
    frames = sorted(p.name for p in (out / "images").glob("*.jpg"))
    assert len(frames) >= 3 and all(n.startswith("t0000") for n in frames)
    assert frames[0] == "t000000.000.jpg"
    assert len(read_ply(out / "report" / "scene.ply")) > 50
    html = (out / "report" / "index.html").read_text()
    assert f"{len(frames)} of {len(frames)} photos registered" in html
    assert f"Frames: {len(frames)} of the 30 frames of clip.mp4 (3.0 s at 10 frames/s, 740x500)" in html
    for name in frames:  # each frame listed, placed
        assert f"<td>{name}</td>" in html
    assert html.count("<td>yes</td>") == len(frames)
    assert {f"images/{n}" for n in frames} | {f"images/{STAMP}"} <= set(read_record(out)["reconstruct"])
    # a rerun reads the frames back instead of the video, and keeps the poses
    kept = [out / "images" / frames[1], out / "scene" / "pair.txt"]
    stamps = [p.stat().st_mtime_ns for p in kept]
    assert main(args) == 0
    assert [p.stat().st_mtime_ns for p in kept] == stamps
    # fewer frames: chosen anew, the run's own earlier frames replaced, the poses redone
    assert main(args + ["--max-frames", "2"]) == 0
    assert len(list((out / "images").glob("*.jpg"))) == 2
    assert "2 of 2 photos registered" in (out / "report" / "index.html").read_text()


def _tree(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*")) if root.exists() else None


BAD_VIDEOS = {"missing": "no such video", "text": "cannot be read as a video", "still": "still image",
              "tripod": "fewer than 2 usable frames"}  # each kind and what its message says


def _bad_video(tmp_path, kind):
    """A video of the ``kind`` of BAD_VIDEOS, in ``tmp_path``."""
    video = tmp_path / "clip.mp4"
    if kind == "text":
        video.write_text("not a video")
    elif kind == "still":
        cv2.imwrite(str(tmp_path / "photo.jpg"), np.random.default_rng(0).integers(0, 255, (60, 80, 3),
                                                                                    dtype=np.uint8))
        video = tmp_path / "photo.jpg"
    elif kind == "tripod":  # the camera never moves: one frame's worth
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (160, 120))
        noise = np.random.default_rng(0).integers(0, 255, (120, 160, 3), np.uint8)
        frame = cv2.GaussianBlur(noise, (0, 0), 2)
        for _ in range(20):
            writer.write(frame)
        writer.release()
    return video


def _cli_error(caplog, args):
    """The one error ``dmvsnet ARGS`` logs (its exit code 2)."""
    caplog.clear()
    with caplog.at_level(logging.ERROR):
        assert main(args) == 2
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1, errors
    return errors[0]


@pytest.mark.parametrize("kind", sorted(BAD_VIDEOS))
def test_a_bad_video_is_refused_before_anything_is_written(tmp_path, caplog, kind):
    video = _bad_video(tmp_path, kind)
    out = tmp_path / "out"
    error = _cli_error(caplog, ["-q", "reconstruct", "--video", str(video), "--out", str(out)])
    assert str(video) in error and BAD_VIDEOS[kind] in error
    assert not out.exists()


@pytest.mark.parametrize("kind", sorted(BAD_VIDEOS))
def test_the_api_refuses_a_bad_video_as_the_command_does(tmp_path, caplog, kind):
    video = _bad_video(tmp_path, kind)
    out = tmp_path / "out"
    with pytest.raises(DMVSNetError) as refused:
        dmvsnet.reconstruct(video=video, out=out)
    assert not out.exists()
    args = ["-q", "reconstruct", "--video", str(video), "--out", str(out)]
    assert str(refused.value) == _cli_error(caplog, args)


def test_the_api_refuses_what_the_command_cannot_be_given(tmp_path, caplog):
    video = write_motorcycle_video(tmp_path / "clip.mp4", frames=4)
    out = tmp_path / "out"
    for kwargs, says in [({"images": tmp_path, "video": video}, "exactly one of images"),
                         ({}, "exactly one of images"), ({"video": video}, "give out"),
                         ({"images": tmp_path, "out": out, "max_frames": 5}, "to a video only")]:
        with pytest.raises(DMVSNetError, match=says):
            dmvsnet.reconstruct(**kwargs)
    # a cap below 2 frames: the message --max-frames 1 gives
    with pytest.raises(DMVSNetError) as refused:
        dmvsnet.reconstruct(video=video, out=out, max_frames=1)
    args = ["-q", "reconstruct", "--video", str(video), "--out", str(out), "--max-frames", "1"]
    assert "max_frames" in str(refused.value) and str(refused.value) == _cli_error(caplog, args)
    assert not out.exists()


def test_the_api_reconstructs_a_video(tmp_path):
    video = write_motorcycle_video(tmp_path / "clip.mp4")
    chosen = [c.name for c in select_frames(video, FrameOptions(max_frames=4), progress=False).chosen]
    res = dmvsnet.reconstruct(video=video, out=tmp_path / "out", max_frames=4, adapt_steps=0)
    # the frames the command's selection picks (the cap's step spacing gives 3), written where it
    # writes them, all placed
    assert len(chosen) == 3 and res.frames == chosen
    assert sorted(p.name for p in (tmp_path / "out" / "images").glob("*.jpg")) == sorted(chosen)
    assert res.registered == res.photos == 3
    assert len(read_ply(res.ply)) == res.points > 50
    assert "Frames: 3 of the 30 frames of clip.mp4" in res.report.read_text()


def test_images_and_video_are_one_or_the_other(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["reconstruct", "--images", str(tmp_path), "--video", "a.mp4", "--out", str(tmp_path / "o")])
    assert "not allowed with argument" in capsys.readouterr().err


def test_the_cli_default_is_the_options_default():
    from dmvsnet.cli.reconstruct import MAX_FRAMES
    from dmvsnet.sfm.video_frames import FrameOptions

    assert MAX_FRAMES == FrameOptions().max_frames
