"""Photos as SfM reads them: a folder mixing formats, rotated JPEGs, 16-bit and over-limit photos, and
COLMAP reading the converted copies (upright, under the photos' own names)."""
import logging
import os

import cv2
import numpy as np
import pycolmap
import pytest
import skimage.data
from PIL import Image, ImageOps

from dmvsnet.cli.main import main
from dmvsnet.sfm.colmap_import import ImportOptions
from dmvsnet.sfm.image_set import PhotoListing, list_images, scan_images, verify_images
from dmvsnet.sfm.mapping import SfmOptions, _pycolmap_options, check_photos
from dmvsnet.sfm.photo_prep import prepare_photos

ORIENTATION, MAKE = 274, 271
PICTURE = np.ascontiguousarray(skimage.data.astronaut()[::4, ::4][:96, :128])  # 96 x 128


def save(path, pixels=PICTURE, orientation=None, **kw):
    exif = Image.Exif()
    exif[MAKE] = "TestCam"
    if orientation is not None:
        exif[ORIENTATION] = orientation
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path, exif=exif, **kw)


def shown(path):
    """The photo as a viewer shows it (PIL.ImageOps.exif_transpose), 8-bit RGB."""
    with Image.open(path) as img:
        return np.asarray(ImageOps.exif_transpose(img).convert("RGB"))


def test_photos_of_another_format_are_read_and_other_files_named(tmp_path, caplog):
    for name in ("a.jpg", "b.JPG"):
        save(tmp_path / name, quality=95)
    save(tmp_path / "c.webp", quality=95)
    for name in ("notes.txt", "IMG_1.CR2", ".hidden.jpg"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "sub").mkdir()
    with caplog.at_level(logging.WARNING):
        listing = scan_images(tmp_path)
    assert listing == PhotoListing(["a.jpg", "b.JPG", "c.webp"],
                                   [("IMG_1.CR2", "camera raw file: convert it to JPEG or TIFF"),
                                    ("notes.txt", "not an image format read here (.txt)")])
    assert list_images(tmp_path) == listing.names
    assert "2 file(s) skipped, 3 photos read: IMG_1.CR2 (camera raw file" in caplog.text
    assert "notes.txt (not an image format read here (.txt))" in caplog.text


def test_a_rotated_photo_is_sized_as_shown(tmp_path):
    """Two landscape photos and one stored landscape but shown portrait (orientation 6): the scene's
    shape check sees the portrait one, which it was blind to when stored sizes were compared."""
    save(tmp_path / "photos" / "a.jpg")
    save(tmp_path / "photos" / "b.jpg")
    save(tmp_path / "photos" / "p.jpg", orientation=6)
    assert verify_images(tmp_path / "photos", ["a.jpg", "p.jpg"]) == [(96, 128), (128, 96)]
    with pytest.raises(Exception, match=r"different shapes: 128x96 \(2: a.jpg, b.jpg\); 96x128 \(1: p.jpg\)"):
        check_photos(tmp_path / "photos", SfmOptions(num_threads=1))


