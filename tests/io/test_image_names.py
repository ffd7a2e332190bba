import json
import os

import pytest

from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.io.image_names import (NAMES_FILE, check_image_names, read_image_names, view_names,
                                    write_image_names)

HOSTILE = ["IMG_0101.jpg", "garden/IMG 0102.jpg", "two\nlines.jpg", "tab\there.jpg", "\"quoted\" 'too'.jpg",
           "<!--<script>a.jpg", "</script><b>x.jpg", "a&b.jpg", "café ☕ 写真.jpg", " leading space.jpg",
           "back\\slash.jpg", "\r\n.jpg"]


def test_names_round_trip_with_spaces_and_folders(tmp_path):
    names = ["IMG_0101.jpg", "garden/IMG 0102.jpg"]
    write_image_names(tmp_path, names)
    assert read_image_names(tmp_path) == names
    assert view_names(tmp_path) == {0: "IMG_0101.jpg", 1: "garden/IMG 0102.jpg"}


def test_any_text_name_round_trips_as_a_json_list(tmp_path):
    write_image_names(tmp_path, HOSTILE)
    assert read_image_names(tmp_path) == HOSTILE
    assert view_names(tmp_path) == dict(enumerate(HOSTILE))
    # the file is a plain JSON list in UTF-8, whatever the locale's encoding
    assert json.loads((tmp_path / NAMES_FILE).read_bytes().decode("utf-8")) == HOSTILE
    assert not (tmp_path / "image_names.txt").exists()


def test_a_name_that_is_not_text_is_refused_naming_the_file(tmp_path):
    bad = os.fsdecode(b"caf\xe9.jpg")  # how Python lists a Latin-1 file name on a UTF-8 file system
    with pytest.raises(FormatError, match=r"image_names.json: cannot store the name of view 1: "
                                          r"'caf\\udce9.jpg' is not valid UTF-8"):
        write_image_names(tmp_path, ["a.jpg", bad])
    assert list(tmp_path.iterdir()) == []  # nothing written, not even a temporary file
    with pytest.raises(DMVSNetError, match=r"photos: photo name 'caf\\udce9.jpg' is not valid UTF-8"):
        check_image_names(["a.jpg", bad], tmp_path / "photos")
    check_image_names(HOSTILE, tmp_path)  # every text name passes
    with pytest.raises(FormatError, match="view 0: the name is empty"):
        write_image_names(tmp_path, [""])


def test_old_txt_file_is_still_read(tmp_path):
    (tmp_path / "image_names.txt").write_bytes("00000000 IMG_0101.jpg\n00000001 café.jpg\n".encode())
    assert read_image_names(tmp_path) == ["IMG_0101.jpg", "café.jpg"]
    write_image_names(tmp_path, ["new.jpg"])  # the JSON file wins once a new version wrote one
    assert read_image_names(tmp_path) == ["new.jpg"]


def test_malformed_txt_file_names_the_line(tmp_path, caplog):
    (tmp_path / "image_names.txt").write_text("00000000 a.jpg\n00000002 b.jpg\n")
    with pytest.raises(FormatError, match=r"image_names.txt:2: expected '00000001 <name>'"):
        read_image_names(tmp_path)
    assert view_names(tmp_path) == {}  # labels fall back to view numbers
    assert "image_names.txt:2" in caplog.text  # and the user is told why


@pytest.mark.parametrize("text, match", [
    ('["a.jpg", ', r"image_names.json:1: not JSON"),
    ('{"0": "a.jpg"}', "expected a JSON list of names, got dict"),
    ('["a.jpg", 3]', "view 1: 3 is not a string"),
    ('["\\ud800.jpg"]', r"view 0: '\\ud800.jpg' is not valid UTF-8"),
])
def test_malformed_json_file_is_named(tmp_path, text, match):
    (tmp_path / NAMES_FILE).write_text(text)
    with pytest.raises(FormatError, match=match):
        read_image_names(tmp_path)
    assert view_names(tmp_path) == {}


def test_json_that_is_not_utf8(tmp_path):
    (tmp_path / NAMES_FILE).write_bytes(b'["caf\xe9.jpg"]')
    with pytest.raises(FormatError, match=r"image_names.json: not UTF-8 text \(byte 5\)"):
        read_image_names(tmp_path)


def test_missing_file(tmp_path, caplog):
    with pytest.raises(FormatError, match=r"image_names.json: cannot open"):
        read_image_names(tmp_path)
    assert view_names(tmp_path) == {}
    assert caplog.text == ""  # a scene from another tool: no names, nothing to warn about
