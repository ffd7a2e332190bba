"""Building the network for inference from a checkpoint (or the shipped weights)."""
from __future__ import annotations

import logging
from typing import Optional, Tuple

import torch

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.inference.options import PredictOptions
from dmvsnet.model import DMVSNet
from dmvsnet.model.checkpoint import check_compatible, extract_state_dict, read_checkpoint

logger = logging.getLogger(__name__)


def default_checkpoint() -> Optional[str]:
    """Path of the weights shipped in the package, or None if this build has none."""
    try:
        from dmvsnet.model.checkpoint import default_weights_path  # provided with the shipped weights
    except ImportError:
        return None
    path = default_weights_path()
    return str(path) if path is not None and path.exists() else None


def build_model(checkpoint: Optional[PathLike], options: PredictOptions, device: torch.device
                ) -> Tuple[torch.nn.Module, PredictOptions]:
    """Network in eval mode on ``device`` with the checkpoint's weights (strict).

    The architecture variant is read from the checkpoint when it says; the options returned carry it."""
    path = checkpoint or default_checkpoint()
    if path is None:
        raise DMVSNetError("no --checkpoint given and this installation ships no default weights")
    ckpt = read_checkpoint(path)
    sd = extract_state_dict(ckpt, path)
    try:
        from dmvsnet.model.checkpoint import infer_options  # variant detection
        model_opts = infer_options(sd, options.model)
    except ImportError:
        model_opts = options.model
    options = options.with_(model=model_opts)
    model = DMVSNet(model_opts)
    check_compatible(model, sd, path)
    model.load_state_dict({k: v.float() for k, v in sd.items()}, strict=True)
    model.eval().to(device)
    if options.fast:
        from dmvsnet.model.fast import prepare_for_inference
        model = prepare_for_inference(model)
    logger.info("loaded %s (epoch %s)", path, ckpt.get("epoch", "?"))
    return model, options


__all__ = ["build_model", "default_checkpoint"]
