"""`dmvsnet fuse` with long scene names: a cloud whose name fits the file system is written (the atomic
writer's temporary name fits too), and one whose name cannot exist is refused before any fusing."""
import logging
import shutil

from dmvsnet.cli.main import main
from dmvsnet.io import read_ply
from dmvsnet.io.atomic import name_limit


def _scene(parity_dir, root, name):
    (root / "data" / name).mkdir(parents=True)
    shutil.copy(parity_dir / "data/scan1/pair.txt", root / "data" / name / "pair.txt")
    shutil.copytree(parity_dir / "fusion/input", root / "depths" / name)


def _fuse(root):
    return main(["-q", "fuse", "--data", str(root / "data"), "--depths", str(root / "depths"),
                 "--out", str(root / "ply"), "--conf", "0.0", "--min-views", "1"])


def test_a_250_character_scene_name_fuses(parity_dir, tmp_path):
    name = "s" * 250
    _scene(parity_dir, tmp_path, name)
    assert _fuse(tmp_path) == 0
    assert len(read_ply(tmp_path / "ply" / f"{name}.ply")) > 0
    assert [p.name for p in (tmp_path / "ply").iterdir()] == [f"{name}.ply"]


def test_a_cloud_name_over_the_limit_is_refused_before_fusing(parity_dir, tmp_path, caplog, monkeypatch):
    name = "s" * (name_limit(tmp_path) - 3)  # a folder can have it; NAME.ply is one byte too long
    _scene(parity_dir, tmp_path, name)
    import dmvsnet.fusion.fuse as fuse

    monkeypatch.setattr(fuse, "fuse_views", lambda *a, **k: (_ for _ in ()).throw(AssertionError("fused")))
    with caplog.at_level(logging.ERROR):
        assert _fuse(tmp_path) == 2
    assert f"{name}.ply" in caplog.text and "file name" in caplog.text
    assert not (tmp_path / "ply").exists()
