"""``dmvsnet export-onnx``: the network as an ONNX file for COLMAP's learned-MVS estimator (and for
:mod:`~dmvsnet.inference.onnx_backend`)."""
from __future__ import annotations

import json
import logging
import warnings
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.export.colmap_contract import INPUT_NAMES, NUM_VIEWS, OUTPUT_NAMES, colmap_inputs
from dmvsnet.export.onnx_model import ColmapOnnxModel
from dmvsnet.io.atomic import atomic_path

logger = logging.getLogger(__name__)

OPSET = 17
# the example the trace runs on: any size works (the export keeps height and width dynamic)
EXAMPLE_SIZE = (128, 192)


def example_inputs(num_views: int, size=EXAMPLE_SIZE) -> dict:
    """Contract inputs of a small synthetic orbit (textured noise), for tracing and checks."""
    rng = np.random.default_rng(0)
    h, w = size
    k = np.array([[0.9 * w, 0, w / 2], [0, 0.9 * w, h / 2], [0, 0, 1]])
    images, ks, es = [], [], []
    for i in range(num_views):
        images.append(rng.integers(0, 256, (h, w, 3), dtype=np.uint8))
        a = 0.05 * (i - num_views // 2)
        e = np.eye(4)
        e[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
        e[0, 3] = -20.0 * (i - num_views // 2)
        ks.append(k)
        es.append(e)
    return colmap_inputs(images, ks, es, 300.0, 900.0)


def export_onnx(net: torch.nn.Module, num_views: int, out: PathLike, metadata: Optional[dict] = None,
                opset: int = OPSET) -> Path:
    """Write ``net`` (a :class:`~dmvsnet.model.DMVSNet` in eval mode, plain modules) behind the COLMAP
    interface for ``num_views`` views to ``out``, checked with ``onnx.checker``; returns the path."""
    import onnx

    if num_views < 2:
        raise DMVSNetError(f"export-onnx: --num-views must be at least 2, got {num_views}")
    if num_views not in NUM_VIEWS:
        logger.warning("COLMAP's estimator accepts %s views; a %d-view model runs with onnxruntime only",
                       " or ".join(map(str, NUM_VIEWS)), num_views)
    wrapper = ColmapOnnxModel(net, num_views).eval()
    example = example_inputs(num_views)
    args = tuple(torch.from_numpy(example[n]) for n in INPUT_NAMES)
    dynamic = {"images": {3: "height", 4: "width"}, "depth": {1: "height", 2: "width"},
               "confidence": {1: "height", 2: "width"}}
    out = Path(out)
    with atomic_path(out) as tmp, torch.no_grad(), warnings.catch_warnings():
        # the tracer warns about Python-side shape checks; the exported graph stays shape-generic
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(wrapper, args, str(tmp), input_names=list(INPUT_NAMES),
                          output_names=list(OUTPUT_NAMES), dynamic_axes=dynamic, opset_version=opset,
                          dynamo=False, do_constant_folding=True)
        model = onnx.load(str(tmp))
        for key, value in (metadata or {}).items():
            entry = model.metadata_props.add()
            entry.key, entry.value = str(key), value if isinstance(value, str) else json.dumps(value)
        model.producer_name = "dmvsnet"
        for output in model.graph.output:  # batch of one, as the interface says (the trace leaves it open)
            output.type.tensor_type.shape.dim[0].dim_value = 1
        onnx.checker.check_model(model, full_check=True)
        onnx.save(model, str(tmp))
    logger.info("wrote %s (%d views, opset %d)", out, num_views, opset)
    return out


__all__ = ["export_onnx", "example_inputs", "OPSET"]