def test_prepared_photos_are_upright_8_bit_and_keep_their_names(tmp_path, caplog):
    photos, work = tmp_path / "photos", tmp_path / "work"
    save(photos / "plain.jpg", quality=95)
    # stored portrait, turned left; orientation 6 shows it as PICTURE (a camera held on its side)
    rotated = np.ascontiguousarray(np.rot90(PICTURE, k=1))
    save(photos / "turned.jpg", rotated, orientation=6, quality=95)
    save(photos / "other.webp", lossless=True)
    deep = PICTURE[..., 0].astype(np.uint16) * 257 + 100
    Image.fromarray(deep).save(photos / "deep.png")
    cv2.imwrite(str(photos / "float.tif"), PICTURE[..., ::-1].astype(np.float32) / 255)  # not for Pillow
    names = ["deep.png", "float.tif", "other.webp", "plain.jpg", "turned.jpg"]
    with caplog.at_level(logging.INFO):
        prepare_photos(photos, names, work)
    assert "turned.jpg: EXIF orientation 6 (turned 90 degrees clockwise)" in caplog.text
    assert (work / "plain.jpg").read_bytes() == (photos / "plain.jpg").read_bytes()  # linked, not re-encoded
    with Image.open(work / "turned.jpg") as img:
        assert img.format == "PNG" and img.size == (128, 96)
        exif = img.getexif()
        assert exif.get(MAKE) == "TestCam" and ORIENTATION not in exif  # EXIF kept, upright now
        np.testing.assert_array_equal(np.asarray(img.convert("RGB")), shown(photos / "turned.jpg"))
        assert np.abs(np.asarray(img, dtype=int) - PICTURE).mean() < 8  # the picture upright (JPEG loss)
    with Image.open(work / "deep.png") as img:
        assert img.mode == "RGB"
        np.testing.assert_array_equal(np.asarray(img)[..., 0], np.round(deep / 257.0).astype(np.uint8))
    np.testing.assert_array_equal(np.asarray(Image.open(work / "other.webp")), PICTURE)
    np.testing.assert_array_equal(np.asarray(Image.open(work / "float.tif")), PICTURE)

    # COLMAP reads the copies by content (the WebP name holds a PNG), and the turned photo upright:
    # from the original it reads the stored 96 x 128 pixels
    pycolmap.extract_features(work / "db.db", work, image_names=names, device=pycolmap.Device.cpu,
                              extraction_options=_pycolmap_options(SfmOptions(num_threads=1))[1])
    db = pycolmap.Database.open(work / "db.db")
    try:
        sizes = {im.name: (db.read_camera(im.camera_id).width, db.read_camera(im.camera_id).height)
                 for im in db.read_all_images()}
    finally:
        db.close()
    assert sizes == dict.fromkeys(names, (128, 96))


def test_photos_over_the_bomb_limit_are_read_shrunk(tmp_path, monkeypatch, caplog):
    """A photo over Pillow's decompression-bomb limit (lowered here to keep the test small) is read at
    half size; the folder check and the copies go through, with the shrink logged."""
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 96 * 128 // 3)  # 4096: both photos over 2x
    for name in ("a.jpg", "b.jpg"):
        save(tmp_path / "photos" / name, quality=95)
    with pytest.raises(Image.DecompressionBombError):
        Image.open(tmp_path / "photos" / "a.jpg")
    listing, shared = check_photos(tmp_path / "photos", SfmOptions(num_threads=1))
    assert listing.names == ["a.jpg", "b.jpg"] and shared
    with caplog.at_level(logging.INFO):
        prepare_photos(tmp_path / "photos", listing.names, tmp_path / "work")
    assert "a.jpg: 128x96 photo (0 Mpx) read at 64x48" in caplog.text
    with Image.open(tmp_path / "work" / "a.jpg") as img:
        assert img.size == (64, 48)


def test_max_size_bounds_the_photos_and_the_sift_extraction(tmp_path):
    assert _pycolmap_options(SfmOptions())[1].max_image_size == 3200
    small = SfmOptions(import_options=ImportOptions(max_size=64, median_depth=600.0))
    assert _pycolmap_options(small)[1].max_image_size == 64
    save(tmp_path / "photos" / "a.png")
    prepare_photos(tmp_path / "photos", ["a.png"], tmp_path / "work", max_side=64)
    with Image.open(tmp_path / "work" / "a.png") as img:
        assert img.size == (64, 48)
    assert not os.path.islink(tmp_path / "work" / "a.png")


def test_the_cli_refuses_a_photo_too_large_to_decode_in_one_line(tmp_path, monkeypatch, caplog):
    """A PNG (no reduced decoding) over twice the bomb limit: exit 2 and one line, not a traceback."""
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 2000)
    save(tmp_path / "photos" / "a.png")
    save(tmp_path / "photos" / "b.jpg", quality=95)  # read at 1/4 scale: fine
    assert main(["sfm", "--images", str(tmp_path / "photos"), "--out", str(tmp_path / "scene")]) == 2
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and errors[0].exc_info is None and "\n" not in errors[0].getMessage()
    assert "a.png: 128x96 pixels (12,288) is more than the 4,000 decoded at once" in errors[0].getMessage()
    assert not (tmp_path / "scene").exists()
