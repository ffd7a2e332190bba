"""The sections of a reconstruction report: views, depth geometry, numbers, the fused cloud."""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from dmvsnet.report.visualize import (BEYOND_COLOR, BELOW_COLOR, colormap_stops, confidence_to_rgb,
                                          depth_range, depth_to_rgb, error_to_rgb, geometry_to_rgb)
from dmvsnet.io import PointCloud, read_image, read_pfm
from dmvsnet.mesh.surface import Mesh
from dmvsnet.report import HtmlReport, colorbar, orbit_cameras, render_cloud
from dmvsnet.report.cloud_viewer import ViewerCamera, cameras_up, viewer_html

ERROR_RANGE_MM = 8.0  # error pictures run from 0 to this (error_to_rgb's default)


def _css(color) -> str:
    return "#%02x%02x%02x" % tuple(color)


ORANGE_BLUE_LEGEND = (f'<p class="legend">Geometry view: '
                      f'<span style="background:{_css(BEYOND_COLOR)}"></span>'
                      f'estimate beyond the true surface <span style="background:{_css(BELOW_COLOR)}"></span>'
                      'in front of it. Saddle-shaped cells show as a fine checkerboard.</p>')


def zoom(image: np.ndarray, size: int = 24, scale: int = 8,
         centre: Optional[Sequence[int]] = None) -> np.ndarray:
    """A ``size`` x ``size`` crop around ``centre`` enlarged ``scale`` times without smoothing."""
    h, w = image.shape[:2]
    cy, cx = (h // 2, w // 2) if centre is None else centre
    y0 = int(np.clip(cy - size // 2, 0, max(h - size, 0)))
    x0 = int(np.clip(cx - size // 2, 0, max(w - size, 0)))
    crop = image[y0:y0 + size, x0:x0 + size]
    return np.repeat(np.repeat(crop, scale, axis=0), scale, axis=1)


def view_section(report: HtmlReport, depth_scene: Path, views: Sequence[int],
                 gt_dir: Optional[Path] = None, names: Optional[Dict[int, str]] = None,
                 unit: str = "scene units") -> None:
    """Per view, a heading (with the user's file name where ``names`` has it, see ``io.image_names``),
    then input, depth and
    confidence pictures with colour bars, and with ground truth error and geometry pictures."""
    names = names or {}
    for v in views:
        image = read_image(depth_scene / "images" / f"{v:08d}.jpg")
        depth = read_pfm(depth_scene / "depth_est" / f"{v:08d}.pfm")
        conf = read_pfm(depth_scene / "confidence" / f"{v:08d}.pfm")
        report.heading(f"View {v}" + (f": {names[v]}" if v in names else ""), level=3)
        pics = [(image * 255).astype(np.uint8), depth_to_rgb(depth), confidence_to_rgb(conf)]
        caps = ["input", "predicted depth (near to far)", "confidence"]
        span = depth_range(depth)
        depth_bar = "" if span is None else colorbar(colormap_stops("turbo"), f"{span[0]:.4g}",
                                                     f"{span[1]:.4g}", unit)
        extras = ["", depth_bar, colorbar(colormap_stops("magma"), "0", "1", "confidence")]
        gt_path = gt_dir / f"{v:08d}.pfm" if gt_dir is not None else None
        if gt_path is not None and gt_path.exists():
            gt = read_pfm(gt_path)
            valid = gt > 0
            geo = geometry_to_rgb(depth, gt, valid)
            ys, xs = np.nonzero(valid)
            centre = (int(np.median(ys)), int(np.median(xs))) if len(ys) else None
            pics += [error_to_rgb(depth, gt, valid), geo, zoom(geo, centre=centre)]
            caps += ["absolute error", "geometry view", "geometry view, 24x24 px enlarged"]
            extras += [colorbar(colormap_stops("inferno"), "0", f"{ERROR_RANGE_MM:g}", unit), "", ""]
        report.figures(pics, caps, width=260, extras=extras)


def cloud_section(report: HtmlReport, cloud: PointCloud, cameras: Sequence[ViewerCamera] = (), count: int = 3,
                  max_points: int = 400_000, viewer_points: int = 150_000,
                  mesh: Optional[Mesh] = None) -> List[np.ndarray]:
    """The fused cloud: an interactive viewer (starting at the first camera, "up" from the cameras;
    with ``mesh`` on its surface, switchable to the points) and ``count`` rendered pictures of the
    cloud for print and for browsers without WebGL; returns the pictures."""
    pts, cols = cloud.points, cloud.colors
    if len(pts) == 0:
        report.text("The fused cloud is empty: no pixel passed the consistency checks.", note=True)
        return []
    report.raw(viewer_html(pts, cols, cameras, max_points=viewer_points, mesh=mesh))
    if len(pts) > max_points:  # a fixed subsample keeps rendering quick and the picture the same
        idx = np.random.default_rng(0).choice(len(pts), max_points, replace=False)
        pts, cols = pts[idx], cols[idx]
    up = cameras_up(cameras)
    renders = [render_cloud(pts, cols, e, size=(360, 480)) for e in orbit_cameras(pts, count, up=up)]
    report.figures(renders, [f"fused cloud, view {i + 1}" for i in range(len(renders))], width=480)
    return renders


__all__ = ["view_section", "cloud_section", "zoom", "ORANGE_BLUE_LEGEND"]
