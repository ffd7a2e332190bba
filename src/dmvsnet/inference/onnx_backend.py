"""``dmvsnet predict --backend onnxruntime``: an exported model (``dmvsnet export-onnx``) run by ONNX
Runtime, fed exactly as COLMAP's learned-MVS estimator feeds it."""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

from dmvsnet.data.mvs_folder import ViewSample
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.export.colmap_contract import INPUT_NAMES, OUTPUT_NAMES, colmap_inputs
from dmvsnet.inference.estimator import DepthEstimator
from dmvsnet.inference.manifest import file_digest
from dmvsnet.inference.options import PredictOptions

logger = logging.getLogger(__name__)

METADATA_KEY = "dmvsnet"  # JSON: variant, num_depth, inverse_depth, weights, training


class OnnxRuntimeModel(DepthEstimator):
    """An exported model in an ONNX Runtime session (CUDA where asked for and available, else CPU).

    ``num_views`` is fixed by the file; :meth:`estimate` takes a :class:`ViewSample` of that many views.
    It is not adaptable: the exported weights are fixed.
    """

    def __init__(self, path: PathLike, device: str = "cpu", threads: int = 0):
        import onnxruntime as ort

        self.path = Path(path)
        if not self.path.is_file():
            raise DMVSNetError(f"{self.path}: ONNX model not found")
        opts = ort.SessionOptions()
        if threads:
            opts.intra_op_num_threads = threads
        providers = ["CPUExecutionProvider"]
        if str(device).startswith("cuda"):
            if "CUDAExecutionProvider" not in ort.get_available_providers():
                raise DMVSNetError(f"{self.path}: --device {device} needs onnxruntime-gpu (this onnxruntime "
                                   "offers " + ", ".join(ort.get_available_providers()) + ")")
            index = int(str(device).partition(":")[2] or 0)
            providers = [("CUDAExecutionProvider", {"device_id": index})] + providers
        try:
            self.session = ort.InferenceSession(str(self.path), opts, providers=providers)
        except Exception as e:  # onnxruntime raises its own exception types for unreadable files
            raise DMVSNetError(f"{self.path}: not a loadable ONNX model ({e})") from e
        names = tuple(i.name for i in self.session.get_inputs())
        outputs = tuple(o.name for o in self.session.get_outputs())
        if names != INPUT_NAMES or outputs != OUTPUT_NAMES:
            raise DMVSNetError(f"{self.path}: inputs {names} and outputs {outputs} are not COLMAP's "
                               f"learned-MVS interface {INPUT_NAMES} -> {OUTPUT_NAMES}")
        self.num_views = int(self.session.get_inputs()[0].shape[1])
        meta = self.session.get_modelmeta().custom_metadata_map.get(METADATA_KEY)
        self.metadata = json.loads(meta) if meta else {}
        self.digest = file_digest(self.path)

    def with_options(self, options: PredictOptions, requested_views: Optional[int] = None) -> PredictOptions:
        """``options`` with this model's view count and digest; refuses another ``requested_views``."""
        if requested_views is not None and requested_views != self.num_views:
            raise DMVSNetError(f"{self.path}: the model takes {self.num_views} views, --num-views asks "
                               f"for {requested_views} (export another with --num-views)")
        return options.with_(num_views=self.num_views, weights=self.digest, fast=False)

    def estimate(self, sample: ViewSample) -> Tuple[np.ndarray, np.ndarray]:
        """``(depth (H, W), confidence (H, W))`` float32 for the sample's reference view."""
        images = [im.transpose(1, 2, 0) for im in sample.images]
        feeds = colmap_inputs(images, sample.intrinsics, sample.extrinsics, float(sample.cam.depth_min),
                              float(sample.depth_end))
        depth, conf = self.session.run(list(OUTPUT_NAMES), feeds)
        h, w = sample.images.shape[2:]
        return depth[0, :h, :w].astype(np.float32), conf[0, :h, :w].astype(np.float32)


__all__ = ["OnnxRuntimeModel", "METADATA_KEY"]
