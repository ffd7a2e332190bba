"""``synth --overwrite`` replaces a dataset synth wrote (recorded, or named as its writers name their
files by an earlier version) and refuses any other folder, deleting nothing."""
import pytest

from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.pipeline.out_record import RECORD
from dmvsnet.synthetic import SynthOptions, write_dataset

TINY = SynthOptions.tiny(num_views=2, stl_spacing=2.0)


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("layout", ["dtu-test", "dtu-train", "blendedmvs"])
@pytest.mark.parametrize("earlier", [False, True], ids=["recorded", "earlier-version"])
def test_overwrite_replaces_a_dataset_synth_wrote(tmp_path, layout, earlier):
    out = write_dataset(tmp_path / "data", TINY.replace(num_lights=1), layout, 1, seed=1)
    if earlier:  # as a version before the record left it: every file named as the writers name them
        (out / RECORD).unlink()
    first = _tree(out)
    write_dataset(out, TINY.replace(num_lights=1), layout, 1, seed=2, overwrite=True)
    second = _tree(out)
    assert {k: v for k, v in second.items() if k != RECORD} != \
        {k: v for k, v in first.items() if k != RECORD}  # the new seed's scene
    assert RECORD in second and sorted(p.name for p in tmp_path.iterdir()) == ["data"]


def test_overwrite_replaces_a_dataset_of_another_layout(tmp_path):
    out = write_dataset(tmp_path / "data", TINY, "dtu-test", 1)
    (out / RECORD).unlink()
    write_dataset(out, TINY, "blendedmvs", 1, overwrite=True)
    assert not (out / "scan1").exists() and (out / "all_list.txt").is_file()


def test_cli_overwrite_refuses_a_folder_with_other_files_and_keeps_them(tmp_path, caplog):
    out = write_dataset(tmp_path / "data", TINY, "dtu-test", 1)
    (out / "scan1" / "notes.txt").write_text("mine")
    (out / "results").mkdir()
    (out / "results" / "scan1.ply").write_text("a fused cloud")
    before = _tree(tmp_path)
    assert main(["synth", "--out", str(out), "--preset", "tiny", "--views", "2", "--overwrite"]) == 2
    assert (f"{out}: holds 2 entries `dmvsnet synth` did not write (results/, scan1/notes.txt); "
            "--overwrite replaces only a folder `dmvsnet synth` wrote") in caplog.text
    assert _tree(tmp_path) == before


def test_overwrite_refuses_a_folder_that_is_no_dataset(tmp_path):
    out = tmp_path / "home"
    (out / "Points" / "stl").mkdir(parents=True)  # named as synth names its files, but no dataset list
    (out / "Points" / "stl" / "stl001_total.ply").write_text("a reference cloud of the user's")
    with pytest.raises(DMVSNetError, match=r"home: is not a folder `dmvsnet synth` wrote"):
        write_dataset(out, TINY, "dtu-test", 1, overwrite=True)
    assert (out / "Points" / "stl" / "stl001_total.ply").read_text() == "a reference cloud of the user's"


@pytest.mark.parametrize("where", ["out", "out/meshes"])
def test_a_mesh_inside_out_is_refused(tmp_path, where):
    import trimesh

    mesh = tmp_path / where / "knot.ply"
    mesh.parent.mkdir(parents=True)
    trimesh.creation.torus(major_radius=30, minor_radius=8).export(mesh)
    with pytest.raises(DMVSNetError, match=r"out: --out holds the --mesh input"):
        write_dataset(tmp_path / "out", TINY.replace(meshes=(str(mesh),)), "dtu-test", 1, overwrite=True)
    assert mesh.is_file()
