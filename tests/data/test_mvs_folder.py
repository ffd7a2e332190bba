"""MVSFolderScene tells the user what the settings change: the inference size, repeated sources."""
import logging

from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.synthetic.plane_scene import write_plane_scene


def test_scene_says_when_it_resizes_or_repeats_sources(tmp_path, caplog):
    folder = write_plane_scene(tmp_path / "plane", (64, 96), views=3)
    with caplog.at_level(logging.INFO, logger="dmvsnet.data.mvs_folder"):
        MVSFolderScene(folder, 5, 50, 96)
    assert "images of 96x64 run at 64x32" in caplog.text
    assert "3 of 3 views have fewer than 4 source views" in caplog.text


def test_truncated_image_is_refused_before_any_view_is_predicted(tmp_path):
    import pytest

    from dmvsnet.errors import FormatError
    folder = write_plane_scene(tmp_path / "plane", (64, 96), views=3)
    image = folder / "images" / "00000002.jpg"
    data = image.read_bytes()
    image.write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError, match="00000002.jpg: JPEG is truncated"):
        MVSFolderScene(folder, 3, 64, 96)


def test_a_scene_of_16_bit_images_loads_the_pixels_they_hold(tmp_path):
    """16-bit PNGs (what scientific cameras and raw converters write) were clipped to white, and
    `predict` ran on blank images without a word."""
    import numpy as np
    from PIL import Image

    eight = write_plane_scene(tmp_path / "eight", (64, 96), views=3)
    deep = write_plane_scene(tmp_path / "deep", (64, 96), views=3)
    for jpg in sorted((deep / "images").glob("*.jpg")):
        grey = np.asarray(Image.open(jpg).convert("L"), dtype=np.uint16)
        Image.fromarray(grey * 257).save(jpg.with_suffix(".png"))  # mode I;16, the same values
        Image.fromarray(grey.astype(np.uint8)).save(eight / "images" / jpg.name.replace(".jpg", ".png"))
        jpg.unlink()
        (eight / "images" / jpg.name).unlink()
    scenes = [MVSFolderScene(folder, 3, 64, 96) for folder in (eight, deep)]
    want, got = (s.load(s.pairs[0]).images for s in scenes)
    assert want.std() > 0.05  # a picture, not a blank
    np.testing.assert_array_equal(got, want)


def test_either_orientation_gives_a_portrait_scene_the_landscape_bound_turned(tmp_path):
    folder = write_plane_scene(tmp_path / "tall", (128, 64), views=3)  # (h, w): portrait
    assert MVSFolderScene(folder, 3, 64, 128).size == (64, 32)  # the bound as given: shrunk to half
    turned = MVSFolderScene(folder, 3, 64, 128, either_orientation=True)
    assert turned.size == (128, 64) and (turned.max_h, turned.max_w) == (128, 64)
    wide = write_plane_scene(tmp_path / "wide", (64, 128), views=3)
    assert MVSFolderScene(wide, 3, 64, 128, either_orientation=True).size == (64, 128)
