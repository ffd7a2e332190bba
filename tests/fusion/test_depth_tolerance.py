"""The vanilla check's depth tolerance set from each pair's parallax (FusionOptions.disparity_px)."""
import numpy as np
import pytest
import torch

from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FusionOptions
from dmvsnet.fusion.consistency import depth_tolerance, pixel_grid, reproject
from dmvsnet.fusion.fuse import fuse_reference
from dmvsnet.fusion.views import FusionView

H, W, F, DEPTH = 48, 64, 80.0, 100.0


def _view(baseline: float, depth: np.ndarray) -> FusionView:
    k = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1]], np.float32)
    e = np.eye(4, dtype=np.float32)
    e[0, 3] = -baseline  # camera centre at x = baseline: a rectified pair along the rows
    conf = np.ones_like(depth)
    return FusionView(depth.astype(np.float32), conf, None, k, e)


def test_parallax_of_a_rectified_pair_is_its_disparity():
    """x_src = x - f b / d, so |d x_src / d ln d| = f b / d: the disparity."""
    ref, src = _view(0.0, np.full((H, W), DEPTH)), _view(2.0, np.full((H, W), DEPTH))
    pix = pixel_grid(H, W, dtype=torch.float64)
    rep = reproject(pix, torch.full((H * W,), DEPTH, dtype=torch.float64), torch.from_numpy(ref.intrinsic),
                    torch.from_numpy(ref.extrinsic), torch.from_numpy(src.depth)[None],
                    torch.from_numpy(src.intrinsic)[None], torch.from_numpy(src.extrinsic)[None])
    np.testing.assert_allclose(rep.parallax.numpy(), F * 2.0 / DEPTH, rtol=1e-6)


def test_tolerance_formula():
    parallax = torch.tensor([0.0, 1.0, 10.0, 1000.0])
    assert depth_tolerance(0.01, None, 0.05, parallax) == 0.01
    got = depth_tolerance(0.01, 0.5, 0.05, parallax)
    np.testing.assert_allclose(got.numpy(), [0.05, 0.05, 0.05, 0.01])  # capped; 0.5 / 10; floored
    np.testing.assert_allclose(depth_tolerance(0.001, 0.5, 0.1, parallax).numpy(), [0.1, 0.1, 0.05, 0.001])


@pytest.mark.parametrize("backend", ["torch", "compiled"])
def test_a_small_baseline_pair_keeps_a_depth_its_parallax_cannot_resolve_better(backend):
    """Disparity f b / d = 1.6 px: a 2 % depth difference is a third of a pixel of matching error,
    which the fixed 1 % refuses and the parallax rule (0.5 px -> 3.1 %) keeps; 10 % is refused by both."""
    rng = np.random.default_rng(0)
    src = _view(2.0, np.full((H, W), DEPTH))
    for offset, fixed_keeps, parallax_keeps in ((0.02, False, True), (0.10, False, False), (0.0, True, True)):
        signs = rng.choice([-1.0, 1.0], size=(H, W))
        ref = _view(0.0, DEPTH * (1 + offset * signs))
        for disparity, want in ((None, fixed_keeps), (0.5, parallax_keeps)):
            opts = FusionOptions(min_views=1, backend=backend, disparity_px=disparity, pix_thresh=2.0)
            geo = fuse_reference(ref, [src], opts).geo.reshape(H, W)[:, 16:]  # columns the source sees
            assert geo.mean() == (1.0 if want else 0.0), (offset, disparity)


def test_backends_agree_with_the_parallax_rule(parity_dir):
    from dmvsnet.fusion.views import load_view
    from dmvsnet.io import read_pair

    scene = parity_dir / "fusion/input"
    views = {v: load_view(scene, v) for v in range(4)}
    for pair in read_pair(parity_dir / "data/scan1/pair.txt"):
        srcs = [views[s] for s in pair.srcs]
        out = [fuse_reference(views[pair.ref], srcs, FusionOptions(min_views=2, backend=b, disparity_px=2.0))
               for b in ("torch", "compiled")]
        assert (out[0].geo != out[1].geo).mean() < 1e-3
        plain = fuse_reference(views[pair.ref], srcs, FusionOptions(min_views=2))
        assert out[1].geo.sum() >= plain.geo.sum()  # the tolerance is never below the fixed one


@pytest.mark.parametrize("changes, fragment", [
    (dict(disparity_px=0.0), "disparity_px"), (dict(disparity_px=-1.0), "disparity_px"),
    (dict(disparity_px=0.5, method="dynamic"), "vanilla"),
    (dict(max_rel_depth_thresh=0.005), "at least rel_depth_thresh")])
def test_bad_settings_are_refused(changes, fragment):
    with pytest.raises(DMVSNetError, match=fragment):
        FusionOptions(**changes)
