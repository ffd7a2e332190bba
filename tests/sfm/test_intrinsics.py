"""The intrinsics refined once the model is built: the principal point kept where it stays near the
centre, the radial distortion held at zero where it buys nothing."""
import pycolmap
import pytest

from dmvsnet.sfm.intrinsics import refine_intrinsics
from tests.support.colmap_models import ModelSpec, build_model, ring_cameras

W, H, F = 640, 480, 600.0
TRUE_CX, TRUE_CY = 0.5 * W + 0.02 * W, 0.5 * H - 0.015 * H  # 2 % and 1.5 % off the centre


def _model(model: str, k1: float, start_k1: float) -> pycolmap.Reconstruction:
    """Exact observations of a camera whose principal point is off the centre (and with distortion
    ``k1``), modelled with the principal point at the centre (what mapping starts from)."""
    extra = () if model == "SIMPLE_PINHOLE" else (k1,)
    spec = ModelSpec([f"{i}.jpg" for i in range(5)], ring_cameras(ring_deg=8.0),
                     [(model, W, H, (F, TRUE_CX, TRUE_CY, *extra))] * 5, [400] * 5, num_points=400)
    rec = build_model(spec)
    for cam in rec.cameras.values():
        cam.params = [F, W / 2, H / 2, *((start_k1,) if extra else ())]
    return rec


def test_an_off_centre_principal_point_is_recovered_and_kept():
    rec = _model("SIMPLE_PINHOLE", 0.0, 0.0)
    out, fit = refine_intrinsics(rec)
    assert fit.principal_point and fit.error_refined < fit.error_built
    cam = next(iter(out.cameras.values()))
    assert cam.params[1] == pytest.approx(TRUE_CX, abs=0.5)
    assert cam.params[2] == pytest.approx(TRUE_CY, abs=0.5)
    assert fit.offsets[0] == pytest.approx((0.02, -0.015), abs=1e-3)
    assert "principal point refined" in fit.describe()


def test_a_principal_point_that_runs_further_than_allowed_stays_at_the_centre():
    rec = _model("SIMPLE_PINHOLE", 0.0, 0.0)
    out, fit = refine_intrinsics(rec, max_offset=0.01)
    assert not fit.principal_point and out is rec
    assert list(next(iter(out.cameras.values())).params) == [F, W / 2, H / 2]
    assert "kept at the image centre" in fit.describe()


def test_a_distortion_the_lens_does_not_have_is_dropped_and_one_it_has_is_kept():
    # no distortion in the images, a spurious k1 in the model: held at zero
    out, fit = refine_intrinsics(_model("SIMPLE_RADIAL", 0.0, 0.01))
    assert not fit.distortion and next(iter(out.cameras.values())).params[3] == 0.0
    assert "no radial distortion" in fit.describe()
    # a real one (k1 = -0.1): kept, and found
    out, fit = refine_intrinsics(_model("SIMPLE_RADIAL", -0.1, 0.0))
    assert fit.distortion and fit.error_no_distortion > 10 * fit.error_refined
    assert next(iter(out.cameras.values())).params[3] == pytest.approx(-0.1, abs=1e-3)


def test_zero_settings_switch_each_check_off():
    rec = _model("SIMPLE_RADIAL", 0.0, 0.01)
    out, fit = refine_intrinsics(rec, max_offset=0.0, distortion_gain=0.0)
    assert out is rec and not fit.principal_point and fit.distortion
    assert list(next(iter(out.cameras.values())).params) == [F, W / 2, H / 2, 0.01]
