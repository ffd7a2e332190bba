import fcntl
import io
import json
import logging
import math
import re

import numpy as np
import pytest
from PIL import Image

from dmvsnet.cli.main import main
from dmvsnet.inference.manifest import LOCK
from dmvsnet.io import read_ply
from dmvsnet.mesh.export import read_mesh


def test_demo_writes_a_self_contained_report(parity_dir, tmp_path, capsys, page):
    out = tmp_path / "demo"
    rc = main(["-q", "demo", "--out", str(out), "--checkpoint", str(parity_dir / "checkpoint.ckpt"),
               "--views", "6", "--height", "128", "--width", "160", "--threads", "1"])
    assert rc == 0
    html = (out / "report/index.html").read_text()
    # every picture embedded, nothing fetched from elsewhere
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) >= 12
    assert not re.search(r'<img src="(?!data:)', html)
    assert not re.search(r'<(script|link|iframe)[^>]* (src|href)=', html)  # no external scripts or styles
    assert not re.search(r'(src|href)="https?:', html) and "import(" not in html
    assert "saddle-cell ratio" in html and "accuracy (mm)" in html
    assert len(read_ply(out / "report/scan1.ply")) > 0
    summary = capsys.readouterr().out
    assert "report:" in summary
    acc = float(re.search(r"accuracy ([0-9.]+) mm", summary).group(1))
    assert math.isfinite(acc)
    # the interactive cloud draws in a real browser, offline, without errors
    page.goto((out / "report/index.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state]", timeout=30_000)
    assert page.get_attribute(".dmvsnet-viewer", "data-state") == "ready"
    shot = np.asarray(Image.open(io.BytesIO(page.query_selector(".dmvsnet-viewer canvas").screenshot())))
    rgb = shot[..., :3].astype(int)
    frustum_red = (rgb[..., 0] > rgb[..., 1] + 100) & (rgb[..., 0] > rgb[..., 2] + 100)
    drawn = ((np.abs(rgb - 250).sum(axis=2) > 60) & ~frustum_red).sum()
    assert drawn > len(read_ply(out / "report/scan1.ply")) // 2  # not blank: points of 2x2 pixels
    assert page.evaluate("document.documentElement.scrollWidth") <= 800
    # the surface is shown first, the points a choice away; its files are beside the cloud
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "mesh"
    page.select_option(".viewer-show", "points")
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "points"
    assert page.errors == []
    mesh = read_mesh(out / "report/scan1.glb")
    assert len(mesh.faces) > 0 and mesh.colors is not None  # (the parity weights: a small cloud)
    assert len(read_mesh(out / "report/scan1_mesh.ply").faces) == len(mesh.faces)
    assert f"mesh:   {out / 'report/scan1.glb'} ({len(mesh.faces)} faces" in summary
    assert "Surface mesh: " in html and "mesh (s)" in html and 'href="scan1.glb"' in html


def test_demo_without_a_mesh(parity_dir, tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["-q", "demo", "--out", str(out), "--checkpoint", str(parity_dir / "checkpoint.ckpt"),
                 "--views", "6", "--height", "96", "--width", "128", "--threads", "1", "--no-mesh"]) == 0
    assert sorted(p.name for p in (out / "report").iterdir()) == ["index.html", "scan1.ply"]
    html = (out / "report/index.html").read_text()
    assert 'class="viewer-show"' not in html and "Surface mesh" not in html
    assert "mesh:" not in capsys.readouterr().out


def test_demo_rejects_bad_size(tmp_path, caplog):
    rc = main(["-q", "demo", "--out", str(tmp_path / "d"), "--height", "100", "--width", "160"])
    assert rc == 2 and "32" in caplog.text
    assert not (tmp_path / "d" / "report").exists()


def test_rerun_with_other_weights_redoes_the_depth_maps(parity_dir, tmp_path, capsys):
    """A demo into a folder that holds another run's depth maps reports the new weights' maps."""
    def run(out, *extra):
        assert main(["-q", "demo", "--out", str(out), "--views", "6", "--height", "96", "--width", "128",
                     "--threads", "1", *extra]) == 0
        return re.search(r"depth error ([0-9.]+) mm", capsys.readouterr().out).group(1)

    first = run(tmp_path / "d", "--checkpoint", str(parity_dir / "checkpoint.ckpt"))
    again = run(tmp_path / "d")  # the shipped weights, same folder
    fresh = run(tmp_path / "fresh")
    assert again == fresh and again != first


def _demo(out, *extra):
    return main(["-q", "demo", "--out", str(out), "--views", "6", "--height", "96", "--width", "128",
                 "--threads", "1", *extra])


def _files(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("stamp", [None, '{"views": 99}'], ids=["no stamp", "another stamp"])
def test_a_users_scene_folder_is_refused_not_deleted(tmp_path, caplog, stamp):
    """The demo used to delete OUT/data and OUT/depths when data/scan1 had no stamp, or another one."""
    out = tmp_path / "d"
    (out / "data/scan1/images").mkdir(parents=True)
    (out / "data/scan1/images/holiday.jpg").write_bytes(b"my photo")
    (out / "depths").mkdir()
    (out / "depths/notes.txt").write_text("my notes")
    if stamp:
        (out / "data/demo_scene.json").write_text(stamp)
    before = _files(out)
    for extra in ([], ["--overwrite"]):
        caplog.clear()
        with caplog.at_level(logging.ERROR):
            assert _demo(out, *extra) == 2
        assert str(out) in caplog.text and "data/scan1/images/holiday.jpg" in caplog.text
        assert "Traceback" not in caplog.text
        assert _files(out) == before  # nothing deleted, nothing written (no lock file either)


def test_a_second_demo_into_a_folder_in_use_is_refused_at_once(tmp_path, caplog):
    out = tmp_path / "d"
    out.mkdir()
    with open(out / LOCK, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with caplog.at_level(logging.ERROR):
            assert _demo(out) == 2
    assert str(out / LOCK) in caplog.text and "another dmvsnet process" in caplog.text
    assert sorted(p.name for p in out.iterdir()) == [LOCK]


def test_overwrite_writes_beside_other_files_and_a_rerun_replaces_only_its_own(tmp_path, caplog):
    out = tmp_path / "d"
    (out / "data").mkdir(parents=True)
    (out / "thesis.tex").write_text("mine")
    (out / "data/calibration.txt").write_text("mine too")
    with caplog.at_level(logging.ERROR):
        assert _demo(out) == 2  # without --overwrite: refused, naming what is foreign
    assert "thesis.tex" in caplog.text and "--overwrite" in caplog.text
    assert not (out / "report").exists()
    assert _demo(out, "--overwrite") == 0
    first = (out / "data/scan1/images/00000000.jpg").read_bytes()
    assert _demo(out, "--overwrite", "--seed", "8") == 0  # another scene: its own files re-rendered
    assert (out / "data/scan1/images/00000000.jpg").read_bytes() != first
    assert json.loads((out / "data/demo_scene.json").read_text())["seed"] == 8
    assert (out / "thesis.tex").read_text() == "mine"
    assert (out / "data/calibration.txt").read_text() == "mine too"
    assert (out / "report/index.html").is_file()
