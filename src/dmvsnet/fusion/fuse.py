"""Depth-map fusion into a coloured point cloud (``dmvsnet fuse``).

For each reference view of the pair file: keep pixels whose confidence passes the thresholds and
that are geometrically consistent with enough source views, average the depth over the consistent
views, and lift the pixels to world points coloured from the reference image.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional

import numpy as np
import torch
from tqdm import tqdm

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.fusion.consistency import (dynamic_levels, pixel_grid, reprojection_errors, reproject,
                                         vanilla_consistency)
from dmvsnet.fusion.options import FusionOptions
from dmvsnet.fusion.views import FusionView, ViewStore
from dmvsnet.io import PointCloud, ViewPair, read_pair, write_ply

logger = logging.getLogger(__name__)


@dataclass
class ViewFusion:
    """Per reference view: masks ``(H, W)`` and the averaged depth."""

    photo: np.ndarray
    geo: np.ndarray
    final: np.ndarray
    depth: np.ndarray


@dataclass
class FusionResult:
    cloud: PointCloud
    views: Dict[int, Dict[str, float]] = field(default_factory=dict)


def photo_mask(view: FusionView, conf) -> np.ndarray:
    c = view.confidences()
    return (c["final"] > conf[2]) & (c["stage2"] > conf[1]) & (c["stage1"] > conf[0])


def fuse_reference(ref: FusionView, srcs: List[FusionView], options: FusionOptions,
                   device: torch.device) -> ViewFusion:
    """Consistency masks and averaged depth of one reference view.

    Only candidate pixels (confidence above the thresholds and positive depth) are reprojected: the
    others can never be kept, so skipping them changes no output. ``geo`` and ``depth`` are therefore
    only meaningful on the candidates (False / the reference depth elsewhere).
    """
    dtype = torch.float32
    h, w = ref.depth.shape
    photo = photo_mask(ref, options.conf)
    candidates = np.flatnonzero(photo.reshape(-1) & (ref.depth.reshape(-1) > 0))
    idx = torch.from_numpy(candidates).to(device)
    depth = torch.from_numpy(np.ascontiguousarray(ref.depth)).to(device, dtype).reshape(-1)[idx]
    pix = pixel_grid(h, w, device, dtype)[:, idx]
    k_ref = torch.from_numpy(np.asarray(ref.intrinsic)).to(device)
    e_ref = torch.from_numpy(np.asarray(ref.extrinsic)).to(device)
    dynamic = options.method == "dynamic"
    n = len(candidates)
    count = torch.zeros(n, device=device, dtype=torch.int32)
    level_counts = torch.zeros(9, n, device=device, dtype=torch.int32) if dynamic else None
    depth_sum = depth.clone()
    for b0 in range(0, len(srcs) if n else 0, max(1, options.src_batch)):
        batch = srcs[b0:b0 + options.src_batch]
        d_src = torch.stack([torch.from_numpy(np.ascontiguousarray(s.depth)) for s in batch]).to(device, dtype)
        k_src = torch.stack([torch.from_numpy(np.asarray(s.intrinsic)) for s in batch]).to(device)
        e_src = torch.stack([torch.from_numpy(np.asarray(s.extrinsic)) for s in batch]).to(device)
        rep = reproject(pix, depth, k_ref, e_ref, d_src, k_src, e_src, quantize=dynamic)
        dist2, diff = reprojection_errors(rep, pix, depth)
        if dynamic:
            levels = dynamic_levels(dist2, diff, depth, options.dist_base, options.rel_diff_base)
            level_counts += levels.sum(1, dtype=torch.int32)
            consistent = levels[-1]  # the loosest level decides which depths are averaged
        else:
            consistent = vanilla_consistency(dist2, diff, depth, options.pix_thresh, options.rel_depth_thresh)
        count += consistent.sum(0, dtype=torch.int32)
        depth_sum += rep.depth.masked_fill_(~consistent, 0).sum(0)
    averaged = depth_sum / (count + 1).to(dtype)
    if dynamic:
        # consistent at level i in at least i source views, for some i in 2..number of sources
        geo_c = torch.zeros(n, dtype=torch.bool, device=device)
        for i in range(2, len(srcs) + 1):
            geo_c |= level_counts[i - 2] >= i
    else:
        geo_c = count >= options.min_views
    geo = np.zeros(h * w, dtype=bool)
    geo[candidates] = geo_c.cpu().numpy()
    out_depth = ref.depth.astype(np.float32).reshape(-1).copy()
    out_depth[candidates] = averaged.cpu().numpy()
    geo = geo.reshape(h, w)
    return ViewFusion(photo, geo, photo & geo, out_depth.reshape(h, w))


def lift(view: FusionView, fused: ViewFusion):
    """World points ``(M, 3)`` float64 and colours ``(M, 3)`` uint8 of the kept pixels."""
    y, x = np.nonzero(fused.final)
    d = fused.depth[y, x].astype(np.float64)
    k = np.asarray(view.intrinsic, dtype=np.float64)
    e = np.asarray(view.extrinsic, dtype=np.float64)
    cam = np.linalg.inv(k) @ (np.stack([x, y, np.ones_like(x)]).astype(np.float64) * d)
    world = np.linalg.inv(e) @ np.vstack([cam, np.ones_like(d)])
    return world[:3].T, view.colors_uint8()[y, x]


def fuse_views(views: Mapping[int, FusionView], pairs: List[ViewPair], options: FusionOptions,
               progress: bool = False, desc: str = "fuse") -> FusionResult:
    """Fuse the reference views of ``pairs`` whose depth is available in ``views``."""
    device = torch.device(options.device)
    points, colors, stats = [], [], {}
    for pair in tqdm(pairs, desc=desc, unit="view", disable=not progress):
        if not pair.srcs:
            continue
        srcs_ids = pair.srcs[: options.max_src_views] if options.max_src_views else pair.srcs
        ref = views[pair.ref]
        srcs = [views[s] for s in srcs_ids]
        for sid, s in zip(srcs_ids, srcs):
            if s.depth.shape != ref.depth.shape:
                raise DMVSNetError(f"view {sid}: depth map is {s.depth.shape[::-1]} but reference view "
                                   f"{pair.ref} is {ref.depth.shape[::-1]}; all views must share one size")
        with torch.no_grad():
            fused = fuse_reference(ref, srcs, options, device)
        p, c = lift(ref, fused)
        points.append(p)
        colors.append(c)
        stats[pair.ref] = {"photo": float(fused.photo.mean()), "geo": float(fused.geo.mean()),
                           "final": float(fused.final.mean())}
        logger.debug("view %d: photo %.3f geo %.3f final %.3f", pair.ref, *stats[pair.ref].values())
    if not points:
        raise DMVSNetError("no reference view with source views to fuse")
    cloud = PointCloud(np.concatenate(points), np.concatenate(colors))
    return FusionResult(cloud, stats)


def fuse_scene(pair_path: PathLike, depth_scene: PathLike, out_ply: Optional[PathLike],
               options: FusionOptions, progress: bool = True) -> FusionResult:
    """Fuse one scene of ``dmvsnet predict``'s output; writes ``out_ply`` atomically if given.

    Every view named by the pair file must have been predicted (checked before any work)."""
    depth_scene = Path(depth_scene)
    if not (depth_scene / "depth_est").is_dir():
        raise DMVSNetError(f"{depth_scene}: no depth_est/ folder (run `dmvsnet predict` first)")
    store = ViewStore(depth_scene)
    pairs = [p for p in read_pair(pair_path) if p.srcs]
    needed = sorted({v for p in pairs for v in [p.ref] + p.srcs})
    missing = [v for v in needed if v not in store]
    if missing:
        raise DMVSNetError(f"{depth_scene}: no depth map for view(s) {missing[:10]} named in {pair_path}")
    opts = options.for_scene(depth_scene.name)
    result = fuse_views(store, pairs, opts, progress=progress, desc=depth_scene.name)
    if len(result.cloud) == 0:
        raise DMVSNetError(f"{depth_scene.name}: fusion kept no point (confidence thresholds {opts.conf}, "
                           f"method {opts.method}); lower --conf or --min-views")
    if out_ply is not None:
        write_ply(out_ply, result.cloud.points.astype(np.float32), result.cloud.colors)
    logger.info("%s: %d points", depth_scene.name, len(result.cloud))
    return result


__all__ = ["FusionView", "ViewFusion", "FusionResult", "fuse_reference", "fuse_views", "fuse_scene", "lift",
           "photo_mask"]
