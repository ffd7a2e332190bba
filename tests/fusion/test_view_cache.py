"""The view cache fusion reads depth maps through: it holds at most its capacity, drops the least
recently used view first, and a reference view's window (itself and its sources) is read at most once
per window, also when fusing a scene with more views than the cache holds."""
import logging

import numpy as np
import pytest

import dmvsnet.fusion.views as views_module
from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FusionOptions, FusionView, ViewStore, fuse_scene


def _store(capacity):
    loaded = []

    def load(folder, view):
        loaded.append(view)
        return FusionView(np.full((2, 3), view + 1, np.float32), np.ones((2, 3), np.float32), None,
                          np.eye(3), np.eye(4))

    return ViewStore("unused", capacity=capacity, loader=load), loaded


def test_the_cache_never_holds_more_than_its_capacity():
    store, loaded = _store(3)
    for v in range(10):
        assert store[v].depth[0, 0] == v + 1
        assert len(store) <= 3
    assert store.resident() == [7, 8, 9] and loaded == list(range(10)) and store.loads == 10


def test_the_least_recently_used_view_goes_first():
    store, loaded = _store(3)
    for v in (0, 1, 2, 0):  # 0 is used again: 1 is now the least recently used
        store[v]
    store[3]
    assert store.resident() == [2, 0, 3]
    store[1]  # dropped, so read again; 2 goes
    assert store.resident() == [0, 3, 1] and loaded == [0, 1, 2, 3, 1]


def test_a_window_reads_only_what_is_missing_and_must_fit():
    store, loaded = _store(4)
    first = store.window([0, 1, 2, 3])
    assert [v.depth[0, 0] for v in first] == [1, 2, 3, 4]
    store.window([4, 1, 2, 3])
    assert loaded == [0, 1, 2, 3, 4] and store.resident() == [4, 1, 2, 3]
    with pytest.raises(ValueError, match="window of 5 views does not fit a cache of 4"):
        store.window([5, 6, 7, 8, 9])


def test_a_bad_capacity_is_refused():
    with pytest.raises(ValueError, match="capacity"):
        ViewStore("unused", capacity=0)
    for bad in (1, 2.5, True):
        with pytest.raises(DMVSNetError, match="view_cache must be an integer of at least 2"):
            FusionOptions(view_cache=bad)


def _spy_windows(monkeypatch):
    """Record, per window fetched, the views read from disk meanwhile, and the cache's largest size."""
    windows, sizes = [], []
    load, window = views_module.load_view, ViewStore.window

    def counting_load(folder, view):
        windows[-1][1].append(view)
        return load(folder, view)

    def spying_window(self, ids):
        self._load = counting_load
        windows.append((list(ids), []))
        got = window(self, ids)
        sizes.append(len(self))
        return got

    monkeypatch.setattr(ViewStore, "window", spying_window)
    return windows, sizes


def test_fusing_reads_each_view_at_most_once_per_window(replicated_scene, tmp_path, monkeypatch):
    pair, scene = replicated_scene
    windows, sizes = _spy_windows(monkeypatch)
    fuse_scene(pair, scene, tmp_path / "out.ply", FusionOptions(min_views=2, view_cache=4), progress=False)
    assert len(windows) == 12 and max(sizes) == 4
    for ids, read in windows:
        assert len(read) == len(set(read)) and set(read) <= set(ids)
    reads = sum(len(read) for _, read in windows)
    assert 12 < reads < 12 * 4  # views were dropped and read again, and some were found in the cache


def test_a_cache_smaller_than_a_window_is_raised_to_it(replicated_scene, tmp_path, monkeypatch, caplog):
    pair, scene = replicated_scene
    windows, sizes = _spy_windows(monkeypatch)
    with caplog.at_level(logging.INFO, logger="dmvsnet.fusion.fuse"):
        fuse_scene(pair, scene, tmp_path / "out.ply", FusionOptions(min_views=2, view_cache=2),
                   progress=False)
    assert "the view cache holds 2 views, the largest window 4" in caplog.text
    assert max(sizes) == 4 and all(len(read) == len(set(read)) for _, read in windows)
