"""Cameras no real lens has are named (dmvsnet.sfm.plausible)."""
import pytest
from support.colmap_models import ModelSpec, build_model, ring_cameras

from dmvsnet.sfm.plausible import FOCAL_RANGE, implausible


def model(camera_model: str, params, width: int = 1024, height: int = 768):
    poses = ring_cameras()
    spec = ModelSpec([f"{v}.jpg" for v in range(5)], poses, [(camera_model, width, height, params)] * 5,
                     seen_counts=[100] * 5)
    return build_model(spec)


@pytest.mark.parametrize("camera_model, params", [
    ("SIMPLE_RADIAL", (800.0, 512.0, 384.0, 0.05)),  # a phone's main camera
    ("SIMPLE_PINHOLE", (1229.0, 512.0, 384.0)),       # COLMAP's prior without EXIF
    ("RADIAL", (400.0, 512.0, 384.0, -0.3, 0.08)),    # a wide lens
])
def test_cameras_a_lens_could_have_pass(camera_model, params):
    assert implausible(model(camera_model, params)) is None


def test_a_focal_length_past_any_lens_is_named_with_its_size():
    # what COLMAP's mapper returned for 8 rendered photos a small step apart (true focal length 1582 px)
    why = implausible(model("SIMPLE_RADIAL", (5463.0, 512.0, 384.0, 0.0)))
    assert why is not None and "5463 px" in why and "1024 px" in why
    assert implausible(model("SIMPLE_RADIAL", (0.9 * FOCAL_RANGE[1] * 1024, 512.0, 384.0, 0.0))) is None
    assert "focal length" in implausible(model("SIMPLE_PINHOLE", (0.2 * 1024, 512.0, 384.0)))


def test_a_distortion_past_colmaps_own_bound_is_named():
    why = implausible(model("SIMPLE_RADIAL", (1500.0, 512.0, 384.0, 1.86)))
    assert why is not None and "distortion of 1.86" in why
    assert implausible(model("RADIAL", (1500.0, 512.0, 384.0, 0.2, -1.2))) is not None


def test_sfm_refuses_a_model_with_implausible_cameras_and_writes_nothing(tmp_path, monkeypatch):
    import cv2
    from support.colmap_models import smooth_texture

    from dmvsnet.errors import DMVSNetError
    from dmvsnet.sfm import mapping

    photos = tmp_path / "photos"
    photos.mkdir()
    for v in range(5):
        cv2.imwrite(str(photos / f"{v}.jpg"), smooth_texture(768, 1024, seed=v))
    built = model("SIMPLE_RADIAL", (5463.0, 512.0, 384.0, 1.86))  # all 5 placed, as COLMAP may return it
    monkeypatch.setattr(mapping, "sparse_reconstruction", lambda *args: (built, "exhaustive", None))
    with pytest.raises(DMVSNetError) as error:
        mapping.run_sfm(photos, tmp_path / "scene")
    assert str(photos) in str(error.value) and "5463 px" in str(error.value)
    assert "further apart" in str(error.value) and "EXIF" in str(error.value)
    assert not (tmp_path / "scene").exists()
    # photos that gave COLMAP their focal length are not told to carry it
    built.cameras[1].has_prior_focal_length = True
    with pytest.raises(DMVSNetError, match="further apart") as error:
        mapping.run_sfm(photos, tmp_path / "scene")
    assert "EXIF" not in str(error.value)
