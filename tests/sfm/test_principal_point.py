"""The principal point refined after mapping and kept only where it stays near the centre."""
import pycolmap
import pytest

from dmvsnet.sfm.principal_point import refine_principal_point
from tests.support.colmap_models import ModelSpec, build_model, ring_cameras

W, H, F = 640, 480, 600.0
TRUE_CX, TRUE_CY = 0.5 * W + 0.02 * W, 0.5 * H - 0.015 * H  # 2 % and 1.5 % off the centre


def _model_with_a_centred_principal_point() -> pycolmap.Reconstruction:
    """Exact observations of a camera whose principal point is off the centre, modelled with the
    principal point at the centre (what mapping starts from)."""
    spec = ModelSpec([f"{i}.jpg" for i in range(5)], ring_cameras(ring_deg=8.0),
                     [("SIMPLE_PINHOLE", W, H, (F, TRUE_CX, TRUE_CY))] * 5, [400] * 5, num_points=400)
    rec = build_model(spec)
    for cam in rec.cameras.values():
        cam.params = [F, W / 2, H / 2]
    return rec


def test_an_off_centre_principal_point_is_recovered_and_kept():
    rec = _model_with_a_centred_principal_point()
    out, fit = refine_principal_point(rec)
    assert fit.kept and fit.error_after < fit.error_before
    cam = next(iter(out.cameras.values()))
    assert cam.params[1] == pytest.approx(TRUE_CX, abs=0.5)
    assert cam.params[2] == pytest.approx(TRUE_CY, abs=0.5)
    assert fit.offsets[0] == pytest.approx((0.02, -0.015), abs=1e-3)
    assert "refined" in fit.describe()


def test_a_fit_that_runs_further_than_allowed_leaves_the_model_as_it_was():
    rec = _model_with_a_centred_principal_point()
    out, fit = refine_principal_point(rec, max_offset=0.01)
    assert not fit.kept and out is rec
    assert list(next(iter(out.cameras.values())).params) == [F, W / 2, H / 2]
    assert "kept at the image centre" in fit.describe()
