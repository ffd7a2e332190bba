"""COLMAP model -> MVSNet scene, on models built in code and written as real binary/text COLMAP files."""
import numpy as np
import pycolmap
import pytest
from support.colmap_models import ModelSpec, build_model, ring_cameras, ring_spec, write_images, write_model
from scipy.ndimage import map_coordinates

from dmvsnet.cli.main import main
from dmvsnet.sfm.colmap_import import ImportOptions, import_colmap
from dmvsnet.io.image_names import LEGACY_NAMES_FILE, NAMES_FILE, read_image_names
from dmvsnet.pipeline.out_record import RECORD
from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.io import image_size, read_cam, read_image, read_pair


VGA_HALF = ("PINHOLE", 320, 240, (500.0, 500.0, 160.0, 120.0))


def five_views(cameras, seen_counts=(400, 300, 200, 100, 50)):
    return ModelSpec(["a.png", "b.png", "c.png", "d.png", "e.png"], ring_cameras(), cameras, seen_counts)


@pytest.fixture
def ring(tmp_path):
    spec = ring_spec()
    rec = build_model(spec)
    images = write_images(spec, tmp_path / "images")
    return spec, rec, images


def scene_files(scene):
    return {p.relative_to(scene).as_posix(): p.read_bytes() for p in sorted(scene.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("binary", [True, False], ids=["bin", "txt"])
def test_cams_are_the_models_cameras(tmp_path, ring, binary):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse", binary=binary)
    result = import_colmap(model, tmp_path / "images", tmp_path / "scene")
    assert result.image_names == ["a.png", "b.jpg", "c.png", "d.jpg", "e.png"]
    assert read_image_names(tmp_path / "scene") == result.image_names
    for v, name in enumerate(result.image_names):
        cam = read_cam(tmp_path / "scene" / "cams" / f"{v:08d}_cam.txt", require_depth_range=True)
        im = rec.find_image_with_name(name)
        fx, fy, cx, cy = rec.cameras[im.camera_id].params
        np.testing.assert_array_equal(cam.extrinsic[:3], np.float32(im.cam_from_world().matrix()))
        np.testing.assert_array_equal(cam.extrinsic[3], [0, 0, 0, 1])
        # COLMAP's pixel centres are at +0.5, dmvsnet's at integers.
        expected = np.float32([[fx, 0, cx - 0.5], [0, fy, cy - 0.5], [0, 0, 1]])
        np.testing.assert_array_equal(cam.intrinsic, expected)


def test_binary_and_text_models_give_the_same_scene(tmp_path, ring):
    _, rec, _ = ring
    import_colmap(write_model(rec, tmp_path / "bin"), tmp_path / "images", tmp_path / "s1")
    import_colmap(write_model(rec, tmp_path / "txt", binary=False), tmp_path / "images", tmp_path / "s2")
    a, b = scene_files(tmp_path / "s1"), scene_files(tmp_path / "s2")
    assert sorted(a) == sorted(b) and len(a) == 5 + 5 + 2 + 1  # and the record of the files written
    for key in a:
        if key.startswith("images/") or key == NAMES_FILE:
            assert a[key] == b[key], key
    # Text models hold poses to 17 significant digits, so numbers agree closely, not bit for bit.
    for v in range(5):
        ca, cb = (read_cam(tmp_path / s / "cams" / f"{v:08d}_cam.txt") for s in ("s1", "s2"))
        np.testing.assert_allclose(ca.extrinsic, cb.extrinsic, atol=1e-6)
        np.testing.assert_array_equal(ca.intrinsic, cb.intrinsic)
        assert ca.depth_min == pytest.approx(cb.depth_min, rel=1e-9)
    pa, pb = (read_pair(tmp_path / s / "pair.txt") for s in ("s1", "s2"))
    assert [p.srcs for p in pa] == [p.srcs for p in pb]
    np.testing.assert_allclose([p.scores for p in pa], [p.scores for p in pb], rtol=1e-9)


def test_projection_matches_colmap(tmp_path, ring):
    """A sparse point projects through the written K, E where COLMAP projects it, minus half a pixel."""
    _, rec, _ = ring
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    xyz = np.array([p.xyz for p in rec.points3D.values()])[:20]
    for v, name in enumerate(result.image_names):
        cam = read_cam(tmp_path / "scene" / "cams" / f"{v:08d}_cam.txt")
        x = (xyz @ np.float64(cam.extrinsic[:3, :3]).T + cam.extrinsic[:3, 3]) @ np.float64(cam.intrinsic).T
        ours = x[:, :2] / x[:, 2:]
        theirs = np.array([rec.find_image_with_name(name).project_point(p) for p in xyz])
        np.testing.assert_allclose(ours, theirs - 0.5, atol=1e-3)


def test_depth_ranges_cover_the_points_each_view_sees(tmp_path, ring):
    _, rec, _ = ring
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    for v, name in enumerate(result.image_names):
        cam = read_cam(tmp_path / "scene" / "cams" / f"{v:08d}_cam.txt", require_depth_range=True)
        im = rec.find_image_with_name(name)
        seen = np.array([rec.points3D[p.point3D_id].xyz for p in im.points2D if p.has_point3D()])
        z = (seen @ im.cam_from_world().matrix()[:, :3].T + im.cam_from_world().matrix()[:, 3])[:, 2]
        depth_max = cam.depth_min + cam.depth_interval * 191
        assert cam.depth_min <= z.min() and z.max() <= depth_max
        assert depth_max - cam.depth_min < 3 * (z.max() - z.min()) + 0.6 * z.max()  # not absurdly wide
        assert result.depth_ranges[v, 0] == pytest.approx(cam.depth_min)


def test_pairs_rank_views_sharing_more_points_higher(tmp_path, ring):
    _, rec, _ = ring
    import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    pairs = read_pair(tmp_path / "scene" / "pair.txt", existing_views=range(5))
    assert [p.ref for p in pairs] == [0, 1, 2, 3, 4]
    # e (view 4) sees everything: d shares 300 points, c 200, b 100, a 50, all at ~5 degrees.
    assert pairs[4].srcs == [3, 2, 1, 0]
    assert pairs[4].scores == sorted(pairs[4].scores, reverse=True) and pairs[4].scores[-1] > 0
    assert all(len(p.srcs) == 4 and p.ref not in p.srcs for p in pairs)


def test_images_are_written_as_jpg_at_model_size(tmp_path, ring):
    _, rec, images = ring
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    for v, name in enumerate(result.image_names):
        out = tmp_path / "scene" / "images" / f"{v:08d}.jpg"
        assert image_size(out) == (240, 320)
        if name.endswith(".jpg"):  # copied untouched
            assert out.read_bytes() == (tmp_path / "images" / name).read_bytes()
        err = np.abs(read_image(out) * 255 - images[name]).mean()
        assert err < 2.0, (name, err)


def test_non_pinhole_cameras_are_undistorted(tmp_path):
    """SIMPLE_RADIAL views: written pixels where a point projects match the source pixels where the
    distorted camera projects it."""
    spec = ring_spec(model="SIMPLE_RADIAL", params=(500.0, 160.0, 120.0, -0.08))
    rec = build_model(spec)
    images = write_images(spec, tmp_path / "images")
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    assert result.undistorted
    grid = np.stack(np.meshgrid(np.linspace(-80, 80, 9), np.linspace(-80, 80, 9), [0.0]), -1).reshape(-1, 3)
    for v, name in enumerate(result.image_names):
        cam = read_cam(tmp_path / "scene" / "cams" / f"{v:08d}_cam.txt")
        out = read_image(tmp_path / "scene" / "images" / f"{v:08d}.jpg") * 255
        x = (grid @ np.float64(cam.extrinsic[:3, :3]).T + cam.extrinsic[:3, 3]) @ np.float64(cam.intrinsic).T
        u, w = x[:, 0] / x[:, 2], x[:, 1] / x[:, 2]
        src = np.array([rec.find_image_with_name(name).project_point(p) for p in grid]) - 0.5
        for c in range(3):
            ours = map_coordinates(out[..., c], [w, u], order=1)
            theirs = map_coordinates(images[name][..., c].astype(float), [src[:, 1], src[:, 0]], order=1)
            assert np.abs(ours - theirs).mean() < 3.0, (name, c)
        assert out.shape[:2] == result.size


def test_sizes_of_one_shape_are_resized_to_one(tmp_path):
    spec = five_views([VGA_HALF] * 4 + [("PINHOLE", 640, 480, (1000.0, 1000.0, 320.0, 240.0))])
    rec = build_model(spec)
    write_images(spec, tmp_path / "images")
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    assert result.size == (240, 320)
    cam = read_cam(tmp_path / "scene" / "cams" / "00000004_cam.txt")
    # 640x480 -> 320x240: f halves, corner-origin principal point halves, then -0.5.
    np.testing.assert_allclose(cam.intrinsic, [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]])
    assert image_size(tmp_path / "scene" / "images" / "00000004.jpg") == (240, 320)


def test_max_size_shrinks_with_intrinsics(tmp_path, ring):
    _, rec, _ = ring
    import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene",
                  ImportOptions(max_size=160))
    cam = read_cam(tmp_path / "scene" / "cams" / "00000000_cam.txt")
    np.testing.assert_allclose(cam.intrinsic, [[250, 0, 79.5], [0, 255, 59.5], [0, 0, 1]])
    assert image_size(tmp_path / "scene" / "images" / "00000000.jpg") == (120, 160)


