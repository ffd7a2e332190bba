"""The training losses: the paper's terms as the authors release them, and terms outside the paper that
are off unless asked for.

* :mod:`.terms`: one function per term (L_est eq. 4, L_int eq. 5, L_sub; L_cov, the quantile interval,
  L_interp);
* :mod:`.sampling`: the maps they read (checkerboard maps, the output depth, bilinear samples in cells);
* :mod:`.total`: :class:`LossOptions` and the loss over passes and stages, :func:`dmvsnet_loss`.

Under the paper's three terms the two depths of a pixel whose error the network cannot predict settle
near the 0.38 and 0.62 quantiles of that error, so about a quarter of the intervals hold the truth
however long the network trains (``benchmarks/interval_coverage.py``); the checkerboard makes saddle
cells only where they do.
"""
from dmvsnet.losses.sampling import (bilinear_in_cells, checkerboard_maps, full_cells, half_pixel_average,
                                     selected_depth)
from dmvsnet.losses.terms import (INTERVAL_TARGETS, coverage_loss, estimation_loss, interpolation_loss,
                                  interval_loss, pinball, quantile_interval_loss, regression_loss,
                                  subpixel_loss)
from dmvsnet.losses.total import (STAGE_WEIGHTS, TERMS, DMVSNetLoss, LossOptions, PassLoss, dmvsnet_loss,
                                  pass_loss)

__all__ = ["bilinear_in_cells", "checkerboard_maps", "full_cells", "half_pixel_average", "selected_depth",
           "INTERVAL_TARGETS", "coverage_loss", "estimation_loss", "interpolation_loss", "interval_loss",
           "pinball", "quantile_interval_loss", "regression_loss", "subpixel_loss", "STAGE_WEIGHTS", "TERMS",
           "DMVSNetLoss", "LossOptions", "PassLoss", "dmvsnet_loss", "pass_loss"]
