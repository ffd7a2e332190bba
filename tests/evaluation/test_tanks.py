import json

import numpy as np
import pytest

from dmvsnet.errors import FormatError
from dmvsnet.evaluation.tanks import (CropVolume, TanksOptions, evaluate_tanks, f_score, read_alignment,
                                      voxel_downsample)


def grid(n=40, step=0.01):
    x, y = np.meshgrid(np.arange(n) * step, np.arange(n) * step, indexing="ij")
    return np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]


def test_precision_recall_on_hand_made_clouds():
    gt = grid(step=0.25)  # 40 x 40 points, exactly representable coordinates
    # Reconstruction: the left half exactly, plus as many points 5 units off the surface.
    left = gt[gt[:, 0] < 4.9]
    recon = np.concatenate([left, left + [0, 0, 5.0]])
    r = evaluate_tanks(recon, gt, TanksOptions(tau=0.6, voxel_size=0.01))
    assert r.precision == pytest.approx(0.5)
    # GT columns of the right half within 0.6 of the left half: x = 5.0 and 5.25.
    assert r.recall == pytest.approx((20 + 2) / 40)
    assert r.fscore == pytest.approx(2 * 0.5 * 0.55 / 1.05)
    # Distances equal to tau do not count (strict <): the column 0.5 away is out at tau = 0.5.
    assert r.curves([0.5])[1][0] == pytest.approx(21 / 40)
    assert r.curves([0.5001])[1][0] == pytest.approx(22 / 40)


def test_alignment_and_crop(tmp_path):
    gt = grid()
    t = np.eye(4)
    t[:3, 3] = [1.0, 2.0, 3.0]
    recon = gt - t[:3, 3]  # the reconstruction lives in a shifted frame
    np.savetxt(tmp_path / "trans.txt", t)
    align = read_alignment(tmp_path / "trans.txt")
    assert evaluate_tanks(recon, gt, TanksOptions(0.005, 0.001), alignment=align).fscore == pytest.approx(1.0)
    assert evaluate_tanks(recon, gt, TanksOptions(0.005, 0.001)).fscore == 0.0
    # Crop to the square [0, 0.2]^2 (z axis orthogonal): points outside the square are dropped from both.
    crop = {"class_name": "SelectionPolygonVolume", "orthogonal_axis": "Z", "axis_min": -1, "axis_max": 1,
            "bounding_polygon": [[-0.005, -0.005, 0], [0.205, -0.005, 0], [0.205, 0.205, 0],
                                 [-0.005, 0.205, 0]],
            "version_major": 1, "version_minor": 0}
    (tmp_path / "crop.json").write_text(json.dumps(crop))
    volume = CropVolume.from_json(tmp_path / "crop.json")
    assert volume.contains(gt).sum() == 21 * 21
    half = recon[recon[:, 0] + 1.0 < 0.095]
    r = evaluate_tanks(half, gt, TanksOptions(0.005, 0.001), volume, align)
    assert (r.num_reconstruction, r.num_ground_truth) == (10 * 21, 21 * 21)
    assert r.precision == 1.0 and r.recall == pytest.approx(10 / 21)


def test_polygon_crossing_rule():
    # An L-shaped polygon in x/z (orthogonal axis Y).
    poly = np.array([[0, 0, 0], [2, 0, 0], [2, 0, 1], [1, 0, 1], [1, 0, 2], [0, 0, 2]], float)
    vol = CropVolume("y", -1.0, 1.0, poly)
    pts = np.array([[0.5, 0, 0.5], [1.5, 0, 0.5], [0.5, 0, 1.5], [1.5, 0, 1.5], [0.5, 1.0, 0.5],
                    [0.5, 1.01, 0.5], [-0.1, 0, 0.5]])
    np.testing.assert_array_equal(vol.contains(pts), [1, 1, 1, 0, 1, 0, 0])


def test_voxel_downsample_is_centroid_per_voxel():
    pts = np.array([[0, 0, 0], [0.4, 0, 0], [1.0, 0, 0], [1.2, 0.2, 0]], float)
    out = voxel_downsample(pts, 1.0)  # voxels start at min - 0.5: [-0.5, 0.5), [0.5, 1.5)
    np.testing.assert_allclose(sorted(map(tuple, out)), [(0.2, 0, 0), (1.1, 0.1, 0)])


def test_f_score_and_bad_files(tmp_path):
    assert f_score(0.0, 0.0) == 0.0 and f_score(1.0, 0.5) == pytest.approx(2 / 3)
    (tmp_path / "bad.json").write_text('{"class_name": "SelectionPolygonVolume", "axis_min": 0}')
    with pytest.raises(FormatError, match="bad.json.*axis_max"):
        CropVolume.from_json(tmp_path / "bad.json")
    (tmp_path / "t.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(FormatError, match="t.txt"):
        read_alignment(tmp_path / "t.txt")
    far = CropVolume("z", 10, 11, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float))
    with pytest.raises(FormatError, match="rec.ply"):
        evaluate_tanks(grid(), grid(), TanksOptions(0.01), far, sources=("rec.ply", "gt.ply"))


def test_cli_tanks(tmp_path, capsys):
    from dmvsnet.cli.main import main
    from dmvsnet.io.ply import write_ply
    gt = grid(step=0.25)
    write_ply(tmp_path / "gt.ply", gt)
    write_ply(tmp_path / "rec.ply", gt[gt[:, 0] < 4.9])
    assert main(["evaluate", "tanks", "--ply", str(tmp_path / "rec.ply"), "--gt", str(tmp_path / "gt.ply"),
                 "--tau", "0.3", "--voxel", "0.01", "--plot", str(tmp_path / "curve.png"),
                 "--json", str(tmp_path / "r.json")]) == 0
    assert "fscore" in capsys.readouterr().out
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["rows"][0]["recall"] == pytest.approx(21 / 40) and data["rows"][0]["precision"] == 1.0
    assert (tmp_path / "curve.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["evaluate", "tanks", "--ply", str(tmp_path / "missing.ply"),
                 "--gt", str(tmp_path / "gt.ply"), "--tau", "0.3"]) == 2
