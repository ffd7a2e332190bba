import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.report.view_sources import find_sources


def test_run_output_folder_gives_cloud_depths_and_names(run_folder):
    s = find_sources(run_folder)
    assert s.ply == run_folder / "report" / "scene.ply"
    assert s.depth_scene == run_folder / "depths" / "scene"
    assert s.names == {0: "photo_0.jpg", 1: "photo_1.jpg", 2: "photo_2.jpg"}


def test_predicted_scene_and_bare_ply(run_folder):
    assert find_sources(run_folder / "depths" / "scene").ply is None
    bare = find_sources(run_folder / "report" / "scene.ply")
    assert (bare.ply, bare.depth_scene, bare.mesh) == (run_folder / "report" / "scene.ply", None, None)
    with_depths = find_sources(run_folder / "report" / "scene.ply", run_folder / "depths" / "scene")
    assert with_depths.depth_scene == run_folder / "depths" / "scene"


@pytest.mark.parametrize("make, message", [
    (lambda d: d / "missing", "no such file or folder"),
    (lambda d: (d / "cloud.txt").write_text("x") and d / "cloud.txt", "not a .ply file"),
    (lambda d: d, "neither a predicted scene"),
])
def test_refusals_name_the_path(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(DMVSNetError, match=message) as e:
        find_sources(path)
    assert str(path) in str(e.value)


def test_depths_that_are_not_a_predicted_scene(run_folder, tmp_path):
    with pytest.raises(DMVSNetError, match="not a predicted scene"):
        find_sources(run_folder / "report" / "scene.ply", tmp_path)


def test_the_mesh_beside_a_cloud_is_found_and_never_taken_for_the_cloud(run_folder):
    mesh = run_folder / "report" / "scene_mesh.ply"
    mesh.write_bytes(b"ply")  # (found by its name; read when shown)
    for path in (run_folder, run_folder / "report" / "scene.ply"):
        s = find_sources(path)
        assert (s.ply, s.mesh) == (run_folder / "report" / "scene.ply", mesh)
