"""Fuzzing the readers of the field's formats: random bytes and mutations of valid files give either a
valid result or one FormatError naming the file; never another exception, never a hang."""
import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dmvsnet.errors import FormatError
from dmvsnet.io import CamFile, ViewPair, read_cam, read_pair, read_pfm, read_ply, write_cam, write_pair
from dmvsnet.io import write_pfm, write_ply

EXAMPLES = 120
# derandomised: CI runs the same examples every time (a failure reproduces); raise EXAMPLES, or drop
# derandomize, to search further
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def valid_files(folder):
    """One valid file of each format, as bytes."""
    k = np.array([[300.0, 0, 80], [0, 300.0, 64], [0, 0, 1]])
    write_cam(folder / "c.txt", CamFile(np.eye(4), k, 425.0, 2.5, 192, 905.0))
    write_pair(folder / "p.txt", [ViewPair(0, [1, 2], [0.5, 0.4]), ViewPair(1, [0], [0.5]),
                                  ViewPair(2, [0, 1], [0.4, 0.3])])
    write_pfm(folder / "d.pfm", np.random.default_rng(0).random((6, 5)).astype(np.float32) + 1)
    write_ply(folder / "x.ply", np.random.default_rng(1).random((20, 3)).astype(np.float32),
              np.full((20, 3), 200, np.uint8))
    return {name: (folder / name).read_bytes() for name in ("c.txt", "p.txt", "d.pfm", "x.ply")}


READERS = {"c.txt": read_cam, "p.txt": read_pair, "d.pfm": read_pfm, "x.ply": read_ply}


def mutate(data: bytes, edits) -> bytes:
    out = bytearray(data)
    for kind, pos, value in edits:
        if not out:
            out.append(value)
            continue
        pos %= len(out)
        if kind == 0:
            out[pos] = value                      # overwrite a byte
        elif kind == 1:
            del out[pos:pos + 1 + value % 16]     # delete a run
        elif kind == 2:
            out[pos:pos] = bytes([value]) * (1 + value % 8)  # insert a run
        else:
            out = out[:pos]                       # truncate
    return bytes(out)


def read_once(reader, path):
    start = time.perf_counter()
    try:
        reader(path)
    except FormatError as e:
        assert str(path) in str(e)
    assert time.perf_counter() - start < 5.0  # no hang on a malformed size or count


edit = st.tuples(st.integers(0, 3), st.integers(0, 10_000), st.integers(0, 255))


@FUZZ
@given(name=st.sampled_from(sorted(READERS)), edits=st.lists(edit, min_size=1, max_size=6))
def test_mutated_valid_files(tmp_path, name, edits):
    data = mutate(valid_files(tmp_path)[name], edits)
    path = tmp_path / ("fuzzed_" + name)
    path.write_bytes(data)
    read_once(READERS[name], path)


@FUZZ
@given(name=st.sampled_from(sorted(READERS)), data=st.binary(max_size=400))
def test_random_bytes(tmp_path, name, data):
    path = tmp_path / ("random_" + name)
    path.write_bytes(data)
    read_once(READERS[name], path)


@FUZZ
@given(name=st.sampled_from(["c.txt", "p.txt"]),
       text=st.text(alphabet="0123456789 .-+eE\nnaif", max_size=300))
def test_number_soup(tmp_path, name, text):
    """Text made of the characters of numbers: the readers' parsing paths, not their first check."""
    path = tmp_path / ("soup_" + name)
    header = {"c.txt": "extrinsic\n", "p.txt": ""}[name]
    path.write_text(header + text)
    read_once(READERS[name], path)
