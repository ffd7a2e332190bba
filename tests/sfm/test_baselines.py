import math

import numpy as np
import pytest

from dmvsnet.io import write_cam, write_pair
from dmvsnet.io.cams import CamFile
from dmvsnet.io.pair import ViewPair
from dmvsnet.sfm.baselines import baseline_summary, view_angles


def _scene(tmp_path, baseline, depth=100.0, f=500.0, width=640):
    (tmp_path / "cams").mkdir()
    for v, x in enumerate((0.0, baseline)):
        e = np.eye(4, dtype=np.float32)
        e[0, 3] = -x
        k = np.array([[f, 0, width / 2], [0, f, 240], [0, 0, 1]], np.float32)
        cam = CamFile(e, k, depth / 2, depth / 191)
        cam.num_depth, cam.depth_max = 192.0, depth * 2
        write_cam(tmp_path / "cams" / f"{v:08d}_cam.txt", cam)
    write_pair(tmp_path / "pair.txt", [ViewPair(0, [1], [1.0]), ViewPair(1, [0], [1.0])])
    return tmp_path


def test_angle_and_parallax_of_a_known_pair(tmp_path):
    scene = _scene(tmp_path, baseline=5.0)  # mid depth sqrt(50 * 200) = 100
    (ref, src, angle, parallax), _ = view_angles(scene)
    assert (ref, src) == (0, 1)
    assert angle == pytest.approx(math.degrees(math.atan(5.0 / 100.0)), rel=1e-4)
    assert parallax == pytest.approx(500 * 5.0 / 100.0, rel=1e-3)  # f b / z
    assert view_angles(scene, width=320)[0][3] == pytest.approx(parallax / 2, rel=1e-6)


@pytest.mark.parametrize("baseline, words", [(1.0, "close together"), (100.0, "far apart"), (15.0, None)])
def test_advice_says_when_the_spacing_limits_depth(tmp_path, baseline, words):
    advice = baseline_summary(_scene(tmp_path, baseline)).advice()
    if words is None:
        assert advice is None
    else:
        assert words in advice


def test_the_angle_is_taken_at_the_predicted_depth_where_the_maps_exist(tmp_path):
    from dmvsnet.io import write_pfm

    scene = _scene(tmp_path, baseline=5.0)  # the depth range's mid depth: 100
    maps = tmp_path / "depth_est"
    maps.mkdir()
    depth = np.full((48, 64), 50.0, np.float32)  # the surface at 50, where the range says 100
    depth[:4] = 0.0  # (holes do not count)
    write_pfm(maps / "00000000.pfm", depth)
    rows = view_angles(scene, depth_maps=maps)
    assert rows[0][2] == pytest.approx(math.degrees(math.atan(5.0 / 50.0)), rel=1e-4)
    assert rows[1][2] == pytest.approx(math.degrees(math.atan(5.0 / 100.0)), rel=1e-4)  # no map: the range
    assert baseline_summary(scene, depth_maps=maps).max_angle_deg == pytest.approx(rows[0][2])
