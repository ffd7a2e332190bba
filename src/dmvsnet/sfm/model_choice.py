"""Mapping the same photos more than once, and which model is kept.

COLMAP's incremental mapper grows its model from one initial pair, and photos a small step apart let
that start decide the model: runs of one 8-photo sweep placed 2 photos, or all 8 with cameras that bend
every depth map, or all 8 with cameras close to the truth (:mod:`dmvsnet.sfm.star_tracks`). So the
mapper runs again from other starts, each model is scored on the same dense tracks
(:func:`~dmvsnet.sfm.star_tracks.tracks_cost`), and the best scored model whose cameras a lens could
have (:func:`~dmvsnet.sfm.plausible.implausible`) is kept. The first run starts where COLMAP chooses;
the others from the pairs of :func:`initial_pairs` (on that sweep 6 of 13 pairs of near neighbours led
to good models, about 1 in 5 of COLMAP's own starts under other seeds did). Mapping stops early once
the best scored model has been found twice (two runs whose cameras explain the same observations
equally well, :data:`AGREE_SHARE`): another run is unlikely to find a better start.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional, Tuple

import numpy as np
import pycolmap

from dmvsnet.sfm.plausible import implausible
from dmvsnet.sfm.star_tracks import OUTLIER_PX, StarTracks, observation_errors, star_tracks

log = logging.getLogger(__name__)

# Two models agree (the same start, found twice) when under AGREE_SHARE of the tracks' observations
# differ by more than AGREE_PX in their reprojection errors. Runs of the rendered sweeps: models of one
# start differed at 0-0.4 % of the observations, those of different starts at 7-82 %, also where their
# costs were within 0.3 % of each other (two poor models).
AGREE_PX = 0.5
AGREE_SHARE = 0.02
# Above this cost (px^2) the kept model explains its tracks poorly: on the rendered sweeps good models
# cost 0.34-0.92 and poor ones 1.68-3.98 (docs/runs/photo-path-mapping.md)
POOR_COST = 1.5


@dataclass(frozen=True)
class MappingChoice:
    """What :func:`choose_model` did: ``costs`` of each run's model on the dense tracks in the order run
    (None: no model, or no tracks to score it on), ``kept`` the index of the model kept, ``tracks`` how
    many tracks scored them."""

    costs: List[Optional[float]]
    kept: int
    tracks: int

    @property
    def poor(self) -> bool:
        """Whether even the kept model explains the tracks poorly (:data:`POOR_COST`)."""
        kept = self.costs[self.kept]
        return kept is not None and kept > POOR_COST

    def describe(self) -> str:
        shown = ", ".join("not scored" if c is None else f"{c:.2f}" for c in self.costs)
        warning = (f"; no run explains the photos well (every cost over {POOR_COST:g}, where cameras that "
                   f"hold cost under 1): depth maps may bend, photos further apart or with EXIF help"
                   if self.poor else "")
        return (f"mapped {len(self.costs)} times, each model scored on {self.tracks} dense tracks (robust "
                f"mean squared reprojection error, px^2: {shown}); kept run {self.kept + 1}{warning}")


def initial_pairs(database: Path, min_inliers: int = 100) -> List[Tuple[int, int]]:
    """Image id pairs to start mapping from, in the order to try them: those with the most verified
    matches (at least ``min_inliers``) first, each next one preferring photos no earlier pair started
    from, so that successive runs start in different parts of the set."""
    db = pycolmap.Database.open(database)
    try:
        pair_ids, inliers = db.read_two_view_geometry_num_inliers()
    finally:
        db.close()
    ranked = [pycolmap.pair_id_to_image_pair(p) for c, p in sorted(zip(inliers, pair_ids), reverse=True)
              if c >= min_inliers]
    order: List[Tuple[int, int]] = []
    used: set = set()
    while ranked:
        fresh = [p for p in ranked if not used & set(p)]
        pick = fresh[0] if fresh else ranked[0]
        order.append(tuple(pick))
        ranked.remove(pick)
        used = set() if not fresh else used | set(pick)
    return order


def _placed(rec: Optional[pycolmap.Reconstruction]) -> int:
    return 0 if rec is None else sum(im.has_pose for im in rec.images.values())


Model = Optional[pycolmap.Reconstruction]


def choose_model(first: Model, map_again: Callable[[int], Model], photos_dir: Path, runs: int,
                 track_source: Optional[Callable[[pycolmap.Reconstruction], StarTracks]] = None
                 ) -> Tuple[Model, Optional[MappingChoice]]:
    """``(model, what was done)``: ``first`` and up to ``runs - 1`` more models from ``map_again(k)`` (k =
    1, 2, ...: another start), the best scored plausible one kept (module doc); ``(first, None)`` when
    ``runs`` is 1. The tracks come from the model placing the most photos (3 or more; taken again when a
    later one places more); ``track_source`` makes them (default :func:`star_tracks` of the photos)."""
    if runs <= 1:
        return first, None
    make = track_source or (lambda rec: star_tracks(rec, photos_dir))
    models = [first]
    tracks: Optional[StarTracks] = None
    source = 2  # photos placed by the model the tracks came from
    errors: List[Optional[np.ndarray]] = [None]  # each model's observation errors, capped

    def scored(model: Model) -> Optional[np.ndarray]:
        if model is None or tracks is None:
            return None
        return np.minimum(observation_errors(model, tracks), OUTLIER_PX)

    def cost(k: int) -> float:
        return float("inf") if errors[k] is None else float(np.mean(errors[k] ** 2))

    def order(k: int) -> Tuple[bool, float, int]:  # plausible first, then lower cost, then photos placed
        return models[k] is not None and implausible(models[k]) is None, -cost(k), _placed(models[k])

    def agree(a: int, b: int) -> bool:
        return (errors[a] is not None and errors[b] is not None
                and np.mean(np.abs(errors[a] - errors[b]) > AGREE_PX) < AGREE_SHARE)

    while True:
        fresh = make(models[-1]) if _placed(models[-1]) > source else None
        if fresh is not None and len(fresh.track):  # (photos sharing too few points give no tracks)
            source, tracks = _placed(models[-1]), fresh
            errors[:] = [scored(m) for m in models]
        else:
            errors[-1] = scored(models[-1])
        best = max(range(len(models)), key=order)
        settled = order(best)[0] and any(agree(best, k) for k in range(len(models)) if k != best)
        if len(models) >= runs or settled:
            break
        log.info("mapping again from another start (%d of at most %d runs)", len(models) + 1, runs)
        models.append(map_again(len(models)))
        errors.append(None)
    choice = MappingChoice([None if e is None else cost(k) for k, e in enumerate(errors)], best,
                           tracks.count if tracks is not None else 0)
    (log.warning if choice.poor else log.info)("%s", choice.describe())
    return models[best], choice


__all__ = ["MappingChoice", "choose_model", "initial_pairs", "AGREE_PX", "AGREE_SHARE", "POOR_COST"]
