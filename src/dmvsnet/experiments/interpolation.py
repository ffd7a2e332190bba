"""Appendix A: expected absolute bilinear-interpolation error of one depth cell.

Fusion reads depths at sub-pixel positions by bilinear interpolation of the four surrounding pixels,
so an interpolated error depends on the signs of the four estimation errors, not only on their size:
with errors of magnitude 1 everywhere, a one-sided cell (all +1) has expected absolute interpolated
error 1, a saddle-shaped cell (+1, -1, -1, +1 in the checkerboard pattern) only 0.25.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

Corners = Tuple[float, float, float, float]

# Corner order: (x, y), (x+1, y), (x, y+1), (x+1, y+1).
ONE_SIDED: Corners = (1.0, 1.0, 1.0, 1.0)
SADDLE: Corners = (1.0, -1.0, -1.0, 1.0)


def bilinear_interpolation(corners: Sequence[float], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eq. (9), Appendix A: the bilinearly interpolated error at fractional offsets ``u = x - floor(x)``,
    ``v = y - floor(y)`` in [0, 1] from the corner errors ``(e(x,y), e(x+1,y), e(x,y+1), e(x+1,y+1))``."""
    e00, e10, e01, e11 = (float(c) for c in corners)
    return e00 * (1 - u) * (1 - v) + e10 * u * (1 - v) + e01 * (1 - u) * v + e11 * u * v


def expected_abs_interpolation_error(corners: Sequence[float], samples: int = 1000) -> float:
    """Eq. (10), Appendix A: the mean of ``|bilinear_interpolation|`` over the unit cell (area S = 1),
    integrated numerically with the midpoint rule on ``samples`` x ``samples`` points."""
    if len(corners) != 4:
        raise ValueError(f"a cell has 4 corner errors, got {len(corners)}")
    if samples < 1:
        raise ValueError("samples must be positive")
    t = (np.arange(samples) + 0.5) / samples
    u, v = np.meshgrid(t, t, indexing="ij")
    return float(np.abs(bilinear_interpolation(corners, u, v)).mean())


@dataclass
class CellResult:
    name: str
    corners: Corners
    estimation_error: float     # mean absolute corner error
    interpolation_error: float  # expected absolute interpolated error, eq. (10)

    def row(self) -> dict:
        return {"cell": self.name, "corners": " ".join(f"{c:g}" for c in self.corners),
                "estimation_error": self.estimation_error, "interpolation_error": self.interpolation_error}


def interpolation_experiment(extra: Optional[Dict[str, Sequence[float]]] = None,
                             samples: int = 1000) -> List[CellResult]:
    """The one-sided and saddle-shaped cells of Appendix A, plus any ``extra`` named cells."""
    cells: Dict[str, Sequence[float]] = {"one-sided": ONE_SIDED, "saddle-shaped": SADDLE}
    cells.update(extra or {})
    return [CellResult(name, tuple(float(c) for c in corners), float(np.mean(np.abs(corners))),
                       expected_abs_interpolation_error(corners, samples)) for name, corners in cells.items()]


__all__ = ["ONE_SIDED", "SADDLE", "bilinear_interpolation", "expected_abs_interpolation_error", "CellResult",
           "interpolation_experiment"]
