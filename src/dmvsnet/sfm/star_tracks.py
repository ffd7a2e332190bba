"""How well a model's cameras explain dense multi-view tracks: a score that tells SfM models apart.

Photos a small step apart let COLMAP's incremental mapper settle, run to run, on models that fit their
own few hundred sparse points equally well and yet differ in every depth map: on a rendered sweep of 8
photos, 11 runs with different seeds gave 5 that placed 2 photos, 4 that placed all 8 with cameras
allowing 0.6-13 % of the first view's depth within 2 %, and 2 whose cameras, refined on dense
correspondences, allowed 91-92 % (docs/runs/photo-path-mapping.md). What tells them apart is a larger
sample of the images: corners of each photo tracked by optical flow into the photos it overlaps most
(:func:`star_tracks`), each track triangulated with the model's cameras and its reprojection errors
measured (:func:`observation_errors`). The tracks follow the images, not the model's geometry, so one
set scores every model of the same photos; the score is the robust mean :func:`tracks_cost`, in which
an observation the model cannot explain costs as much as an outlier. On that sweep the true cameras
cost 0.51, the two good models 0.55-0.56 (0.505 once refined on dense correspondences) and the others
2.5-3.5 (pixels squared, outliers beyond 2 px).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import List

import numpy as np
import pycolmap

from dmvsnet.sfm.flow_matches import (FlowSettings, best_partners, detect_corners, photos_for_flow,
                                      shared_observations, sparse_observations, track_into)

log = logging.getLogger(__name__)

# Corners per photo and partners per photo: some 4 x 6000 tracks a photo, about 2 s a photo at 1024 px
STAR_CORNERS = 6000
STAR_PARTNERS = 4
# A track further off than this (pixels, RMS over its views) counts as an outlier in the cost
OUTLIER_PX = 2.0


@dataclass(frozen=True)
class StarTracks:
    """Dense tracks, each a corner of one photo and where optical flow found it in other photos.

    Attributes:
        names: the photos, by name (a track's views index this list).
        track: ``(M,)`` the track of each observation.
        view: ``(M,)`` the photo of each observation.
        xy: ``(M, 2)`` the observation, COLMAP pixel coordinates at the photos' size.
    """

    names: List[str]
    track: np.ndarray
    view: np.ndarray
    xy: np.ndarray

    @property
    def count(self) -> int:
        return int(self.track.max()) + 1 if len(self.track) else 0


def star_tracks(rec: pycolmap.Reconstruction, photos_dir, corners: int = STAR_CORNERS,
                partners: int = STAR_PARTNERS, settings: FlowSettings = FlowSettings()) -> StarTracks:
    """Corners of each placed photo of ``rec`` tracked into the (up to ``partners``) photos it shares the
    most sparse points with (15 or more), the tracking started where those shared points say the photos
    move; tracks seen in 2 or more photos. ``rec``'s sparse points choose partners and start the
    tracking; its cameras play no part."""
    photos_dir = Path(photos_dir)
    image_ids = sorted(i for i, im in rec.images.items() if im.has_pose)
    observed = sparse_observations(rec, image_ids)
    point_ids = [set(o) for o in observed]
    settings = replace(settings, corners=corners)
    began = time.perf_counter()
    grays, factor = photos_for_flow([photos_dir / rec.images[i].name for i in image_ids], settings.max_size)
    tracks, views, points, next_track = [], [], [], 0
    for a in range(len(image_ids)):
        found = detect_corners(grays[a], settings)
        owner = np.full(len(found), -1)
        for b in best_partners(point_ids, a, partners):
            seen = shared_observations(observed, a, b)
            kept, there = track_into(grays, factor, a, b, found, seen, settings)
            new = kept[owner[kept] < 0]  # the corner's first partner opens its track
            owner[new] = next_track + np.arange(len(new))
            next_track += len(new)
            tracks += [owner[new], owner[kept]]
            views += [np.full(len(new), a), np.full(len(kept), b)]
            points += [(found[new].astype(np.float64) + 0.5) * factor, there]
    log.info("%d dense tracks in %d photos in %.1f s", next_track, len(image_ids),
             time.perf_counter() - began)
    if not tracks:
        return StarTracks([rec.images[i].name for i in image_ids], np.zeros(0, int), np.zeros(0, int),
                          np.zeros((0, 2)))
    return StarTracks([rec.images[i].name for i in image_ids], np.concatenate(tracks), np.concatenate(views),
                      np.concatenate(points))


def observation_errors(rec: pycolmap.Reconstruction, tracks: StarTracks) -> np.ndarray:
    """``(M,)`` each observation's reprojection error (pixels) under ``rec``'s cameras, its track
    triangulated linearly from the observations in the photos ``rec`` places (lens distortion taken
    out); inf in photos ``rec`` does not place, in tracks seen in fewer than 2 placed photos, and where
    the point falls behind the camera."""
    by_name = {im.name: im for im in rec.images.values() if im.has_pose}
    placed = np.array([n in by_name for n in tracks.names], bool)
    errors = np.full(len(tracks.track), np.inf)
    keep = np.flatnonzero(placed[tracks.view]) if len(tracks.view) else np.zeros(0, int)
    if not len(keep):
        return errors
    track, view, xy = tracks.track[keep], tracks.view[keep], tracks.xy[keep]
    cameras = [rec.cameras[by_name[n].camera_id] if p else None for n, p in zip(tracks.names, placed)]
    poses = np.stack([by_name[n].cam_from_world().matrix() if p else np.zeros((3, 4))
                      for n, p in zip(tracks.names, placed)])
    rays = np.empty_like(xy)
    for v in np.unique(view):
        rays[view == v] = cameras[v].cam_from_img(xy[view == v])
    # DLT: each observation adds two rows x * P3 - P1 and y * P3 - P2; the normal matrix A^T A of a track
    # is summed over its observations and its smallest eigenvector is the point
    p = poses[view]
    # (a distortion model can fail to take its distortion out far from the centre: no ray, no row)
    ray_ok = np.isfinite(rays).all(axis=1)
    rays[~ray_ok] = 0.0
    rows = np.stack([rays[:, :1] * p[:, 2] - p[:, 0], rays[:, 1:] * p[:, 2] - p[:, 1]], 1)
    rows[~ray_ok] = 0.0
    normal = np.zeros((tracks.count, 4, 4))
    np.add.at(normal, track, np.einsum("mri,mrj->mij", rows, rows))
    solvable = ((np.bincount(track[ray_ok], minlength=tracks.count) >= 2)
                & np.isfinite(normal).all(axis=(1, 2)))
    world = np.zeros((tracks.count, 3))
    vectors = np.linalg.eigh(normal[solvable])[1][:, :, 0]
    w = vectors[:, 3:]
    world[solvable] = vectors[:, :3] / np.where(np.abs(w) < 1e-12, 1e-12, w)
    in_camera = np.einsum("mij,mj->mi", p[:, :, :3], world[track]) + p[:, :, 3]
    seen = solvable[track] & ray_ok & (in_camera[:, 2] > 0)
    mine = np.full(len(track), np.inf)
    for v in np.unique(view[seen]):
        at = seen & (view == v)
        mine[at] = np.linalg.norm(cameras[v].img_from_cam(in_camera[at]) - xy[at], axis=1)
    errors[keep] = np.where(np.isnan(mine), np.inf, mine)
    return errors


def track_errors(rec: pycolmap.Reconstruction, tracks: StarTracks) -> np.ndarray:
    """``(T,)`` each track's RMS reprojection error (pixels) over its observations in the photos ``rec``
    places (:func:`observation_errors`); inf where fewer than 2 are placed or it falls behind a camera."""
    errors = observation_errors(rec, tracks)
    placed = {im.name for im in rec.images.values() if im.has_pose}
    counted = np.isin(tracks.view, [v for v, name in enumerate(tracks.names) if name in placed])
    track, mine = tracks.track[counted], errors[counted]
    finite = mine < 1e6  # (a point near infinity is no more explained than one behind)
    size = np.bincount(track, minlength=tracks.count)
    total = np.bincount(track, weights=np.where(finite, mine, 0.0) ** 2, minlength=tracks.count)
    broken = np.bincount(track, weights=~finite, minlength=tracks.count) > 0
    return np.where((size >= 2) & ~broken, np.sqrt(total / np.maximum(size, 1)), np.inf)


def tracks_cost(rec: pycolmap.Reconstruction, tracks: StarTracks, outlier_px: float = OUTLIER_PX) -> float:
    """The robust mean over the tracks' observations of their squared reprojection errors under ``rec``
    (each capped at ``outlier_px`` squared: the truncated quadratic of MSAC), pixels squared; lower
    explains more. An observation in a photo ``rec`` does not place costs the cap, so a model placing
    fewer photos is not the cheaper for it."""
    if not len(tracks.track):
        return float(outlier_px ** 2)
    return float(np.mean(np.minimum(observation_errors(rec, tracks), outlier_px) ** 2))


__all__ = ["StarTracks", "star_tracks", "observation_errors", "track_errors", "tracks_cost", "STAR_CORNERS",
           "STAR_PARTNERS", "OUTLIER_PX"]
