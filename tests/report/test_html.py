"""The report's pictures: embedded no larger than the page shows them (twice, for dense screens)."""
import base64
import io
import re

import numpy as np
from PIL import Image

from dmvsnet.report import HtmlReport
from dmvsnet.report.html import fit_width


def _embedded_sizes(page: str):
    return [Image.open(io.BytesIO(base64.b64decode(b))).size
            for b in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)]


def test_wide_pictures_are_embedded_at_twice_their_shown_width():
    big = np.zeros((768, 1024, 3), np.uint8)
    big[:, 512:] = 200
    small = np.full((24, 30), 7, np.uint8)
    report = HtmlReport("t")
    report.figures([big, small], ["big", "small"], width=260)
    assert _embedded_sizes(report.render()) == [(520, 390), (30, 24)]  # (w, h); a small one untouched
    plain = HtmlReport("t")
    plain.figures([big], ["big"])  # no shown width: as it is
    assert _embedded_sizes(plain.render()) == [(1024, 768)]


def test_fit_width_averages_areas():
    stripes = np.tile(np.array([0, 255], np.uint8), (4, 4))  # (4, 8): alternating columns
    half = fit_width(stripes, 4)
    assert half.shape == (2, 4) and np.all(np.abs(half.astype(int) - 127) <= 1)
    assert fit_width(stripes, 8) is stripes
