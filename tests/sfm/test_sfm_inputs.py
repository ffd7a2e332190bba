"""Photos that cannot become a scene: one clear error, nothing written."""
import os

import numpy as np
import pytest
import skimage.data
from PIL import Image

from dmvsnet.cli.main import main
from dmvsnet.sfm.image_set import common_size, list_images
from dmvsnet.sfm import mapping
from dmvsnet.sfm.mapping import SfmOptions, choose_matcher, run_sfm
from dmvsnet.errors import DMVSNetError, FormatError


def save(folder, name, img):
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(folder / name)


def assert_nothing_written(tmp_path):
    assert not (tmp_path / "scene").exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def assert_refused(tmp_path, match, error=DMVSNetError, options=None, photos="photos"):
    """run_sfm on ``tmp_path/photos`` raises ``error`` matching ``match`` and writes nothing."""
    with pytest.raises(error, match=match):
        run_sfm(tmp_path / photos, tmp_path / "scene", options)
    assert_nothing_written(tmp_path)


def test_empty_and_missing_folders(tmp_path):
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "notes.txt").write_text("not a photo")
    assert_refused(tmp_path, "photos: no images found")
    assert_refused(tmp_path, "nothere: no such folder", photos="nothere")


def test_too_few_photos(tmp_path):
    save(tmp_path / "photos", "0.png", skimage.data.astronaut()[::4, ::4])
    assert_refused(tmp_path, r"1 photo\(s\); structure from motion needs at least 2")


def test_unreadable_photo_is_named(tmp_path):
    for i in range(3):
        save(tmp_path / "photos", f"{i}.png", skimage.data.astronaut()[::4, ::4])
    data = (tmp_path / "photos" / "1.png").read_bytes()
    (tmp_path / "photos" / "1.png").write_bytes(data[: len(data) // 2])  # truncated
    assert_refused(tmp_path, "1.png: not a readable image", error=FormatError)


def test_photo_name_that_is_not_text_is_refused_before_any_work(tmp_path):
    for i in range(3):
        save(tmp_path / "photos", f"{i}.png", skimage.data.astronaut()[::4, ::4])
    # A Latin-1 name on a UTF-8 file system: Python lists it with a surrogate escape.
    os.rename(tmp_path / "photos" / "1.png", os.path.join(os.fsencode(tmp_path / "photos"), b"caf\xe9.png"))
    assert_refused(tmp_path, r"photos: photo name 'caf\\udce9.png' is not valid UTF-8")


def test_portrait_mixed_with_landscape(tmp_path):
    img = skimage.data.astronaut()[::4, :96]  # 128 x 96
    for i in range(3):
        save(tmp_path / "photos", f"l{i}.png", img)
    save(tmp_path / "photos", "p.png", img.transpose(1, 0, 2).copy())
    assert_refused(tmp_path, r"different shapes: 96x128 \(3: .*\); 128x96 \(1: p.png\)")


def test_photos_that_do_not_overlap(tmp_path):
    """Four unrelated pictures: no model; the error names the photos and says what to do."""
    for name in ("astronaut", "coffee", "chelsea", "rocket"):
        img = getattr(skimage.data, name)()
        save(tmp_path / "photos", f"{name}.png", np.ascontiguousarray(img[:240, :320]))
    assert_refused(tmp_path, r"only \d of 4 photos could be placed \(need 2\); not placed: "
                             r".*astronaut.png \(\d+ features, matched with \d photos\)"
                             r".*Cause: too few matches.*photos that overlap",
                   options=SfmOptions(num_threads=1))


def test_cli_reports_bad_input_with_exit_code_2(tmp_path):
    (tmp_path / "photos").mkdir()
    assert main(["sfm", "--images", str(tmp_path / "photos"), "--out", str(tmp_path / "scene")]) == 2
    assert_nothing_written(tmp_path)


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture
def photos_unread(tmp_path, monkeypatch):
    """Three photos in ``tmp_path/photos``, and the list of times SfM started reading them."""
    for i in range(3):
        save(tmp_path / "photos", f"IMG_{i}.png", skimage.data.astronaut()[::4, ::4])
    calls = []
    monkeypatch.setattr(mapping, "check_photos", lambda *a: calls.append(a) or pytest.fail("photos read"))
    return tmp_path / "photos", calls


def test_cli_overwrite_refuses_a_folder_of_other_files_before_any_work(tmp_path, photos_unread, caplog):
    photos, calls = photos_unread
    home = tmp_path / "home"
    save(home / "Documents", "scan.png", skimage.data.astronaut()[::8, ::8])
    (home / "thesis.tex").write_text("mine")
    before = _tree(tmp_path)
    assert main(["sfm", "--images", str(photos), "--out", str(home), "--overwrite"]) == 2
    assert f"{home}: holds 2 entries `dmvsnet sfm` did not write (Documents/, thesis.tex)" in caplog.text
    assert _tree(tmp_path) == before and calls == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "photos"]  # no staging folder either


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]], ids=["plain", "overwrite"])
def test_cli_refuses_an_out_that_is_or_holds_the_photos(tmp_path, photos_unread, caplog, overwrite):
    photos, calls = photos_unread
    before = _tree(tmp_path)
    for out, how in ((photos, "is"), (tmp_path, "holds")):
        assert main(["sfm", "--images", str(photos), "--out", str(out), *overwrite]) == 2
        assert f"{out}: --out {how} the --images input ({photos})" in caplog.text
    assert _tree(tmp_path) == before and calls == []


