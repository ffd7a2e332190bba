"""Options of the synthetic scene generator, with presets for the layouts it imitates.

Units are millimetres throughout (DTU's scale), so DTU depth ranges and evaluation thresholds apply.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

from dmvsnet.errors import DMVSNetError
from dmvsnet.options import Options

LAYOUTS = ("dtu-train", "dtu-test", "blendedmvs")
RIGS = ("cap", "ring", "dome")
# Image sides must stay addressable by the per-pixel arrays we keep (a 49-view 8k x 8k float scene would
# need tens of gigabytes); larger requests are refused up front.
MAX_SIDE = 8192
# dtu-train image names carry the 1-based view number in three digits (rect_001 ... rect_999).
MAX_DTU_TRAIN_VIEWS = 999


@dataclass(frozen=True)
class SynthOptions(Options):
    """How scenes are built, rendered and written.

    Camera rig: ``rig`` is ``"cap"`` (DTU: views on a spherical cap in serpentine rows, looking at the
    objects), ``"ring"`` (Tanks and Temples: one walk-around ring) or ``"dome"`` (BlendedMVS: rows all
    around the scene). ``focal_scale`` is fx / width; DTU's 1446 px for 640 px images gives a 25 degree
    horizontal field of view. ``elevation`` spans the rows (degrees above the ground), ``azimuth_span``
    the cap's width (degrees; ring and dome go all around).

    Depth ranges: each view's cam file covers the visible depths widened by ``depth_margin`` of the
    range on each side, sampled by ``num_depth`` planes (interval = range / (num_depth - 1)).

    Evaluation assets (DTU layouts): STL samples every ``stl_spacing`` mm, an observability mask of
    ``obs_res`` mm voxels over the object box grown by ``bb_margin`` mm, a voxel counting as observed up to
    ``obs_margin`` mm behind the visible surface, and a ground plane lifted by ``plane_offset`` mm so the
    ground itself is below it.
    """

    PREFIX = "synth"

    height: int = 512
    width: int = 640
    num_views: int = 49
    num_lights: int = 7
    test_light: int = 3
    rig: str = "cap"
    focal_scale: float = 1446.0 / 640.0
    principal_offset: Tuple[float, float] = (0.018, 0.019)
    distance: float = 600.0
    elevation: Tuple[float, float] = (15.0, 55.0)
    azimuth_span: float = 100.0
    rig_jitter: float = 1.0
    num_objects: Tuple[int, int] = (5, 8)
    object_size: Tuple[float, float] = (40.0, 100.0)
    placement_radius: float = 85.0
    ground_size: float = 520.0
    meshes: Tuple[str, ...] = ()
    sphere_subdivisions: int = 4
    num_depth: int = 192
    depth_margin: float = 0.02
    num_src: int = 10
    view_points: int = 20000
    eval_assets: bool = True
    stl_spacing: float = 0.2
    obs_res: float = 2.0
    obs_margin: float = 10.0
    bb_margin: float = 20.0
    plane_offset: float = 0.5
    jpeg_quality: int = 95

    # ---- presets -------------------------------------------------------------------------------
    @classmethod
    def dtu(cls, **overrides) -> "SynthOptions":
        """DTU: 49 views on a spherical cap, 512x640 images, 7 light conditions, 192 depth planes."""
        return cls(**overrides)

    @classmethod
    def tanks(cls, **overrides) -> "SynthOptions":
        """Tanks and Temples: a walk-around ring of wide-angle views (544x960)."""
        base = dict(height=544, width=960, num_views=36, rig="ring", focal_scale=0.62,
                    principal_offset=(0.0, 0.0), distance=300.0, elevation=(12.0, 24.0), ground_size=900.0,
                    num_lights=1, test_light=0)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def blendedmvs(cls, **overrides) -> "SynthOptions":
        """BlendedMVS (low-res set): 576x768 images on a dome around the scene, 128 depth planes."""
        base = dict(height=576, width=768, num_views=40, rig="dome", focal_scale=1.05,
                    principal_offset=(0.0, 0.0), distance=430.0, elevation=(20.0, 60.0), ground_size=700.0,
                    num_lights=1, test_light=0, num_depth=128, eval_assets=False)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def tiny(cls, **overrides) -> "SynthOptions":
        """For tests: 8 views at 128x160, few objects, coarse evaluation assets; renders in about a second."""
        base = dict(height=128, width=160, num_views=8, num_objects=(3, 4), sphere_subdivisions=3,
                    view_points=3000, stl_spacing=1.0, obs_res=4.0, elevation=(25.0, 50.0), azimuth_span=70.0)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def preset(cls, name: str, **overrides) -> "SynthOptions":
        if name not in SYNTH_PRESETS:
            raise DMVSNetError(f"unknown synth preset {name!r}; choose one of {', '.join(SYNTH_PRESETS)}")
        return getattr(cls, name)(**overrides)

    replace = Options.with_  # (the name callers of this struct have used)

    # ---- validation ----------------------------------------------------------------------------
    @property
    def render_test_light(self) -> int:
        """The light condition used where a layout has one image per view (dtu-test, blendedmvs)."""
        return min(self.test_light, self.num_lights - 1)

    def check(self, layout: Optional[str] = None) -> "SynthOptions":
        """Raise one :class:`DMVSNetError` naming the first impossible setting; return self. At
        construction every rule but the layout's; when scenes are made, with ``layout`` (one of
        :data:`LAYOUTS`), also what that layout allows."""
        if layout is not None and layout not in LAYOUTS:
            self.fail(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
        for name in ("height", "width", "num_views", "num_lights", "num_depth", "num_src", "view_points"):
            self.require_int(name)
        if self.height <= 0 or self.width <= 0:
            self.fail(f"image size must be positive, got {self.height}x{self.width}")
        if self.height % 32 or self.width % 32:
            self.fail(f"image size {self.height}x{self.width} is not a multiple of 32 (the cascade network "
                      f"and the reference loaders need height and width divisible by 32)")
        if max(self.height, self.width) > MAX_SIDE:
            self.fail(f"image size {self.height}x{self.width} exceeds the {MAX_SIDE} pixel limit per side")
        if self.num_views < 2:
            self.fail(f"need at least 2 views for multi-view stereo, got {self.num_views}")
        if layout == "dtu-train" and self.num_views > MAX_DTU_TRAIN_VIEWS:
            self.fail(f"the dtu-train layout numbers views with three digits "
                      f"(at most {MAX_DTU_TRAIN_VIEWS}), got {self.num_views}")
        if self.num_lights < 1:
            self.fail(f"need at least 1 light condition, got {self.num_lights}")
        if not 0 <= self.test_light:
            self.fail(f"test_light must not be negative, got {self.test_light}")
        if self.rig not in RIGS:
            self.fail(f"unknown camera rig {self.rig!r}; choose one of {', '.join(RIGS)}")
        if self.num_depth < 2:
            self.fail(f"num_depth must be at least 2, got {self.num_depth}")
        lo, hi = self.num_objects
        if not (0 <= lo <= hi) or (hi == 0 and not self.meshes):
            self.fail(f"num_objects must be a range 0 <= min <= max with at least one object, "
                      f"got {self.num_objects}")
        if not (0 < self.object_size[0] <= self.object_size[1]):
            self.fail(f"object_size must be a positive range, got {self.object_size}")
        self.require_positive("focal_scale", "distance", "ground_size", "stl_spacing", "obs_res",
                              "placement_radius")
        if self.stl_spacing < 0.05:
            self.fail(f"stl_spacing {self.stl_spacing} mm is too fine (at least 0.05 mm; DTU uses 0.2)")
        if self.distance <= self.object_size[1]:
            self.fail(f"cameras at {self.distance} mm would sit inside objects of up to "
                      f"{self.object_size[1]} mm")
        if not (0 <= self.elevation[0] <= self.elevation[1] < 90):
            self.fail(f"elevation must be a range within [0, 90) degrees, got {self.elevation}")
        if not 0 <= self.depth_margin < 0.5:
            self.fail(f"depth_margin must be in [0, 0.5), got {self.depth_margin}")
        if not 1 <= self.jpeg_quality <= 100:
            self.fail(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        return self


# Object-scene presets (classmethods of SynthOptions), for the CLI's --preset choices.
SYNTH_PRESETS = ("dtu", "tanks", "blendedmvs", "tiny")

__all__ = ["SynthOptions", "SYNTH_PRESETS", "LAYOUTS", "RIGS", "MAX_SIDE", "MAX_DTU_TRAIN_VIEWS"]
