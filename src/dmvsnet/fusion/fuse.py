"""Depth-map fusion into a coloured point cloud (``dmvsnet fuse``).

For each reference view of the pair file: keep pixels whose confidence passes the thresholds and
that are geometrically consistent with enough source views, average the depth over the consistent
views, and lift the pixels to world points coloured from the reference image, with normals from the
reference's depth around them (:mod:`dmvsnet.fusion.normals`).
"""
from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Tuple, Union

import numpy as np
import torch
from tqdm import tqdm

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.fusion.round_trip import PaddedDepths, lift_pixels, round_trip
from dmvsnet.fusion.consistency import (depth_tolerance, dynamic_levels, pixel_grid, reprojection_errors,
                                         reproject, round_trip_matrices, vanilla_consistency)
from dmvsnet.fusion.normals import depth_normals
from dmvsnet.fusion.options import FusionOptions
from dmvsnet.fusion.output import PlyStream, PointSink, PointsInMemory, WrittenCloud
from dmvsnet.fusion.views import FusionView, ViewStore, check_view_files
from dmvsnet.io import PointCloud, ViewPair, read_pair
from dmvsnet.io.atomic import check_name_length

logger = logging.getLogger(__name__)


@dataclass
class ViewFusion:
    """Result for one reference view: the confidence mask ``photo`` (H, W); the candidate pixels
    (flat indices ``candidates`` (N,), those passing ``photo`` with positive depth), which of them are
    geometrically consistent (``geo`` (N,) bool) and their averaged depth ``depth`` (N,) float32."""

    photo: np.ndarray
    candidates: np.ndarray
    geo: np.ndarray
    depth: np.ndarray

    @property
    def kept(self) -> np.ndarray:
        """Flat indices of the pixels that become points."""
        return self.candidates[self.geo]

    def final_mask(self) -> np.ndarray:
        """``(H, W)`` bool: the kept pixels."""
        mask = np.zeros(self.photo.size, dtype=bool)
        mask[self.kept] = True
        return mask.reshape(self.photo.shape)


@dataclass
class FusionResult:
    cloud: Union[PointCloud, WrittenCloud]
    views: Dict[int, Dict[str, float]] = field(default_factory=dict)


def photo_mask(view: FusionView, conf) -> np.ndarray:
    c = view.confidences()
    return (c["final"] > conf[2]) & (c["stage2"] > conf[1]) & (c["stage1"] > conf[0])


Accumulated = Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]


def _accumulate_torch(ref: FusionView, candidates: np.ndarray, depth: np.ndarray, srcs: List[FusionView],
                      options: FusionOptions) -> Accumulated:
    """Round trip of the candidate pixels with torch, over batches of source views ->
    (count, depth_sum, level_counts | None) as numpy arrays (see :func:`.compiled.round_trip`)."""
    device = torch.device(options.device)
    dtype = torch.float32
    dynamic = options.method == "dynamic"
    h, w = ref.depth.shape
    pix = pixel_grid(h, w, device, dtype)[:, torch.from_numpy(candidates).to(device)]
    depth_t = torch.from_numpy(depth).to(device, dtype)
    k_ref, e_ref = _cams([ref], device)
    n = len(candidates)
    count = torch.zeros(n, device=device, dtype=torch.int32)
    level_counts = torch.zeros(9, n, device=device, dtype=torch.int32) if dynamic else None
    depth_sum = torch.zeros(n, device=device, dtype=dtype)
    for b0 in range(0, len(srcs) if n else 0, max(1, options.src_batch)):
        batch = srcs[b0:b0 + options.src_batch]
        d_src = torch.stack([torch.from_numpy(np.ascontiguousarray(s.depth)) for s in batch])
        d_src = d_src.to(device, dtype)
        k_src, e_src = _cams(batch, device)
        rep = reproject(pix, depth_t, k_ref[0], e_ref[0], d_src, k_src, e_src, quantize=dynamic)
        dist2, diff = reprojection_errors(rep, pix, depth_t)
        if dynamic:
            levels = dynamic_levels(dist2, diff, depth_t, options.dist_base, options.rel_diff_base)
            level_counts += levels.sum(1, dtype=torch.int32)
            consistent = levels[-1]  # the loosest level decides which depths are averaged
        else:
            rel = depth_tolerance(options.rel_depth_thresh, options.disparity_px,
                                  options.max_rel_depth_thresh, rep.parallax)
            consistent = vanilla_consistency(dist2, diff, depth_t, options.pix_thresh, rel)
        count += consistent.sum(0, dtype=torch.int32)
        depth_sum += rep.depth.masked_fill_(~consistent, 0).sum(0)
    levels = None if level_counts is None else level_counts.cpu().numpy()
    return count.cpu().numpy(), depth_sum.cpu().numpy(), levels


