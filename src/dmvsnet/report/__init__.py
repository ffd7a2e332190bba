"""Self-contained HTML reports and point-cloud pictures."""
from dmvsnet.report.cloud_render import render_cloud, orbit_cameras
from dmvsnet.report.html import HtmlReport, colorbar

__all__ = ["HtmlReport", "colorbar", "render_cloud", "orbit_cameras"]