def test_portrait_and_landscape_are_refused(tmp_path):
    spec = five_views([VGA_HALF] * 4 + [("PINHOLE", 240, 320, (500.0, 500.0, 120.0, 160.0))])
    write_images(spec, tmp_path / "images")
    model = write_model(build_model(spec), tmp_path / "sparse")
    with pytest.raises(DMVSNetError, match=r"different shapes: 320x240 \(4: .*240x320 \(1: e.png\)"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["images", "sparse"]


def test_spherical_camera_is_refused(tmp_path):
    spec = five_views([("EQUIRECTANGULAR", 640, 320, ())] * 5, [0] * 5)
    # No points or keypoints: the import must stop at the camera model before it needs them.
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera.create_from_model_name(1, "EQUIRECTANGULAR", 1.0, 640, 320)
    rec.add_camera_with_trivial_rig(cam)
    for i, (name, pose) in enumerate(zip(spec.names, spec.poses)):
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, keypoints=np.zeros((0, 2)), camera_id=1,
                                                        image_id=i + 1), pycolmap.Rigid3d(pose))
    write_images(spec, tmp_path / "images")
    with pytest.raises(DMVSNetError, match="EQUIRECTANGULAR, which has no pinhole equivalent"):
        import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    assert not (tmp_path / "scene").exists()


