import numpy as np
import pytest

from dmvsnet.errors import FormatError
from dmvsnet.io import read_pfm, read_pfm_with_scale, write_pfm


@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("shape", [(5, 7), (4, 6, 3)])
def test_roundtrip_both_endiannesses(tmp_path, endian, shape):
    img = np.random.default_rng(0).normal(size=shape).astype(np.float32)
    p = tmp_path / "a.pfm"
    write_pfm(p, img, scale=2.5, endian=endian)
    back, scale = read_pfm_with_scale(p)
    assert scale == 2.5
    np.testing.assert_array_equal(back, img)
    # rows are stored bottom-up: the first stored row is the image's last row
    raw = p.read_bytes()
    body = raw[len(raw) - img.nbytes:]
    first = np.frombuffer(body[: img.shape[1] * 4 * (3 if img.ndim == 3 else 1)], dtype=endian + "f4")
    np.testing.assert_array_equal(first, img[-1].reshape(-1))


def test_reads_reference_depth(parity_dir):
    d = read_pfm(parity_dir / "expected/scan1/depth_est/00000000.pfm")
    assert d.shape == (128, 160) and d.dtype == np.float32 and np.isfinite(d).all()


def test_truncated_file_names_file(tmp_path):
    p = tmp_path / "t.pfm"
    write_pfm(p, np.ones((4, 4), np.float32))
    p.write_bytes(p.read_bytes()[:-5])
    with pytest.raises(FormatError, match="t.pfm.*truncated"):
        read_pfm(p)


def test_bad_header(tmp_path):
    p = tmp_path / "h.pfm"
    p.write_bytes(b"P6\n4 4\n-1\n" + b"\0" * 64)
    with pytest.raises(FormatError, match=r"h.pfm:1: not a PFM"):
        read_pfm(p)
    p.write_bytes(b"Pf\n4 x\n-1\n" + b"\0" * 64)
    with pytest.raises(FormatError, match=r"h.pfm:2: malformed size"):
        read_pfm(p)


def test_nonfinite_rejected_with_position(tmp_path):
    img = np.ones((3, 4), np.float32)
    img[1, 2] = np.nan
    p = tmp_path / "n.pfm"
    write_pfm(p, img)
    with pytest.raises(FormatError, match="row 1, column 2"):
        read_pfm(p)
    assert np.isnan(read_pfm(p, require_finite=False)[1, 2])


def test_write_is_atomic_on_bad_input(tmp_path):
    p = tmp_path / "x.pfm"
    with pytest.raises(ValueError):
        write_pfm(p, np.ones((2, 3, 2), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_written_files_get_default_permissions(tmp_path):
    import os
    write_pfm(tmp_path / "p.pfm", np.ones((2, 2), np.float32))
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "p.pfm").stat().st_mode & 0o777 == 0o666 & ~mask


def test_check_depth_refuses_negative_and_multichannel_maps(tmp_path):
    import numpy as np
    import pytest

    from dmvsnet.errors import FormatError
    from dmvsnet.io.pfm import check_depth
    ok = np.ones((4, 5), np.float32)
    assert check_depth(ok, tmp_path / "d.pfm") is ok
    bad = ok.copy()
    bad[2, 3] = -1
    with pytest.raises(FormatError, match=r"d.pfm: negative depth -1.0 at row 2, column 3"):
        check_depth(bad, tmp_path / "d.pfm")
    with pytest.raises(FormatError, match="one channel"):
        check_depth(np.ones((4, 5, 3), np.float32), tmp_path / "d.pfm")
