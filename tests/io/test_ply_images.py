import numpy as np
import pytest

from dmvsnet.errors import FormatError
from dmvsnet.io import read_image, read_ply, write_image, write_ply


def test_ply_roundtrip_binary_little_endian(tmp_path):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(100, 3)).astype(np.float32)
    col = rng.integers(0, 255, size=(100, 3), dtype=np.uint8)
    write_ply(tmp_path / "c.ply", pts, col)
    head = (tmp_path / "c.ply").read_bytes()[:200]
    assert b"binary_little_endian" in head and b"property uchar red" in head
    back = read_ply(tmp_path / "c.ply")
    np.testing.assert_array_equal(back.points.astype(np.float32), pts)
    np.testing.assert_array_equal(back.colors, col)


def test_ply_errors(tmp_path):
    (tmp_path / "x.ply").write_bytes(b"not a ply at all")
    with pytest.raises(FormatError, match="x.ply"):
        read_ply(tmp_path / "x.ply")
    with pytest.raises(FormatError, match="not found"):
        read_ply(tmp_path / "missing.ply")


def test_reads_reference_ply(parity_dir):
    cloud = read_ply(parity_dir / "fusion/expected.ply")
    assert len(cloud) == 58527 and cloud.colors is not None


def test_image_roundtrip_png_exact(tmp_path):
    img = np.random.default_rng(2).integers(0, 256, size=(6, 8, 3), dtype=np.uint8)
    write_image(tmp_path / "a.png", img)
    np.testing.assert_array_equal(read_image(tmp_path / "a.png"), img.astype(np.float32) / 255)


def test_unreadable_image(tmp_path):
    (tmp_path / "a.jpg").write_bytes(b"garbage")
    with pytest.raises(FormatError, match="a.jpg: not a readable image"):
        read_image(tmp_path / "a.jpg")
