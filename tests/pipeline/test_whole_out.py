"""An --out folder written as a whole (sfm, import-colmap, synth): --overwrite replaces a folder the
command wrote (recorded, or of an earlier version: every file named as the command names its files),
and refuses anything else, deleting nothing."""
import os

import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.pipeline.out_record import RECORD, read_record, write_record
from dmvsnet.pipeline.whole_out import (FolderLayout, check_replaceable, foreign_entries,
                                        refuse_inputs_inside, whole_out_folder)
from tests.support.files import tree, write_file

LAYOUT = FolderLayout("sfm", (r"images/\d{8}\.jpg", r"pair\.txt", r"sparse/cameras\.bin"), (r"pair\.txt",),
                      kin=("import-colmap",))


def _earlier_scene(root):
    """A scene as an earlier version wrote it: the layout's files, no record."""
    write_file(root / "images/00000000.jpg", "old")
    write_file(root / "pair.txt", "old")
    write_file(root / "sparse/cameras.bin", "old")
    return root


def _replace(out, overwrite=True, inputs=()):
    with whole_out_folder(out, LAYOUT, overwrite, inputs) as tmp:
        write_file(tmp / "pair.txt", "new")
        write_file(tmp / "images/00000000.jpg", "new")


def test_a_folder_of_an_earlier_version_is_replaced_and_the_new_one_recorded(tmp_path):
    out = _earlier_scene(tmp_path / "scene")
    _replace(out)
    assert tree(out) == [RECORD, "images", "images/00000000.jpg", "pair.txt"]
    assert (out / "pair.txt").read_text() == "new"
    assert read_record(out) == {"sfm": ["images/00000000.jpg", "pair.txt"]}
    assert not [p for p in tmp_path.iterdir() if p.name != "scene"]  # no staging folder left


def test_a_recorded_folder_is_replaced_also_where_its_files_are_not_the_layouts(tmp_path):
    out = tmp_path / "scene"
    write_file(out / "notes/of-a-later-version.txt")  # a name this version does not know, but recorded
    write_record(out, {"import-colmap": ["notes/of-a-later-version.txt"]})  # a kin's folder
    check_replaceable(out, LAYOUT)
    _replace(out)
    assert not (out / "notes").exists()


@pytest.mark.parametrize("foreign, named", [
    ("thesis.tex", "thesis.tex"), ("images/IMG_0001.JPG", "images/IMG_0001.JPG"),
    ("sparse/0/cameras.bin", "sparse/0/"), ("Documents/taxes.pdf", "Documents/")])
def test_a_folder_with_foreign_entries_is_refused_and_nothing_is_deleted(tmp_path, foreign, named):
    out = _earlier_scene(tmp_path / "scene")
    write_file(out / foreign, "mine")
    before = tree(tmp_path)
    with pytest.raises(DMVSNetError) as e:
        with whole_out_folder(out, LAYOUT, True):
            pytest.fail("the block ran")
    assert f"{out}: holds 1 entry `dmvsnet sfm` did not write ({named})" in str(e.value)
    assert tree(tmp_path) == before and (out / foreign).read_text() == "mine"


def test_a_recorded_folder_with_a_file_added_since_is_refused(tmp_path):
    out = tmp_path / "scene"
    _replace(out, overwrite=False)
    write_file(out / "my-notes.txt", "mine")
    with pytest.raises(DMVSNetError, match=r"holds 1 entry `dmvsnet sfm` did not write \(my-notes.txt\)"):
        _replace(out)
    assert (out / "my-notes.txt").read_text() == "mine"


def test_layout_files_without_a_marker_or_record_are_not_taken_for_an_output(tmp_path):
    out = tmp_path / "colmap-project"
    write_file(out / "sparse/cameras.bin", "a user's model")  # named like sfm's, but no scene beside it
    with pytest.raises(DMVSNetError, match=r"is not a folder `dmvsnet sfm` wrote .*none of pair.txt"):
        _replace(out)
    assert (out / "sparse/cameras.bin").read_text() == "a user's model"


def test_a_home_folder_is_refused_without_being_read_through(tmp_path, monkeypatch):
    home = tmp_path / "home"
    write_file(home / "Documents/taxes/2025.pdf")
    write_file(home / "pair.txt")  # even with a scene's file in it
    scanned = []
    real = os.scandir
    monkeypatch.setattr(os, "scandir", lambda path: scanned.append(str(path)) or real(path))
    assert foreign_entries(home, LAYOUT, set()) == ["Documents/"]
    assert scanned == [str(home)]


def test_a_link_where_a_layout_folder_goes_is_foreign_and_not_followed(tmp_path):
    elsewhere = write_file(tmp_path / "photos/00000000.jpg", "mine")
    out = tmp_path / "scene"
    write_file(out / "pair.txt")
    os.symlink(elsewhere.parent, out / "images")
    with pytest.raises(DMVSNetError, match=r"\(images\)"):
        _replace(out)
    assert elsewhere.read_text() == "mine"


def test_files_added_while_the_command_ran_are_refused_and_the_old_folder_kept(tmp_path):
    out = _earlier_scene(tmp_path / "scene")
    with pytest.raises(DMVSNetError, match="late.txt"):
        with whole_out_folder(out, LAYOUT, True) as tmp:
            write_file(tmp / "pair.txt", "new")
            write_file(out / "late.txt", "mine")  # the user, during a long run
    assert (out / "late.txt").read_text() == "mine" and (out / "pair.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]


def test_without_overwrite_an_existing_folder_is_refused(tmp_path):
    out = _earlier_scene(tmp_path / "scene")
    with pytest.raises(DMVSNetError, match="already exists"):
        _replace(out, overwrite=False)
    assert (out / "pair.txt").read_text() == "old"


@pytest.mark.parametrize("overwrite", [False, True])
@pytest.mark.parametrize("where", ["same", "above"])
def test_an_out_that_is_or_holds_an_input_is_refused_before_any_work(tmp_path, where, overwrite):
    photos = write_file(tmp_path / "project/photos/IMG_0001.JPG", "mine").parent
    out = photos if where == "same" else photos.parent
    with pytest.raises(DMVSNetError, match=r"--out (is|holds) the --images input"):
        with whole_out_folder(out, LAYOUT, overwrite, inputs=[("--images", photos)]):
            pytest.fail("the block ran")
    assert tree(tmp_path) == ["project", "project/photos", "project/photos/IMG_0001.JPG"]


def test_an_out_inside_an_input_folder_or_beside_it_is_accepted(tmp_path):
    photos = write_file(tmp_path / "photos/IMG_0001.JPG", "mine").parent
    refuse_inputs_inside(photos / "scene", [("--images", photos)])
    refuse_inputs_inside(tmp_path / "photos-scene", [("--images", photos)])  # a name's prefix is not a parent