def _accumulate_compiled(ref: FusionView, candidates: np.ndarray, depth: np.ndarray, srcs: List[FusionView],
                         options: FusionOptions, pool: Optional[PaddedDepths] = None,
                         keys: Optional[List[int]] = None) -> Accumulated:
    """The same with the compiled CPU loop (:mod:`.compiled`); ``pool`` keeps padded source depths
    between reference views, found by ``keys`` (the sources' view ids) where given."""
    k_ref, e_ref = _cams([ref], torch.device("cpu"))
    k_src, e_src = _cams(srcs, torch.device("cpu"))
    a, a_t, b, b_t = round_trip_matrices(k_ref[0], e_ref[0], k_src, e_src)
    if pool is None:
        pool = PaddedDepths(len(srcs))
    slots = pool.slots(srcs, keys)
    return round_trip(candidates, ref.depth.shape[1], depth, torch.cat([a, a_t], 2).numpy(),
                      torch.cat([b, b_t], 2).numpy(), pool.pool, slots, dynamic=options.method == "dynamic",
                      pix_thresh=options.pix_thresh, rel_thresh=options.rel_depth_thresh,
                      dist_base=options.dist_base, rel_base=options.rel_diff_base,
                      disparity_px=options.disparity_px or 0.0, max_rel_thresh=options.max_rel_depth_thresh)


def _cams(views: List[FusionView], device):
    k = torch.stack([torch.from_numpy(np.asarray(s.intrinsic)) for s in views]).to(device)
    e = torch.stack([torch.from_numpy(np.asarray(s.extrinsic)) for s in views]).to(device)
    return k, e


def use_compiled(options: FusionOptions) -> bool:
    """Whether the compiled loop runs: backend 'compiled', or 'auto' on a CPU device."""
    return options.backend == "compiled" or (options.backend == "auto"
                                              and torch.device(options.device).type == "cpu")


def consistent_enough(count: np.ndarray, level_counts: Optional[np.ndarray], num_src: int,
                      options: FusionOptions) -> np.ndarray:
    """Geometric mask ``(N,)`` from the per-pixel counts of consistent source views."""
    if options.method == "vanilla":
        return count >= options.min_views
    # consistent at level i in at least i source views, for some i in 2..number of sources (levels
    # stop at 10; the reference code has no level for an 11th source view and fails there)
    geo = np.zeros(count.shape, dtype=bool)
    for i in range(2, min(num_src, 10) + 1):
        geo |= level_counts[i - 2] >= i
    return geo


def fuse_reference(ref: FusionView, srcs: List[FusionView], options: FusionOptions,
                   pool: Optional[PaddedDepths] = None, keys: Optional[List[int]] = None) -> ViewFusion:
    """Consistency mask and averaged depth of one reference view.

    Only candidate pixels (confidence above the thresholds and positive depth) are reprojected: the
    others can never be kept, so skipping them changes no output. ``pool``: padded source depths
    reused across reference views by the compiled backend, by view id ``keys`` where given (else by
    the views' identity).
    """
    photo = photo_mask(ref, options.conf)
    flat = ref.depth.reshape(-1)
    candidates = np.flatnonzero(photo.reshape(-1) & (flat > 0))
    depth = flat[candidates].astype(np.float32)
    if use_compiled(options):
        count, depth_sum, level_counts = _accumulate_compiled(ref, candidates, depth, srcs, options, pool,
                                                              keys)
    else:
        count, depth_sum, level_counts = _accumulate_torch(ref, candidates, depth, srcs, options)
    averaged = ((depth_sum + depth) / (count + 1)).astype(np.float32)  # the reference depth counts once
    geo = consistent_enough(count, level_counts, len(srcs), options)
    return ViewFusion(photo, candidates, geo, averaged)