def test_list_images_sorts_and_filters(tmp_path):
    for name in ("b.JPG", "a.png", ".hidden.png", "c.txt"):
        (tmp_path / name).write_bytes(b"")
    assert list_images(tmp_path) == ["a.png", "b.JPG"]


def test_common_size_prefers_the_most_common_and_shrinks():
    sizes = [(240, 320), (240, 320), (241, 322)]
    assert common_size(sizes, ["a", "b", "c"]) == (240, 320)
    assert common_size(sizes, ["a", "b", "c"], max_size=160) == (120, 160)
    with pytest.raises(DMVSNetError, match="different shapes"):
        common_size(sizes + [(240, 400)], ["a", "b", "c", "d"])


def test_unknown_camera_model_and_spatial_without_gps(tmp_path):
    for i in range(3):
        save(tmp_path / "photos", f"{i}.png", skimage.data.astronaut()[::4, ::4])
    # bad settings are refused when the options are made, before any photo is read
    with pytest.raises(DMVSNetError, match="unknown camera model 'FISH'"):
        SfmOptions(camera_model="FISH")
    with pytest.raises(DMVSNetError, match="EQUIRECTANGULAR has no pinhole equivalent"):
        SfmOptions(camera_model="EQUIRECTANGULAR")
    assert_refused(tmp_path, "spatial matching needs the photos' positions",
                   options=SfmOptions(matcher="spatial", num_threads=1))


def test_matcher_choice():
    assert choose_matcher(SfmOptions(), 50) == "exhaustive"
    assert choose_matcher(SfmOptions(), 51) == "sequential"
    assert choose_matcher(SfmOptions.video(), 5) == "sequential"
    bound = SfmOptions(exhaustive_max_images=200)  # the bound is a setting: every pair up to it
    assert [choose_matcher(bound, n) for n in (3, 200, 201, 1000)] == ["exhaustive"] * 2 + ["sequential"] * 2
    assert choose_matcher(SfmOptions(matcher="exhaustive"), 1000) == "exhaustive"  # a named matcher stays
    for bad in (1, 50.5, True, None):
        with pytest.raises(DMVSNetError, match="exhaustive_max_images must be an integer of at least 2"):
            SfmOptions(exhaustive_max_images=bad)
    with pytest.raises(DMVSNetError, match="unknown matcher 'fast'; choose from auto, exhaustive"):
        SfmOptions(matcher="fast")


def test_no_flow_refine_reaches_the_options():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.sfm import options_from_args

    for command in (["sfm", "--images", "p", "--out", "o"], ["reconstruct", "--images", "p", "--out", "o"]):
        def parsed(*flags):
            return options_from_args(build_parser().parse_args(command + list(flags)))

        assert parsed().flow_refinement is True
        assert parsed("--no-flow-refine").flow_refinement is False


def test_mapping_runs_reach_the_options_and_are_checked():
    from dmvsnet.cli.main import build_parser
    from dmvsnet.cli.sfm import options_from_args

    for command in (["sfm", "--images", "p", "--out", "o"], ["reconstruct", "--images", "p", "--out", "o"]):
        def parsed(*flags):
            return options_from_args(build_parser().parse_args(command + list(flags)))

        assert parsed().mapping_runs == 8
        assert parsed("--mapping-runs", "1").mapping_runs == 1
    for bad in (0, 2.5, True):
        with pytest.raises(DMVSNetError, match="mapping_runs must be an integer of at least 1"):
            SfmOptions(mapping_runs=bad)
    with pytest.raises(DMVSNetError, match="runs_max_photos must be an integer of at least 3"):
        SfmOptions(runs_max_photos=2)
