"""``dmvsnet view``: a local web viewer of a fused cloud with its cameras, photos and depth maps."""
from __future__ import annotations

import argparse
import logging

from dmvsnet.cli.argtypes import non_negative_int, positive_int, unit_interval

logger = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser(
        "view", help="a local web viewer of a fused cloud, its cameras and depth maps",
        description="Serve an interactive 3-D view (viser, in the browser) of a fused cloud and its surface "
                    "mesh, the camera frustums with their photos, and each view's depth map as points. PATH "
                    "is the output folder of `dmvsnet reconstruct` or `dmvsnet demo` (the surface shown "
                    "first where they wrote one, the points a choice away), a predicted scene "
                    "(depth_est/, cams/, images/) or a .ply file (with NAME_mesh.ply beside it, its "
                    "surface). The view starts at the first camera. "
                    "The server answers only the URL it prints, which carries a random token, and only "
                    "pages of its own address (any other request gets 403).")
    p.add_argument("path", metavar="PATH", help="run output folder, predicted scene or .ply")
    p.add_argument("--depths", help="a predicted scene whose cameras and depth maps to show with a .ply")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0 for all)")
    p.add_argument("--port", type=non_negative_int, default=None,
                   help="port (default 8080, or the next free one if taken; a port given here must be "
                        "free, 0 for any)")
    p.add_argument("--max-points", type=positive_int, default=1_000_000,
                   help="cloud points sent to the browser, a fixed random subset (default 1,000,000)")
    p.add_argument("--max-faces", type=positive_int, default=1_000_000,
                   help="surface mesh faces sent to the browser, more simplified (default 1,000,000)")
    p.add_argument("--min-confidence", type=unit_interval, default=0.3,
                   help="depth-map pixels shown need this confidence (default 0.3)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dmvsnet.errors import DMVSNetError
    from dmvsnet.report.live_viewer import ViewOptions, serve
    from dmvsnet.report.view_sources import find_sources

    sources = find_sources(args.path, args.depths)  # refuses bad paths before the server starts
    options = ViewOptions(host=args.host, port=args.port, max_points=args.max_points,
                          max_faces=args.max_faces, min_confidence=args.min_confidence)
    try:
        import viser  # noqa: F401
    except ImportError:
        raise DMVSNetError("dmvsnet view needs viser: pip install viser") from None
    if not logger.isEnabledFor(logging.DEBUG):  # its INFO line per connection repeats ours
        logging.getLogger("websockets").setLevel(logging.WARNING)
    # the URL is what the command gives the user (its token is needed), so it is printed even with -q
    serve(sources, options, announce=lambda url: print(f"viewer at {url} (Ctrl-C to stop)", flush=True))
    return 0
