"""The Python API on arrays and on a scene folder: the README's example runs as written, and its
depth equals what `dmvsnet predict` computes for the same views."""
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dmvsnet
from dmvsnet.synthetic.plane_scene import write_plane_scene
from dmvsnet.io import read_cam, read_image, read_pair, read_pfm, read_ply

ROOT = Path(__file__).resolve().parents[1]


def test_import_is_light():
    code = "import sys, dmvsnet; print(dmvsnet.__version__, 'torch' in sys.modules)"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == [dmvsnet.__version__, "False"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    # sides that are not multiples of 32: predict resizes the views and scales their intrinsics
    return write_plane_scene(tmp_path_factory.mktemp("api") / "plane", (100, 140), views=4)


@pytest.fixture(scope="module")
def model():
    return dmvsnet.load_model()


def test_arrays_give_exactly_what_predict_writes_for_the_folder(scene, model, tmp_path):
    result = dmvsnet.predict_folder(model, scene, tmp_path, num_views=4)
    assert result.predicted == 4 and result.size == (96, 128)
    written = tmp_path / "plane"
    for pair in read_pair(scene / "pair.txt"):
        views = [pair.ref] + pair.srcs[:3]  # the order predict takes them in
        images = [read_image(scene / "images" / f"{v:08d}.jpg") for v in views]
        cams = [read_cam(scene / "cams" / f"{v:08d}_cam.txt") for v in views]
        ref = cams[0]
        depth_range = (ref.depth_min, ref.depth_min + ref.num_depth * ref.depth_interval)  # as stated
        out = dmvsnet.predict(model, images, [c.intrinsic for c in cams], [c.extrinsic for c in cams],
                              depth_range)
        assert out.depth.shape == out.confidence.shape == (96, 128)
        name = f"{pair.ref:08d}"
        np.testing.assert_array_equal(out.depth, read_pfm(written / "depth_est" / f"{name}.pfm"))
        np.testing.assert_array_equal(out.confidence, read_pfm(written / "confidence" / f"{name}.pfm"))
        cam = read_cam(written / "cams" / f"{name}_cam.txt")  # the camera at the depth map's size
        np.testing.assert_array_equal(out.intrinsics, cam.intrinsic)
    cloud = dmvsnet.fuse(scene, written, tmp_path / "plane.ply", min_views=2)
    # the cloud the API returns is the one written (its size depends on the shipped weights)
    assert len(cloud.cloud.points) > 100
    np.testing.assert_array_equal(read_ply(tmp_path / "plane.ply").points, cloud.cloud.points)


def test_bad_arrays_are_refused(model):
    image = np.zeros((64, 64, 3), np.uint8)
    k, e = np.eye(3), np.eye(4)
    with pytest.raises(dmvsnet.DMVSNetError, match="at least 2"):
        dmvsnet.predict(model, [image], [k], [e], (1, 2))
    with pytest.raises(dmvsnet.DMVSNetError, match="0 < near < far"):
        dmvsnet.predict(model, [image, image], [k, k], [e, e], (5, 2))
    with pytest.raises(dmvsnet.DMVSNetError, match="differ in size"):
        dmvsnet.predict(model, [image, image[:32]], [k, k], [e, e], (1, 2))


def test_readme_example_runs(tmp_path):
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(import dmvsnet\n.*?)```", readme, re.S)
    assert block, "the README's Python example"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 12
    write_plane_scene(tmp_path / "scene", (96, 128), views=4)
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True, timeout=300,
                   env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)})
    assert (tmp_path / "scene.ply").is_file()
