import base64
import dataclasses
import io
import json
import re

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from dmvsnet.errors import DMVSNetError
from dmvsnet.io import PointCloud
from dmvsnet.io.image_names import view_names, write_image_names
from dmvsnet.report import HtmlReport
from dmvsnet.report.pages import cloud_section, view_section
from dmvsnet.report.cloud_viewer import (VIEWER_STYLE, ViewerCamera, cameras_up, scene_cameras,
                                         viewer_html, viewer_payload)

def _page(pts, cols, cams, **kw):
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><style>body{{margin:0}}{VIEWER_STYLE}"
            f"</style></head><body>{viewer_html(pts, cols, cams, **kw)}</body></html>")


def _expected_mask(pts, cam: ViewerCamera, w: int, h: int) -> np.ndarray:
    """Where the cloud falls on a (h, w) canvas seen from ``cam``, as the viewer frames it (same
    vertical field of view, principal point at the centre)."""
    c = pts @ cam.extrinsic[:3, :3].T + cam.extrinsic[:3, 3]
    f = h * cam.intrinsic[1, 1] / cam.size[0]
    u = np.floor(w / 2 + f * c[:, 0] / c[:, 2]).astype(int)
    v = np.floor(h / 2 + f * c[:, 1] / c[:, 2]).astype(int)
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    mask = np.zeros((h, w), bool)
    mask[v[ok], u[ok]] = True
    return ndimage.binary_closing(mask, iterations=2)


def _drawn(page) -> np.ndarray:
    canvas = page.query_selector(".dmvsnet-viewer canvas")
    shot = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)
    return np.abs(shot - 250).sum(axis=2) > 60  # background is #fafafa


def test_payload_round_trips_the_cloud_within_its_quantisation(f_cloud, cameras):
    pts, cols = f_cloud[0][:5000], f_cloud[1][:5000]
    data = viewer_payload(pts, cols, cameras)
    q = np.frombuffer(base64.b64decode(data["points"]), "<u2").reshape(-1, 3)
    back = np.asarray(data["origin"]) + q * np.asarray(data["step"])
    assert np.abs(back - pts).max() <= 0.51 * max(data["step"]) + 1e-12
    assert np.array_equal(np.frombuffer(base64.b64decode(data["colors"]), np.uint8).reshape(-1, 3), cols)
    assert [c["name"] for c in data["cameras"]] == ["photo_0.jpg", "photo_1.jpg", "photo_2.jpg"]
    np.testing.assert_allclose(data["up"], [0, 1, 0], atol=1e-9)
    # the camera's look-at target is the median depth of the cloud in front of it, along its axis
    c0 = data["cameras"][0]
    assert np.linalg.norm(np.subtract(c0["target"], c0["centre"])) == pytest.approx(
        np.median((pts - cameras[0].centre) @ cameras[0].axes()[2]), rel=1e-9)
    assert c0["fov"] == pytest.approx(np.degrees(2 * np.arctan(120 / 220)))  # K's fy, 240 rows


def test_payload_decimates_to_a_fixed_subset_and_refuses_an_empty_cloud(f_cloud, cameras):
    pts, cols = f_cloud[0][:5000], f_cloud[1][:5000]
    a = viewer_payload(pts, cols, cameras, max_points=1000)
    assert (a["count"], a["total"]) == (1000, len(pts))
    assert a == viewer_payload(pts, cols, cameras, max_points=1000)
    with pytest.raises(DMVSNetError, match="empty"):
        viewer_payload(pts[:0], cols[:0], cameras)


def test_frusta_start_at_the_camera_centres_and_rims_project_to_the_image_corners(f_cloud, cameras):
    cams = cameras
    data = viewer_payload(*f_cloud, cams)
    lines = np.frombuffer(base64.b64decode(data["frusta"]), "<f4").reshape(len(cams), 16, 3)
    for cam, seg in zip(cams, lines):
        np.testing.assert_allclose(seg[0:8:2], np.repeat(cam.centre[None], 4, 0), atol=1e-5)
        c = seg[8::2] @ cam.extrinsic[:3, :3].T + cam.extrinsic[:3, 3]
        uv = (c @ cam.intrinsic.T)[:, :2] / c[:, 2:]
        np.testing.assert_allclose(uv, [[0, 0], [320, 0], [320, 240], [0, 240]], atol=1e-3)


def test_cameras_up_is_the_mean_of_minus_image_y(cameras):
    np.testing.assert_allclose(cameras_up(cameras), [0, 1, 0], atol=1e-9)
    assert cameras_up([]) is None


HOSTILE = ["<!--<script>a.jpg", "</script><b>x", "a&b"]


