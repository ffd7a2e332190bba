"""Cache entries come back only for the same input files and fields; damaged or foreign entries and
unwritable caches cost a warning, never a wrong array."""
import logging
import os

import numpy as np

from dmvsnet.evaluation.file_cache import file_key, read_entry, write_entry


def test_key_follows_the_files_and_fields(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    a.write_bytes(b"1"), b.write_bytes(b"2")
    key = file_key([a, b], version=1)
    assert key == file_key([a, b], version=1) and len(key) == 24
    assert key != file_key([a, b], version=2) and key != file_key([b, a], version=1)
    stat = a.stat()
    os.utime(a, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    assert file_key([a, b], version=1) != key


def test_round_trip_and_refusals(tmp_path, caplog):
    entry = tmp_path / "cache" / "e.npz"
    arrays = {"x": np.arange(5), "m": np.eye(3, dtype=bool)}
    assert read_entry(entry, "k", "thing") is None  # absent: no warning
    write_entry(entry, "k", arrays, "thing")
    got = read_entry(entry, "k", "thing")
    assert set(got) == {"x", "m"} and (got["x"] == arrays["x"]).all() and got["m"].dtype == bool
    with caplog.at_level(logging.WARNING):
        assert read_entry(entry, "other", "thing") is None  # of other inputs
        entry.write_bytes(entry.read_bytes()[:40])  # truncated
        assert read_entry(entry, "k", "thing") is None
    assert caplog.text.count("thing") == 2 and "rebuilding" in caplog.text


def test_an_unwritable_cache_warns(tmp_path, caplog):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with caplog.at_level(logging.WARNING):
        write_entry(blocked / "e.npz", "k", {"x": np.zeros(2)}, "thing")
    assert "could not write the thing" in caplog.text
