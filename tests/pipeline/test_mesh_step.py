"""The mesh stage of demo and reconstruct: meshes a cloud beside it (PLY, glb, stamp), reads the files
back on a rerun with the same cloud and settings, and meshes again when either changed or a file is
missing or damaged; a cloud that cannot be meshed costs the run its mesh only."""
import logging

import pytest

from dmvsnet.io import read_ply, write_ply
from dmvsnet.mesh import MeshOptions
from dmvsnet.pipeline.mesh_step import MeshFiles, mesh_or_none, mesh_stage
from support.spheres import sphere_cloud

FAST = MeshOptions(depth=5)


def _cloud(path, **kw):
    c = sphere_cloud(**kw)
    write_ply(path, c.points, c.colors, c.normals)
    return read_ply(path)


@pytest.fixture
def files(tmp_path):
    (tmp_path / "report").mkdir()
    return MeshFiles.for_cloud(tmp_path / "report" / "scene.ply")


def test_the_files_go_beside_the_cloud(files):
    assert [p.name for p in files.all()] == ["scene_mesh.ply", "scene.glb", ".scene_mesh.json"]


def test_a_rerun_reuses_the_mesh_and_a_change_makes_it_again(files):
    cloud = _cloud(files.cloud)
    first = mesh_stage(cloud, files, FAST)
    assert not first.reused and all(p.is_file() for p in files.all())
    stamps = [p.stat().st_mtime_ns for p in files.all()]
    again = mesh_stage(cloud, files, FAST.with_(threads=1))  # the thread count does not matter
    assert again.reused and [p.stat().st_mtime_ns for p in files.all()] == stamps
    assert len(again.mesh.faces) == len(first.mesh.faces) and (again.mesh.colors == first.mesh.colors).all()
    assert "reused" in again.describe() and f"{len(first.mesh.faces):,} faces" in again.describe()
    assert not mesh_stage(cloud, files, FAST.with_(depth=6)).reused  # other settings
    assert not mesh_stage(_cloud(files.cloud, seed=1), files, FAST.with_(depth=6)).reused  # another cloud
    files.glb.unlink()
    assert not mesh_stage(read_ply(files.cloud), files, FAST.with_(depth=6)).reused  # a file missing
    files.ply.write_bytes(b"ply\nformat nonsense\n")
    redone = mesh_stage(read_ply(files.cloud), files, FAST.with_(depth=6))  # a damaged file
    assert not redone.reused and len(redone.mesh.faces) > 0


def test_a_cloud_that_cannot_be_meshed_gives_no_mesh_and_a_warning(files, caplog):
    cloud = _cloud(files.cloud, n=5)
    seconds = {}
    with caplog.at_level(logging.WARNING):
        assert mesh_or_none(cloud, files, FAST, seconds, "4/5") is None
    assert "no surface mesh" in caplog.text and "too few to mesh" in caplog.text
    assert not any(p.exists() for p in files.all()) and seconds["mesh"] >= 0
    assert mesh_or_none(cloud, files, None, seconds := {}, "4/5") is None and seconds == {}  # none asked
