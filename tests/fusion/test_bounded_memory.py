"""Fusion streams: views through a bounded cache, points straight into the PLY. The file is the one
the whole cloud held in memory gives (same points, same order, same bytes), whatever the cache size,
with normals, for both accumulation backends; a failed run leaves no file behind."""
import numpy as np
import pytest

import dmvsnet.fusion.fuse as fuse
from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.fusion.output import VERTEX, PlyStream, ply_header
from dmvsnet.io import write_ply
from dmvsnet.io.atomic import temp_affixes


def _records(path):
    data = path.read_bytes()
    count = int(data.split(b"element vertex ")[1].split(b"\n")[0])
    header = ply_header(count)
    assert data.startswith(header)
    return np.frombuffer(data[len(header):], VERTEX)


@pytest.mark.parametrize("backend,method", [("compiled", "vanilla"), ("torch", "vanilla"),
                                            ("compiled", "dynamic")])
def test_small_cache_large_cache_and_memory_give_the_same_bytes(replicated_scene, parity_dir, tmp_path,
                                                                backend, method):
    pair, scene = replicated_scene
    opts = FusionOptions(min_views=2, backend=backend, method=method)
    small = fuse_scene(pair, scene, tmp_path / "small.ply", opts.with_(view_cache=4), progress=False)
    fuse_scene(pair, scene, tmp_path / "large.ply", opts.with_(view_cache=12), progress=False)
    held = fuse_scene(pair, scene, None, opts, progress=False).cloud
    write_ply(tmp_path / "memory.ply", held.points, held.colors, held.normals)
    data = (tmp_path / "small.ply").read_bytes()
    assert data == (tmp_path / "large.ply").read_bytes() == (tmp_path / "memory.ply").read_bytes()
    assert b"property float nx" in data and len(held) > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["large.ply", "memory.ply", "pair.txt", "scene",
                                                           "small.ply"]  # no spill file left
    # the streamed result reads its cloud back from the file: what the held cloud is, dtypes included
    assert len(small.cloud) == len(held)
    for name in ("points", "colors", "normals"):
        got, want = getattr(small.cloud, name), getattr(held, name)
        assert got.dtype == want.dtype and np.array_equal(got, want)
    # each copy of the parity scene fuses to the parity scene's points, in view order
    fuse_scene(parity_dir / "data/scan1/pair.txt", parity_dir / "fusion/input", tmp_path / "once.ply", opts,
               progress=False)
    once = _records(tmp_path / "once.ply")
    assert np.array_equal(_records(tmp_path / "small.ply"), np.tile(once, 3))


def test_a_run_that_fails_midway_leaves_no_file(replicated_scene, tmp_path, monkeypatch):
    pair, scene = replicated_scene
    lift, calls = fuse.lift, []

    def failing_lift(view, fused):
        calls.append(1)
        if len(calls) == 5:
            raise RuntimeError("disk on fire")
        return lift(view, fused)

    monkeypatch.setattr(fuse, "lift", failing_lift)
    out = tmp_path / "ply"
    with pytest.raises(RuntimeError, match="disk on fire"):
        fuse_scene(pair, scene, out / "s.ply", FusionOptions(min_views=2, view_cache=4), progress=False)
    assert list(out.iterdir()) == []  # neither the cloud nor the points spilled so far


def test_an_empty_cloud_is_refused_and_not_written(replicated_scene, tmp_path):
    pair, scene = replicated_scene
    out = tmp_path / "ply"
    with pytest.raises(DMVSNetError, match="fusion kept no point"):
        fuse_scene(pair, scene, out / "s.ply", FusionOptions(conf=(0.0, 0.0, 1.0)), progress=False)
    assert list(out.iterdir()) == []


def test_the_spill_file_is_named_as_fuse_clears_after_an_interruption(tmp_path):
    prefix, suffix = temp_affixes(tmp_path, "scan1", ".tmp.ply")  # what `dmvsnet fuse` removes
    with PlyStream(tmp_path / "scan1.ply"):
        (spill,) = tmp_path.iterdir()
        assert spill.name.startswith(prefix) and spill.name.endswith(suffix)
    assert list(tmp_path.iterdir()) == []
