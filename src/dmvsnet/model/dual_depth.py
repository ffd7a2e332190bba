"""The paper's dual-depth operations: regression, checkerboard selection, interval confidence."""
from __future__ import annotations

import torch


def checkerboard_mask(height: int, width: int, device=None) -> torch.Tensor:
    """``(H, W)`` bool, True where ``x % 2 == y % 2`` (x = column, y = row)."""
    y = torch.arange(height, device=device).view(height, 1) % 2
    x = torch.arange(width, device=device).view(1, width) % 2
    return y == x


def depth_regression(prob: torch.Tensor, hypotheses: torch.Tensor) -> torch.Tensor:
    """Expected depth under each probability volume (paper eq. 3).

    Args:
        prob: ``(B, K, D, H, W)`` softmax over D; hypotheses: ``(B, D, H, W)`` shared by the K volumes.
    Returns:
        ``(B, K, H, W)``.
    """
    return torch.sum(prob * hypotheses.unsqueeze(1), dim=2)


def checkerboard_select(d_min: torch.Tensor, d_max: torch.Tensor) -> torch.Tensor:
    """Checkerboard selection (paper eq. 6): ``min(D)`` where x%2 == y%2, ``max(D)`` elsewhere.

    Args:
        d_min, d_max: ``(..., H, W)``.
    """
    mask = checkerboard_mask(d_min.shape[-2], d_min.shape[-1], d_min.device)
    return torch.where(mask, d_min, d_max)


def branch_interval(dual: torch.Tensor):
    """Each pixel's dual-depth interval from the branch the released network reads there: branch 1
    (channels 0-1) on even rows, branch 2 (channels 2-3) on odd rows.

    Args:
        dual: ``(B, 4, H, W)``.
    Returns:
        ``(lo, hi)``, each ``(B, H, W)``.
    """
    h = dual.shape[-2]
    even_row = (torch.arange(h, device=dual.device) % 2 == 0).view(h, 1)
    b1, b2 = dual[:, 0:2], dual[:, 2:4]
    return (torch.where(even_row, b1.min(1)[0], b2.min(1)[0]),
            torch.where(even_row, b1.max(1)[0], b2.max(1)[0]))


def dual_checkerboard_select(dual: torch.Tensor) -> torch.Tensor:
    """Final depth from the two branches' dual depths, as the released network selects it.

    Eq. 6 applied to :func:`branch_interval` (branch chosen by row parity).

    Args:
        dual: ``(B, 4, H, W)``: channels 0-1 branch 1, 2-3 branch 2.
    Returns:
        ``(B, H, W)``.
    """
    return checkerboard_select(*branch_interval(dual))


def min_select(dual: torch.Tensor) -> torch.Tensor:
    """The one-sided alternative to the checkerboard (paper Table 4): the minimum of each pixel's
    branch dual depth, branch chosen by row parity as in :func:`dual_checkerboard_select`."""
    return branch_interval(dual)[0]


def interval_centre(dual: torch.Tensor) -> torch.Tensor:
    """The middle of each pixel's dual-depth interval, what the checkerboard selection oscillates around.

    Args:
        dual: ``(B, 4, H, W)`` (two branches, read as :func:`branch_interval` reads them), ``(B, 2, H, W)``
            (one branch) or ``(B, 1, H, W)`` (single depth: the depth itself).
    Returns:
        ``(B, H, W)``.
    """
    if dual.shape[1] == 4:
        lo, hi = branch_interval(dual)
        return (lo + hi) / 2
    return dual.mean(1)


def interval_confidence(dual: torch.Tensor, interval: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """Confidence from the spread of the predicted depths (paper eq. 7).

    The paper writes ``F = 2 sigmoid(1 / U) - 1`` with U the dual-depth interval; the released network
    measures U as the standard deviation of the pixel's predicted depths in units of the stage's
    hypothesis interval: ``F = 2 sigmoid(interval / (std + eps)) - 1``, in (0, 1).

    Args:
        dual: ``(B, K, H, W)`` depths of one pass; interval: scalar tensor.
    Returns:
        ``(B, H, W)``.
    """
    spread = dual.var(1, unbiased=False).sqrt()
    return 2 * (torch.sigmoid(interval / (spread + eps)) - 0.5)


__all__ = ["checkerboard_mask", "depth_regression", "checkerboard_select", "branch_interval",
           "dual_checkerboard_select", "min_select", "interval_centre", "interval_confidence"]
