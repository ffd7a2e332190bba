"""Every options struct is frozen and checks itself at construction: a bad value raises one DMVSNetError
that names the setting (COLMAP's Check()), and a copy made with with_() is checked again.

The structs are found by walking the package, so a new one is held to this without being listed."""
import dataclasses
import importlib
import pkgutil

import pytest

import dmvsnet
from dmvsnet.adaptation.options import AdaptOptions
from dmvsnet.errors import DMVSNetError
from dmvsnet.evaluation.depth_eval import DepthEvalOptions
from dmvsnet.evaluation.dtu import DTUEvalOptions
from dmvsnet.evaluation.tanks import TanksOptions
from dmvsnet.experiments.depth_geometry import DepthGeometryOptions
from dmvsnet.fusion import FusionOptions
from dmvsnet.inference import PredictOptions
from dmvsnet.model.options import ModelOptions
from dmvsnet.options import Options
from dmvsnet.pipeline.demo import DemoOptions
from dmvsnet.pipeline.reconstruct import ReconstructOptions
from dmvsnet.report.live_viewer import ViewOptions
from dmvsnet.sfm.colmap_import import ImportOptions
from dmvsnet.sfm.mapping import SfmOptions
from dmvsnet.synthetic.options import SynthOptions
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.training.config import TrainConfig

# Fields without a default, per struct (a new struct with one fails below until it is named here).
REQUIRED = {"TanksOptions": {"tau": 0.01}}


def _option_structs():
    found = {}
    for module in pkgutil.walk_packages(dmvsnet.__path__, "dmvsnet."):
        if module.name.endswith("__main__"):  # (running it is the command line)
            continue
        for name, value in vars(importlib.import_module(module.name)).items():
            ours = isinstance(value, type) and value.__module__ == module.name and value is not Options
            # a struct derived from the base under any name, and one named like a struct that is not
            named = dataclasses.is_dataclass(value) and name.endswith(("Options", "Config"))
            if ours and (named or issubclass(value, Options)):
                found[name] = value
    return [found[name] for name in sorted(found)]


STRUCTS = _option_structs()


def _default(cls):
    return cls(**REQUIRED.get(cls.__name__, {}))


def test_the_walk_finds_the_structs():
    names = {cls.__name__ for cls in STRUCTS}
    assert {"PredictOptions", "FusionOptions", "SynthOptions", "PhotoOptions", "AdaptOptions", "TrainConfig",
            "DepthEvalOptions", "DTUEvalOptions", "ImportOptions", "SfmOptions",
            "ReconstructOptions"} <= names
    assert len(names) >= 16