def lift(view: FusionView, fused: ViewFusion) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points ``(M, 3)`` float32, colours ``(M, 3)`` uint8 and unit normals ``(M, 3)`` float32
    (facing this view's camera, :mod:`.normals`) of the kept pixels."""
    kept = fused.kept
    cam_to_world = np.linalg.inv(np.asarray(view.extrinsic, dtype=np.float64))
    m = np.c_[cam_to_world[:3, :3] @ np.linalg.inv(np.asarray(view.intrinsic, dtype=np.float64)),
              cam_to_world[:3, 3]]
    world = lift_pixels(kept, fused.photo.shape[1], fused.depth[fused.geo], m)
    normals = depth_normals(kept, normal_depth(view, fused), m, cam_to_world[:3, 3], world)
    return world, view.colors_uint8().reshape(-1, 3)[kept], normals


def normal_depth(view: FusionView, fused: ViewFusion) -> np.ndarray:
    """``(H, W)`` float32 depth the normals are taken from: the averaged depth at the candidate pixels
    (less noisy than one view's), 0 elsewhere (pixels that failed the confidence test are not
    trusted as neighbours)."""
    depth = np.zeros(view.depth.size, np.float32)
    depth[fused.candidates] = fused.depth
    return depth.reshape(view.depth.shape)


def source_ids(pair: ViewPair, options: FusionOptions) -> List[int]:
    """The source views of ``pair`` that fusion uses (the first ``max_src_views``, where set)."""
    return pair.srcs[: options.max_src_views] if options.max_src_views else list(pair.srcs)


def largest_window(pairs: List[ViewPair], options: FusionOptions) -> int:
    """Views one reference needs at once (itself and its sources), at most over ``pairs``."""
    return max((1 + len(set(source_ids(p, options))) for p in pairs if p.srcs), default=1)


def _window(views: Mapping[int, FusionView], ids: List[int]) -> List[FusionView]:
    return views.window(ids) if isinstance(views, ViewStore) else [views[v] for v in ids]


def fuse_views(views: Mapping[int, FusionView], pairs: List[ViewPair], options: FusionOptions,
               progress: bool = False, desc: str = "fuse", sink: Optional[PointSink] = None) -> FusionResult:
    """Fuse the reference views of ``pairs`` whose depth is available in ``views``.

    One reference view at a time: its window of views is taken from ``views`` (a :class:`ViewStore`
    loads and caches them), and its points go to ``sink`` as they are made (:mod:`.output`; default
    :class:`~dmvsnet.fusion.output.PointsInMemory`), whose ``finish()`` gives the result's cloud.
    """
    sink = PointsInMemory() if sink is None else sink
    stats = {}
    # padded copies of as many depths as the view cache holds (a dropped view is padded again anyway)
    capacity = views.capacity if isinstance(views, ViewStore) else 16
    pool = PaddedDepths(capacity) if use_compiled(options) else None
    for pair in tqdm(pairs, desc=desc, unit="view", disable=not progress):
        if not pair.srcs:
            continue
        srcs_ids = source_ids(pair, options)
        ref, *srcs = _window(views, [pair.ref] + srcs_ids)
        for sid, s in zip(srcs_ids, srcs):
            if s.depth.shape != ref.depth.shape:
                raise DMVSNetError(f"view {sid}: depth map is {s.depth.shape[::-1]} but reference view "
                                   f"{pair.ref} is {ref.depth.shape[::-1]}; all views must share one size")
        with torch.no_grad():
            fused = fuse_reference(ref, srcs, options, pool, srcs_ids)
        sink.add(*lift(ref, fused))
        pixels = fused.photo.size
        # candidates lie inside the photometric mask, so the kept pixels are the consistent candidates
        stats[pair.ref] = {"photo": float(fused.photo.sum()) / pixels, "geo": float(fused.geo.sum()) / pixels,
                           "final": float(fused.geo.sum()) / pixels}
        logger.debug("view %d: photo %.3f geo %.3f final %.3f", pair.ref, *stats[pair.ref].values())
    if not stats:
        raise DMVSNetError("no reference view with source views to fuse")
    return FusionResult(sink.finish(), stats)


def check_scene(pair_path: PathLike, depth_scene: PathLike) -> List:
    """The pair file's views with sources, after checking that every view it names was predicted and
    that each of its files reads and is valid (:func:`~dmvsnet.fusion.views.check_view_files`)."""
    depth_scene = Path(depth_scene)
    if not (depth_scene / "depth_est").is_dir():
        raise DMVSNetError(f"{depth_scene}: no depth_est/ folder (run `dmvsnet predict` first)")
    store = ViewStore(depth_scene)
    pairs = [p for p in read_pair(pair_path) if p.srcs]
    needed = sorted({v for p in pairs for v in [p.ref] + p.srcs})
    missing = [v for v in needed if v not in store]
    if missing:
        raise DMVSNetError(f"{depth_scene}: no depth map for view(s) {missing[:10]} named in {pair_path}")
    for v in needed:
        check_view_files(depth_scene, v)
    return pairs


def fuse_scene(pair_path: PathLike, depth_scene: PathLike, out_ply: Optional[PathLike],
               options: FusionOptions, progress: bool = True, pairs: Optional[List] = None) -> FusionResult:
    """Fuse one scene of ``dmvsnet predict``'s output; writes ``out_ply`` atomically if given.

    Memory is bounded whatever the number of views: views are read through a cache of
    ``options.view_cache`` views, and with ``out_ply`` the points are streamed to it (the result's
    cloud is then a :class:`~dmvsnet.fusion.output.WrittenCloud`, read from the file on use); without
    it they are kept in memory.

    Every view named by the pair file must have been predicted, and its files valid (checked before
    any work, :func:`check_scene`); ``pairs``: what :func:`check_scene` returned, if it already ran."""
    depth_scene = Path(depth_scene)
    if out_ply is not None:
        check_name_length(out_ply)  # a name the file system refuses would fail only after the fusing
    if pairs is None:
        pairs = check_scene(pair_path, depth_scene)
    opts = options.for_scene(depth_scene.name)
    window = largest_window(pairs, opts)
    if window > opts.view_cache:
        logger.info("%s: the view cache holds %d views, the largest window %d (a reference and its "
                    "sources): %d are kept", depth_scene.name, opts.view_cache, window, window)
    store = ViewStore(depth_scene, capacity=max(opts.view_cache, window))
    with contextlib.ExitStack() as stack:
        sink = None if out_ply is None else stack.enter_context(PlyStream(out_ply))
        result = fuse_views(store, pairs, opts, progress=progress, desc=depth_scene.name, sink=sink)
    if len(result.cloud) == 0:
        raise DMVSNetError(f"{depth_scene.name}: fusion kept no point (confidence thresholds {opts.conf}, "
                           f"method {opts.method}); lower --conf or --min-views")
    logger.debug("%s: %d views read for %d reference views", depth_scene.name, store.loads,
                 len(result.views))
    logger.info("%s: %d points", depth_scene.name, len(result.cloud))
    return result


__all__ = ["FusionView", "ViewFusion", "FusionResult", "fuse_reference", "use_compiled", "fuse_views",
           "check_scene", "fuse_scene", "lift", "photo_mask", "source_ids", "largest_window"]
