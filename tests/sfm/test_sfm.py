"""Structure from motion on rendered photos of a synthetic scene with known cameras and surface."""
import dataclasses
import shutil

import cv2
import numpy as np
import pycolmap
import pytest
from PIL import Image
from scipy.spatial import cKDTree

from dmvsnet.cli.main import main
from dmvsnet.io.image_names import read_image_names
from dmvsnet.pipeline.out_record import RECORD
from dmvsnet.pipeline.whole_out import check_replaceable
from dmvsnet.sfm.scene_layout import SFM_SCENE
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.sfm.mapping import SfmOptions, run_sfm
from dmvsnet.synthetic import SynthOptions, generate_scene
from dmvsnet.fusion import FusionOptions, fuse_scene
from support.similarity import apply_similarity, rotation_angle_deg, umeyama
from dmvsnet.io import read_cam, read_image, read_ply, write_cam, write_image, write_pfm
from dmvsnet.io.images import to_uint8

NUM_VIEWS = 12
# A DTU-like cap narrowed so that 12 views overlap well (the full 100 degree cap needs DTU's 49).
SYNTH = SynthOptions.dtu(height=480, width=640, num_views=NUM_VIEWS, num_lights=1, test_light=0,
                         eval_assets=False, azimuth_span=60.0, elevation=(25.0, 45.0))
# Fewer features than the default 8192: matching stays quick, and a rendered scene has plenty.
SFM = dataclasses.replace(SfmOptions.synthetic(), num_threads=1, max_num_features=1500)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The rendered scene and its photos as PNG files (named by view index)."""
    scene = generate_scene(SYNTH, seed=0)
    folder = tmp_path_factory.mktemp("synthetic") / "photos"
    folder.mkdir()
    for v in range(NUM_VIEWS):
        write_image(folder / f"view_{v:02d}.png", scene.images[v, 0])
    return scene, folder


@pytest.fixture(scope="module")
def sfm_scene(synthetic, tmp_path_factory):
    """``run_sfm`` (synthetic preset, one thread) on the photos."""
    out = tmp_path_factory.mktemp("sfm") / "scan"
    return out, run_sfm(synthetic[1], out, SFM)


def centre(cam):
    return -np.float64(cam.extrinsic[:3, :3]).T @ np.float64(cam.extrinsic[:3, 3])


def align_to_truth(scene_dir, truth_scene):
    """Scene cams, true cameras in the same order, and ``(s, R, t)`` with world_true = s R world_est + t."""
    names = read_image_names(scene_dir)
    cams = [read_cam(scene_dir / "cams" / f"{v:08d}_cam.txt", require_depth_range=True)
            for v in range(len(names))]
    truth = [truth_scene.cameras[int(n[5:7])] for n in names]
    sim = umeyama(np.array([centre(c) for c in cams]), np.array([c.center for c in truth]))
    return names, cams, truth, sim


def assert_true_poses(scene_dir, truth_scene):
    """The scene's cameras, mapped by the best similarity, on the true ones: centres within 1 % of the
    scene's size, orientations within a degree, the true intrinsics."""
    names, cams, truth, (s, R, t) = align_to_truth(scene_dir, truth_scene)
    true_c = np.array([c.center for c in truth])
    scene_size = np.linalg.norm(np.ptp(np.vstack([true_c, truth_scene.bounds]), axis=0))
    est_c = np.array([centre(c) for c in cams])
    centre_err = np.linalg.norm(apply_similarity(s, R, t, est_c) - true_c, axis=1)
    # world_true = s R world_est + t, so cam_from_world_true = cam_from_world_est R^T
    angles = [rotation_angle_deg(np.float64(c.extrinsic[:3, :3]) @ R.T @ tc.rotation.T)
              for c, tc in zip(cams, truth)]
    print(f"max centre error {centre_err.max():.3f} mm of scene size {scene_size:.0f} mm, max rotation "
          f"error {max(angles):.3f} deg, focal {cams[0].intrinsic[0, 0]:.1f} "
          f"(true {truth[0].intrinsic[0, 0]})")
    assert centre_err.max() < 0.01 * scene_size, (centre_err, scene_size)
    assert max(angles) < 1.0, angles
    np.testing.assert_allclose(cams[0].intrinsic, truth[0].intrinsic, rtol=0.01, atol=2.0)
    return names, cams, s


