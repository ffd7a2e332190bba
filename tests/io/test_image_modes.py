"""Every image mode and bit depth is read as the rule says, against conversions written here in numpy
(independent of Pillow's and of dmvsnet.io.image_modes'), or refused in one FormatError naming it."""
import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image, UnidentifiedImageError

from dmvsnet.errors import FormatError
from dmvsnet.io import read_image
from dmvsnet.io.images import read_image_uint8

PROPERTY = settings(max_examples=12, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def grey3(values):
    return np.repeat(np.asarray(values, dtype=np.uint8)[..., None], 3, axis=2)


def from16(values):
    """The 16-bit rule as stated: v * 255 / 65535, rounded (= v / 257)."""
    return np.round(np.asarray(values, dtype=np.float64) / 257.0).astype(np.uint8)


# Each case: (rng, h, w, path stem) -> (file written, expected uint8 RGB).
def case_1bit(rng, h, w, stem):
    bits = rng.random((h, w)) < 0.5
    Image.fromarray(bits).save(f"{stem}.png")
    return f"{stem}.png", grey3(bits * 255)


def case_grey(rng, h, w, stem):
    v = rng.integers(0, 256, (h, w), dtype=np.uint8)
    Image.fromarray(v, "L").save(f"{stem}.png")
    return f"{stem}.png", grey3(v)


def _palette(rng, h, w):
    idx = rng.integers(0, 256, (h, w), dtype=np.uint8)
    palette = rng.integers(0, 256, (256, 3), dtype=np.uint8)
    img = Image.fromarray(idx, "L")
    img.putpalette(palette.ravel().tolist())
    return img.convert("P") if img.mode != "P" else img, palette[idx]


def case_palette(rng, h, w, stem):
    img, expected = _palette(rng, h, w)
    img.save(f"{stem}.png")
    return f"{stem}.png", expected


def case_palette_alpha(rng, h, w, stem):
    img, expected = _palette(rng, h, w)
    pa = img.convert("PA")
    pa.putalpha(Image.fromarray(rng.integers(0, 256, (h, w), dtype=np.uint8), "L"))
    pa.save(f"{stem}.tif")
    return f"{stem}.tif", expected


def case_grey_alpha(rng, h, w, stem):
    v = rng.integers(0, 256, (h, w, 2), dtype=np.uint8)
    Image.fromarray(v, "LA").save(f"{stem}.png")
    return f"{stem}.png", grey3(v[..., 0])


def case_rgba(rng, h, w, stem):
    v = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    Image.fromarray(v, "RGBA").save(f"{stem}.png")
    return f"{stem}.png", v[..., :3]


def case_cmyk(rng, h, w, stem):
    v = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    Image.fromarray(v, "CMYK").save(f"{stem}.tif")
    c, k = v[..., :3].astype(np.float64), v[..., 3:].astype(np.float64)
    return f"{stem}.tif", np.round((255 - c) * (255 - k) / 255).astype(np.uint8)


def case_ycbcr(rng, h, w, stem):
    v = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    Image.fromarray(v, "YCbCr").save(f"{stem}.tif")
    y, cb, cr = (v[..., i].astype(np.float64) for i in range(3))
    rgb = np.stack([y + 1.402 * (cr - 128), y - 0.344136 * (cb - 128) - 0.714136 * (cr - 128),
                    y + 1.772 * (cb - 128)], axis=-1)  # JFIF
    return f"{stem}.tif", np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def case_grey16_png(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w), dtype=np.uint16)
    Image.fromarray(v).save(f"{stem}.png")  # Pillow: mode I;16
    return f"{stem}.png", grey3(from16(v))


def case_grey16_big_endian_tiff(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w), dtype=np.uint16)
    # frombytes: Pillow's convert("I;16B") clips at 255
    Image.frombytes("I;16B", (w, h), v.astype(">u2").tobytes()).save(f"{stem}.tif")  # opens as I;16B
    return f"{stem}.tif", grey3(from16(v))


def case_int32_tiff(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w)).astype(np.int32)
    Image.fromarray(v, "I").save(f"{stem}.tif")
    return f"{stem}.tif", grey3(from16(v))


def case_float32_tiff(rng, h, w, stem):
    v = rng.random((h, w), dtype=np.float32)
    Image.fromarray(v, "F").save(f"{stem}.tif")
    return f"{stem}.tif", grey3(np.round(v.astype(np.float64) * 255))


