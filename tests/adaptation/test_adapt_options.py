"""AdaptOptions check themselves."""
import pytest

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.errors import DMVSNetError


def test_defaults_are_off_and_the_photo_preset_is_on():
    assert not AdaptOptions.off().enabled
    assert AdaptOptions.photos().enabled and AdaptOptions.photos(steps=3).steps == 3


@pytest.mark.parametrize("changes, field", [
    (dict(steps=-1), "steps"), (dict(steps=2.5), "steps"), (dict(steps=True), "steps"),
    (dict(lr=0.0), "lr"), (dict(lr=float("nan")), "lr"), (dict(ssim_weight=1.5), "ssim_weight"),
    (dict(stage_weights=()), "stage_weights"), (dict(stage_weights=(0.0, 0.0, 0.0)), "stage_weights"),
    (dict(stage_weights=(1.0, -1.0, 1.0)), "stage_weights"), (dict(seed=None), "seed"),
    (dict(smooth_weight=-0.1), "smooth_weight"), (dict(smooth_weight=float("inf")), "smooth_weight"),
    (dict(recompute=1), "recompute"), (dict(params="bn"), "unknown parameter subset"),
    (dict(crop_h=250, crop_w=320), "crop_h"), (dict(crop_h=256), "crop_h and crop_w"),
    (dict(crop_h=256, crop_w=16), "crop_w"), (dict(patience=-1), "patience"),
    (dict(min_delta=1.5), "min_delta"), (dict(consistency_weight=-1.0), "consistency_weight"),
    (dict(bracket_weight=float("nan")), "bracket_weight"),
])
def test_bad_settings_are_named(changes, field):
    with pytest.raises(DMVSNetError, match=f"adapt: .*{field}"):
        AdaptOptions(**changes).check()
    with pytest.raises(DMVSNetError, match=f"adapt: .*{field}"):
        AdaptOptions().with_(**changes)


def test_adaptation_size_needs_both_sides_of_at_least_32():
    import pytest

    from dmvsnet.adaptation import AdaptOptions
    from dmvsnet.errors import DMVSNetError

    assert AdaptOptions(steps=3, max_h=256, max_w=320).check().max_w == 320
    for changes, fragment in ((dict(max_h=256), "both"), (dict(max_h=16, max_w=320), "max_h"),
                              (dict(max_h=256, max_w=True), "max_w")):
        with pytest.raises(DMVSNetError, match=fragment):
            AdaptOptions(steps=3, **changes).check()
