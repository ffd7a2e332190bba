"""Options of the photographic scene generator, with a check that names the first bad setting."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from dmvsnet.options import Options

CAMERA_LAYOUTS = ("orbit", "forward", "pair")


@dataclass(frozen=True)
class PhotoOptions(Options):
    """How photographic training scenes are built, rendered and degraded.

    Scenes are closed rooms (floor, walls, ceiling) holding ``num_objects`` objects, every surface
    textured with crops of real photographs, so every pixel sees a surface. ``views`` (min, max) per
    scene; ``layouts`` drawn with ``layout_weights``: ``orbit`` (views on an arc looking at the objects,
    like DTU), ``forward`` (a hand-held sweep looking ahead, like LLFF), ``pair`` (a rectified stereo
    pair: two views, same rotation and intrinsics). ``scale``: range of the scene's overall size (the
    depth unit is arbitrary). Photometry per view: ``exposure`` gain range, ``white_balance`` spread
    per channel, ``noise`` (read-noise sigma range), ``blur`` sigma range (pixels), ``vignetting``
    strength range, ``jpeg_quality`` range; per scene: a key light with cast shadows, ambient light and
    Blinn-Phong highlights of up to ``specular`` strength.
    """

    PREFIX = "photo scenes"

    height: int = 128
    width: int = 160
    views: Tuple[int, int] = (2, 7)
    layouts: Tuple[str, ...] = CAMERA_LAYOUTS
    layout_weights: Tuple[float, ...] = (0.4, 0.35, 0.25)
    num_objects: Tuple[int, int] = (6, 16)
    scale: Tuple[float, float] = (0.5, 50.0)
    focal: Tuple[float, float] = (0.8, 1.6)  # fx / width
    baseline: Tuple[float, float] = (0.02, 0.12)
    num_depth: int = 192
    depth_margin: float = 0.03
    exposure: Tuple[float, float] = (0.7, 1.3)
    white_balance: float = 0.08
    noise: Tuple[float, float] = (0.001, 0.01)
    blur: Tuple[float, float] = (0.0, 0.8)
    vignetting: Tuple[float, float] = (0.0, 0.35)
    specular: float = 0.5
    jpeg_quality: Tuple[int, int] = (70, 95)
    installed_photos: bool = True

    # ---- presets -------------------------------------------------------------------------------
    @classmethod
    def train(cls, **overrides) -> "PhotoOptions":
        """Training scenes at 128x160 (the CPU curriculum's first size)."""
        return cls(**overrides)

    @classmethod
    def train_large(cls, **overrides) -> "PhotoOptions":
        """Training scenes at 256x320 (the curriculum's second size)."""
        return cls(**{"height": 256, "width": 320, **overrides})

    @classmethod
    def tiny(cls, **overrides) -> "PhotoOptions":
        """For tests: 64x96 images, few objects."""
        return cls(**{"height": 64, "width": 96, "num_objects": (3, 5), **overrides})

    replace = Options.with_  # (the name callers of this struct have used)

    def check(self) -> "PhotoOptions":
        """Raise one :class:`DMVSNetError` naming the first impossible setting; return self."""
        for name, low in (("height", 32), ("width", 32), ("num_depth", 2)):
            self.require_int(name, at_least=low)
        if self.height % 32 or self.width % 32:
            self.fail(f"image size {self.height}x{self.width} is not a multiple of 32")
        lo, hi = self.views
        if not 2 <= lo <= hi <= 49:
            self.fail(f"views must be a range within 2..49, got {self.views}")
        if not self.layouts or any(k not in CAMERA_LAYOUTS for k in self.layouts):
            self.fail(f"layouts must be some of {', '.join(CAMERA_LAYOUTS)}, got {self.layouts}")
        if len(self.layout_weights) != len(self.layouts) or min(self.layout_weights) < 0 \
                or sum(self.layout_weights) <= 0:
            self.fail(f"layout_weights {self.layout_weights} must be one non-negative weight per layout")
        ranges = {"num_objects": (0, None), "scale": (1e-6, None), "focal": (0.1, 10.0),
                  "exposure": (0.05, 20.0), "noise": (0.0, 0.5), "blur": (0.0, 10.0),
                  "vignetting": (0.0, 1.0), "jpeg_quality": (1, 100), "baseline": (1e-4, 1.0)}
        for name, (low, high) in ranges.items():
            a, b = getattr(self, name)
            if not (a <= b and a >= low and (high is None or b <= high)):
                self.fail(f"{name} must be a range min <= max within "
                          f"[{low}, {high if high is not None else 'inf'}], got {(a, b)}")
        if not 0 <= self.depth_margin < 0.5:
            self.fail(f"depth_margin must be in [0, 0.5), got {self.depth_margin}")
        if not 0 <= self.white_balance < 0.5 or not 0 <= self.specular <= 1:
            self.fail(f"white_balance must be in [0, 0.5) and specular in [0, 1], got {self.white_balance}, "
                      f"{self.specular}")
        return self


PHOTO_PRESETS = {"photo": PhotoOptions.train, "photo-large": PhotoOptions.train_large,
                 "photo-tiny": PhotoOptions.tiny}

__all__ = ["PhotoOptions", "PHOTO_PRESETS", "CAMERA_LAYOUTS"]
