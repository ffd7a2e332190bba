"""Photographic synthetic scenes: options check themselves, scenes fill the frame, cameras and depth are
consistent, pairs are rectified, the evaluation pair is never a texture, and the dataset resumes."""
import json

import numpy as np
import pytest

from dmvsnet.data.blendedmvs import BlendedMVSDataset
from dmvsnet.synthetic.photo.bank import EXCLUDED, photo_bank
from dmvsnet.synthetic.photo.dataset import MAX_RANGE_RATIO, SETTINGS, scene_name, write_photo_dataset
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.synthetic.photo.render import render_view
from dmvsnet.synthetic.photo.scene import build_scene
from dmvsnet.errors import DMVSNetError
from dmvsnet.io import read_cam, read_pair, read_pfm


@pytest.mark.parametrize("change,fragment", [
    ({"height": 100}, "multiple of 32"), ({"views": (1, 4)}, "views"), ({"layouts": ("spiral",)}, "layouts"),
    ({"noise": (0.1, 0.0)}, "noise"), ({"jpeg_quality": (0, 90)}, "jpeg_quality"),
    ({"layout_weights": (1.0,)}, "layout_weights")])
def test_bad_options_name_the_setting(change, fragment):
    with pytest.raises(DMVSNetError, match=fragment):
        PhotoOptions.tiny(**change).check()


def test_bank_has_photographs_and_never_the_evaluation_pair():
    names, images = photo_bank(False)
    assert len(names) >= 5
    assert not any(excluded in n for n in names for excluded in EXCLUDED)
    assert all(im.dtype == np.float32 and im.ndim == 3 and im.shape[2] == 3 for im in images)


@pytest.mark.parametrize("layout", ["orbit", "forward", "pair"])
def test_scene_fills_the_frame_and_depth_is_consistent_between_views(layout):
    options = PhotoOptions.tiny(layouts=(layout,), layout_weights=(1.0,), installed_photos=False)
    scene = build_scene(options, np.random.default_rng(7))
    assert scene.layout == layout
    assert 2 <= len(scene.cameras) <= options.views[1]
    (d0, img0), (d1, _) = (render_view(scene, c) for c in scene.cameras[:2])
    assert (d0 > 0).all() and (d1 > 0).all()  # a closed room: no void
    assert img0.shape == (options.height, options.width, 3) and np.isfinite(img0).all() and img0.std() > 0
    # a pixel of view 0 lifted to 3-D and projected into view 1 lands where view 1 sees the same depth
    c0, c1 = scene.cameras[:2]
    ys, xs = np.mgrid[0:options.height:7, 0:options.width:7]
    pts = c0.center + d0[ys, xs].reshape(-1, 1) * c0.pixel_directions(xs, ys)
    x, y, z = c1.project(pts)
    inside = c1.in_image(x, y, z) & (x > 1) & (y > 1) & (x < options.width - 2) & (y < options.height - 2)
    seen = d1[np.round(y[inside]).astype(int), np.round(x[inside]).astype(int)]
    agree = np.abs(seen - z[inside]) < 0.02 * z[inside]
    assert inside.sum() > 20 and agree.mean() > 0.7  # the rest: occlusions and depth edges
    if layout == "pair":
        np.testing.assert_allclose(c0.rotation, c1.rotation)
        np.testing.assert_allclose(c0.intrinsic, c1.intrinsic)
        baseline = c1.rotation @ (c1.center - c0.center)
        assert abs(baseline[1]) < 1e-9 and abs(baseline[2]) < 1e-9 and baseline[0] > 0


