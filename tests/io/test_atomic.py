"""Atomic writes: the temporary names they use fit the file system's name limit whatever the target's
name, and a target name over that limit is refused up front with the name and the limit."""
import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.io.atomic import atomic_dir, atomic_open, check_name_length, name_limit


def test_a_target_at_the_name_limit_is_written(tmp_path):
    target = tmp_path / ("s" * (name_limit(tmp_path) - 4) + ".ply")
    with atomic_open(target) as f:
        f.write(b"cloud")
    assert target.read_bytes() == b"cloud"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]  # no temporary left behind


def test_a_folder_at_the_name_limit_is_made_and_replaced(tmp_path):
    target = tmp_path / ("d" * name_limit(tmp_path))
    for text in ("first", "second"):
        with atomic_dir(target, overwrite=True) as tmp:
            (tmp / "f.txt").write_text(text)
    assert (target / "f.txt").read_text() == "second"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_multibyte_names_are_cut_on_a_character_boundary(tmp_path):
    target = tmp_path / ("é" * ((name_limit(tmp_path) - 4) // 2) + ".txt")  # 2 bytes a character
    with atomic_open(target, "w") as f:
        f.write("x")
    assert target.read_text() == "x"


def test_a_name_over_the_limit_is_refused_before_writing(tmp_path):
    target = tmp_path / ("s" * name_limit(tmp_path) + ".ply")
    with pytest.raises(DMVSNetError) as e:
        check_name_length(target)
    assert target.name in str(e.value) and f"at most {name_limit(tmp_path)}" in str(e.value)
    with pytest.raises(DMVSNetError):
        with atomic_open(target) as f:
            f.write(b"never")
    with pytest.raises(DMVSNetError):
        with atomic_dir(tmp_path / ("d" * (name_limit(tmp_path) + 1))):
            pass
    assert list(tmp_path.iterdir()) == []