def test_recovered_cameras_match_the_true_ones(synthetic, sfm_scene):
    scene, _ = synthetic
    out, result = sfm_scene
    assert result.unregistered == [] and result.matcher == "exhaustive" and result.skipped == []
    assert pycolmap.Reconstruction(result.sparse_dir).num_reg_images() == NUM_VIEWS
    # the cameras were refined on dense correspondences, and say so
    flow = result.flow
    # (thousands: only corners of at least FlowSettings.quality of the strongest are tracked)
    assert flow.kept and flow.matches > 5000 and flow.error_after < flow.error_before
    assert "refined on" in result.cameras_text()
    # how well the photos pin the focal length down is measured and said
    assert flow.focal is not None and flow.focal.describe() in result.cameras_text()
    names, cams, s = assert_true_poses(out, scene)
    assert names == [f"view_{v:02d}.png" for v in range(NUM_VIEWS)]
    for v, (c, n) in enumerate(zip(cams, names)):
        z = scene.depths[int(n[5:7])]
        lo, hi = np.percentile(z[z > 0], [1, 99])
        d_min, d_max = np.array([c.depth_min, c.depth_min + 191 * c.depth_interval]) * s
        assert d_min <= lo and hi <= d_max, (v, d_min, d_max, lo, hi)


def save_as_phone_would(folder, v, image):
    """View ``v`` in one of four forms a photo folder mixes: a JPEG stored on its side with EXIF
    orientation 6 or 8 (a camera held upright), a WebP, a 16-bit PNG. Returns its name."""
    kind = v % 4
    if kind < 2:
        exif = Image.Exif()
        exif[274] = (6, 8)[kind]  # 6: shown turned clockwise, so stored turned counter-clockwise
        stored = np.ascontiguousarray(np.rot90(image, k=(1, -1)[kind]))
        Image.fromarray(stored).save(folder / f"view_{v:02d}.jpg", exif=exif, quality=95)
        return f"view_{v:02d}.jpg"
    if kind == 2:
        Image.fromarray(image).save(folder / f"view_{v:02d}.webp", lossless=True)
        return f"view_{v:02d}.webp"
    cv2.imwrite(str(folder / f"view_{v:02d}.png"), image[..., ::-1].astype(np.uint16) * 257)
    return f"view_{v:02d}.png"


def test_the_photos_are_mapped_again_and_the_model_that_explains_their_tracks_is_kept(sfm_scene):
    _, result = sfm_scene
    choice = result.mapping
    # a well-spread rendered set: the second run finds the first's model again, and mapping stops
    assert choice is not None and len(choice.costs) == 2, choice
    assert choice.costs[choice.kept] == min(choice.costs)
    assert choice.costs[choice.kept] < 1.0 and choice.tracks > 5000  # (px^2: sub-pixel tracks)
    assert choice.describe() in result.cameras_text()


def test_turned_jpegs_webp_and_16_bit_photos_give_the_true_cameras(synthetic, tmp_path):
    """SfM on the photos as a phone's folder holds them reads each upright and at 8 bits: the same
    cameras as from the plain PNGs, the scene's images upright; the stray file is reported."""
    scene, _ = synthetic
    photos = tmp_path / "photos"
    photos.mkdir()
    true_images = [to_uint8(scene.images[v, 0]) for v in range(NUM_VIEWS)]
    names = [save_as_phone_would(photos, v, true_images[v]) for v in range(NUM_VIEWS)]
    (photos / "notes.txt").write_text("shot at noon")
    result = run_sfm(photos, tmp_path / "scan", SFM)
    assert result.photos == sorted(names) and result.unregistered == []
    assert result.skipped == [("notes.txt", "not an image format read here (.txt)")]
    written, _, _ = assert_true_poses(tmp_path / "scan", scene)
    for v, name in enumerate(written):
        got = read_image(tmp_path / "scan" / "images" / f"{v:08d}.jpg") * 255
        assert np.abs(got - true_images[int(name[5:7])]).mean() < 3, name  # upright, not clipped


def test_true_depths_fuse_onto_the_true_surface(synthetic, sfm_scene, tmp_path):
    """The scene's cams and pairs agree with fusion: the true depths in the scene's units, fused, land
    on the true surface once mapped back by the similarity."""
    scene, _ = synthetic
    out, _ = sfm_scene
    names, cams, _, (s, R, t) = align_to_truth(out, scene)
    pred = tmp_path / "depths" / "scan"
    for sub in ("depth_est", "confidence", "cams", "images"):
        (pred / sub).mkdir(parents=True)
    for v, n in enumerate(names):
        z = scene.depths[int(n[5:7])] / s
        write_pfm(pred / "depth_est" / f"{v:08d}.pfm", z.astype(np.float32))
        write_pfm(pred / "confidence" / f"{v:08d}.pfm", (z > 0).astype(np.float32))
        write_cam(pred / "cams" / f"{v:08d}_cam.txt", cams[v])
        shutil.copy(out / "images" / f"{v:08d}.jpg", pred / "images" / f"{v:08d}.jpg")
    options = FusionOptions.dtu(conf=(0.0, 0.0, 0.5), min_views=2, max_src_views=4)
    result = fuse_scene(out / "pair.txt", pred, None, options, progress=False)
    points = apply_similarity(s, R, t, result.cloud.points.astype(np.float64))
    lo, hi = scene.bounds
    points = points[np.all((points > lo) & (points < hi), axis=1)]  # where the truth is sampled
    # Distance to dense samples of the true surface (0.5 mm apart: adds up to ~0.35 mm by itself).
    dist, _ = cKDTree(scene.sample_surface(spacing=0.5, visible_only=False)).query(points)
    print(f"{len(points)} fused points in the object box: distance to the true surface median "
          f"{np.median(dist):.3f} mm, 95% {np.percentile(dist, 95):.3f} mm")
    assert len(points) > 0.5 * NUM_VIEWS * 480 * 640 * np.mean(scene.depths > 0) * 0.3
    # (the cameras' own error sets these figures: 0.49-0.80 mm median as the flow refinement's corner
    # threshold went from 0.001 to 0.05 of the strongest; a wrong scale, axis or view is tens of mm)
    assert np.median(dist) < 0.9 and np.percentile(dist, 95) < 2.0


