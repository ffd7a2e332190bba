"""Settings of ``dmvsnet fuse``."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

from dmvsnet.data.tanks import tanks_scene
from dmvsnet.options import Options

METHODS = ("vanilla", "dynamic")
# FusionOptions.photos: the matching error the depth check allows, in depth-map pixels; measured with
# reconstruct's 1024x768 maps, where 1 px kept a fifth more of the pixels than 0.5 px at the same
# F-score (docs/photos.md), and 2 px no more than 1 px
PHOTO_DISPARITY_PX = 1.0
BACKENDS = ("auto", "torch", "compiled")
VIEW_CACHE = 24  # FusionOptions.view_cache: two windows of a reference and 10 sources, plus slack


@dataclass(frozen=True)
class FusionOptions(Options):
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
    view_cache: views ``fuse_scene`` keeps loaded (least recently used out first), the bound on its
    memory besides the output; raised to the largest window (a reference and its sources) where
    that is larger. The default holds a DTU or Tanks and Temples window (11 views) twice over, so
    the next reference view finds most of its sources loaded.
    """

    PREFIX = "fusion"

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
    view_cache: int = VIEW_CACHE

    def check(self) -> "FusionOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        self.require_one_of("method", METHODS)
        self.require_one_of("backend", BACKENDS)
        if len(self.conf) != 3:
            self.fail("conf takes three thresholds (stage 1, stage 2, final)")
        self.require_in_range("conf", 0, 1, values=self.conf, unit=" (confidence is a probability)")
        self.require_int("min_views", at_least=1, why=" (0 would switch the consistency check off)")
        self.require_positive("pix_thresh", "rel_depth_thresh", "dist_base", "rel_diff_base",
                              "max_rel_depth_thresh")
        if self.disparity_px is not None:
            if self.method != "vanilla":
                self.fail("disparity_px sets the vanilla check's depth tolerance; the dynamic check has "
                          "its own")
            if not (isinstance(self.disparity_px, (int, float)) and 0 < self.disparity_px < 100):
                self.fail(f"disparity_px must be a number of pixels in (0, 100), got {self.disparity_px!r}")
        if self.max_rel_depth_thresh < self.rel_depth_thresh:
            self.fail(f"max_rel_depth_thresh ({self.max_rel_depth_thresh}) must be at least rel_depth_thresh "
                      f"({self.rel_depth_thresh})")
        self.require_int("src_batch", at_least=1)
        self.require_int("max_src_views", at_least=1, optional=True)
        self.require_int("view_cache", at_least=2, why=" (a reference view and one source)")
        self.require_device()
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
        return self if scene is None else self.with_(conf=scene.conf)


FUSION_PRESETS = {"dtu": FusionOptions.dtu, "dtu-dynamic": FusionOptions.dtu_dynamic,
                  "tanks": FusionOptions.tanks, "photos": FusionOptions.photos}

__all__ = ["FusionOptions", "FUSION_PRESETS", "METHODS", "BACKENDS"]
