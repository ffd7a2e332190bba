"""Preparing a loaded network for inference: eval mode, device, fast rewrite, the weights' size."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Optional, Tuple

import torch

from dmvsnet.errors import PathLike
from dmvsnet.inference.estimator import NetworkEstimator
from dmvsnet.inference.manifest import file_digest
from dmvsnet.inference.options import PredictOptions
from dmvsnet.model.checkpoint import load_network
from dmvsnet.model.inference_rewrite import prepare_for_inference
from dmvsnet.weights import checkpoint_or_shipped
from dmvsnet.weights.declared_size import check_inference_size

logger = logging.getLogger(__name__)


def build_model(checkpoint: Optional[PathLike], options: PredictOptions, device: torch.device,
                prefer_stored: bool = False) -> Tuple[torch.nn.Module, PredictOptions]:
    """The inference preparation on top of the one loader
    (:func:`~dmvsnet.model.checkpoint.load_network`): the network of ``checkpoint`` (None: the shipped
    weights) in eval mode on ``device``, rewritten for fast inference as ``options`` asks; with
    ``options.adapt`` enabled the plain network, for :func:`~dmvsnet.inference.adapted.adapted_model`.

    Depth sampling comes from ``options.model``, or, with ``prefer_stored``, from the settings a
    checkpoint written by ``dmvsnet train`` stores. The options returned carry what was used: the
    network's options, the weights' digest, and the size the weights declare they are meant for.
    """
    options.check()  # (a precision this device cannot run is refused, not silently replaced)
    path = checkpoint_or_shipped(checkpoint)
    model, ckpt = load_network(path, options.model, prefer_stored=prefer_stored,
                             selection=options.model.selection)
    options = options.with_(model=model.options, weights=file_digest(path))
    options = _size_for_weights(options, ckpt.get("inference_size"), path)
    model_opts = model.options
    model.eval().to(device)
    if not options.adapt.enabled:  # (an adapted network is prepared after its adaptation, per scene)
        model = prepared_for(model, options, device)
    logger.info("loaded %s (%s, epoch %s)", path, model_opts.variant, ckpt.get("epoch", "?"))
    return model, options


def build_estimator(checkpoint: Optional[PathLike], options: PredictOptions, device: torch.device,
                    prefer_stored: bool = False) -> Tuple[NetworkEstimator, PredictOptions]:
    """:func:`build_model`'s network as the estimator ``predict`` runs: on ``device``, at
    ``options.precision``; with ``options.adapt`` enabled, adapted per scene by ``predict_scene``."""
    network, options = build_model(checkpoint, options, device, prefer_stored)
    return NetworkEstimator(network, torch.device(device), options.precision), options


def prepared_for(model: torch.nn.Module, options: PredictOptions, device: torch.device) -> torch.nn.Module:
    """The plain network ``model`` as ``options`` predicts with it: rewritten for fast inference when
    ``options.fast`` (bf16 on the CPU: the convolutions in bfloat16; on CUDA, reduced precision is
    autocast at predict time), else itself."""
    if not options.fast:
        return model
    cpu_bf16 = options.precision == "bf16" and torch.device(device).type == "cpu"
    return prepare_for_inference(model, torch.bfloat16 if cpu_bf16 else torch.float32)


def _size_for_weights(options: PredictOptions, declared, path) -> PredictOptions:
    """``options`` with max_h/max_w shrunk to the size the weights declare they are meant for, unless
    the user set the size (``size_from_weights`` off)."""
    if not options.size_from_weights or declared is None:
        return options
    h, w = check_inference_size(declared, source=path)
    if h >= options.max_h and w >= options.max_w:
        return options
    capped = options.with_(max_h=min(h, options.max_h), max_w=min(w, options.max_w), per_scene_size=False)
    logger.info("%s: these weights are meant for images up to %dx%d; predicting at most at %dx%d "
                "(--max-h/--max-w to choose)", Path(path).name, w, h, capped.max_w, capped.max_h)
    return capped


__all__ = ["build_model", "build_estimator", "prepared_for"]
