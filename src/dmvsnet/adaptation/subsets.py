"""Which of the network's parameters an adaptation changes (``AdaptOptions.params``).

A subset is cheaper than the whole network in two ways: the optimizer touches fewer tensors, and
autograd neither stores nor back-propagates through what lies before the first adapted parameter.
With ``last-stage`` the feature pyramid and the two coarser stages run without a graph: only the
finest stage's two 3-D regularisers (first pass and cascade dual-depth pass) are fitted, on the loss
of that stage's depth.
"""
from __future__ import annotations

from typing import List

import torch.nn as nn

from dmvsnet.errors import DMVSNetError


def adapted_parameters(model: nn.Module, subset: str) -> List[nn.Parameter]:
    """The parameters of ``model`` (a plain :class:`~dmvsnet.model.network.DMVSNet`) that ``subset``
    names: ``all``; ``batchnorm``, every BatchNorm's weight and bias; ``last-stage``, those of the last
    stage's ``cost_regularization`` and ``cost_regularization_refine`` modules."""
    if subset == "all":
        return list(model.parameters())
    if subset == "batchnorm":
        norms = (nn.BatchNorm2d, nn.BatchNorm3d)
        chosen = [p for m in model.modules() if isinstance(m, norms) for p in m.parameters(recurse=False)]
    elif subset == "last-stage":
        chosen = list(model.cost_regularization[-1].parameters())
        if len(model.cost_regularization_refine):
            chosen += list(model.cost_regularization_refine[-1].parameters())
    else:
        raise DMVSNetError(f"adapt: unknown parameter subset {subset!r}")
    if not chosen:
        raise DMVSNetError(f"adapt: this network has no parameters in the subset {subset!r}")
    return chosen


def trained_stages(subset: str, num_stages: int) -> List[bool]:
    """Per stage, whether ``subset`` changes its depth: a stage it does not change cannot be moved by its
    loss, which is then not computed (``last-stage``: only the last; otherwise every stage)."""
    return [subset != "last-stage" or s == num_stages - 1 for s in range(num_stages)]


__all__ = ["adapted_parameters", "trained_stages"]
