"""A scene's own network: the plain network adapted to the scene's views (:mod:`dmvsnet.adaptation`),
then prepared for prediction as the options say."""
from __future__ import annotations

import copy
import logging

import torch

from dmvsnet.adaptation import adapt_to_views
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.inference.model import prepared_for
from dmvsnet.inference.options import PredictOptions

logger = logging.getLogger(__name__)


def adapted_model(model: torch.nn.Module, scene: MVSFolderScene, options: PredictOptions,
                  device: torch.device, progress: bool = True) -> torch.nn.Module:
    """A copy of the plain ``model`` fine-tuned on every reference view of ``scene`` (each with the
    sources it is predicted with, at the inference size or the smaller one ``options.adapt`` names),
    ready to predict them. ``model`` is left as it is. The steps visit the views in an order fixed by
    ``options.adapt.seed``, so a scene's adapted network, and its outputs, are the same in every run."""
    return prepared_for(adapted_copy(model, scene, options, device, progress), options, device)


def adapted_copy(model: torch.nn.Module, scene: MVSFolderScene, options: PredictOptions,
                 device: torch.device, progress: bool = True) -> torch.nn.Module:
    """The fine-tuned copy of :func:`adapted_model` in eval mode, before its preparation for
    prediction (whose rewrite changes its parameters, so this is the form whose weights are shared)."""
    adapt = options.adapt
    if adapt.max_h is not None and (adapt.max_h < scene.max_h or adapt.max_w < scene.max_w):
        scene = MVSFolderScene(scene.dir, scene.num_views, min(adapt.max_h, scene.max_h),
                               min(adapt.max_w, scene.max_w), scene.num_depth, scene.interval_scale,
                               scene.inverse_depth, scene.either_orientation)
    samples = [scene.load(pair) for pair in scene.pairs]
    own = copy.deepcopy(model).to(device)
    result = adapt_to_views(own, samples, options.adapt, device, progress=progress)
    logger.info("%s: adapted to its %d views in %d steps (%.0f s)", scene.name, len(samples),
                len(result.losses), result.seconds)
    return own.eval()


__all__ = ["adapted_model", "adapted_copy"]
