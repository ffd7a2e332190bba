"""Settings of ``dmvsnet predict``."""
from __future__ import annotations

from dataclasses import dataclass, field

from dmvsnet.adaptation.options import AdaptOptions
from dmvsnet.data.tanks import tanks_scene
from dmvsnet.inference.precision import check_precision
from dmvsnet.model.options import ModelOptions
from dmvsnet.options import Options


PHOTO_SIZE = (768, 1024)  # (h, w): the largest depth maps ``reconstruct`` predicts by default


@dataclass(frozen=True)
class PredictOptions(Options):
    """num_views: reference + sources per prediction; max_h/max_w: the image is shrunk to fit, then
    floored to multiples of 32; fast: exact-math inference optimisations (BN folding, oneDNN-friendly
    layouts); precision: ``fp32`` (default, exact) or an opt-in reduced precision, NOT exact
    (:mod:`dmvsnet.inference.precision`: bf16 on CPUs with AMX, bf16/fp16 autocast on CUDA).

    size_from_weights: where the weights declare the largest size they are meant to predict at
    (``inference_size`` in the file: networks trained on small images lose accuracy on much larger
    ones), max_h/max_w shrink to it when the model is built; off when the user sets a size, and in the
    photo preset, whose size was measured on photos with the shipped weights.

    adapt: self-supervised fine-tuning of a copy of the network on each scene's own views before it is
    predicted (:mod:`dmvsnet.adaptation`; off by default).

    either_orientation: max_h x max_w bounds images of its own orientation and max_w x max_h the others
    (the photo preset: a portrait photo gets as many pixels as a landscape one)."""

    PREFIX = "predict"

    model: ModelOptions = field(default_factory=ModelOptions.dtu)
    num_views: int = 5
    max_h: int = 864
    max_w: int = 1152
    device: str = "cpu"
    fast: bool = True
    precision: str = "fp32"
    overwrite: bool = False
    per_scene_size: bool = False  # look scene names up in the Tanks and Temples table
    size_from_weights: bool = True
    adapt: AdaptOptions = field(default_factory=AdaptOptions.off)
    either_orientation: bool = False
    weights: str = ""  # SHA-256 of the weights used (set by build_model; recorded with the outputs)

    @classmethod
    def dtu(cls, **kw) -> "PredictOptions":
        """The release's DTU test settings: 5 views at 864x1152, 48/32/8 hypotheses, inverse depth."""
        return cls(**kw)

    @classmethod
    def tanks(cls, **kw) -> "PredictOptions":
        """The release's Tanks and Temples settings: 11 views, 64/32/8 hypotheses with ratios 3/2/1,
        per-scene maximum size."""
        kw.setdefault("model", ModelOptions.tanks())
        kw.setdefault("num_views", 11)
        kw.setdefault("max_h", 1080)
        kw.setdefault("max_w", 2048)
        return cls(per_scene_size=True, **kw)

    @classmethod
    def photos(cls, **kw) -> "PredictOptions":
        """A user's photos (``reconstruct``): 5 views, the network adapted to the photos first
        (:meth:`AdaptOptions.photos`), depth maps of up to 1024x768 (:data:`PHOTO_SIZE`), four times
        the pixels of the weights' declared 256x320: with the cameras SfM finds they measured more
        accurate and made a denser, more complete cloud (benchmarks/photo_path.py, docs/photos.md),
        at about 1.6 times the time. Portrait photos get up to 768x1024 (``either_orientation``); smaller
        photos are predicted at their own size."""
        kw.setdefault("adapt", AdaptOptions.photos())
        kw.setdefault("size_from_weights", False)
        kw.setdefault("either_orientation", True)  # (phones take portrait photos as often as landscape)
        kw.setdefault("max_h", PHOTO_SIZE[0])
        kw.setdefault("max_w", PHOTO_SIZE[1])
        return cls(**kw)

    @classmethod
    def synthetic(cls, **kw) -> "PredictOptions":
        kw.setdefault("model", ModelOptions.synthetic())
        return cls(**kw)

    def for_scene(self, name: str) -> "PredictOptions":
        """These options with the scene's own maximum size where the preset has one."""
        scene = tanks_scene(name) if self.per_scene_size else None
        if scene is None:
            return self
        return self.with_(max_h=scene.max_h, max_w=scene.max_w)

    def check(self) -> "PredictOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        for name, low in (("num_views", 2), ("max_h", 32), ("max_w", 32)):
            self.require_int(name, at_least=low)
        self.require_device()
        check_precision(self.precision, self.device, self.fast)
        self.require_type("model", ModelOptions)
        self.require_type("adapt", AdaptOptions)  # (each checked itself when it was made)
        return self


# How predictions run: the torch network, or ONNX Runtime on a file of `dmvsnet export-onnx`.
PREDICT_BACKENDS = ("torch", "onnxruntime")

PREDICT_PRESETS = {"dtu": PredictOptions.dtu, "tanks": PredictOptions.tanks,
                   "synthetic": PredictOptions.synthetic, "photos": PredictOptions.photos}

__all__ = ["PREDICT_BACKENDS", "PredictOptions", "PREDICT_PRESETS"]
