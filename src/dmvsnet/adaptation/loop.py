"""The adaptation loop: Adam steps on the photometric loss of a scene's own views."""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import List, Sequence

import numpy as np
import torch
from tqdm import tqdm

from dmvsnet.adaptation.memory import recomputed_regularisers, release_freed_memory
from dmvsnet.adaptation.options import AdaptOptions
from dmvsnet.adaptation.photometric import photometric_loss
from dmvsnet.data.mvs_folder import ViewSample
from dmvsnet.errors import DMVSNetError

logger = logging.getLogger(__name__)


@dataclass
class AdaptResult:
    """losses: the loss of each step before its update; skipped: steps whose loss was not finite (no
    update); seconds: wall time."""

    losses: List[float] = field(default_factory=list)
    skipped: int = 0
    seconds: float = 0.0


def step_order(num_samples: int, steps: int, seed: int) -> List[int]:
    """Which sample each step uses: seeded shuffles of all samples, one after another, cut at ``steps``
    (every view is used before any is used again)."""
    rng = np.random.default_rng(seed)
    order: List[int] = []
    while len(order) < steps:
        order += rng.permutation(num_samples).tolist()
    return order[:steps]


def _batch(sample: ViewSample, device: torch.device):
    def t(a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a)).unsqueeze(0).to(device)

    return t(sample.images), t(sample.intrinsics), t(sample.extrinsics), t(sample.planes)


def sample_loss(model: torch.nn.Module, sample: ViewSample, options: AdaptOptions,
                device: torch.device) -> torch.Tensor:
    """The photometric loss of the network's prediction for one view (with its graph)."""
    images, intrinsics, extrinsics, planes = _batch(sample, device)
    out = model(images, intrinsics, extrinsics, planes)
    n = len(out.stages)
    if len(options.stage_weights) != n:
        raise DMVSNetError(f"adapt: {len(options.stage_weights)} stage weights for a network of {n} stages")
    matrices = [model.source_from_reference(intrinsics, extrinsics, 2 ** (n - 1 - s)) for s in range(n)]
    return photometric_loss([st.depth for st in out.stages], images, matrices, options.stage_weights,
                            options.ssim_weight, options.smooth_weight)


def adapt_to_views(model: torch.nn.Module, samples: Sequence[ViewSample], options: AdaptOptions,
                   device: torch.device, progress: bool = True) -> AdaptResult:
    """Fine-tune ``model`` (a plain :class:`~dmvsnet.model.network.DMVSNet`, in place) on ``samples``.

    BatchNorm keeps its running statistics (eval mode): one scene's views are too few to re-estimate
    them, and batch statistics of a single view would change the network's function at predict time.
    """
    options.check()
    result = AdaptResult()
    if not options.enabled:
        return result
    if not samples:
        raise DMVSNetError("adapt: no views to adapt to")
    if getattr(model, "fast_inference", False):
        raise ValueError("adapt the plain network, before dmvsnet.model.fast.prepare_for_inference")
    model.eval()
    params = [p for p in model.parameters()]
    for p in params:
        p.requires_grad_(True)
    # On the CPU the cost volumes are warped and correlated in the compiled loop with its own backward
    # (grid_sample's backward runs on one thread): steps about 30 % faster. Its sums run in another
    # order, so a run resumed in another process may adapt differently in the last bits.
    compiled = getattr(model, "compiled_training", None)
    if compiled is not None:
        model.compiled_training = True
    optimizer = torch.optim.Adam(params, lr=options.lr)
    start = time.perf_counter()
    bar = tqdm(step_order(len(samples), options.steps, options.seed), desc="adapt", unit="step",
               disable=not progress)
    try:
        with recomputed_regularisers(model, options.recompute):
            for index in bar:
                loss = sample_loss(model, samples[index], options, device)
                value = float(loss.detach())
                if not math.isfinite(value):
                    del loss  # (its graph is freed by a backward pass only)
                    result.skipped += 1
                    logger.warning("adapt: step on view %d has a non-finite loss; skipped",
                                   samples[index].ref)
                    continue
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                del loss
                release_freed_memory()  # (the freed graph's pages, dmvsnet.adaptation.memory)
                result.losses.append(value)
                bar.set_postfix(loss=f"{value:.4f}")
    finally:
        if compiled is not None:
            model.compiled_training = compiled
        for p in params:
            p.requires_grad_(False)
    result.seconds = time.perf_counter() - start
    if result.losses:
        k = max(1, len(result.losses) // 5)
        logger.info("adapt: %d steps in %.0f s, photometric loss %.4f -> %.4f (means of the first and last "
                    "%d)", len(result.losses), result.seconds, np.mean(result.losses[:k]),
                    np.mean(result.losses[-k:]), k)
    return result


__all__ = ["AdaptResult", "step_order", "sample_loss", "adapt_to_views"]