def test_dataset_is_read_by_the_trainer_and_resumes(tmp_path):
    options = PhotoOptions.tiny(installed_photos=False)
    out = write_photo_dataset(tmp_path / "photo", options, 3, seed=5, progress=False)
    first = (out / scene_name(0) / "blended_images" / "00000000.jpg").read_bytes()
    (out / scene_name(1)).rename(tmp_path / "gone")  # as if interrupted before scene 1 was finished
    write_photo_dataset(out, options, 3, seed=5, progress=False)
    assert (out / scene_name(1) / "cams" / "pair.txt").is_file()
    assert (out / scene_name(0) / "blended_images" / "00000000.jpg").read_bytes() == first
    with pytest.raises(DMVSNetError, match="other settings"):
        write_photo_dataset(out, options, 3, seed=6, progress=False)
    assert json.loads((out / SETTINGS).read_text())["seed"] == 5
    pairs = read_pair(out / scene_name(2) / "cams" / "pair.txt")
    assert all(len(p.srcs) == len(pairs) - 1 for p in pairs)
    cam = read_cam(out / scene_name(2) / "cams" / "00000000_cam.txt")
    depth = read_pfm(out / scene_name(2) / "rendered_depth_maps" / "00000000.pfm")
    valid = depth > 0
    assert valid.mean() > 0.5 and cam.depth_min <= depth[valid].min() and depth[valid].max() <= cam.depth_max
    assert cam.depth_max / cam.depth_min <= MAX_RANGE_RATIO * (1 + 1e-6)
    data = BlendedMVSDataset(out, "all", nviews=4, num_depth=48, min_views=2, median_depth=600.0)
    counts = set()
    for i in range(len(data)):
        sample = data[i]
        counts.add(sample["images"].shape[0])
        valid = sample["mask"][2] > 0
        assert abs(np.median(sample["depth"][2][valid]) - 600.0) < 1.0
    assert counts <= {2, 3, 4} and len(counts) >= 2


def test_only_an_interrupted_runs_staging_folder_is_removed(tmp_path):
    out = tmp_path / "photo"
    mine = out / ".photos.partial" / "holiday.jpg"  # hidden entries are let be, and kept
    mine.parent.mkdir(parents=True)
    mine.write_text("mine")
    leftover = out / ".photo000000.k2x_9abc.partial"
    leftover.mkdir()
    (leftover / "half-written.jpg").write_text("x")
    write_photo_dataset(out, PhotoOptions.tiny(installed_photos=False), 1, seed=5, progress=False)
    assert mine.read_text() == "mine" and not leftover.exists()
    assert (out / scene_name(0) / "cams" / "pair.txt").is_file()


def test_dataset_records_its_photographs_and_refuses_another_set(tmp_path):
    options = PhotoOptions.tiny(installed_photos=False)
    out = write_photo_dataset(tmp_path / "photo", options, 1, seed=5, progress=False)
    stamp = json.loads((out / SETTINGS).read_text())
    assert stamp["photos"] == list(photo_bank(False)[0])
    # a folder rendered where another set of photographs was installed: its seed meant other scenes
    stamp["photos"] = stamp["photos"][:-1]
    (out / SETTINGS).write_text(json.dumps(stamp))
    with pytest.raises(DMVSNetError, match="other photographs.*0 missing here, 1 new"):
        write_photo_dataset(out, options, 2, seed=5, progress=False)
    assert not (out / scene_name(1)).exists()


def test_dataset_warns_when_no_installed_photographs_are_found(tmp_path, monkeypatch, caplog):
    import dmvsnet.synthetic.photo.dataset as dataset

    monkeypatch.setattr(dataset, "photo_bank", lambda installed: photo_bank(False))
    with caplog.at_level("WARNING", logger=dataset.__name__):
        dataset.write_photo_dataset(tmp_path / "photo", PhotoOptions.tiny(), 1, seed=5, progress=False)
    assert "no installed photographs" in caplog.text and "packaged sample photographs only" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING", logger=dataset.__name__):
        dataset.write_photo_dataset(tmp_path / "other", PhotoOptions.tiny(installed_photos=False), 1, seed=5,
                                    progress=False)
    assert "no installed photographs" not in caplog.text
