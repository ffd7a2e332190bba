"""The image reader's orientation and size handling: EXIF orientation on request (checked against
PIL.ImageOps.exif_transpose), reduced decoding of large photos, and Pillow's decompression-bomb limit
as one FormatError instead of a traceback."""
import warnings

import cv2
import numpy as np
import pytest
from PIL import Image, ImageOps

from dmvsnet.errors import FormatError
from dmvsnet.io.images import image_size, read_image_uint8, read_size

ORIENTATION = 274


def photo(h=24, w=40, seed=0):
    """A smooth, asymmetric picture (JPEG keeps it close, every turn of it differs)."""
    y, x = np.mgrid[0:h, 0:w]
    rng = np.random.default_rng(seed)
    img = np.stack([x * 255 // w, y * 255 // h, (x + 2 * y) * 255 // (w + 2 * h)], axis=-1).astype(np.uint8)
    return np.clip(img.astype(int) + rng.integers(-3, 4, img.shape), 0, 255).astype(np.uint8)


def save_oriented(path, pixels, orientation, **kw):
    exif = Image.Exif()
    exif[ORIENTATION] = orientation
    Image.fromarray(pixels).save(path, exif=exif, **kw)


@pytest.mark.parametrize("orientation", range(1, 9))
def test_upright_applies_the_exif_orientation_as_photo_viewers_do(tmp_path, orientation):
    path = tmp_path / "p.png"
    save_oriented(path, photo(), orientation)
    with Image.open(path) as img:
        shown = np.asarray(ImageOps.exif_transpose(img).convert("RGB"))
    np.testing.assert_array_equal(read_image_uint8(path, upright=True), shown)
    np.testing.assert_array_equal(read_image_uint8(path), photo())  # stored pixels by default
    assert image_size(path, upright=True) == shown.shape[:2]


@pytest.mark.parametrize("orientation", (6, 8))
def test_a_portrait_jpeg_is_read_upright(tmp_path, orientation):
    path = tmp_path / "portrait.jpg"
    save_oriented(path, photo(), orientation, quality=95)  # stored 40x24, shown 24x40
    with Image.open(path) as img:
        shown = np.asarray(ImageOps.exif_transpose(img).convert("RGB"))
    got = read_image_uint8(path, upright=True)
    assert got.shape == (40, 24, 3) == shown.shape
    np.testing.assert_array_equal(got, shown)


def test_read_size_shrinks_by_side_then_by_halves_under_a_pixel_count():
    assert read_size((3000, 4000)) == (3000, 4000)
    assert read_size((3000, 4000), max_side=1000) == (750, 1000)
    assert read_size((3000, 4000), max_pixels=4_000_000) == (1500, 2000)
    assert read_size((3000, 4000), max_pixels=100_000) == (187, 250)  # 1/16
    assert read_size((3000, 4000), max_side=1000, max_pixels=200_000) == (375, 500)


@pytest.fixture
def bomb_limit(monkeypatch):
    """Pillow's limit lowered to 1000 pixels: it refuses images over 2000 as decompression bombs."""
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)


def test_a_jpeg_over_the_bomb_limit_is_read_at_a_reduced_scale(tmp_path, bomb_limit):
    path = tmp_path / "big.jpg"
    Image.fromarray(photo(48, 64)).save(path, quality=95)  # 3072 pixels: over twice the limit
    with pytest.raises(Image.DecompressionBombError):
        Image.open(path)  # what every reader met before
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no DecompressionBombWarning either
        small = read_image_uint8(path, max_pixels=1000)
    assert small.shape == (24, 32, 3)  # decoded at 1/2 (DCT scaling), never whole
    reference = photo(48, 64).reshape(24, 2, 32, 2, 3).mean(axis=(1, 3))
    assert np.abs(small - reference).mean() < 4


def test_an_image_too_large_to_decode_is_refused_in_one_line(tmp_path, bomb_limit):
    path = tmp_path / "big.png"
    Image.fromarray(photo(48, 64)).save(path)  # PNG: no reduced decoding
    for kwargs in ({}, {"max_pixels": 1000}):
        with pytest.raises(FormatError, match=r"big\.png: 64x48 pixels \(3,072\) is more than the 2,000 "
                                              r"decoded at once .*save it as JPEG") as err:
            read_image_uint8(path, **kwargs)
        assert "\n" not in str(err.value)
    with pytest.raises(FormatError, match=r"big\.jpg: 64x48 pixels .*give sfm/reconstruct a --max-size"):
        Image.fromarray(photo(48, 64)).save(tmp_path / "big.jpg")
        read_image_uint8(tmp_path / "big.jpg")  # at full size, as asked


def test_an_image_between_the_warning_and_the_refusal_reads_without_a_warning(tmp_path, bomb_limit):
    path = tmp_path / "mid.png"
    Image.fromarray(photo(30, 50)).save(path)  # 1500 pixels: Pillow would warn
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(read_image_uint8(path), photo(30, 50))
        assert image_size(path) == (30, 50)


def test_an_mpo_photo_is_decoded_at_a_reduced_scale_like_a_jpeg(tmp_path, monkeypatch):
    """Many phones write MPO files (a JPEG followed by more pictures): Pillow names their format MPO."""
    path = tmp_path / "phone.jpg"
    Image.fromarray(photo(48, 64)).save(path, format="MPO", save_all=True,
                                        append_images=[Image.fromarray(photo(48, 64, seed=1))])
    with Image.open(path) as img:
        assert img.format == "MPO"
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)
    assert read_image_uint8(path, max_pixels=1000).shape == (24, 32, 3)


def test_the_size_of_an_image_only_opencv_reads(tmp_path):
    path = tmp_path / "float.tif"
    cv2.imwrite(str(path), np.zeros((5, 7, 3), np.float32))
    assert image_size(path) == (5, 7) and read_image_uint8(path).shape == (5, 7, 3)
