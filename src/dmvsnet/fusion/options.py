"""Settings of ``dmvsnet fuse``."""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Optional, Tuple

from dmvsnet.data.tanks import tanks_scene
from dmvsnet.errors import DMVSNetError

METHODS = ("vanilla", "dynamic")
PHOTO_DISPARITY_PX = 0.5  # FusionOptions.photos: the matching error the depth check allows, in pixels
BACKENDS = ("auto", "torch", "compiled")


@dataclass(frozen=True)
class FusionOptions:
    """method: 'vanilla' (MVSNet geometric check) or 'dynamic' (D2HC-RMVSNet's dynamic check).

    conf: confidence thresholds (stage 1, stage 2, final); a pixel needs confidence above each (the
    stage maps ``confidence/N_stage1.pfm``/``_stage2.pfm`` are used when present, else the final map).
    min_views: consistent source views a pixel needs (vanilla).
    pix_thresh / rel_depth_thresh: vanilla reprojection error (px) and relative depth difference.
    disparity_px: where set, the vanilla check's depth tolerance follows each pair's parallax: the
    depth error a matching error of this many depth-map pixels causes, between ``rel_depth_thresh`` and
    ``max_rel_depth_thresh`` (:func:`~dmvsnet.fusion.consistency.depth_tolerance`); None: the fixed
    ``rel_depth_thresh``, as MVSNet and the paper fuse.
    dist_base / rel_diff_base: dynamic thresholds per level i = 2..10 (i * base).
    src_batch: source views processed together by the torch backend (bounds memory).
    backend: 'auto' (the compiled loop on a CPU device, torch elsewhere), 'torch' or 'compiled' (CPU).
    """

    method: str = "vanilla"
    conf: Tuple[float, float, float] = (0.0, 0.0, 0.3)
    min_views: int = 5
    pix_thresh: float = 1.0
    rel_depth_thresh: float = 0.01
    disparity_px: Optional[float] = None
    max_rel_depth_thresh: float = 0.05
    dist_base: float = 1 / 4
    rel_diff_base: float = 1 / 1300
    max_src_views: Optional[int] = None
    src_batch: int = 2
    device: str = "cpu"
    backend: str = "auto"
    per_scene_conf: bool = False

    def __post_init__(self):
        self.check()

    def check(self) -> "FusionOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        def fail(message: str) -> None:
            raise DMVSNetError(f"fusion: {message}")

        if self.method not in METHODS:
            fail(f"unknown method {self.method!r}; choose from {', '.join(METHODS)}")
        if self.backend not in BACKENDS:
            fail(f"unknown backend {self.backend!r}; choose from {', '.join(BACKENDS)}")
        if len(self.conf) != 3:
            fail("conf takes three thresholds (stage 1, stage 2, final)")
        if not all(0.0 <= c <= 1.0 for c in self.conf):
            fail(f"confidence thresholds must be in [0, 1] (confidence is a probability), "
                 f"got {list(self.conf)}")
        if isinstance(self.min_views, bool) or not isinstance(self.min_views, int) or self.min_views < 1:
            fail(f"min_views must be an integer of at least 1 (0 would switch the consistency check off), "
                 f"got {self.min_views!r}")
        for name in ("pix_thresh", "rel_depth_thresh", "dist_base", "rel_diff_base", "max_rel_depth_thresh"):
            if not getattr(self, name) > 0:
                fail(f"{name} must be positive, got {getattr(self, name)}")
        if self.disparity_px is not None:
            if self.method != "vanilla":
                fail("disparity_px sets the vanilla check's depth tolerance; the dynamic check has its own")
            if not (isinstance(self.disparity_px, (int, float)) and 0 < self.disparity_px < 100):
                fail(f"disparity_px must be a number of pixels in (0, 100), got {self.disparity_px!r}")
        if self.max_rel_depth_thresh < self.rel_depth_thresh:
            fail(f"max_rel_depth_thresh ({self.max_rel_depth_thresh}) must be at least rel_depth_thresh "
                 f"({self.rel_depth_thresh})")
        if self.src_batch < 1 or (self.max_src_views is not None and self.max_src_views < 1):
            fail(f"src_batch and max_src_views must be at least 1, "
                 f"got {self.src_batch}, {self.max_src_views}")
        if not re.fullmatch(r"cpu|cuda(:\d+)?", str(self.device)):
            fail(f"device must be cpu, cuda or cuda:N, got {self.device!r}")
        return self

    @classmethod
    def dtu(cls, **kw) -> "FusionOptions":
        """The paper's DTU setting: vanilla check, confidence > 0.3, at least 5 consistent views."""
        return cls(**kw)

    @classmethod
    def dtu_dynamic(cls, **kw) -> "FusionOptions":
        """The paper's DTU result with the dynamic check (Table 2, DMVSNet*)."""
        return cls(method="dynamic", **kw)

    @classmethod
    def photos(cls, **kw) -> "FusionOptions":
        """A user's photos (``reconstruct``): 3 consistent views (photo sets are smaller than DTU's
        49 views), and a depth check that follows each pair's parallax, since photos taken a small
        step apart cannot meet a fixed 1 % (measured in benchmarks/photo_path.py)."""
        kw.setdefault("min_views", 3)
        kw.setdefault("disparity_px", PHOTO_DISPARITY_PX)
        return cls(**kw)

    @classmethod
    def tanks(cls, **kw) -> "FusionOptions":
        """The release's Tanks and Temples setting: dynamic check, per-scene confidence thresholds."""
        kw.setdefault("conf", (0.1, 0.15, 0.7))
        return cls(method="dynamic", per_scene_conf=True, **kw)

    def for_scene(self, name: str) -> "FusionOptions":
        scene = tanks_scene(name) if self.per_scene_conf else None
        return self if scene is None else replace(self, conf=scene.conf)

    def with_(self, **changes) -> "FusionOptions":
        return replace(self, **changes)


FUSION_PRESETS = {"dtu": FusionOptions.dtu, "dtu-dynamic": FusionOptions.dtu_dynamic,
                  "tanks": FusionOptions.tanks, "photos": FusionOptions.photos}

__all__ = ["FusionOptions", "FUSION_PRESETS", "METHODS", "BACKENDS"]
