import numpy as np
import pytest

from dmvsnet.errors import FormatError
from dmvsnet.io import CamFile, ViewPair, read_cam, read_pair, write_cam, write_pair

CAM = """extrinsic
0.970263 0.00747983 0.241939 -191.02
-0.0147429 0.999493 0.0282234 3.28832
-0.241605 -0.030951 0.969881 22.5401
0.0 0.0 0.0 1.0

intrinsic
2892.33 0 823.205
0 2883.18 619.071
0 0 1

425.0 2.5
"""


def test_reads_dtu_cam(tmp_path):
    p = tmp_path / "00000000_cam.txt"
    p.write_text(CAM)
    cam = read_cam(p, require_depth_range=True)
    assert cam.extrinsic.shape == (4, 4) and cam.intrinsic[0, 0] == np.float32(2892.33)
    assert (cam.depth_min, cam.depth_interval, cam.num_depth) == (425.0, 2.5, None)


def test_roundtrip_with_full_depth_line(tmp_path):
    cam = CamFile(np.eye(4, dtype=np.float32), np.array([[100, 0, 50], [0, 100, 40], [0, 0, 1]], np.float32),
                  1.5, 0.01, 192, 3.42)
    write_cam(tmp_path / "c.txt", cam)
    back = read_cam(tmp_path / "c.txt")
    np.testing.assert_array_equal(back.intrinsic, cam.intrinsic)
    assert (back.depth_min, back.depth_interval, back.num_depth, back.depth_max) == (1.5, 0.01, 192, 3.42)


@pytest.mark.parametrize("mutate, msg", [
    (lambda s: s.replace("0.0 0.0 0.0 1.0", "0.0 0.0 1.0"), r"intrinsic|extrinsic"),
    (lambda s: s.replace("2892.33", "nan"), r":8: intrinsic: non-finite"),
    (lambda s: s.replace("2892.33", "abc"), r":8: intrinsic: 'abc' is not a number"),
    (lambda s: s.split("intrinsic")[0], r"missing 'intrinsic'"),
    (lambda s: s.replace("0.970263", "2.0"), r"not orthonormal"),
    (lambda s: s.replace("425.0 2.5", "425.0"), r"depth line"),
    (lambda s: s.replace("425.0 2.5", "425.0 2.5 0"), r":12: num_depth .* integer of at least 2, got 0"),
    (lambda s: s.replace("425.0 2.5", "425.0 2.5 -192"), r"num_depth .* got -192"),
    (lambda s: s.replace("425.0 2.5", "425.0 2.5 191.5"), r"num_depth .* got 191.5"),
    (lambda s: s.replace("425.0 2.5", "425.0 2.5 192 400"), r"depth_max 400.0 must exceed depth_min 425.0"),
    (lambda s: s.replace("425.0 2.5", "1e38 1e37"), r"overflows float32"),
    (lambda s: s.replace("425.0 2.5", "-425.0 2.5"), r"must not be negative"),
    (lambda s: s.replace("0 2883.18 619.071", "2892.33 2883.18 619.071"),
     r":9: intrinsic must be upper-triangular"),
    (lambda s: s.replace("0.970263 0.00747983 0.241939", "-0.970263 -0.00747983 -0.241939"), r"reflection"),
])
def test_bad_cam_files_name_file_and_line(tmp_path, mutate, msg):
    p = tmp_path / "bad_cam.txt"
    p.write_text(mutate(CAM))
    with pytest.raises(FormatError, match=msg) as e:
        read_cam(p)
    assert "bad_cam.txt" in str(e.value)


def test_missing_depth_range_when_required(tmp_path):
    p = tmp_path / "c.txt"
    p.write_text(CAM.replace("425.0 2.5", "0.0 0.0 0.0 0.0"))
    assert read_cam(p).depth_min == 0.0
    with pytest.raises(FormatError, match="depth range must be positive"):
        read_cam(p, require_depth_range=True)


def test_pair_roundtrip_and_validation(tmp_path):
    pairs = [ViewPair(0, [1, 2], [10.5, 3.0]), ViewPair(1, [0], [10.5]), ViewPair(2, [], [])]
    write_pair(tmp_path / "pair.txt", pairs)
    assert read_pair(tmp_path / "pair.txt", existing_views=[0, 1, 2]) == pairs
    with pytest.raises(FormatError, match=r"pair.txt:3: view 0: source view 2 does not exist"):
        read_pair(tmp_path / "pair.txt", existing_views=[0, 1])
    (tmp_path / "pair.txt").write_text("2\n0\n2 1 5.0\n1\n0\n")
    with pytest.raises(FormatError, match=r":3: view 0: declares 2 source views"):
        read_pair(tmp_path / "pair.txt")
    (tmp_path / "pair.txt").write_text("3\n0\n1 1 5.0\n1\n1 0 5.0\n")
    with pytest.raises(FormatError, match="declares 3 views but holds 2"):
        read_pair(tmp_path / "pair.txt")


def test_pair_refuses_a_view_matched_with_itself_or_a_source_twice(tmp_path):
    (tmp_path / "pair.txt").write_text("2\n0\n2 0 5.0 1 4.0\n1\n1 0 3.0\n")
    with pytest.raises(FormatError, match=r"pair.txt:3: view 0 lists itself as a source view"):
        read_pair(tmp_path / "pair.txt")
    (tmp_path / "pair.txt").write_text("2\n0\n2 1 5.0 1 4.0\n1\n1 0 3.0\n")
    with pytest.raises(FormatError, match=r"pair.txt:3: view 0: source view 1 is listed twice"):
        read_pair(tmp_path / "pair.txt")
