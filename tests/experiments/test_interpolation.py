import numpy as np
import pytest
from scipy.integrate import dblquad

from dmvsnet.cli.main import main
from dmvsnet.experiments.interpolation import (ONE_SIDED, SADDLE, bilinear_interpolation,
                                               expected_abs_interpolation_error, interpolation_experiment)


def test_paper_values():
    assert expected_abs_interpolation_error(ONE_SIDED) == pytest.approx(1.0, abs=1e-3)
    assert expected_abs_interpolation_error(SADDLE) == pytest.approx(0.25, abs=1e-3)
    rows = {r.name: r for r in interpolation_experiment()}
    assert rows["one-sided"].estimation_error == rows["saddle-shaped"].estimation_error == 1.0
    ratio = rows["one-sided"].interpolation_error / rows["saddle-shaped"].interpolation_error
    assert ratio == pytest.approx(4, abs=0.02)


def test_interpolation_reproduces_corners():
    c = (0.3, -1.2, 2.0, 0.7)
    u, v = np.array([0, 1, 0, 1.0]), np.array([0, 0, 1, 1.0])
    np.testing.assert_allclose(bilinear_interpolation(c, u, v), c)


@pytest.mark.parametrize("corners", [(1, 0, 0, 0), (1, -1, 1, -1), (0.3, -1.2, 2.0, 0.7), (-2, -1, -3, -0.5)])
def test_arbitrary_corners_match_adaptive_quadrature(corners):
    reference, _ = dblquad(lambda v, u: abs(bilinear_interpolation(corners, u, v)), 0, 1, 0, 1, epsabs=1e-9)
    assert expected_abs_interpolation_error(corners, samples=800) == pytest.approx(reference, abs=1e-3)


def test_cli(capsys, tmp_path):
    assert main(["experiment", "interpolation", "--corners", "1", "0", "0", "0",
                 "--json", str(tmp_path / "i.json")]) == 0
    out = capsys.readouterr().out
    assert "saddle-shaped" in out and "0.2500" in out and "1.0000" in out
    assert (tmp_path / "i.json").is_file()
