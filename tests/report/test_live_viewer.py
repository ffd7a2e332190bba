import io
import time

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from support.net import free_port

from dmvsnet.errors import DMVSNetError
from dmvsnet.report.live_viewer import LiveViewer, ViewOptions, _quaternion, load_content
from dmvsnet.report.view_sources import find_sources


def _rotation(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_quaternion_of_rotations_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        r *= np.sign(np.linalg.det(r))
        np.testing.assert_allclose(_rotation(_quaternion(r)), r, atol=1e-9)


def test_content_centres_the_cloud_and_lifts_confident_depth_pixels(run_folder, f_cloud):
    c = load_content(find_sources(run_folder), ViewOptions(depth_points=10_000))
    np.testing.assert_allclose(c.points + c.centre, f_cloud[0], atol=1e-9)  # all 60,000, in order
    np.testing.assert_allclose(np.median(c.points, axis=0), 0, atol=1e-9)
    assert sorted(c.depth_clouds) == [0, 1, 2] and sorted(c.photos) == [0, 1, 2]
    for pts in c.depth_clouds.values():  # only confident pixels (the F) come back, on the plane z = 5
        world = pts + c.centre
        np.testing.assert_allclose(world[:, 2], 5.0, atol=1e-4)
        assert len(pts) > 300 and np.all(np.abs(world[:, :2]) <= 1.01)


def test_options_check():
    with pytest.raises(DMVSNetError, match="min_confidence"):
        ViewOptions(min_confidence=2).check()
    with pytest.raises(DMVSNetError, match="port"):
        ViewOptions(port=70000).check()


def test_viewer_serves_the_cloud_from_the_first_camera_to_a_real_browser(run_folder, page):
    viewer = LiveViewer(load_content(find_sources(run_folder), ViewOptions()), ViewOptions(port=free_port()))
    try:
        page.set_viewport_size({"width": 1000, "height": 700})
        page.goto(viewer.url)  # the printed URL, with its token: the server refuses the bare address
        page.wait_for_selector("canvas", timeout=30_000)
        blue = 0.0
        # the scene arrives over the websocket after the page loads; software rendering beside a busy
        # test worker took over 20 s once, and once (a full suite on a slow day) never came in 60 s:
        # wait up to 60 s, then load the page once more and wait again (each loop ends once drawn)
        for attempt in range(2):
            if attempt:
                page.reload()
                page.wait_for_selector("canvas", timeout=30_000)
            for _ in range(120):
                time.sleep(0.5)
                shot = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)
                band = shot[:, 340:660]  # where the F falls; the panels lie outside it
                is_blue = (band[..., 2] > band[..., 0] + 60) & (band[..., 2] > band[..., 1] + 40)
                blue = is_blue.mean()
                if blue > 0.1:
                    break
            if blue > 0.1:
                break
        assert blue > 0.1, "the cloud was not drawn"
        # The F as the first camera sees it: its own projection, framed as the viewer frames it (the
        # same vertical field of view on a 1000x700 canvas), matches what was drawn.
        cam = viewer.content.cameras[0]
        world = viewer.content.points + viewer.content.centre
        c = world @ cam.extrinsic[:3, :3].T + cam.extrinsic[:3, 3]
        f = 700 * cam.intrinsic[1, 1] / cam.size[0]
        u = np.floor(500 + f * c[:, 0] / c[:, 2]).astype(int)
        v = np.floor(350 + f * c[:, 1] / c[:, 2]).astype(int)
        expected = np.zeros((700, 1000), bool)
        expected[v, u] = True
        expected = ndimage.binary_dilation(ndimage.binary_closing(expected, iterations=2), iterations=3)
        drawn = (shot[..., 2] > shot[..., 0] + 60) & (shot[..., 2] > shot[..., 1] + 40)
        assert drawn[~expected].mean() < 0.005
        assert (drawn & expected).sum() / ndimage.binary_erosion(expected, iterations=3).sum() > 0.8
        assert page.locator("text=60,000 of 60,000 points").count() == 1
        # looking through camera 0 the frusta are hidden; turning the view brings them back
        assert not any(f.visible for f in viewer.frusta)
        time.sleep(1.5)
        page.mouse.move(500, 400)
        page.mouse.down()
        page.mouse.move(650, 450, steps=10)
        page.mouse.up()
        for _ in range(20):
            if all(f.visible for f in viewer.frusta):
                break
            time.sleep(0.25)
        assert all(f.visible for f in viewer.frusta)
        assert page.errors == []
    finally:
        viewer.stop()



def _shot(page):
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def _wait_for(page, test, seconds=60):
    """Screenshots until ``test(shot)`` holds (the scene comes over the websocket, slowly beside busy
    test workers); the last shot."""
    for _ in range(int(seconds / 0.5)):
        time.sleep(0.5)
        shot = _shot(page)
        if test(shot):
            break
    return shot


def test_a_run_with_a_mesh_shows_the_surface_first_and_the_points_on_request(run_folder, f_mesh, page):
    from dmvsnet.mesh.export import write_meshes

    write_meshes([run_folder / "report" / "scene_mesh.ply"], f_mesh.vertices, f_mesh.faces, f_mesh.colors)
    sources = find_sources(run_folder)
    assert sources.mesh == run_folder / "report" / "scene_mesh.ply"
    assert sources.ply == run_folder / "report" / "scene.ply"  # the mesh is not taken for the cloud
    content = load_content(sources, ViewOptions())
    assert len(content.mesh.faces) == content.total_faces == len(f_mesh.faces)
    np.testing.assert_allclose(content.mesh.vertices + content.centre, f_mesh.vertices, atol=1e-5)
    viewer = LiveViewer(content, ViewOptions(port=free_port()))
    try:
        page.set_viewport_size({"width": 1000, "height": 700})
        page.goto(viewer.url)
        page.wait_for_selector("canvas", timeout=30_000)

        def hue(shot, channel):  # one channel 40 above the others, inside the F's band
            band = shot[:, 340:660]
            return (band[..., channel] > np.delete(band, channel, axis=2).max(axis=2) + 40).mean()

        shot = _wait_for(page, lambda s: hue(s, 1) > 0.1)
        assert hue(shot, 1) > 0.1, "the surface was not drawn"
        assert hue(shot, 2) < 0.01  # the points start hidden
        assert page.locator(f"text={len(f_mesh.faces):,} of {len(f_mesh.faces):,} faces").count() == 1
        viewer.show("points")
        shot = _wait_for(page, lambda s: hue(s, 2) > 0.1 and hue(s, 1) < 0.01)
        assert hue(shot, 2) > 0.1 and hue(shot, 1) < 0.01
        assert page.errors == []
    finally:
        viewer.stop()
