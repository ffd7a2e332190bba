"""The compiled CPU round trip against the torch one (the torch path mirrors the reference fusion)."""
import numpy as np
import pytest
import torch
import torch.nn.functional as F

from dmvsnet.fusion import FusionOptions
from dmvsnet.fusion.round_trip import _round_trip_pixel, pad_depths, round_trip
from dmvsnet.fusion.fuse import fuse_reference
from dmvsnet.fusion.views import load_view
from dmvsnet.io import read_pair


def test_bilinear_tap_matches_grid_sample_with_zero_padding():
    rng = np.random.default_rng(0)
    h, w = 7, 9
    img = rng.random((h, w)).astype(np.float32) + 1
    pad = pad_depths([img])[0]
    # positions inside, on and across the border, far outside, and non-finite
    xs = np.r_[rng.uniform(-1.5, w + 0.5, 400), -1.0, -0.999, w - 1, w - 0.001, w, np.nan, np.inf]
    ys = np.r_[rng.uniform(-1.5, h + 0.5, 400), 0.5, 0.5, 3.0, 3.0, 3.0, 1.0, 2.0]
    flat = np.zeros(12)
    flat[10] = 1.0  # back-projection z = sampled depth; forward map: identity at depth 1 plus (x, y) shift
    got = []
    for x, y in zip(xs, ys):
        fwd = np.array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0], np.float64)
        fwd[3], fwd[7] = x, y
        got.append(_round_trip_pixel(0, 1.0, 1.0, tuple(fwd), tuple(flat), pad, False)[0])  # pixel (0, 0)
    x_t = torch.nan_to_num(torch.tensor(xs), nan=-2.0, posinf=-2.0, neginf=-2.0)
    y_t = torch.nan_to_num(torch.tensor(ys), nan=-2.0, posinf=-2.0, neginf=-2.0)
    grid = torch.stack([x_t / ((w - 1) / 2) - 1, y_t / ((h - 1) / 2) - 1], -1).view(1, 1, -1, 2)
    want = F.grid_sample(torch.from_numpy(img).double()[None, None], grid, mode="bilinear",
                         padding_mode="zeros", align_corners=True).view(-1).numpy()
    finite = np.isfinite(xs)
    np.testing.assert_allclose(np.array(got)[finite], want[finite], rtol=1e-6, atol=1e-6)
    assert np.isnan(np.array(got)[~finite]).all()  # as in the torch round trip: fails every test


@pytest.mark.parametrize("method", ["vanilla", "dynamic"])
def test_compiled_agrees_with_torch_on_the_fixture(parity_dir, method):
    scene = parity_dir / "fusion/input"
    views = {v: load_view(scene, v) for v in range(4)}
    total = differ = 0
    for pair in read_pair(parity_dir / "data/scan1/pair.txt"):
        srcs = [views[s] for s in pair.srcs]
        out = {b: fuse_reference(views[pair.ref], srcs, FusionOptions(method=method, min_views=2, backend=b))
               for b in ("torch", "compiled")}
        t, c = out["torch"], out["compiled"]
        np.testing.assert_array_equal(t.candidates, c.candidates)
        total += len(t.geo)
        differ += int((t.geo != c.geo).sum())
        both = t.geo & c.geo
        rel = np.abs(t.depth[both] - c.depth[both]) / t.depth[both]
        assert (rel > 1e-5).mean() < 5e-3  # a source view flipping at a threshold moves the average
        assert both.sum() > 0.2 * len(both)
    # only pixels within float32 rounding of a threshold may decide differently
    assert differ <= 1e-3 * total


def test_round_trip_counts_a_known_configuration():
    # identical cameras and depth maps: every pixel well inside is consistent with every source view
    h, w = 6, 8
    depth = np.full((h, w), 5.0, np.float32)
    eye = np.tile(np.c_[np.eye(3), np.zeros(3)], (3, 1, 1))
    y, x = np.mgrid[1:h - 1, 1:w - 1]
    flat = (y * w + x).ravel()
    count, dsum, levels = round_trip(flat, w, np.full(x.size, 5.0), eye, eye,
                                     pad_depths([depth] * 3), dynamic=True, pix_thresh=1, rel_thresh=0.01,
                                     dist_base=0.25, rel_base=1 / 1300, threads=1)
    assert (count == 3).all() and np.allclose(dsum, 15.0)
    assert levels.shape == (9, x.size) and (levels == 3).all()
    far = np.full(x.size, 7.0)  # wrong reference depth: the relative difference 2/7 fails every test
    count, _, levels = round_trip(flat, w, far, eye, eye, pad_depths([depth] * 3), dynamic=True,
                                  pix_thresh=1, rel_thresh=0.01, dist_base=0.25, rel_base=1 / 1300)
    assert (count == 0).all() and (levels == 0).all()


def test_tightest_level_matches_testing_every_level():
    from dmvsnet.fusion.round_trip import _tightest_level
    rng = np.random.default_rng(1)
    db, rb, d = 0.25, 1 / 1300, 600.0
    levels = np.arange(2, 11)
    # random errors, and errors exactly on every level's thresholds (and one ulp either side)
    around = np.tile([1 - 1e-16, 1, 1 + 1e-16], 9)
    dist = np.r_[rng.uniform(0, 3, 300), np.repeat(levels * db, 3) * around]
    rel = np.r_[rng.uniform(0, 10, 300) * rb, np.repeat(levels * rb, 3) * around]
    for dist2, diff in zip(np.r_[dist ** 2, dist ** 2, np.nan], np.r_[rel * d, rel[::-1] * d, 0.0]):
        passing = [lv for lv in levels if dist2 < (lv * db) ** 2 and diff < lv * rb * d]
        assert _tightest_level(dist2, diff, d, db, rb) == (passing[0] if passing else 11)
