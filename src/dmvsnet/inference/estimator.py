"""What predicts a view: one interface for every backend, as COLMAP's learned-MVS estimator is one.

A :class:`DepthEstimator` takes a problem (a :class:`~dmvsnet.data.mvs_folder.ViewSample`: the
reference view first, its sources, their cameras and the depth hypotheses) and returns the reference
view's depth and confidence. What a backend can do beyond that is declared, not inferred from its type:
``adaptable`` says whether it can be fine-tuned on a scene's own views (test-time adaptation).

Backends: :class:`NetworkEstimator` (the torch network, plain or rewritten for fast inference, or a
copy adapted to a scene) and :class:`~dmvsnet.inference.onnx_backend.OnnxRuntimeModel` (an exported
model run by ONNX Runtime).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Tuple

import numpy as np
import torch

from dmvsnet.data.mvs_folder import MVSFolderScene, ViewSample
from dmvsnet.errors import DMVSNetError
from dmvsnet.inference.options import PredictOptions
from dmvsnet.inference.precision import autocast_for


class DepthEstimator(ABC):
    """A problem in, the reference view's ``(depth (H, W), confidence (H, W))`` float32 out."""

    adaptable: ClassVar[bool] = False

    @abstractmethod
    def estimate(self, sample: ViewSample) -> Tuple[np.ndarray, np.ndarray]:
        """Depth and confidence of ``sample``'s reference view, at the sample's size."""

    def adapted_to(self, scene: MVSFolderScene, options: PredictOptions,
                   progress: bool = True) -> "DepthEstimator":
        """An estimator fine-tuned on ``scene``'s views as ``options.adapt`` says (this one unchanged)."""
        check_adaptable(self)
        raise NotImplementedError(f"{type(self).__name__} declares itself adaptable but does not adapt")


def check_adaptable(estimator: DepthEstimator) -> None:
    """Refuse adaptation, before any work, with an estimator that cannot be adapted."""
    if not estimator.adaptable:
        raise DMVSNetError(f"adaptation fine-tunes the torch network; {type(estimator).__name__} cannot be "
                           "adapted (an exported model is fixed)")


class NetworkEstimator(DepthEstimator):
    """The torch network on ``device``, run at ``precision``.

    ``network`` is what :func:`~dmvsnet.inference.model.build_model` prepared: rewritten for fast
    inference, or, when the options adapt, the plain network that :meth:`adapted_to` copies.
    """

    adaptable = True

    def __init__(self, network: torch.nn.Module, device: torch.device, precision: str = "fp32"):
        self.network = network
        self.device = torch.device(device)
        self.precision = precision

    @torch.no_grad()
    def estimate(self, sample: ViewSample) -> Tuple[np.ndarray, np.ndarray]:
        def tensor(a: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(a).unsqueeze(0).to(self.device)

        with autocast_for(self.precision, self.device):
            out = self.network(tensor(sample.images), tensor(sample.intrinsics), tensor(sample.extrinsics),
                               tensor(sample.planes))
        return out.depth[0].float().cpu().numpy(), out.confidence[0].float().cpu().numpy()

    def adapted_to(self, scene: MVSFolderScene, options: PredictOptions,
                   progress: bool = True) -> "NetworkEstimator":
        from dmvsnet.inference.adapted import adapted_model  # (adaptation imports the training parts)

        return NetworkEstimator(adapted_model(self.network, scene, options, self.device, progress),
                                self.device, self.precision)


__all__ = ["DepthEstimator", "check_adaptable", "NetworkEstimator"]
