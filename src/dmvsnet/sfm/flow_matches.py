"""Dense correspondences between overlapping photos: corners tracked by optical flow.

SIFT finds a few thousand features per photo and, on repeated or low-contrast texture, matches only a
few hundred of them per pair. Photos a small step apart move little from one to the next, which is
what pyramidal Lucas-Kanade tracking handles best: Shi-Tomasi corners of one photo, tracked into the
other (started where the pair's shared sparse points say they move), kept where tracking back lands
where they started. Tens of thousands of such correspondences per scene constrain the cameras far
more than the sparse model's tracks (:mod:`dmvsnet.sfm.flow_refinement`).

Coordinates are COLMAP's (the centre of the top-left pixel at (0.5, 0.5)), at the photos' size.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

_LK_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.01)


@dataclass(frozen=True)
class FlowSettings:
    """corners: Shi-Tomasi corners per photo (at most); quality: the weakest corner's score as a share of
    the photo's strongest; min_distance: pixels between corners (at the flow's size); window:
    Lucas-Kanade window (pixels); levels: pyramid levels; max_fb: largest distance (pixels at the
    flow's size) between a corner and where tracking it there and back lands; max_size: photos are
    tracked at most this long side (coordinates scaled back)."""

    corners: int = 20000
    # Weak corners pass the there-and-back check yet land a pixel or more off, pulled towards where they
    # started (the pair's affine motion): on a rendered pair, tracked from the true positions, corners of
    # 0.001 of the strongest score landed a median 1.16 px off, those of 0.05 0.27 px. What the fitted
    # cameras allowed on 6 rendered sweeps rose from 0.744 to 0.879 (docs/photos.md, the 3 held out while
    # choosing 0.05: 0.749 to 0.856).
    quality: float = 0.05
    min_distance: int = 3
    window: int = 21
    levels: int = 5
    max_fb: float = 0.5
    max_size: int = 1280


def shrink_for_flow(gray: np.ndarray, max_size: int) -> Tuple[np.ndarray, float]:
    """``(image, factor)``: ``gray`` shrunk so its long side is at most ``max_size`` (area averaging),
    and the factor from the shrunk image's coordinates to the photo's."""
    h, w = gray.shape
    scale = max(h, w) / max_size
    if scale <= 1:
        return gray, 1.0
    size = (max(1, round(w / scale)), max(1, round(h / scale)))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA), w / size[0]


def detect_corners(gray: np.ndarray, settings: FlowSettings) -> np.ndarray:
    """``(N, 2)`` float32 OpenCV pixel coordinates of up to ``settings.corners`` corners, refined to
    sub-pixel positions."""
    found = cv2.goodFeaturesToTrack(gray, settings.corners, settings.quality, settings.min_distance,
                                    blockSize=5)
    if found is None:
        return np.zeros((0, 2), np.float32)
    found = cv2.cornerSubPix(gray, found, (4, 4), (-1, -1), _LK_CRITERIA)
    return found.reshape(-1, 2)


def track(gray_a: np.ndarray, gray_b: np.ndarray, corners: np.ndarray, settings: FlowSettings,
          guess: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Track ``corners`` ``(N, 2)`` of ``gray_a`` into ``gray_b``, starting at ``guess`` ``(N, 2)`` (None:
    where they are), and back.

    Returns:
        ``(kept (M,) indices into corners, positions in gray_b (M, 2))``, OpenCV pixel coordinates.
    """
    if len(corners) == 0:
        return np.zeros(0, int), np.zeros((0, 2), np.float32)
    lk = dict(winSize=(settings.window, settings.window), maxLevel=settings.levels, criteria=_LK_CRITERIA)
    start = corners.reshape(-1, 1, 2).astype(np.float32)
    if guess is None:
        there, ok, _ = cv2.calcOpticalFlowPyrLK(gray_a, gray_b, start, None, **lk)
    else:
        first = guess.reshape(-1, 1, 2).astype(np.float32)
        there, ok, _ = cv2.calcOpticalFlowPyrLK(gray_a, gray_b, start, first,
                                                flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
    back, ok_back, _ = cv2.calcOpticalFlowPyrLK(gray_b, gray_a, there, start.copy(),
                                                flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
    there, back = there.reshape(-1, 2), back.reshape(-1, 2)
    h, w = gray_b.shape
    inside = (there[:, 0] >= 0) & (there[:, 1] >= 0) & (there[:, 0] <= w - 1) & (there[:, 1] <= h - 1)
    good = ((ok.ravel() == 1) & (ok_back.ravel() == 1) & inside
            & (np.linalg.norm(back - corners, axis=1) < settings.max_fb))
    kept = np.flatnonzero(good)
    return kept, there[kept]


def affine_guess(points_a: np.ndarray, points_b: np.ndarray) -> Optional[np.ndarray]:
    """The ``(2, 3)`` affine map taking ``points_a`` ``(K, 2)`` onto ``points_b`` (robust fit), or None
    with fewer than 6 points or no fit."""
    if len(points_a) < 6:
        return None
    matrix, _ = cv2.estimateAffine2D(points_a.astype(np.float32), points_b.astype(np.float32),
                                     ransacReprojThreshold=8.0)
    return matrix


def track_into(grays: Sequence[np.ndarray], factor: float, a: int, b: int, corners: np.ndarray,
               shared: Optional[Tuple[np.ndarray, np.ndarray]], settings: FlowSettings
               ) -> Tuple[np.ndarray, np.ndarray]:
    """``corners`` ``(N, 2)`` of ``grays[a]`` (OpenCV coordinates at the flow's size) tracked into
    ``grays[b]``, started by the affine motion of ``shared`` (the pair's shared sparse observations,
    COLMAP coordinates at the photos' size; None: where they are). Returns ``(kept (M,) indices into
    corners, their positions in b (M, 2))``, COLMAP coordinates at the photos' size (``factor`` scales
    the flow's to the photos')."""
    guess = None
    if shared is not None:
        matrix = affine_guess(shared[0] / factor - 0.5, shared[1] / factor - 0.5)
        if matrix is not None:
            guess = corners @ matrix[:, :2].T + matrix[:, 2]
    kept, there = track(grays[a], grays[b], corners, settings, guess)
    return kept, (there.astype(np.float64) + 0.5) * factor


def pair_correspondences(grays: Sequence[np.ndarray], factor: float, pairs: Sequence[Tuple[int, int]],
                         shared: Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]],
                         settings: FlowSettings) -> Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]]:
    """Correspondences of each pair ``(a, b)`` of ``grays`` (the photos at the flow's size; ``factor``
    scales their coordinates to the photos'): ``(points in a (M, 2), points in b (M, 2))`` float64,
    COLMAP coordinates at the photos' size. ``shared[(a, b)]``: the pair's shared sparse observations
    (COLMAP coordinates at the photos' size), which start the tracking."""
    corners: Dict[int, np.ndarray] = {}
    out: Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]] = {}
    for a, b in pairs:
        if a not in corners:
            corners[a] = detect_corners(grays[a], settings)
        c = corners[a]
        kept, there = track_into(grays, factor, a, b, c, shared.get((a, b)), settings)
        out[(a, b)] = ((c[kept].astype(np.float64) + 0.5) * factor, there)
    return out


