"""COLMAP's learned-MVS ONNX interface: names, shapes and the inputs its estimator prepares.

COLMAP's ONNX MVS estimator (the MVSFormer++ one, ``src/colmap/mvs/mvsformer_plus_plus.cc``) runs any
ONNX file with these inputs, in this order, all float32:

- ``images`` ``(1, V, 3, H, W)``: RGB / 255, normalised with the ImageNet mean and std, each view at the
  top left of an ``H x W`` canvas (the largest view size rounded up to a multiple of 64) whose padding
  is 0 after normalisation; view 0 is the reference.
- ``source_from_reference_stage1..4`` ``(1, V - 1, 4, 4)``: ``P_src(s) P_ref(s)^-1`` with
  ``P(s) = [K_s R | K_s t; 0 0 0 1]``, ``K_s`` the first two rows of K times s = 1/8, 1/4, 1/2, 1.
- ``reference_inverse_intrinsics_stage1`` ``(1, 3, 3)``: ``K_{1/8}^-1`` of the reference.
- ``depth_values`` ``(1, 192)``: uniform in depth from depth_min to depth_max, both included.

and reads ``depth`` and ``confidence``, each ``(1, H, W)`` at the padded size, keeping the top-left
block of the reference's size where ``confidence >= min_confidence`` and the depth is in range.
:func:`colmap_inputs` prepares the inputs exactly so, for the tests and the onnxruntime backend.
"""
from __future__ import annotations

from typing import Dict, Sequence

import numpy as np

from dmvsnet.geometry.camera import scaled_intrinsics

INPUT_NAMES = ("images", "source_from_reference_stage1", "source_from_reference_stage2",
               "source_from_reference_stage3", "source_from_reference_stage4",
               "reference_inverse_intrinsics_stage1", "depth_values")
OUTPUT_NAMES = ("depth", "confidence")
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
STAGE_SCALES = (0.125, 0.25, 0.5, 1.0)
NUM_DEPTH_VALUES = 192
PAD_MULTIPLE = 64
NUM_VIEWS = (5, 10)  # what COLMAP's estimator accepts


def padded_size(sizes: Sequence[Sequence[int]]) -> tuple:
    """The canvas ``(H, W)`` for views of ``(h, w)`` sizes: the largest, rounded up to 64."""
    h = max(int(s[0]) for s in sizes)
    w = max(int(s[1]) for s in sizes)
    up = lambda n: -(-n // PAD_MULTIPLE) * PAD_MULTIPLE  # noqa: E731
    return up(h), up(w)


def scaled_projection(k: np.ndarray, extrinsic: np.ndarray, scale: float) -> np.ndarray:
    """``[K_s R | K_s t; 0 0 0 1]`` (float64 4x4) for a 3x3 K and a 4x4 (or 3x4) world-to-camera pose."""
    ks = scaled_intrinsics(np.asarray(k, np.float64), scale)
    p = np.eye(4)
    p[:3, :4] = ks @ np.asarray(extrinsic, np.float64)[:3, :4]
    return p


def colmap_inputs(images: Sequence[np.ndarray], intrinsics: Sequence[np.ndarray],
                  extrinsics: Sequence[np.ndarray], depth_min: float, depth_max: float
                  ) -> Dict[str, np.ndarray]:
    """The contract's inputs for views ``images`` (each ``(h, w, 3)`` uint8 RGB, or float RGB in [0, 1]),
    3x3 intrinsics and 4x4 world-to-camera extrinsics at those sizes; view 0 is the reference.

    Returns the 7 arrays keyed by :data:`INPUT_NAMES` (float32, in COLMAP's layout and numerics: the
    matrices in double precision, then rounded).
    """
    if not (len(images) == len(intrinsics) == len(extrinsics)) or len(images) < 2:
        raise ValueError("colmap_inputs needs as many images, intrinsics and extrinsics, at least 2")
    if not 0 < depth_min < depth_max:
        raise ValueError(f"colmap_inputs: depth range must be 0 < min < max, got {depth_min}, {depth_max}")
    height, width = padded_size([im.shape[:2] for im in images])
    mean = np.asarray(IMAGENET_MEAN, np.float32)
    std = np.asarray(IMAGENET_STD, np.float32)
    canvas = np.zeros((1, len(images), 3, height, width), np.float32)
    for i, im in enumerate(images):
        rgb = im.astype(np.float32) / 255.0 if im.dtype == np.uint8 else im.astype(np.float32)
        h, w = rgb.shape[:2]
        canvas[0, i, :, :h, :w] = ((rgb - mean) / std).transpose(2, 0, 1)
    out = {"images": canvas}
    for n, scale in enumerate(STAGE_SCALES, 1):
        ref_inv = np.linalg.inv(scaled_projection(intrinsics[0], extrinsics[0], scale))
        rel = [scaled_projection(k, e, scale) @ ref_inv for k, e in zip(intrinsics[1:], extrinsics[1:])]
        out[f"source_from_reference_stage{n}"] = np.stack(rel)[None].astype(np.float32)
    k1 = scaled_intrinsics(np.asarray(intrinsics[0], np.float64), STAGE_SCALES[0])
    out["reference_inverse_intrinsics_stage1"] = np.linalg.inv(k1)[None].astype(np.float32)
    steps = np.arange(NUM_DEPTH_VALUES, dtype=np.float64) / (NUM_DEPTH_VALUES - 1)
    out["depth_values"] = (depth_min + (depth_max - depth_min) * steps)[None].astype(np.float32)
    return {name: out[name] for name in INPUT_NAMES}


def colmap_depth_filter(depth: np.ndarray, confidence: np.ndarray, size: Sequence[int], depth_min: float,
                        depth_max: float, min_confidence: float = 0.5) -> np.ndarray:
    """What COLMAP keeps of the outputs ``(1, H, W)`` for a reference of ``size`` ``(h, w)``: the
    top-left block, depth zeroed where confidence < ``min_confidence`` or out of range."""
    h, w = int(size[0]), int(size[1])
    d = depth[0, :h, :w].astype(np.float32).copy()
    keep = (confidence[0, :h, :w] >= min_confidence) & (d >= depth_min) & (d <= depth_max)
    d[~keep] = 0
    return d


__all__ = ["INPUT_NAMES", "OUTPUT_NAMES", "IMAGENET_MEAN", "IMAGENET_STD", "STAGE_SCALES",
           "NUM_DEPTH_VALUES", "PAD_MULTIPLE", "NUM_VIEWS", "padded_size", "scaled_projection",
           "colmap_inputs", "colmap_depth_filter"]