def test_predict_and_fuse_run_on_the_scene(sfm_scene, parity_dir, tmp_path):
    """`dmvsnet predict` and `dmvsnet fuse` take the scene unchanged (random weights: no accuracy)."""
    out, _ = sfm_scene
    assert main(["-q", "predict", "--data", str(out), "--out", str(tmp_path / "pred"), "--checkpoint",
                 str(parity_dir / "checkpoint.ckpt"), "--num-views", "3", "--max-h", "128", "--max-w", "160",
                 "--threads", "1"]) == 0
    assert len(list((tmp_path / "pred" / "scan" / "depth_est").glob("*.pfm"))) == NUM_VIEWS
    assert main(["-q", "fuse", "--data", str(out.parent), "--depths", str(tmp_path / "pred"), "--out",
                 str(tmp_path / "ply"), "--conf", "0.0", "--min-views", "1"]) == 0
    assert len(read_ply(tmp_path / "ply" / "scan.ply")) > 0


def test_cli_photos_preset_undistorts_and_the_scene_loads(synthetic, tmp_path, capsys):
    """The default preset (radial distortion, undistorted on import) on the lower two rows (8 photos)."""
    photos = tmp_path / "photos"
    photos.mkdir()
    for v in range(8):
        shutil.copy(synthetic[1] / f"view_{v:02d}.png", photos)
    assert main(["sfm", "--images", str(photos), "--out", str(tmp_path / "scene"), "--threads", "1",
                 "--max-features", "1500", "--max-size", "320"]) == 0
    out = capsys.readouterr().out
    assert "8 of 8 placed" in out and "(undistorted)" in out
    cams = [read_cam(p) for p in sorted((tmp_path / "scene" / "cams").iterdir())]
    assert len(cams) == 8 and (tmp_path / "scene" / "sparse" / "points3D.bin").is_file()
    # SfM units are arbitrary: scaled so the median point depth is DTU-like (the cameras are ~600 away).
    assert 300 < np.median([c.depth_min for c in cams]) < 650
    loaded = MVSFolderScene(tmp_path / "scene", num_views=3, max_h=256, max_w=320)
    sample = loaded.load(loaded.pairs[0])
    assert sample.images.shape[0] == 3 and np.isfinite(sample.planes).all()


def test_overwrite_replaces_a_scene_sfm_wrote_also_one_of_an_earlier_version(synthetic, sfm_scene, tmp_path):
    """What run_sfm writes is what --overwrite takes for its own: recorded, and (without the record, as
    an earlier version left it) by the names of its files; the rerun replaces it."""
    out = tmp_path / "scan"
    shutil.copytree(sfm_scene[0], out)
    check_replaceable(out, SFM_SCENE)
    (out / RECORD).unlink()
    check_replaceable(out, SFM_SCENE)  # an earlier version's scene, sparse/ of this pycolmap included
    (out / "pair.txt").write_text("the old poses")
    photos = tmp_path / "photos"
    photos.mkdir()
    for v in range(8):
        shutil.copy(synthetic[1] / f"view_{v:02d}.png", photos)
    assert main(["-q", "sfm", "--images", str(photos), "--out", str(out), "--overwrite", "--preset",
                 "synthetic", "--threads", "1", "--max-features", "1500", "--max-size", "320"]) == 0
    assert len(read_image_names(out)) == 8 and (out / RECORD).is_file()
    assert len((out / "pair.txt").read_text().split()) > 8



def test_flow_refinement_fits_at_most_its_budget_of_correspondences(synthetic, sfm_scene):
    from dmvsnet.sfm.flow_refinement import refine_with_flow

    _, result = sfm_scene
    rec = pycolmap.Reconstruction(result.sparse_dir)
    refined, info = refine_with_flow(rec, synthetic[1], max_matches=3000)
    assert info.pairs >= NUM_VIEWS and info.matches <= max(3000, 500 * info.pairs)
    assert info.matches < 0.5 * result.flow.matches
    assert refined is not rec or not info.kept  # (a copy when kept: the model given is left as it was)
