"""A self-contained HTML report: every picture is embedded, so the file opens offline anywhere."""
from __future__ import annotations

import base64
import html
import io
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
from PIL import Image

from dmvsnet.errors import PathLike
from dmvsnet.io.atomic import atomic_open
from dmvsnet.report.cloud_viewer import VIEWER_STYLE

_STYLE = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1200px;
color:#222;padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
.grid{display:flex;flex-wrap:wrap;gap:12px}.fig{margin:0}.fig img{max-width:100%;border:1px solid #ccc}
.fig figcaption{font-size:.85em;color:#555;text-align:center}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}
th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}.note{color:#555;font-size:.92em}
.legend span{display:inline-block;width:1em;height:1em;vertical-align:middle;margin:0 .3em 0 1em}
h3{font-size:1.05em;margin:1.4em 0 .4em}.cbar{height:10px;border:1px solid #ccc;margin-top:3px}
.cbar-labels{display:flex;justify-content:space-between;font-size:.8em;color:#555}
img{height:auto}@media (max-width:600px){body{margin:1em auto}.fig{width:100%!important}}
"""


def colorbar(stops: Sequence[str], low: str, high: str, unit: str = "") -> str:
    """HTML of a horizontal colour bar (CSS gradient through ``stops``) labelled at both ends."""
    middle = f"<span>{html.escape(unit)}</span>" if unit else ""
    return (f'<div class="cbar" style="background:linear-gradient(to right,{",".join(stops)})"></div>'
            f'<div class="cbar-labels"><span>{html.escape(low)}</span>{middle}'
            f"<span>{html.escape(high)}</span></div>")


def png_data_uri(image: np.ndarray) -> str:
    """``data:`` URI of an (H, W, 3) or (H, W) uint8 image as PNG."""
    buf = io.BytesIO()
    Image.fromarray(np.asarray(image)).save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def fit_width(image: np.ndarray, max_w: int) -> np.ndarray:
    """An (H, W, 3) or (H, W) uint8 image shrunk by area averaging to at most ``max_w`` wide (as it is
    when it fits)."""
    h, w = image.shape[:2]
    if w <= max_w:
        return image
    size = (max_w, max(1, round(h * max_w / w)))
    return np.asarray(Image.fromarray(np.asarray(image)).resize(size, Image.Resampling.BOX))


class HtmlReport:
    """Sections of text, figures and tables, written as one HTML file."""

    def __init__(self, title: str):
        self.title = title
        self._parts: List[str] = []

    def heading(self, text: str, level: int = 2) -> None:
        self._parts.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def text(self, text: str, note: bool = False) -> None:
        cls = ' class="note"' if note else ""
        self._parts.append(f"<p{cls}>{html.escape(text)}</p>")

    def raw(self, markup: str) -> None:
        self._parts.append(markup)

    def figures(self, images: Sequence[np.ndarray], captions: Sequence[str],
                width: Optional[int] = None, extras: Optional[Sequence[str]] = None) -> None:
        """A row of pictures with captions; ``extras``: HTML under each picture (e.g. a colour bar).
        With ``width`` (CSS px) each picture is embedded at most twice that wide (sharp on high-density
        screens): a report of 1024 px depth maps stays a few MB."""
        style = f' style="width:{width}px"' if width else ""
        if width:
            images = [fit_width(im, 2 * width) for im in images]
        extras = list(extras or []) + [""] * (len(images) - len(extras or []))
        items = [f'<figure class="fig"{style}><img src="{png_data_uri(im)}" alt="{html.escape(c)}">{x}'
                 f"<figcaption>{html.escape(c)}</figcaption></figure>"
                 for im, c, x in zip(images, captions, extras)]
        self._parts.append('<div class="grid">' + "".join(items) + "</div>")

    def table(self, rows: Sequence[Dict[str, Any]], columns: Optional[Sequence[str]] = None,
              digits: int = 3) -> None:
        if not rows:
            return
        cols = list(columns or rows[0].keys())

        def cell(v: Any) -> str:
            if isinstance(v, float):
                return f"{v:.{digits}f}"
            return html.escape(str(v))

        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        body = "".join("<tr>" + "".join(f"<td>{cell(r.get(c, ''))}</td>" for c in cols) + "</tr>"
                       for r in rows)
        self._parts.append(f"<table><tr>{head}</tr>{body}</table>")

    def render(self) -> str:
        return (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
                f"<title>{html.escape(self.title)}"
                f"</title><style>{_STYLE}{VIEWER_STYLE}</style></head><body><h1>{html.escape(self.title)}</h1>"
                + "\n".join(self._parts) + "</body></html>")

    def write(self, path: PathLike) -> None:
        with atomic_open(path, "w") as f:
            f.write(self.render())


__all__ = ["HtmlReport", "png_data_uri", "colorbar"]
