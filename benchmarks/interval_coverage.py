"""Where the training losses put the two depths of a pixel whose error the network cannot predict.

    python benchmarks/interval_coverage.py [--sigma 30] [--corr 0 4] [--coverage-weights 0 2 4 6 8]

A network's depth at a pixel is its best guess plus an error it cannot see from its input. Here that
error is a random field (standard deviation ``--sigma``, Gaussian-smoothed over ``--corr`` pixels; 0:
independent per pixel) and the "network" is four learned offsets: each branch's two depths are the
guess plus one offset each, the same at every pixel, as a convolutional network that cannot see the
error would place them. The offsets are fitted with Adam to the package's own loss (:func:`pass_loss`:
L_est, L_int as released or detached, L_sub, and optionally L_cov), and then the final depth is taken
with the package's checkerboard selection and scored with its cell metrics on new fields.

What it shows: under the paper's three terms the interval settles at a fixed share of the error
distribution (a quarter of the pixels covered with L_int as released, a third with the detached
target), nearly whatever the error's size where smooth-L1 is linear, so the saddle-cell ratio cannot
rise with more training; it rises with L_cov's weight, and so does the mean depth error.
Prints one row per loss and correlation length.
"""
from __future__ import annotations

import argparse
import logging

import numpy as np
import torch
import torch.nn.functional as F

from dmvsnet.evaluation.depth_metrics import cell_geometry
from dmvsnet.losses import LossOptions, bilinear_in_cells, pass_loss
from dmvsnet.model.dual_depth import branch_interval, dual_checkerboard_select

log = logging.getLogger("interval_coverage")


def error_field(n: int, size: int, sigma: float, corr: float, generator: torch.Generator) -> torch.Tensor:
    """``(n, size, size)`` unpredictable errors: white noise smoothed by a Gaussian of ``corr`` pixels,
    rescaled to standard deviation ``sigma``."""
    e = torch.randn(n, 1, size, size, generator=generator)
    if corr > 0:
        r = int(3 * corr)
        x = torch.arange(-r, r + 1, dtype=torch.float32)
        k = torch.exp(-0.5 * (x / corr) ** 2)
        k = k / k.sum()
        e = F.conv2d(F.pad(e, (r, r, 0, 0), mode="circular"), k.view(1, 1, 1, -1))
        e = F.conv2d(F.pad(e, (0, 0, r, r), mode="circular"), k.view(1, 1, -1, 1))
    e = e[:, 0]
    return e / e.std() * sigma


def fit_offsets(sigma: float, corr: float, terms: LossOptions, steps: int, size: int,
                seed: int) -> torch.Tensor:
    """The four depth offsets ``(4,)`` (branch 1: 0-1, branch 2: 2-3) that minimise the loss when the
    truth is the network's guess plus an :func:`error_field`."""
    g = torch.Generator().manual_seed(seed)
    offsets = (torch.tensor([-0.1, 0.1, -0.1, 0.1]) * sigma).requires_grad_(True)
    opt = torch.optim.Adam([offsets], lr=0.02 * sigma)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    valid = torch.ones(8, size, size, dtype=torch.bool)
    for _ in range(steps):
        truth = error_field(8, size, sigma, corr, g)  # the guess is 0: depths are the offsets
        depths = offsets.view(1, 4, 1, 1).expand(8, 4, size, size)
        loss = pass_loss(depths, truth, valid, 1.0, terms).total
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return offsets.detach()


def score(offsets: torch.Tensor, sigma: float, corr: float, size: int, seed: int) -> dict:
    """Covered share, mean absolute error of the checkerboard depth at the pixels and between them
    (bilinear, one random position per cell), saddle and one-sided ratios on new error fields."""
    g = torch.Generator().manual_seed(seed + 1_000_003)
    truth = error_field(32, size, sigma, corr, g)
    depths = offsets.view(1, 4, 1, 1).expand(32, 4, size, size)
    lo, hi = branch_interval(depths)
    final = dual_checkerboard_select(depths)
    covered = float(((lo <= truth) & (truth <= hi)).float().mean())
    err = (final - truth).numpy()
    cells = [cell_geometry(e, np.ones_like(e, dtype=bool)) for e in err]
    n = sum(c.cells for c in cells)
    # what fusion reads: both maps interpolated at one random position per 2x2 cell
    u, v = torch.rand(2, 32, size - 1, size - 1, generator=g)
    interp = (bilinear_in_cells(final, u, v) - bilinear_in_cells(truth, u, v)).abs().mean()
    return {"covered": covered, "abs_error": float(np.abs(err).mean()), "interp_error": float(interp),
            "saddle": sum(c.saddle for c in cells) / n, "one_sided": sum(c.one_sided for c in cells) / n}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sigma", type=float, default=30.0, help="error standard deviation (depth units)")
    p.add_argument("--corr", type=float, nargs="+", default=[0.0, 4.0],
                   help="error correlation lengths in pixels (0: independent per pixel)")
    p.add_argument("--coverage-weights", type=float, nargs="+", default=[0.0, 2.0, 4.0, 6.0, 8.0])
    p.add_argument("--interp-weights", type=float, nargs="*", default=[1.0, 4.0])
    p.add_argument("--quantiles", type=float, nargs="*", default=[0.1, 0.25])
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--size", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(args.threads)
    losses = [LossOptions(), LossOptions(interval_target="detached")]
    losses += [LossOptions(coverage_weight=w) for w in args.coverage_weights if w > 0]
    losses += [LossOptions(interp_weight=w) for w in args.interp_weights if w > 0]
    losses += [LossOptions(interval_target="quantile", interval_quantile=q) for q in args.quantiles]
    log.info("sigma %g; the error of the best single depth (the median) is %.2f", args.sigma,
             args.sigma * np.sqrt(2 / np.pi))
    log.info(f"{'interval':>14} {'L_cov w':>7} {'L_interp w':>10} {'corr':>5} {'covered':>8} {'abs err':>8} "
             f"{'interp err':>10} {'saddle':>7} {'one-sided':>9}")
    for corr in args.corr:
        for terms in losses:
            off = fit_offsets(args.sigma, corr, terms, args.steps, args.size, args.seed)
            r = score(off, args.sigma, corr, args.size, args.seed)
            target = terms.interval_target
            if target == "quantile":
                target += f" {terms.interval_quantile:g}"
            log.info(f"{target:>14} {terms.coverage_weight:>7g} {terms.interp_weight:>10g} {corr:>5g} "
                     f"{r['covered']:>8.3f} {r['abs_error']:>8.2f} {r['interp_error']:>10.2f} "
                     f"{r['saddle']:>7.3f} {r['one_sided']:>9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
