"""The Python API: ``dmvsnet.load_model``, ``dmvsnet.predict``, ``dmvsnet.predict_folder``,
``dmvsnet.fuse`` and ``dmvsnet.reconstruct``.

The model's depth sampling (planes, inverse depth, variant) comes from the checkpoint; nothing has to
be repeated by hand::

    import dmvsnet
    model = dmvsnet.load_model()                      # the shipped weights (synthetic training)
    out = dmvsnet.predict(model, images, intrinsics, extrinsics, depth_range=(400, 900))
    out.depth, out.confidence, out.intrinsics         # (H', W') maps at the network's size
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Tuple

import numpy as np

from dmvsnet.errors import DMVSNetError, PathLike


@dataclass
class Model:
    """A loaded network with the options it runs with (see :func:`load_model`)."""

    estimator: object  # NetworkEstimator: the network, its device and precision
    options: object    # PredictOptions

    @property
    def network(self):
        """The torch network (``torch.nn.Module``) that predicts."""
        return self.estimator.network

    @property
    def device(self):
        return self.estimator.device


@dataclass
class Prediction:
    """Depth and confidence ``(H', W')`` float32 of the reference view, at the network's size (H', W'
    multiples of 32), and the reference intrinsics ``(3, 3)`` at that size."""

    depth: np.ndarray
    confidence: np.ndarray
    intrinsics: np.ndarray


def load_model(checkpoint: Optional[PathLike] = None, device: str = "cpu", fast: bool = True,
               precision: str = "fp32") -> Model:
    """The network of ``checkpoint`` (default: the shipped weights) in eval mode on ``device``, with
    the depth sampling the checkpoint stores; ``precision`` fp32 (exact) or an opt-in reduced one
    (:mod:`dmvsnet.inference.precision`).

    The network is the one ``dmvsnet predict`` runs: loaded by the one loader
    (:func:`dmvsnet.model.checkpoint.load_network`) and prepared for inference as ``predict`` prepares
    it (:func:`dmvsnet.inference.model.build_estimator`)."""
    import torch

    from dmvsnet.inference.model import build_estimator
    from dmvsnet.inference.options import PredictOptions

    options = PredictOptions(device=str(device), fast=fast, precision=precision).check()
    estimator, options = build_estimator(checkpoint, options, torch.device(device), prefer_stored=True)
    return Model(estimator, options)


def _as_rgb(image: np.ndarray, index: int) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise DMVSNetError(f"predict: image {index} must be (H, W, 3) RGB, got shape {image.shape}")
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    rgb = image.astype(np.float32)
    if not np.isfinite(rgb).all() or rgb.min() < 0 or rgb.max() > 1:
        raise DMVSNetError(f"predict: image {index} must be uint8, or float in [0, 1]")
    return rgb


def predict(model: Model, images: Sequence[np.ndarray], intrinsics: Sequence[np.ndarray],
            extrinsics: Sequence[np.ndarray], depth_range: Tuple[float, float],
            max_size: Optional[Tuple[int, int]] = None) -> Prediction:
    """Depth of view 0 from itself and the other views, exactly as ``dmvsnet predict`` computes it for
    a scene folder holding these views (view 0 the reference, the others its sources in this order).

    Args:
        images: V >= 2 images ``(H, W, 3)`` RGB, uint8 or float in [0, 1], all of one size.
        intrinsics: V ``(3, 3)`` pinhole matrices at that size; extrinsics: V ``(4, 4)`` world-to-camera.
        depth_range: ``(near, far)`` of the reference view as its cam file states it: ``depth_min``,
            and ``depth_min + num_depth x depth_interval``. As ``dmvsnet predict`` samples a cam
            file's range, the planes reach the model's ``interval_scale`` (1.06 for the DTU settings)
            times that range beyond ``near``.
        max_size: ``(max_h, max_w)``: larger images are shrunk to fit; both sides are floored to
            multiples of 32. Default: the model's (864x1152, or the smaller size its weights declare
            they are meant for).
    Raises:
        DMVSNetError: counts, sizes or the depth range do not fit.
    """
    from dmvsnet.data.mvs_folder import range_interval, view_sample
    from dmvsnet.data.preprocess import inference_size
    from dmvsnet.inference.runner import drop_depths_behind_camera
    from dmvsnet.io.cams import CamFile

    if not (len(images) == len(intrinsics) == len(extrinsics)) or len(images) < 2:
        raise DMVSNetError("predict: give as many images, intrinsics and extrinsics, at least 2 of each")
    near, far = (float(v) for v in depth_range)
    if not (np.isfinite([near, far]).all() and 0 < near < far):
        raise DMVSNetError(f"predict: depth_range must be 0 < near < far, got {depth_range}")
    rgb = [_as_rgb(im, i) for i, im in enumerate(images)]
    if len({im.shape for im in rgb}) != 1:
        raise DMVSNetError(f"predict: the images differ in size: {sorted({im.shape[:2] for im in rgb})}")
    h, w = rgb[0].shape[:2]
    size = inference_size(h, w, *(max_size or (model.options.max_h, model.options.max_w)))
    if min(size) < 32:
        raise DMVSNetError(f"predict: images of {w}x{h} are too small (the network needs 32x32 or more)")
    mo = model.options.model
    interval = range_interval(near, far, mo.num_depth, mo.interval_scale)
    es = [np.asarray(e, np.float32) for e in extrinsics]
    ks = [np.asarray(k, np.float32) for k in intrinsics]
    # the views as their cam files would give them: the reference's states the depth range
    cams = [CamFile(es[0], ks[0], near, (far - near) / mo.num_depth, mo.num_depth, far)]
    cams += [CamFile(e, k) for e, k in zip(es[1:], ks[1:])]
    sample = view_sample(0, list(range(len(rgb))), rgb, cams, size, interval, mo.num_depth,
                         mo.inverse_depth, "predict: depth_range")
    depth, conf = model.estimator.estimate(sample)
    depth, conf, _ = drop_depths_behind_camera(depth, conf)  # 0: no depth, as the files have it
    return Prediction(depth, conf, sample.intrinsics[0])


def predict_folder(model: Model, scene: PathLike, out: PathLike, num_views: int = 5,
                   max_size: Optional[Tuple[int, int]] = None):
    """:func:`predict` over every view of an MVSNet scene folder (images/, cams/, pair.txt), written
    as ``dmvsnet predict`` writes it (``OUT/SCENE/depth_est``, ...); ``max_size`` as there. Returns its
    SceneResult."""
    from dmvsnet.inference.runner import predict_scene

    options = model.options.with_(num_views=num_views)
    if max_size is not None:
        options = options.with_(max_h=max_size[0], max_w=max_size[1])
    options = options.check()
    return predict_scene(model.estimator, scene, out, options, progress=False)


def fuse(scene: PathLike, depths: PathLike, out_ply: Optional[PathLike] = None, min_views: int = 3,
         preset: str = "dtu"):
    """Fuse the depth maps of ``depths`` (one scene of :func:`predict_folder`'s output) with the views
    of ``scene/pair.txt``; writes ``out_ply`` if given. Returns the FusionResult (``.cloud.points``)."""
    from dmvsnet.fusion import FUSION_PRESETS, fuse_scene

    options = FUSION_PRESETS[preset](min_views=min_views).check()
    return fuse_scene(Path(scene) / "pair.txt", depths, out_ply, options, progress=False)


def reconstruct(images: Optional[PathLike] = None, out: Optional[PathLike] = None,
                checkpoint: Optional[PathLike] = None, adapt_steps: Optional[int] = None,
                video: Optional[PathLike] = None, max_frames: Optional[int] = None):
    """Photos -> SfM -> depth maps -> fused cloud -> mesh -> report, as ``dmvsnet reconstruct``:
    from the folder of photos ``images``, or from the frames chosen from ``video`` (as its
    ``--video``, at most ``max_frames`` of them: its ``--max-frames``, None its default). ``adapt_steps``
    as its ``--adapt`` (None: its default, ``AdaptOptions.photos()``; 0: off). Returns the
    ReconstructResult (``.ply``, ``.report``, ``.points``, ``.frames``).

    Raises:
        DMVSNetError: not exactly one of ``images`` and ``video``, no ``out``, ``max_frames`` without a
            video, or what the command reports for the same input (a video that is missing, unreadable,
            a still image or without two usable frames), before anything is written.
    """
    from dmvsnet.adaptation import AdaptOptions
    from dmvsnet.pipeline.reconstruct import ReconstructOptions
    from dmvsnet.pipeline.reconstruct import reconstruct as run
    from dmvsnet.sfm.video_frames import FrameOptions

    if (images is None) == (video is None):
        raise DMVSNetError("reconstruct: give exactly one of images (a folder of photos) and video (a clip)")
    if out is None:
        raise DMVSNetError("reconstruct: give out, the output folder")
    if max_frames is not None and video is None:
        raise DMVSNetError("reconstruct: max_frames applies to a video only")
    defaults = ReconstructOptions()
    adapt = defaults.predict.adapt if adapt_steps is None else AdaptOptions.photos(steps=adapt_steps)
    frames = defaults.frames if max_frames is None else FrameOptions(max_frames=max_frames)
    options = ReconstructOptions(checkpoint=str(checkpoint) if checkpoint else None,
                                 predict=defaults.predict.with_(adapt=adapt), frames=frames)
    return run(None if images is None else Path(images), Path(out), options, progress=False,
               video=None if video is None else Path(video))


__all__ = ["Model", "Prediction", "load_model", "predict", "predict_folder", "fuse", "reconstruct"]
