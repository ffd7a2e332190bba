"""Settings of ``dmvsnet fuse``."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Tuple

from dmvsnet.data.tanks import tanks_scene

METHODS = ("vanilla", "dynamic")
BACKENDS = ("auto", "torch", "compiled")


@dataclass(frozen=True)
class FusionOptions:
    """method: 'vanilla' (MVSNet geometric check) or 'dynamic' (D2HC-RMVSNet's dynamic check).

    conf: confidence thresholds (stage 1, stage 2, final); a pixel needs confidence above each (the
    stage maps ``confidence/N_stage1.pfm``/``_stage2.pfm`` are used when present, else the final map).
    min_views: consistent source views a pixel needs (vanilla).
    pix_thresh / rel_depth_thresh: vanilla reprojection error (px) and relative depth difference.
    dist_base / rel_diff_base: dynamic thresholds per level i = 2..10 (i * base).
    src_batch: source views processed together by the torch backend (bounds memory).
    backend: 'auto' (the compiled loop on a CPU device, torch elsewhere), 'torch' or 'compiled' (CPU).
    """

    method: str = "vanilla"
    conf: Tuple[float, float, float] = (0.0, 0.0, 0.3)
    min_views: int = 5
    pix_thresh: float = 1.0
    rel_depth_thresh: float = 0.01
    dist_base: float = 1 / 4
    rel_diff_base: float = 1 / 1300
    max_src_views: Optional[int] = None
    src_batch: int = 2
    device: str = "cpu"
    backend: str = "auto"
    per_scene_conf: bool = False

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown fusion method {self.method!r}; choose from {METHODS}")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown fusion backend {self.backend!r}; choose from {BACKENDS}")
        if len(self.conf) != 3:
            raise ValueError("conf takes three thresholds (stage 1, stage 2, final)")

    @classmethod
    def dtu(cls, **kw) -> "FusionOptions":
        """The paper's DTU setting: vanilla check, confidence > 0.3, at least 5 consistent views."""
        return cls(**kw)

    @classmethod
    def dtu_dynamic(cls, **kw) -> "FusionOptions":
        """The paper's DTU result with the dynamic check (Table 2, DMVSNet*)."""
        return cls(method="dynamic", **kw)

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
                  "tanks": FusionOptions.tanks}

__all__ = ["FusionOptions", "FUSION_PRESETS", "METHODS", "BACKENDS"]
