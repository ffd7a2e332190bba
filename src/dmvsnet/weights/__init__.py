"""Weights shipped with the package, and the export that makes them from a training checkpoint.

``dmvsnet_synthetic.pt`` holds the full model trained **on synthetic scenes only** (see its
``training`` entry for the command and data); it exists so the demo and ``dmvsnet predict`` work out of
the box. For real data use the released DTU / Tanks and Temples checkpoints (``--checkpoint``).
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Dict, Optional

import torch

from dmvsnet.errors import PathLike
from dmvsnet.io.atomic import atomic_path
from dmvsnet.model.checkpoint import extract_state_dict, options_from_checkpoint, read_checkpoint

logger = logging.getLogger(__name__)

WEIGHTS_DIR = Path(__file__).resolve().parent


def export_weights(checkpoint: PathLike, out: PathLike, half: bool = True,
                   training: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """Write the model weights of a training checkpoint as a small inference checkpoint.

    Keeps ``model`` (fp16 floating tensors when ``half``; BN counters stay integers), the network
    ``options``, the ``variant``, the source ``epoch`` and ``progress``, and ``training`` (how the weights
    were made: command, data recipe, time). No optimizer state. Written atomically. Returns the dict.
    """
    ckpt = read_checkpoint(checkpoint)
    sd = extract_state_dict(ckpt, checkpoint)
    options = options_from_checkpoint(ckpt, checkpoint)
    model = {k: (v.half() if half and v.is_floating_point() else v).clone() for k, v in sd.items()}
    state = {"model": model, "options": {k: (list(v) if isinstance(v, tuple) else v)
                                         for k, v in vars(options).items()},
             "variant": options.variant, "epoch": ckpt.get("epoch"), "progress": ckpt.get("progress"),
             "training": dict(training or {}), "metrics": ckpt.get("metrics", {})}
    with atomic_path(out) as tmp:
        torch.save(state, tmp)
    logger.info("exported %s (%s, %d tensors%s) to %s", checkpoint, options.variant, len(model),
                ", fp16" if half else "", out)
    return state


__all__ = ["WEIGHTS_DIR", "export_weights"]