def _renamed(cameras, names):
    return [dataclasses.replace(c, name=n) for c, n in zip(cameras, names)]


def test_names_cannot_end_the_data_script(f_cloud, cameras):
    cams = _renamed(cameras, HOSTILE)
    html = viewer_html(*f_cloud, cams)
    data = re.search(r'<script type="application/json" class="viewer-data">(.*?)</script>', html, re.S)
    assert not set(data.group(1)) & set("<>&")  # so no name can end the script or hide its end
    assert json.loads(data.group(1)) == viewer_payload(*f_cloud, cams)
    assert "<b>x</button>" not in html and "a&amp;b</button>" in html  # button labels escaped


def test_viewer_draws_the_cloud_from_the_first_camera_in_a_real_browser(page, tmp_path, f_cloud, cameras):
    pts, cols = f_cloud
    cams = cameras
    (tmp_path / "v.html").write_text(_page(pts, cols, cams))
    page.goto((tmp_path / "v.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state]", timeout=30_000)
    assert page.get_attribute(".dmvsnet-viewer", "data-state") == "ready"
    drawn = _drawn(page)
    h, w = drawn.shape
    expected = _expected_mask(pts, cams[0], w, h)
    assert drawn.mean() > 0.02  # not blank
    grown = ndimage.binary_dilation(expected, iterations=3)
    assert drawn[~grown].mean() < 0.01  # nothing drawn where the cloud is not (frustum lines aside)
    assert (drawn & grown).sum() / expected.sum() > 0.8  # and the cloud's silhouette is covered
    # the third camera's button shows the cloud as that camera sees it
    page.click("button[data-camera='2']")
    drawn2 = _drawn(page)
    expected2 = _expected_mask(pts, cams[2], w, h)
    assert (drawn2 & ndimage.binary_dilation(expected2, iterations=3)).sum() / expected2.sum() > 0.8
    assert (drawn2 != drawn).mean() > 0.02
    # dragging turns the view
    box = page.query_selector(".dmvsnet-viewer canvas").bounding_box()
    page.mouse.move(box["x"] + 300, box["y"] + 200)
    page.mouse.down()
    page.mouse.move(box["x"] + 450, box["y"] + 260, steps=8)
    page.mouse.up()
    assert (_drawn(page) != drawn2).mean() > 0.02
    # looking through a camera the frusta are hidden; once the view is turned they are drawn (red)
    shot = np.asarray(Image.open(io.BytesIO(page.query_selector(".dmvsnet-viewer canvas").screenshot()))
                      .convert("RGB")).astype(int)
    assert ((shot[..., 0] > 150) & (shot[..., 1] < 110) & (shot[..., 2] < 110)).sum() > 50
    assert page.errors == []


def test_viewer_page_fits_a_phone_screen(page, tmp_path, f_cloud, cameras):
    (tmp_path / "v.html").write_text(_page(*f_cloud, cameras))
    page.set_viewport_size({"width": 390, "height": 800})
    page.goto((tmp_path / "v.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state='ready']", timeout=30_000)
    assert page.evaluate("document.documentElement.scrollWidth") <= 390
    assert page.errors == []


def _hostile_report(run_folder, cameras, f_cloud):
    """A whole report as `dmvsnet reconstruct` builds it, for photos with hostile names: the names
    go through the scene's names file into the title, text, view headings, viewer and table."""
    scene, depth_scene = run_folder / "scene", run_folder / "depths" / "scene"
    write_image_names(scene, HOSTILE)
    names = view_names(scene)
    report = HtmlReport(f"run on {HOSTILE[0]}")
    report.text(f"Not registered: {', '.join(HOSTILE)}.")
    report.heading("Depth maps")
    view_section(report, depth_scene, [0, 2], names=names)
    report.heading("Fused point cloud")
    cloud_section(report, PointCloud(*f_cloud), scene_cameras(depth_scene, names))
    report.table([{"view": names[v], "kept": 0.5} for v in range(3)])
    report.heading("Time")
    report.table([{"report (s)": 1.0}])
    report.write(run_folder / "report" / "index.html")
    return run_folder / "report" / "index.html"


def test_report_with_hostile_names_draws_and_keeps_every_section_in_a_real_browser(page, run_folder, cameras,
                                                                                   f_cloud):
    page.goto(_hostile_report(run_folder, cameras, f_cloud).as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state]", timeout=30_000)
    assert page.get_attribute(".dmvsnet-viewer", "data-state") == "ready"
    drawn = _drawn(page)  # the viewer draws the cloud from the first camera, as without the names
    h, w = drawn.shape
    expected = _expected_mask(f_cloud[0], cameras[0], w, h)
    assert (drawn & ndimage.binary_dilation(expected, iterations=3)).sum() / expected.sum() > 0.8
    # every name reads as text, and the sections after the viewer are still there
    assert page.title() == f"run on {HOSTILE[0]}"
    assert page.inner_text("p") == f"Not registered: {', '.join(HOSTILE)}."
    assert page.eval_on_selector_all("h3", "e => e.map(x => x.textContent)") == [
        f"View 0: {HOSTILE[0]}", f"View 2: {HOSTILE[2]}"]
    assert page.eval_on_selector_all(".viewer-cams button", "e => e.map(x => x.textContent)") == HOSTILE
    assert page.eval_on_selector_all("h2", "e => e.map(x => x.textContent)") == [
        "Depth maps", "Fused point cloud", "Time"]
    assert page.eval_on_selector_all("table tr td:first-child", "e => e.map(x => x.textContent)") == [
        *HOSTILE, "1.000"]
    assert page.eval_on_selector_all("figcaption", "e => e.length") == 6 + 3  # 2 views x 3, 3 renders
    assert page.query_selector_all("b") == []  # no name became markup
    page.click("button[data-camera='2']")  # the third camera's button still works
    expected2 = _expected_mask(f_cloud[0], cameras[2], w, h)
    assert (_drawn(page) & ndimage.binary_dilation(expected2, iterations=3)).sum() / expected2.sum() > 0.8
    assert page.errors == []


def _hue_mask(page, channel):
    """Where the canvas is clearly of one hue: ``channel`` (0 red, 1 green, 2 blue) 40 above the others."""
    canvas = page.query_selector(".dmvsnet-viewer canvas")
    shot = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)
    others = np.delete(shot, channel, axis=2)
    return (shot[..., channel] > others.max(axis=2) + 40)


def test_viewer_draws_the_mesh_first_and_switches_to_the_points_in_a_real_browser(page, tmp_path, f_cloud,
                                                                                  f_mesh, cameras):
    pts, cols = f_cloud
    (tmp_path / "v.html").write_text(_page(pts, cols, cameras, mesh=f_mesh))
    page.goto((tmp_path / "v.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state]", timeout=30_000)
    assert page.get_attribute(".dmvsnet-viewer", "data-state") == "ready"
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "mesh"
    green = _hue_mask(page, 1)
    h, w = green.shape
    expected = _expected_mask(pts, cameras[0], w, h)
    grown = ndimage.binary_dilation(expected, iterations=3)
    # the surface fills the F's silhouette (a closed surface: more of it than the points at size 2)
    assert (green & grown).sum() / expected.sum() > 0.9
    assert green[~grown].mean() < 0.005  # and nothing lies outside it
    assert not _hue_mask(page, 2)[grown].any()  # the blue points are hidden
    # shaded, not black: lit from the viewer, the plane facing it keeps most of its colour
    canvas = page.query_selector(".dmvsnet-viewer canvas")
    shot = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB")).astype(int)
    inner = ndimage.binary_erosion(expected, iterations=4)
    assert np.median(shot[inner & green][:, 1]) > 0.6 * 170
    assert "faces of the surface" in page.inner_text(".viewer-status")
    # the choice shows the points instead: blue on the F, no green anywhere
    page.select_option(".viewer-show", "points")
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "points"
    blue = _hue_mask(page, 2)
    assert (blue & grown).sum() / expected.sum() > 0.5 and blue[~grown].mean() < 0.005
    assert not _hue_mask(page, 1).any()
    # and back; the camera buttons move the surface with the view
    page.select_option(".viewer-show", "mesh")
    assert (_hue_mask(page, 1) & grown).sum() / expected.sum() > 0.9
    page.click("button[data-camera='2']")
    expected2 = _expected_mask(pts, cameras[2], w, h)
    green2 = _hue_mask(page, 1)
    assert (green2 & ndimage.binary_dilation(expected2, iterations=3)).sum() / expected2.sum() > 0.9
    assert page.errors == []


def test_a_viewer_without_a_mesh_has_no_choice_and_shows_the_points(page, tmp_path, f_cloud, cameras):
    (tmp_path / "v.html").write_text(_page(*f_cloud, cameras))
    page.goto((tmp_path / "v.html").as_uri())
    page.wait_for_selector(".dmvsnet-viewer[data-state='ready']", timeout=30_000)
    assert page.query_selector(".viewer-show") is None
    assert page.get_attribute(".dmvsnet-viewer", "data-show") == "points"
    assert page.errors == []
