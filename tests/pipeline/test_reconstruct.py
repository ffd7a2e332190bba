"""`dmvsnet reconstruct` end to end on real photos: SfM, depth maps, fusion, and a report a person can
read (the user's file names, units, the interactive cloud drawing in a real browser); a rerun reuses
the poses."""
import fcntl
import logging
from types import SimpleNamespace

import numpy as np
import pytest
from support.photos import write_motorcycle_photos

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.inference.manifest import LOCK, read_manifest
from dmvsnet.io import read_pfm, read_ply
from dmvsnet.io.images import read_image_uint8
from dmvsnet.mesh.export import read_mesh
from dmvsnet.pipeline.out_record import read_record


def test_photos_to_cloud_and_report(tmp_path, page):
    photos = write_motorcycle_photos(tmp_path / "photos")
    out = tmp_path / "out"
    args = ["reconstruct", "--images", str(photos), "--out", str(out), "--max-size", "512", "--threads", "1",
            "--max-features", "1500", "--adapt", "0"]  # the adapted path: the stereo-pair test below
    # (--max-size bounds SIFT's image size too: at 256 px too few features match to place all 5 photos)
    assert main(args) == 0
    cloud = read_ply(out / "report" / "scene.ply")
    assert len(cloud) > 50 and np.isfinite(cloud.points).all()
    html = (out / "report" / "index.html").read_text()
    assert "5 of 5 photos registered" in html
    for name in ("View 0: view0.png", "View 2: view2.png", "View 4: view4.png"):
        assert f"<h3>{name}</h3>" in html
    assert "SfM units (median depth 600)" in html and "sfm (s)" in html
    assert "kept in the cloud (share)" in html
    scene_w = read_image_uint8(next((out / "scene" / "images").iterdir())).shape[1]
    depth_w = read_pfm(out / "depths" / "scene" / "depth_est" / "00000000.pfm").shape[1]
    assert depth_w == scene_w // 32 * 32 > 320  # the photo's own size, not the weights' 256x320
    assert "Spacing of the photos: neighbouring photos see the scene under a median angle of" in html
    assert "Cameras: no focal length in the photos" in html and "principal point" in html
    assert "as trained, on synthetic scenes only (--adapt 0)" in html
    # the surface: beside the cloud, as glb for the web, in the report with its size and time, recorded
    mesh = read_mesh(out / "report" / "scene.glb")
    assert len(mesh.faces) > 100
    assert len(read_mesh(out / "report" / "scene_mesh.ply").faces) == len(mesh.faces)
    assert f"Surface mesh: {len(mesh.faces):,} faces" in html and "mesh (s)" in html and "made in" in html
    assert {"report/scene.glb", "report/scene_mesh.ply"} <= set(read_record(out)["reconstruct"])
    page.goto((out / "report" / "index.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state]", timeout=30_000)
    assert page.get_attribute(".dmvsnet-viewer", "data-state") == "ready"
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "mesh"
    assert page.locator("button[data-camera]").count() == 5
    page.set_viewport_size({"width": 390, "height": 800})  # a phone: no sideways scrolling
    page.reload()
    page.wait_for_selector(".dmvsnet-viewer[data-state='ready']", timeout=30_000)
    assert page.evaluate("document.documentElement.scrollWidth") <= 390
    assert page.errors == []
    kept = [out / "scene" / "pair.txt", out / "depths" / "scene" / "depth_est" / "00000000.pfm",
            out / "report" / "scene.glb", out / "report" / "scene_mesh.ply"]
    stamps = [p.stat().st_mtime_ns for p in kept]
    assert main(args) == 0  # the second run reuses the camera poses, the depth maps and the mesh
    assert [p.stat().st_mtime_ns for p in kept] == stamps
    assert "(reused)" in (out / "report" / "index.html").read_text()


def test_a_stereo_pair_reconstructs_with_adaptation(tmp_path):
    photos = write_motorcycle_photos(tmp_path / "photos")
    for extra in ("view1.png", "view2.png", "view3.png"):
        (photos / extra).unlink()  # keep the Middlebury left and right photos only
    out = tmp_path / "out"
    assert main(["-q", "reconstruct", "--images", str(photos), "--out", str(out), "--max-size", "256",
                 "--threads", "1", "--max-features", "1500", "--adapt", "2", "--no-mesh"]) == 0  # min-views 1
    assert len(read_ply(out / "report" / "scene.ply")) > 50
    assert sorted(p.name for p in (out / "report").iterdir()) == ["index.html", "scene.ply"]  # --no-mesh
    html = (out / "report" / "index.html").read_text()
    assert "2 of 2 photos registered" in html
    assert "and two photos cannot determine it" in html and "1.2 times the longer side" in html
    assert "fine-tuned on these photos for 2 steps" in html
    assert read_manifest(out / "depths" / "scene")["adapt"]["steps"] == 2


def test_the_python_api_passes_adaptation_on(tmp_path, monkeypatch):
    import dmvsnet
    import dmvsnet.pipeline.reconstruct as pipeline

    seen = []
    monkeypatch.setattr(pipeline, "reconstruct",
                        lambda images, out, options, progress, video: seen.append(options))
    dmvsnet.reconstruct(tmp_path, tmp_path / "out", adapt_steps=7)
    dmvsnet.reconstruct(tmp_path, tmp_path / "out")
    dmvsnet.reconstruct(tmp_path, tmp_path / "out", adapt_steps=0)
    assert [o.predict.adapt.steps for o in seen] == [7, AdaptOptions.photos().steps, 0]


def test_reconstruct_adapts_to_the_photos_by_default(tmp_path, monkeypatch):
    import dmvsnet.pipeline.reconstruct as pipeline

    seen = []
    result = SimpleNamespace(registered=2, photos=2, points=0, ply="p", report="r", mesh_files=None)
    monkeypatch.setattr(pipeline, "reconstruct",
                        lambda images, out, options, video: seen.append(options) or result)
    base = ["reconstruct", "--images", str(tmp_path), "--out", str(tmp_path / "out")]
    assert main(base) == 0 and main(base + ["--adapt", "0"]) == 0
    assert seen[0].predict.adapt == AdaptOptions.photos() and seen[0].predict.adapt.steps > 0
    assert not seen[1].predict.adapt.enabled
    assert pipeline.ReconstructOptions().predict.adapt == AdaptOptions.photos()


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_a_second_run_into_a_folder_in_use_is_refused_before_sfm(tmp_path, caplog, monkeypatch):
    """The later run's SfM used to replace scene/ while the first one predicted from it."""
    import dmvsnet.pipeline.reconstruct as pipeline

    monkeypatch.setattr(pipeline, "run_sfm", lambda *a, **k: pytest.fail("SfM ran"))
    out = tmp_path / "out"
    (out / "scene").mkdir(parents=True)
    (out / "scene/pair.txt").write_text("the first run's poses")
    before = _tree(out)
    with open(out / LOCK, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with caplog.at_level(logging.ERROR):
            rc = main(["-q", "reconstruct", "--images", str(tmp_path), "--out", str(out), "--overwrite"])
    assert rc == 2 and str(out / LOCK) in caplog.text and "another dmvsnet process" in caplog.text
    assert _tree(out) == {**before, LOCK: b""}


def test_redoing_the_poses_is_refused_where_scene_holds_files_it_did_not_write(tmp_path, caplog,
                                                                               monkeypatch):
    import dmvsnet.pipeline.reconstruct as pipeline

    monkeypatch.setattr(pipeline, "run_sfm", lambda *a, **k: pytest.fail("SfM ran"))
    out = tmp_path / "out"
    (out / "scene/images").mkdir(parents=True)
    (out / "scene/images/keep.jpg").write_bytes(b"a photo of mine")
    (out / "depths/scene/depth_est").mkdir(parents=True)
    (out / "depths/scene/depth_est/00000000.pfm").write_bytes(b"maps of another program")
    before = _tree(out)
    with caplog.at_level(logging.ERROR):
        rc = main(["-q", "reconstruct", "--images", str(tmp_path), "--out", str(out), "--overwrite"])
    assert rc == 2 and "scene/images/keep.jpg" in caplog.text and "depths/scene/depth_est" in caplog.text
    assert _tree(out) == before


def test_redoing_the_poses_removes_only_its_own_depth_maps(tmp_path, monkeypatch):
    import dmvsnet.pipeline.reconstruct as pipeline
    from dmvsnet.errors import DMVSNetError
    from dmvsnet.pipeline.out_folder import claim_out_folder

    out = tmp_path / "out"
    with claim_out_folder(out, "reconstruct", ["depths"]):  # a run's outputs, recorded as its own
        (out / "depths/scene/depth_est").mkdir(parents=True)
        (out / "depths/scene/depth_est/00000000.pfm").write_bytes(b"old poses' map")
    (out / "depths/compare").mkdir()
    (out / "depths/compare/colmap.pfm").write_bytes(b"the user's")

    def sfm(images, scene, options):
        assert not (out / "depths/scene").exists()  # the old maps are gone before new poses land
        raise DMVSNetError("stop here")

    monkeypatch.setattr(pipeline, "run_sfm", sfm)
    assert main(["-q", "reconstruct", "--images", str(tmp_path), "--out", str(out), "--overwrite"]) == 2
    assert (out / "depths/compare/colmap.pfm").read_bytes() == b"the user's"  # rmtree(depths) took it


def test_a_file_of_the_users_where_the_mesh_goes_is_refused_before_sfm(tmp_path, caplog, monkeypatch):
    import dmvsnet.pipeline.reconstruct as pipeline

    monkeypatch.setattr(pipeline, "run_sfm", lambda *a, **k: pytest.fail("SfM ran"))
    out = tmp_path / "out"
    (out / "report").mkdir(parents=True)
    (out / "report/scene.glb").write_bytes(b"my own model")
    before = _tree(out)
    with caplog.at_level(logging.ERROR):
        assert main(["-q", "reconstruct", "--images", str(tmp_path), "--out", str(out)]) == 2
    assert "report/scene.glb" in caplog.text and _tree(out) == before
    # without the mesh nothing is written there, and the run goes on (to SfM, here stopped)
    monkeypatch.setattr(pipeline, "run_sfm", lambda *a, **k: (_ for _ in ()).throw(DMVSNetError("stop")))
    assert main(["-q", "reconstruct", "--images", str(tmp_path), "--out", str(out), "--no-mesh"]) == 2
    assert "stop" in caplog.text and (out / "report/scene.glb").read_bytes() == b"my own model"