def test_bad_inputs_name_what_is_wrong(tmp_path, ring):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FormatError, match="empty: not a COLMAP sparse model"):
        import_colmap(tmp_path / "empty", tmp_path / "images", tmp_path / "scene")
    with pytest.raises(DMVSNetError, match="no such folder"):
        import_colmap(tmp_path / "nothere", tmp_path / "images", tmp_path / "scene")
    (tmp_path / "images" / "c.png").unlink()
    with pytest.raises(FormatError, match=r"c.png: image 'c.png' of the model is missing"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene")
    (tmp_path / "images" / "c.png").write_bytes(b"not an image")
    with pytest.raises(FormatError, match="c.png: not a readable image"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene")
    (model / "points3D.bin").write_bytes((model / "points3D.bin").read_bytes()[:1000])
    with pytest.raises(FormatError, match=r"points3D.bin: truncated: 1000 bytes cannot hold the 300 records"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene")
    text = write_model(rec, tmp_path / "text", binary=False)
    (text / "cameras.txt").write_text("1 PINHOLE 320 240 500 abc\n")
    with pytest.raises(FormatError, match="text: cannot read the COLMAP model"):
        import_colmap(text, tmp_path / "images", tmp_path / "scene")
    assert not (tmp_path / "scene").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary leftovers


def test_wrongly_sized_image_is_refused(tmp_path, ring):
    _, rec, images = ring
    from PIL import Image
    Image.fromarray(images["b.jpg"][::2, ::2]).save(tmp_path / "images" / "b.jpg")
    with pytest.raises(FormatError, match=r"b.jpg: is 160x120 but its camera in the model is 320x240"):
        import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")


def test_existing_output_needs_overwrite_which_refuses_a_folder_of_other_files(tmp_path, ring):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse")
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "keep.txt").write_text("mine")
    with pytest.raises(DMVSNetError, match="already exists"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene")
    with pytest.raises(DMVSNetError, match=r"scene: holds 1 entry `dmvsnet import-colmap` did not write "
                                           r"\(keep.txt\); --overwrite replaces only a folder"):
        import_colmap(model, tmp_path / "images", tmp_path / "scene", ImportOptions(overwrite=True))
    assert [p.name for p in (tmp_path / "scene").iterdir()] == ["keep.txt"]
    assert (tmp_path / "scene" / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("earlier", [False, True], ids=["recorded", "earlier-version"])
def test_overwrite_replaces_a_scene_it_wrote(tmp_path, ring, earlier):
    _, rec, _ = ring
    model, scene = write_model(rec, tmp_path / "sparse"), tmp_path / "scene"
    import_colmap(model, tmp_path / "images", scene)
    (scene / "pair.txt").write_text("the old poses")
    if earlier:  # a scene of a version before the record: its files are named as this one names them
        (scene / RECORD).unlink()
        (scene / NAMES_FILE).rename(scene / LEGACY_NAMES_FILE)
    import_colmap(model, tmp_path / "images", scene, ImportOptions(overwrite=True, max_size=100))
    assert len(read_pair(scene / "pair.txt")) == 5 and image_size(scene / "images/00000000.jpg") == (75, 100)
    assert not (scene / LEGACY_NAMES_FILE).exists() and (scene / RECORD).is_file()


def test_cli_refuses_an_out_holding_the_images_or_foreign_files(tmp_path, ring, caplog):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse")
    before = scene_files(tmp_path)
    for out, message in ((tmp_path, "--out holds the --images input"),
                         (tmp_path / "images", "--out is the --images input"),
                         (tmp_path / "sparse", "--out is the --model input")):
        argv = ["import-colmap", "--model", str(model), "--images", str(tmp_path / "images"),
                "--out", str(out), "--overwrite"]
        assert main(argv) == 2
        assert message in caplog.text
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("mine")
    assert main(argv[:-2] + [str(tmp_path / "mine"), "--overwrite"]) == 2
    assert "mine: holds 1 entry `dmvsnet import-colmap` did not write (thesis.tex)" in caplog.text
    assert scene_files(tmp_path) == {**before, "mine/thesis.tex": b"mine"}


def test_cli_import_colmap(tmp_path, ring, capsys):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse", binary=False)
    argv = ["import-colmap", "--model", str(model), "--images", str(tmp_path / "images"),
            "--out", str(tmp_path / "scene")]
    assert main(argv) == 0
    assert "5 views" in capsys.readouterr().out
    assert len(list((tmp_path / "scene" / "cams").iterdir())) == 5
    assert main(argv) == 2  # exists: refused, logged
    assert main(argv[:-1] + [str(tmp_path / "s2"), "--max-size", "100"]) == 0
    assert image_size(tmp_path / "s2" / "images" / "00000000.jpg") == (75, 100)


def test_views_observing_few_points_are_left_out(tmp_path, caplog):
    spec = five_views([VGA_HALF] * 5, [400, 300, 200, 100, 5])
    rec = build_model(spec)
    write_images(spec, tmp_path / "images")
    result = import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    assert result.image_names == ["a.png", "b.png", "c.png", "d.png"]
    assert "fewer than 10 sparse points: e.png" in caplog.text
    assert sorted(p.name for p in (tmp_path / "scene" / "cams").iterdir())[-1] == "00000003_cam.txt"


def test_median_depth_scales_the_world(tmp_path, ring):
    _, rec, _ = ring
    model = write_model(rec, tmp_path / "sparse")
    plain = import_colmap(model, tmp_path / "images", tmp_path / "s1")
    scaled = import_colmap(model, tmp_path / "images", tmp_path / "s2", ImportOptions(median_depth=60.0))
    # Every view sees the points around the origin from 600 away: the factor is close to 1/10.
    assert scaled.world_scale == pytest.approx(0.1, rel=0.05)
    np.testing.assert_allclose(scaled.depth_ranges, plain.depth_ranges * scaled.world_scale, rtol=1e-9)
    for v in range(5):
        a, b = (read_cam(tmp_path / s / "cams" / f"{v:08d}_cam.txt") for s in ("s1", "s2"))
        np.testing.assert_allclose(b.extrinsic[:3, :3], a.extrinsic[:3, :3], atol=1e-6)
        np.testing.assert_allclose(b.extrinsic[:3, 3], a.extrinsic[:3, 3] * scaled.world_scale, rtol=1e-5)
        np.testing.assert_array_equal(b.intrinsic, a.intrinsic)
    assert [p.srcs for p in read_pair(tmp_path / "s1" / "pair.txt")] == \
        [p.srcs for p in read_pair(tmp_path / "s2" / "pair.txt")]


def test_rotated_jpeg_is_written_without_its_orientation_tag(tmp_path, ring):
    """COLMAP and Pillow read stored pixels; a copied EXIF rotation would make OpenCV readers turn it."""
    from PIL import Image
    _, rec, images = ring
    exif = Image.Exif()
    exif[274] = 6
    Image.fromarray(images["b.jpg"]).save(tmp_path / "images" / "b.jpg", exif=exif.tobytes(), quality=95)
    import_colmap(write_model(rec, tmp_path / "sparse"), tmp_path / "images", tmp_path / "scene")
    out = tmp_path / "scene" / "images" / "00000001.jpg"
    with Image.open(out) as img:
        assert img.getexif().get(274, 1) == 1 and img.size == (320, 240)
    assert np.abs(read_image(out) * 255 - images["b.jpg"]).mean() < 3.0
    assert (tmp_path / "scene" / "images" / "00000003.jpg").read_bytes() == \
        (tmp_path / "images" / "d.jpg").read_bytes()
