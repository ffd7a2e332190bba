"""Written layouts read back by the project's readers and by the reference loaders' logic."""
import re

import cv2
import numpy as np
import pytest
import scipy.io
from PIL import Image

from dmvsnet.synthetic import SynthOptions, generate_scene, write_dataset, write_dtu_test_scene
from dmvsnet.synthetic.cameras import dtu_raw_intrinsic, dtu_raw_layout
from dmvsnet.io import image_size, read_cam, read_image, read_pair, read_pfm, read_ply

TINY = SynthOptions.tiny()
SEED = 11


@pytest.fixture(scope="module")
def trees(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    return {
        "dtu-test": write_dataset(root / "test", TINY, "dtu-test", 2, SEED),
        "dtu-train": write_dataset(root / "train", TINY, "dtu-train", 2, SEED),
        "blendedmvs": write_dataset(root / "bmvs", TINY.replace(num_depth=128), "blendedmvs", 2, SEED),
    }


@pytest.fixture(scope="module")
def scan1():
    return generate_scene(TINY, SEED, scene_index=1, lights=[TINY.render_test_light])


def test_dtu_test_layout(trees, scan1):
    root = trees["dtu-test"]
    assert (root / "test.txt").read_text().split() == ["scan1", "scan2"]
    v = TINY.num_views
    pairs = read_pair(root / "scan1" / "pair.txt", existing_views=range(v))
    assert [p.ref for p in pairs] == list(range(v))
    assert [p.srcs for p in pairs] == [p.srcs for p in scan1.pairs]
    np.testing.assert_allclose(np.concatenate([p.scores for p in pairs]),
                               np.concatenate([p.scores for p in scan1.pairs]), rtol=1e-5)
    for i in range(v):
        img = read_image(root / "scan1" / "images" / f"{i:08d}.jpg")
        assert img.shape == (TINY.height, TINY.width, 3)
        assert np.abs(img - scan1.images[i, 0]).mean() < 0.02  # JPEG q95 of the rendered image
        cam = read_cam(root / "scan1" / "cams" / f"{i:08d}_cam.txt", require_depth_range=True)
        np.testing.assert_allclose(cam.intrinsic, scan1.cameras[i].intrinsic, rtol=1e-6)  # image resolution
        np.testing.assert_allclose(cam.extrinsic, scan1.cameras[i].extrinsic, rtol=1e-6, atol=1e-5)
        depth = read_pfm(root / "scan1" / "depth_gt" / f"{i:08d}.pfm")
        assert np.array_equal(depth, scan1.depths[i])
        z = depth[depth > 0]
        assert cam.depth_min < z.min() and cam.depth_min + 191 * cam.depth_interval > z.max()
        assert len((root / "scan1" / "cams" / f"{i:08d}_cam.txt").read_text().splitlines()[11].split()) == 2


def _reference_prepare(hr: np.ndarray, h: int, w: int) -> np.ndarray:
    """The reference DTU training loader: halve with nearest neighbour, then centre-crop."""
    hh, ww = hr.shape
    ds = cv2.resize(hr, (ww // 2, hh // 2), interpolation=cv2.INTER_NEAREST)
    sh, sw = (ds.shape[0] - h) // 2, (ds.shape[1] - w) // 2
    return ds[sh:sh + h, sw:sw + w]


def test_dtu_train_layout_matches_image_resolution_depth(trees, scan1):
    root = trees["dtu-train"]
    h, w, v = TINY.height, TINY.width, TINY.num_views
    raw = dtu_raw_layout(h, w)
    for i in range(v):
        for light in range(7):
            path = root / "Rectified" / "scan1_train" / f"rect_{i + 1:03d}_{light}_r5000.png"
            with Image.open(path) as im:
                assert im.mode == "RGB" and im.size == (w, h)
        hr = read_pfm(root / "Depths_raw" / "scan1" / f"depth_map_{i:04d}.pfm")
        assert hr.shape == (raw.raw_height, raw.raw_width)
        assert np.array_equal(_reference_prepare(hr, h, w), scan1.depths[i])
        with Image.open(root / "Depths_raw" / "scan1" / f"depth_visual_{i:04d}.png") as im:
            visual = np.array(im, dtype=np.float32)
        assert visual.shape == hr.shape and np.array_equal(visual > 10, hr > 0)
        mask = _reference_prepare((visual > 10).astype(np.float32), h, w)
        assert np.array_equal(mask > 0.5, scan1.depths[i] > 0)
        cam = read_cam(root / "Cameras" / "train" / f"{i:08d}_cam.txt", require_depth_range=True)
        K = scan1.cameras[i].intrinsic.copy()
        K[:2] /= 4  # DTU training cams describe the image downsampled 4x
        np.testing.assert_allclose(cam.intrinsic, K, rtol=1e-6)
    # One set of cams and one pair file for all scans: the rig is shared, ranges cover every scan.
    pairs = read_pair(root / "Cameras" / "pair.txt", existing_views=range(v))
    assert all(p.srcs for p in pairs)
    assert not (root / "Cameras" / "scan1").exists()
    for i in range(v):
        cam = read_cam(root / "Cameras" / "train" / f"{i:08d}_cam.txt")
        for scan in ("scan1", "scan2"):
            hr = read_pfm(root / "Depths_raw" / scan / f"depth_map_{i:04d}.pfm")
            z = _reference_prepare(hr, h, w)
            z = z[z > 0]
            assert cam.depth_min < z.min() and cam.depth_min + 191 * cam.depth_interval > z.max()
    assert (root / "train.txt").read_text().split() == ["scan1"]
    assert (root / "val.txt").read_text().split() == ["scan2"]


def test_raw_camera_sees_along_image_rays():
    h, w = 512, 640
    raw = dtu_raw_layout(h, w)
    assert (raw.raw_height, raw.raw_width, raw.start_h, raw.start_w) == (1200, 1600, 44, 80)
    K = np.array([[1446.0, 0, 331.6], [0, 1446.0, 265.6], [0, 0, 1]])
    Kr = dtu_raw_intrinsic(K, raw)
    x, y = np.array([0.0, 17.0, 639.0]), np.array([0.0, 300.0, 511.0])
    raw_pix = np.stack([2 * (x + raw.start_w), 2 * (y + raw.start_h), np.ones(3)])
    img_pix = np.stack([x, y, np.ones(3)])
    np.testing.assert_allclose(np.linalg.solve(Kr, raw_pix), np.linalg.solve(K, img_pix), atol=1e-12)


def test_blendedmvs_layout(trees):
    root = trees["blendedmvs"]
    ids = (root / "all_list.txt").read_text().split()
    assert len(ids) == 2 and all(re.fullmatch(r"[0-9a-f]{24}", i) for i in ids)
    assert (root / "training_list.txt").read_text().split() + \
        (root / "validation_list.txt").read_text().split() == ids
    for sid in ids:
        pairs = read_pair(root / sid / "cams" / "pair.txt", existing_views=range(TINY.num_views))
        assert len(pairs) == TINY.num_views
        for i in range(TINY.num_views):
            assert image_size(root / sid / "blended_images" / f"{i:08d}.jpg") == (TINY.height, TINY.width)
            cam = read_cam(root / sid / "cams" / f"{i:08d}_cam.txt", require_depth_range=True)
            assert cam.num_depth == 128
            assert cam.depth_max == pytest.approx(cam.depth_min + 127 * cam.depth_interval, rel=1e-9)
            depth = read_pfm(root / sid / "rendered_depth_maps" / f"{i:08d}.pfm")
            # The reference loader's mask: depth >= depth_min, exactly the pixels that see a surface.
            assert np.array_equal(depth >= cam.depth_min, depth > 0) and depth.max() < cam.depth_max
    # Every BlendedMVS scene has its own cameras.
    a = read_cam(root / ids[0] / "cams" / "00000000_cam.txt").extrinsic
    b = read_cam(root / ids[1] / "cams" / "00000000_cam.txt").extrinsic
    assert not np.allclose(a, b)


@pytest.mark.parametrize("layout", ["dtu-test", "dtu-train"])
def test_evaluation_assets(trees, layout):
    root = trees[layout]
    for scan in (1, 2):
        stl = read_ply(root / "Points" / "stl" / f"stl{scan:03d}_total.ply").points
        obs = scipy.io.loadmat(root / "ObsMask" / f"ObsMask{scan}_10.mat")
        mask, bb, res = obs["ObsMask"], obs["BB"], obs["Res"]
        assert mask.ndim == 3 and mask.dtype == np.uint8 and bb.shape == (2, 3) and res.shape == (1, 1)
        np.testing.assert_allclose(bb[1], bb[0] + (np.array(mask.shape) - 1) * res[0, 0])
        # The evaluator's indexing (MATLAB round((Q - BB(1,:)) / Res) + 1, here 0-based): STL is observed.
        idx = np.rint((stl - bb[0]) / res[0, 0]).astype(int)
        assert np.all((idx >= 0) & (idx < mask.shape))
        assert mask[idx[:, 0], idx[:, 1], idx[:, 2]].mean() > 0.99
        # Deep under the ground nothing is observed; a good share of the box is.
        below = np.rint((-TINY.obs_margin - 2 * res[0, 0] - bb[0, 2]) / res[0, 0]).astype(int)
        if below >= 0:
            assert not mask[:, :, :below + 1].any()
        assert 0.2 < mask.mean() < 1.0
        P = scipy.io.loadmat(root / "ObsMask" / f"Plane{scan}.mat")["P"]
        assert P.shape == (4, 1)
        side = np.concatenate([stl, np.ones((len(stl), 1))], axis=1) @ P[:, 0]
        ground = stl[:, 2] == 0
        assert ground.sum() > 1000 and (~ground).sum() > 1000
        assert np.all(side[stl[:, 2] > TINY.plane_offset + 1e-3] > 0)  # objects above the plane
        assert np.all(side[ground] < 0)  # the ground itself is excluded, like DTU's table


def test_dtu_test_scene_helper(tmp_path):
    opts = TINY.replace(num_views=4)
    scan = write_dtu_test_scene(tmp_path, opts, seed=2, scan_id=7)
    assert scan == tmp_path / "scan7"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ObsMask", "Points", "scan7"]
    assert (tmp_path / "Points" / "stl" / "stl007_total.ply").is_file()
    write_dtu_test_scene(tmp_path, opts, seed=2, scan_id=8)  # merges beside scan7
    assert (tmp_path / "ObsMask" / "ObsMask8_10.mat").is_file() and (tmp_path / "scan7").is_dir()
    ref = generate_scene(opts, seed=2, scene_index=7, lights=())
    assert np.array_equal(read_pfm(scan / "depth_gt" / "00000002.pfm"), ref.depths[2])


def test_written_bytes_are_deterministic(tmp_path):
    opts = TINY.replace(num_views=3)
    a = write_dataset(tmp_path / "a", opts, "dtu-test", 1, seed=4)
    b = write_dataset(tmp_path / "b", opts, "dtu-test", 1, seed=4)
    c = write_dataset(tmp_path / "c", opts, "dtu-test", 1, seed=5)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) == 3 * 3 + 2 + 3 + 1  # images, depths, cams; pair, list; stl, 2 mats; the record
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for f in files:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    differ = [f for f in files if (a / f).read_bytes() != (c / f).read_bytes()]
    assert len(differ) >= len(files) - 1 - 2  # but the record (of the same names) and, at most, a list file
