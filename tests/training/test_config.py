"""Training settings check themselves; the photo preset is the one real photos need."""
import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.training.config import PRESETS, TrainConfig


def test_photo_preset_matches_what_reconstruct_predicts_with():
    c = PRESETS["photo"]()
    assert c.dataset == "blendedmvs" and c.batch_size == 1 and (c.min_views, c.views) == (2, 7)
    assert c.model.inverse_depth and c.model.num_depth == 192 and tuple(c.model.ndepths) == (48, 32, 8)
    assert c.median_depth == 600.0
    assert TrainConfig.from_dict(c.to_dict()) == c  # stored in checkpoints and read back for --resume


@pytest.mark.parametrize("changes,fragment", [
    ({"min_views": 1}, "min_views must be within 2..7"),
    ({"min_views": 8}, "min_views must be within 2..7"),
    ({"batch_size": 2}, "batch size 1"),
    ({"dataset": "dtu"}, "blendedmvs layout"),
])
def test_view_count_range_needs_single_samples_of_the_blendedmvs_layout(changes, fragment):
    with pytest.raises(DMVSNetError, match=fragment):
        TrainConfig.photo(**changes)


def test_interval_target_flag_reaches_the_config():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.train import _changes
    from dmvsnet.training.config import apply_overrides

    args = build_parser("train").parse_args(["train", "--preset", "photo", "--interval-target", "detached"])
    train, model = _changes(args)
    assert apply_overrides(TrainConfig.photo(), train, model).interval_target == "detached"
    default = build_parser("train").parse_args(["train", "--preset", "photo"])
    assert apply_overrides(TrainConfig.photo(), *_changes(default)).interval_target == "released"


def test_coverage_weight_flag_reaches_the_config_and_is_checked():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.train import _changes
    from dmvsnet.model.options import ModelOptions
    from dmvsnet.training.config import apply_overrides

    args = build_parser("train").parse_args(["train", "--preset", "photo", "--coverage-weight", "4"])
    assert apply_overrides(TrainConfig.photo(), *_changes(args)).coverage_weight == 4.0
    assert TrainConfig.photo().coverage_weight == 0.0
    with pytest.raises(DMVSNetError, match="coverage_weight must be"):
        TrainConfig.photo(coverage_weight=-1.0)
    with pytest.raises(DMVSNetError, match="single-depth"):
        TrainConfig.photo(coverage_weight=1.0, model=ModelOptions(variant="single-depth"))


def test_loss_flags_reach_the_loss_options_the_run_trains_with():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.train import _changes
    from dmvsnet.model.options import ModelOptions
    from dmvsnet.training.config import apply_overrides

    args = build_parser("train").parse_args(["train", "--preset", "photo", "--interp-weight", "2",
                                             "--interval-target", "quantile", "--interval-quantile", "0.2"])
    loss = apply_overrides(TrainConfig.photo(), *_changes(args)).loss
    assert (loss.interp_weight, loss.interval_target, loss.interval_quantile) == (2.0, "quantile", 0.2)
    assert loss.geometry
    assert TrainConfig.photo().loss.interp_weight == 0.0
    plain = TrainConfig.photo(model=ModelOptions(variant="no-geometry-loss"), interp_weight=1.0).loss
    assert not plain.geometry and plain.interp_weight == 1.0
    with pytest.raises(DMVSNetError, match="interval_quantile must"):
        TrainConfig.photo(interval_quantile=0.7)


def test_crop_flag_reaches_the_config_as_a_tuple():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.train import _changes
    from dmvsnet.training.config import apply_overrides

    args = build_parser("train").parse_args(["train", "--preset", "photo", "--crop", "256", "320"])
    assert apply_overrides(TrainConfig.photo(), *_changes(args)).crop == (256, 320)
    default = build_parser("train").parse_args(["train", "--preset", "photo"])
    assert apply_overrides(TrainConfig.photo(), *_changes(default)).crop is None
