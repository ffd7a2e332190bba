"""Self-contained HTML reports and point-cloud pictures; each name loads its module on first use
(:mod:`dmvsnet.lazy`)."""
from dmvsnet.lazy import lazy_exports

_EXPORTS = {"HtmlReport": "html", "colorbar": "html", "render_cloud": "cloud_render",
            "orbit_cameras": "cloud_render"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
