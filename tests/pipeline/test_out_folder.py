"""The --out folder of demo/reconstruct: a record of the command's own files, foreign files refused
(or tolerated, never deleted), one lock for the whole folder."""
import fcntl
import os

import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.inference.manifest import LOCK
from dmvsnet.pipeline.out_folder import RECORD, claim_out_folder, read_record, survey
from tests.support.files import tree, write_file

SUBTREES = ("data", "depths", "report")


def test_files_written_in_the_block_are_recorded_and_found_own_next_time(tmp_path):
    out = tmp_path / "out"
    with claim_out_folder(out, "demo", SUBTREES) as folder:
        write_file(out / "data/scan1/a.txt")
        assert not folder.foreign
    assert read_record(out)["demo"] == ["data/scan1/a.txt"]
    again = survey(out, "demo", SUBTREES)
    assert again.owned == {"data/scan1/a.txt"} and not again.foreign
    assert survey(out, "reconstruct", SUBTREES).foreign.keys() == {"data/scan1/a.txt"}  # not its file


def test_a_failing_block_still_records_what_it_wrote(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with claim_out_folder(out, "demo", SUBTREES):
            write_file(out / "depths/scan1/d.pfm")
            raise RuntimeError("interrupted")
    assert survey(out, "demo", SUBTREES).owned == {"depths/scan1/d.pfm"}


def test_foreign_files_are_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "out"
    write_file(out / "thesis.tex")
    before = tree(out)
    with pytest.raises(DMVSNetError) as e:
        with claim_out_folder(out, "demo", SUBTREES):
            pytest.fail("the block ran")
    assert str(out) in str(e.value) and "thesis.tex" in str(e.value) and "--overwrite" in str(e.value)
    assert tree(out) == before  # no lock file, no record


def test_tolerated_foreign_files_are_left_and_stay_foreign(tmp_path):
    out = tmp_path / "out"
    write_file(out / "thesis.tex", "mine")
    with claim_out_folder(out, "demo", SUBTREES, tolerate=True):
        write_file(out / "report/index.html")
    assert (out / "thesis.tex").read_text() == "mine"
    assert survey(out, "demo", SUBTREES).foreign.keys() == {"thesis.tex"}


@pytest.mark.parametrize("foreign", ["data/scan1/images/0.jpg", "data/scan1"])
def test_foreign_files_where_the_command_writes_are_refused_even_when_tolerated(tmp_path, foreign):
    out = tmp_path / "out"
    write_file(out / foreign, "mine")
    with pytest.raises(DMVSNetError, match="where `dmvsnet demo` writes are not its own"):
        with claim_out_folder(out, "demo", SUBTREES, protected=["data/scan1"], tolerate=True):
            pytest.fail("the block ran")
    assert (out / foreign).read_text() == "mine"


def test_a_link_in_the_way_of_a_protected_path_is_refused(tmp_path):
    elsewhere = write_file(tmp_path / "elsewhere/scan1/keep.txt", "mine")
    (tmp_path / "out").mkdir()
    os.symlink(elsewhere.parent.parent, tmp_path / "out/data")  # writing data/scan1 would land there
    with pytest.raises(DMVSNetError, match="data"):
        with claim_out_folder(tmp_path / "out", "demo", SUBTREES, protected=["data/scan1"], tolerate=True):
            pytest.fail("the block ran")
    assert elsewhere.read_text() == "mine"


def test_remove_owned_deletes_only_the_commands_files_and_the_folders_they_emptied(tmp_path):
    out = tmp_path / "out"
    with claim_out_folder(out, "demo", SUBTREES):
        write_file(out / "data/scan1/images/0.jpg")
        write_file(out / "data/Points/stl/stl001_total.ply")
    write_file(out / "data/notes.txt", "mine")
    (out / "data/empty_of_mine").mkdir()
    with claim_out_folder(out, "demo", SUBTREES, tolerate=True) as folder:
        assert folder.remove_owned("data") == 2
    assert tree(out / "data") == ["empty_of_mine", "notes.txt"]
    assert (out / "data/notes.txt").read_text() == "mine"


def test_a_foreign_file_the_run_rewrites_becomes_its_own_and_other_commands_keep_theirs(tmp_path):
    out = tmp_path / "out"
    with claim_out_folder(out, "demo", SUBTREES):
        write_file(out / "data/scan1/a.txt")
    write_file(out / "report/index.html", "an earlier version's report")
    with claim_out_folder(out, "reconstruct", SUBTREES, tolerate=True):
        write_file(out / "report/index.html", "this run's report")
    record = read_record(out)
    assert record["reconstruct"] == ["report/index.html"] and record["demo"] == ["data/scan1/a.txt"]


def test_a_held_lock_refuses_a_second_run_at_once(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with open(out / LOCK, "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(DMVSNetError) as e:
            with claim_out_folder(out, "reconstruct", SUBTREES):
                pytest.fail("the block ran")
    assert str(out / LOCK) in str(e.value) and "another dmvsnet process" in str(e.value)
    assert tree(out) == [LOCK] and not (out / RECORD).exists()


def test_other_top_level_folders_are_one_foreign_entry_and_not_read_through(tmp_path, monkeypatch):
    out = tmp_path / "home"
    write_file(out / "Documents/taxes/2025.pdf")
    walked = []
    real_walk = os.walk
    monkeypatch.setattr(os, "walk", lambda top, **k: walked.append(str(top)) or real_walk(top, **k))
    with pytest.raises(DMVSNetError, match=r"holds 1 file\(s\) .*\(Documents/\)"):
        with claim_out_folder(out, "demo", SUBTREES):
            pytest.fail("the block ran")
    assert walked == []  # the home folder's Documents were not listed one by one


def test_another_commands_files_where_this_one_does_not_look_stay_recorded(tmp_path):
    out = tmp_path / "out"
    with claim_out_folder(out, "reconstruct", ("scene", "depths")):
        write_file(out / "scene/pair.txt")
    with claim_out_folder(out, "demo", SUBTREES, tolerate=True):
        write_file(out / "data/scan1/a.txt")
    assert read_record(out) == {"reconstruct": ["scene/pair.txt"], "demo": ["data/scan1/a.txt"]}
