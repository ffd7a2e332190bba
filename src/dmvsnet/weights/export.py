"""Exporting a training checkpoint (or the average of several) as a small inference weights file, as
``dmvsnet export-weights`` writes it."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Union

import torch

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path
from dmvsnet.model.checkpoint import extract_state_dict, options_from_checkpoint, read_checkpoint
from dmvsnet.weights.declared_size import check_inference_size

logger = logging.getLogger(__name__)


def average_state_dicts(state_dicts: Sequence[Mapping[str, torch.Tensor]], names: Sequence[PathLike]
                        ) -> Dict[str, torch.Tensor]:
    """The uniform average of several checkpoints' weights (as stochastic weight averaging takes it
    along one run's trajectory): floating tensors averaged in float64, integer ones (BatchNorm's
    batch counters) taken from the last. Every checkpoint must have the same keys and shapes."""
    first = state_dicts[0]
    for sd, name in zip(state_dicts[1:], names[1:]):
        if sd.keys() != first.keys():
            raise FormatError(name, f"its weights have other keys than {names[0]}'s: cannot average them")
        bad = [k for k in first if sd[k].shape != first[k].shape]
        if bad:
            raise FormatError(name, f"tensor {bad[0]} has shape {tuple(sd[bad[0]].shape)}, "
                                    f"{tuple(first[bad[0]].shape)} in {names[0]}")
    out = {}
    for k, v in first.items():
        if v.is_floating_point():
            out[k] = (sum(sd[k].double() for sd in state_dicts) / len(state_dicts)).to(v.dtype)
        else:
            out[k] = state_dicts[-1][k].clone()
    return out


def export_weights(checkpoint: Union[PathLike, Sequence[PathLike]], out: PathLike, half: bool = True,
                   training: Optional[Dict[str, Any]] = None,
                   batchnorm: Optional[Callable[[torch.nn.Module], str]] = None,
                   inference_size: Optional[Sequence[int]] = None) -> Dict[str, Any]:
    """Write the model weights of a training checkpoint, or the average of several, as a small
    inference checkpoint.

    Keeps ``model`` (fp16 floating tensors when ``half``; BN counters stay integers), the network
    ``options``, the ``variant``, the (last) source's ``epoch`` and ``progress``, and ``training`` (how the
    weights were made: command, data recipe, time; ``averaged`` lists the sources when there are
    several). No optimizer state. Written atomically. Returns the dict.

    ``batchnorm``, if given, is applied to the float32 network holding those weights (after averaging)
    before they are written, to recompute its BatchNorm statistics (e.g.
    :func:`dmvsnet.training.batchnorm_stats.recompute_from_training_data`); the text it returns is
    stored as ``training["batchnorm"]``. An averaged checkpoint's statistics are the average of its
    sources', which matches none of them, so averaging and recomputing belong together.

    ``inference_size`` ``(H, W)``: the largest images the weights are meant to predict at (``predict``
    and ``reconstruct`` shrink their default size to it); default: what the last source declares.
    """
    if inference_size is not None:  # (refused before any checkpoint is read)
        inference_size = check_inference_size(inference_size)
    sources = [checkpoint] if isinstance(checkpoint, (str, Path)) else list(checkpoint)
    ckpts = [read_checkpoint(c) for c in sources]
    sds = [extract_state_dict(c, name) for c, name in zip(ckpts, sources)]
    options = [options_from_checkpoint(c, name) for c, name in zip(ckpts, sources)]
    for o, name in zip(options[1:], sources[1:]):
        if o != options[0]:
            raise FormatError(name, f"its network options differ from {sources[0]}'s: cannot average them")
    ckpt, options = ckpts[-1], options[0]
    if inference_size is None and ckpt.get("inference_size") is not None:  # what the last source declares
        inference_size = check_inference_size(ckpt["inference_size"], source=sources[-1])
    sd = sds[0] if len(sds) == 1 else average_state_dicts(sds, sources)
    training = dict(training or {})
    if batchnorm is not None:
        sd, training["batchnorm"] = _recomputed(sd, options, batchnorm)
    if len(sources) > 1:
        training.setdefault("averaged", [str(Path(s).name) for s in sources])
    model = {k: (v.half() if half and v.is_floating_point() else v).clone() for k, v in sd.items()}
    state = {"model": model, "options": {k: (list(v) if isinstance(v, tuple) else v)
                                         for k, v in vars(options).items()},
             "variant": options.variant, "epoch": ckpt.get("epoch"), "progress": ckpt.get("progress"),
             "training": training, "metrics": ckpt.get("metrics", {}),
             **({"inference_size": inference_size} if inference_size is not None else {})}
    with atomic_path(out) as tmp:
        torch.save(state, tmp)
    logger.info("exported %s (%s, %d tensors%s) to %s", ", ".join(map(str, sources)), options.variant,
                len(model), ", fp16" if half else "", out)
    return state


def _recomputed(sd: Mapping[str, torch.Tensor], options, batchnorm: Callable[[torch.nn.Module], str]):
    from dmvsnet.model.network import DMVSNet

    model = DMVSNet(options)
    model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in sd.items()}, strict=True)
    description = batchnorm(model)
    return {k: v.detach().clone() for k, v in model.state_dict().items()}, description


__all__ = ["export_weights", "average_state_dicts"]