def sparse_observations(rec, image_ids: Sequence[int]) -> List[Dict[int, np.ndarray]]:
    """Per image of the model ``rec`` (a pycolmap Reconstruction), in ``image_ids``' order: its sparse
    observations, point id -> ``(2,)`` COLMAP pixel coordinates."""
    return [{p.point3D_id: p.xy for p in rec.images[i].points2D if p.has_point3D()} for i in image_ids]


def shared_observations(observed: Sequence[Dict[int, np.ndarray]], a: int, b: int
                        ) -> Tuple[np.ndarray, np.ndarray]:
    """``(in a (K, 2), in b (K, 2))``: the sparse points photos a and b both see
    (:func:`sparse_observations`), which start the tracking between them."""
    common = sorted(observed[a].keys() & observed[b].keys())
    return (np.array([observed[a][p] for p in common]).reshape(-1, 2),
            np.array([observed[b][p] for p in common]).reshape(-1, 2))


def best_partners(observed: Sequence[set], a: int, count: int, min_shared: int = 15) -> List[int]:
    """The (up to ``count``) photos photo ``a`` shares the most sparse points with (at least
    ``min_shared``), most first. ``observed[i]``: the sparse point ids photo i sees."""
    shared = sorted(((len(observed[a] & other), b) for b, other in enumerate(observed) if b != a),
                    reverse=True)
    return [b for n, b in shared[:count] if n >= min_shared]


def covisible_pairs(observed: Sequence[set], per_photo: int, min_shared: int = 15) -> List[Tuple[int, int]]:
    """Each photo with its :func:`best_partners`, as unordered pairs ``(a, b)``, a < b, each once."""
    return sorted({(min(a, b), max(a, b)) for a in range(len(observed))
                   for b in best_partners(observed, a, per_photo, min_shared)})


def photos_for_flow(paths: Sequence, max_size: int) -> Tuple[List[np.ndarray], float]:
    """``(grey images, factor)``: the photos at ``paths`` read in grey and shrunk by
    :func:`shrink_for_flow` (one size: the factor of the last)."""
    grays, factor = [], 1.0
    for path in paths:
        small, factor = shrink_for_flow(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE), max_size)
        grays.append(small)
    return grays, factor


__all__ = ["FlowSettings", "shrink_for_flow", "detect_corners", "track", "affine_guess",
           "track_into", "pair_correspondences", "sparse_observations", "shared_observations",
           "best_partners", "covisible_pairs", "photos_for_flow"]