def case_rgb16_png(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w, 3), dtype=np.uint16)
    cv2.imwrite(f"{stem}.png", v[..., ::-1])  # Pillow opens it as 8-bit RGB, keeping the high byte
    return f"{stem}.png", from16(v)


def case_rgba16_png(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w, 4), dtype=np.uint16)
    cv2.imwrite(f"{stem}.png", v[..., [2, 1, 0, 3]])
    return f"{stem}.png", from16(v[..., :3])


def case_rgb48_tiff(rng, h, w, stem):
    v = rng.integers(0, 65536, (h, w, 3), dtype=np.uint16)
    cv2.imwrite(f"{stem}.tif", v[..., ::-1])
    return f"{stem}.tif", from16(v)


def case_float_rgb_tiff(rng, h, w, stem):
    v = rng.random((h, w, 3), dtype=np.float32)
    cv2.imwrite(f"{stem}.tif", v[..., ::-1])  # Pillow does not open it at all
    return f"{stem}.tif", np.round(v.astype(np.float64) * 255).astype(np.uint8)


CASES = {f.__name__[5:]: f for f in (case_1bit, case_grey, case_palette, case_palette_alpha, case_grey_alpha,
                                       case_rgba, case_cmyk, case_ycbcr, case_grey16_png,
                                       case_grey16_big_endian_tiff, case_int32_tiff, case_float32_tiff,
                                       case_rgb16_png, case_rgba16_png, case_rgb48_tiff, case_float_rgb_tiff)}
# Pillow computes YCbCr -> RGB in fixed point: one level from the exact JFIF formula
TOLERANCE = {"ycbcr": 1}
# the mode Pillow opens each case's file in (None: Pillow cannot open it): the cases cover what they say
PILLOW_MODE = {"1bit": "1", "grey": "L", "palette": "P", "palette_alpha": "PA", "grey_alpha": "LA",
               "rgba": "RGBA", "cmyk": "CMYK", "ycbcr": "YCbCr", "grey16_png": "I;16",
               "grey16_big_endian_tiff": "I;16B", "int32_tiff": "I", "float32_tiff": "F", "rgb16_png": "RGB",
               "rgba16_png": "RGBA", "rgb48_tiff": "RGB", "float_rgb_tiff": None}


def pillow_mode(path):
    try:
        with Image.open(path) as img:
            return img.mode
    except UnidentifiedImageError:
        return None


@pytest.mark.parametrize("case", sorted(CASES))
@PROPERTY
@given(h=st.integers(1, 9), w=st.integers(1, 9), seed=st.integers(0, 2**32 - 1))
def test_every_mode_and_depth_matches_the_numpy_reference(tmp_path, case, h, w, seed):
    path, expected = CASES[case](np.random.default_rng(seed), h, w, str(tmp_path / case))
    assert pillow_mode(path) == PILLOW_MODE[case]
    got = read_image_uint8(path)
    assert got.dtype == np.uint8 and got.shape == (h, w, 3)
    assert np.abs(got.astype(int) - expected.astype(int)).max() <= TOLERANCE.get(case, 0)


def test_a_16_bit_grey_png_is_not_white(tmp_path):
    """The reported failure: convert("RGB") clipped every 16-bit value above 255 to white."""
    Image.fromarray(np.full((4, 6), 32896, np.uint16)).save(tmp_path / "d.png")  # 128 * 257
    assert (read_image(tmp_path / "d.png") * 255 == 128).all()


@pytest.mark.parametrize("values, match", [
    (np.array([[0, 70000]], np.int32),
     r"32-bit integer image with values 0\.\.70000: only values 0\.\.65535"),
    (np.array([[-1, 5]], np.int32), r"values -1\.\.5"),
    (np.array([[0.0, 2.5]], np.float32), r"32-bit float image with values 0\.\.2\.5: only values 0\.\.1"),
    (np.array([[0.0, np.nan]], np.float32), r"and NaN"),
])
def test_values_without_a_rule_are_refused_by_name(tmp_path, values, match):
    path = tmp_path / "odd.tif"
    Image.fromarray(values).save(path)
    with pytest.raises(FormatError, match=r"odd\.tif: .*" + match):
        read_image_uint8(path)


def test_a_mode_without_a_rule_is_refused_by_name(tmp_path):
    Image.new("LAB", (4, 3)).save(tmp_path / "lab.tif")
    with pytest.raises(FormatError, match=r"lab\.tif: image mode LAB \(CIELab colour"):
        read_image_uint8(tmp_path / "lab.tif")
