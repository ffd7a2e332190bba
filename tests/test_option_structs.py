"""Every options struct is frozen and checks itself: a bad value raises one DMVSNetError that names the
setting (COLMAP's Check()), at construction."""
import dataclasses

import pytest

from dmvsnet.sfm.colmap_import import ImportOptions
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.sfm.mapping import SfmOptions
from dmvsnet.synthetic.options import SynthOptions
from dmvsnet.errors import DMVSNetError
from dmvsnet.evaluation.depth_eval import DepthEvalOptions
from dmvsnet.evaluation.dtu import DTUEvalOptions
from dmvsnet.evaluation.tanks import TanksOptions
from dmvsnet.experiments.depth_geometry import DepthGeometryOptions
from dmvsnet.fusion import FusionOptions
from dmvsnet.inference import PredictOptions
from dmvsnet.model.options import ModelOptions
from dmvsnet.pipeline.demo import DemoOptions
from dmvsnet.pipeline.reconstruct import ReconstructOptions
from dmvsnet.report.live_viewer import ViewOptions
from dmvsnet.training.config import TrainConfig

STRUCTS = [ImportOptions, PhotoOptions, SfmOptions, SynthOptions, DepthEvalOptions, DTUEvalOptions,
           TanksOptions, DepthGeometryOptions, FusionOptions, PredictOptions, ModelOptions, DemoOptions,
           ReconstructOptions, ViewOptions, TrainConfig]


@pytest.mark.parametrize("cls", STRUCTS, ids=lambda c: c.__name__)
def test_frozen_with_check(cls):
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    assert callable(getattr(cls, "check", None))
    default = cls(tau=0.01) if cls is TanksOptions else cls()
    field = dataclasses.fields(cls)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(default, field, getattr(default, field))


@pytest.mark.parametrize("make, setting", [
    (lambda: ImportOptions(jpeg_quality=0), "jpeg_quality"),
    (lambda: ImportOptions(max_size=8), "max_size"),
    (lambda: SfmOptions(init_min_tri_angle=0), "init_min_tri_angle"),
    (lambda: SfmOptions(num_threads=0), "num_threads"),
    (lambda: DemoOptions(height=100), "height"),
    (lambda: DemoOptions(device="tpu"), "device"),
    (lambda: DepthGeometryOptions(saddle_phase=0), "saddle_phase"),
    (lambda: ReconstructOptions(fusion="dtu"), "fusion"),
    (lambda: ViewOptions(port=-1), "port"),
    (lambda: TanksOptions(tau=-1), "tau"),
    (lambda: ModelOptions(ndepths=(48, 32, 7)), "ndepths"),
    (lambda: TrainConfig(lr=0), "lr"),
    (lambda: TrainConfig(interval_target="halfway"), "interval_target"),
    (lambda: SynthOptions(jpeg_quality=101).check(), "jpeg_quality"),
])
def test_bad_setting_is_named(make, setting):
    with pytest.raises(DMVSNetError, match=setting):
        make()