@pytest.mark.parametrize("cls", STRUCTS, ids=lambda c: c.__name__)
def test_frozen_and_derived_from_options(cls):
    assert cls.__dataclass_params__.frozen
    assert issubclass(cls, Options), f"{cls.__name__} must derive from dmvsnet.options.Options"
    assert "__post_init__" not in vars(cls), "Options.__post_init__ runs check(); do not replace it"
    default = _default(cls)
    field = dataclasses.fields(cls)[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(default, field.name, None)


@pytest.mark.parametrize("cls", STRUCTS, ids=lambda c: c.__name__)
def test_check_runs_at_construction(cls, monkeypatch):
    class Checked(Exception):
        pass

    def check(self, *args, **kwargs):
        raise Checked

    assert "check" in vars(cls), f"{cls.__name__} has no check() of its own"
    monkeypatch.setattr(cls, "check", check)
    with pytest.raises(Checked):
        _default(cls)


# (struct, a bad value, the setting its message names, a good value of the same setting)
CASES = [
    (ImportOptions, {"jpeg_quality": 0}, "jpeg_quality", {"jpeg_quality": 1}),
    (ImportOptions, {"max_size": 8}, "max_size", {"max_size": 32}),
    (SfmOptions, {"init_min_tri_angle": 0}, "init_min_tri_angle", {"init_min_tri_angle": 2.0}),
    (SfmOptions, {"num_threads": 0}, "num_threads", {"num_threads": 1}),
    (DemoOptions, {"height": 100}, "demo: height", {"height": 96}),
    (DemoOptions, {"device": "tpu"}, "demo: device must be cpu, cuda or cuda:N", {"device": "cuda:1"}),
    (DepthGeometryOptions, {"saddle_phase": 0}, "depth-geometry: saddle_phase", {"saddle_phase": 1}),
    (ReconstructOptions, {"fusion": "dtu"}, "reconstruct: fusion", {"fusion": FusionOptions.dtu()}),
    (ViewOptions, {"port": -1}, "port", {"port": 0}),
    (TanksOptions, {"tau": -1}, "evaluate tanks: tau", {"tau": 1}),
    (ModelOptions, {"ndepths": (48, 32, 7)}, "model: .*ndepths", {"ndepths": (48, 32, 8)}),
    (TrainConfig, {"lr": 0}, "lr", {"lr": 1e-4}),
    (TrainConfig, {"interval_target": "halfway"}, "interval_target", {"interval_target": "detached"}),
    (TrainConfig, {"device": "gpu"}, "device must be cpu, cuda or cuda:N", {"device": "cuda:0"}),
    # the six that used to be checked only where they were used
    (SynthOptions, {"jpeg_quality": 101}, "synth: jpeg_quality", {"jpeg_quality": 100}),
    (PhotoOptions, {"views": (1, 4)}, "photo scenes: views", {"views": (2, 4)}),
    (PredictOptions, {"max_h": 16}, "predict: max_h", {"max_h": 32}),
    (PredictOptions, {"device": "cuda:x"}, "predict: device must be cpu, cuda or cuda:N",
     {"device": "cuda:3"}),
    (DepthEvalOptions, {"min_confidence": 2.0}, "evaluate depth: min_confidence", {"min_confidence": 1.0}),
    (DTUEvalOptions, {"max_dist": 80.0}, "evaluate dtu: max_dist", {"max_dist": 60.0}),
    (AdaptOptions, {"steps": -1}, "adapt: steps", {"steps": 0}),
    (FusionOptions, {"device": "mps"}, "fusion: device must be cpu, cuda or cuda:N", {"device": "cuda:2"}),
]


@pytest.mark.parametrize("cls, bad, setting, good", CASES,
                         ids=[f"{c[0].__name__}-{next(iter(c[1]))}" for c in CASES])
def test_bad_setting_is_named_at_construction_and_in_copies(cls, bad, setting, good):
    base = REQUIRED.get(cls.__name__, {})
    with pytest.raises(DMVSNetError, match=setting):
        cls(**{**base, **bad})
    made = cls(**{**base, **good})  # the same setting, allowed: the refusal was the value's
    assert all(getattr(made, k) == v for k, v in good.items())
    with pytest.raises(DMVSNetError, match=setting):
        dataclasses.replace(made, **bad)
    with pytest.raises(DMVSNetError, match=setting):
        made.with_(**bad)
    assert made.with_(**good) == made and made.with_(**good) is not made


def test_photo_and_synth_keep_their_replace():
    assert PhotoOptions.tiny().replace(height=128).height == 128
    with pytest.raises(DMVSNetError, match="multiple of 32"):
        PhotoOptions.tiny().replace(height=100)
    assert SynthOptions.tiny().replace(num_views=3).num_views == 3
    with pytest.raises(DMVSNetError, match="jpeg_quality"):
        SynthOptions.tiny().replace(jpeg_quality=0)


def test_synth_layout_rules_wait_for_the_layout():
    many = SynthOptions.tiny(num_views=1000)  # fine for dtu-test, too many for dtu-train's names
    assert many.check("dtu-test") is many
    with pytest.raises(DMVSNetError, match="three digits"):
        many.check("dtu-train")
    with pytest.raises(DMVSNetError, match="unknown layout"):
        many.check("eth3d")
