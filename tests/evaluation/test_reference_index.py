"""A reference cloud's search structures give the same distances whether built, read from the cache, or
absent; the cache is keyed by the reference file, so a changed file or a damaged entry is rebuilt, and an
unwritable cache only costs time."""
import logging
import os

import numpy as np
import pytest

from dmvsnet.evaluation.bounded_nn import bounded_nearest
from dmvsnet.evaluation.reference_index import ReferenceIndex, cached_reference_index, index_key
from dmvsnet.io.ply import read_ply, write_ply


def surface(seed: int, n: int = 4000):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 60, (n, 2))
    ref = np.column_stack([xy, 4 * np.sin(xy[:, 0] / 7)]).astype(np.float32).astype(np.float64)
    query = np.concatenate([ref[:1500] + rng.normal(0, 0.4, (1500, 3)), rng.uniform(-30, 90, (500, 3))])
    return ref, query


def test_index_built_or_cached_gives_the_same_distances(tmp_path):
    ref, query = surface(0)
    ply = tmp_path / "stl001_total.ply"
    write_ply(ply, ref.astype(np.float32))
    ref = read_ply(ply).points.astype(np.float64)
    plain = bounded_nearest(query, ref, 5.0)
    built = cached_reference_index(ref, ply, 5.0, tmp_path / "cache")
    entries = list((tmp_path / "cache").glob("*.npz"))
    assert len(entries) == 1 and not list((tmp_path / "cache").glob("*.tmp*"))
    read = cached_reference_index(ref, ply, 5.0, tmp_path / "cache")
    assert read.grid.local.dtype == np.float64 and read.num_points == len(ref)
    for index in (built, read):
        np.testing.assert_array_equal(bounded_nearest(query, ref, 5.0, index), plain)
    for a, b in ((read.grid, built.grid), (read.coarse, built.coarse)):  # float32 storage was exact
        np.testing.assert_array_equal(a.local, b.local)
        np.testing.assert_array_equal(a.table, b.table)
    assert read.coarse.inv_cell == built.coarse.inv_cell < read.grid.inv_cell
    assert (plain < 5.0).any() and (plain == 5.0).any()


def test_an_index_of_another_cloud_or_bound_is_refused():
    ref, query = surface(1)
    index = ReferenceIndex.build(ref, 5.0)
    with pytest.raises(ValueError, match="bound"):
        bounded_nearest(query, ref, 4.0, index)
    with pytest.raises(ValueError, match="points"):
        bounded_nearest(query, ref[:-1], 5.0, index)


def test_a_changed_reference_file_gets_a_new_entry(tmp_path):
    ref, query = surface(2)
    ply = tmp_path / "stl.ply"
    write_ply(ply, ref)
    key = index_key(ply, 5.0)
    assert index_key(ply, 4.0) != key
    moved = ref + [0, 0, 1.0]
    write_ply(ply, moved)
    os.utime(ply, ns=(1, 1))  # a rewrite within the clock's resolution still changes the key
    assert index_key(ply, 5.0) != key
    index = cached_reference_index(moved, ply, 5.0, tmp_path / "cache")
    np.testing.assert_array_equal(bounded_nearest(query, moved, 5.0, index),
                                  bounded_nearest(query, moved, 5.0))


def test_a_damaged_entry_is_rebuilt_with_a_warning(tmp_path, caplog):
    ref, query = surface(3)
    ply = tmp_path / "stl.ply"
    write_ply(ply, ref)
    cached_reference_index(ref, ply, 5.0, tmp_path / "cache")
    (entry,) = (tmp_path / "cache").glob("*.npz")
    entry.write_bytes(entry.read_bytes()[:1000])  # cut short, as by a full disk
    with caplog.at_level(logging.WARNING):
        index = cached_reference_index(ref, ply, 5.0, tmp_path / "cache")
    assert "unreadable" in caplog.text
    np.testing.assert_array_equal(bounded_nearest(query, ref, 5.0, index), bounded_nearest(query, ref, 5.0))
    assert entry.stat().st_size > 100_000  # replaced by a whole entry


def test_an_unwritable_cache_costs_only_time(tmp_path, caplog):
    ref, query = surface(4)
    ply = tmp_path / "stl.ply"
    write_ply(ply, ref)
    blocker = tmp_path / "cache"
    blocker.write_text("a file where the folder should be")
    with caplog.at_level(logging.WARNING):
        index = cached_reference_index(ref, ply, 5.0, blocker)
    assert "could not write" in caplog.text
    np.testing.assert_array_equal(bounded_nearest(query, ref, 5.0, index), bounded_nearest(query, ref, 5.0))
    assert cached_reference_index(ref, ply, 5.0, None).num_points == len(ref)
