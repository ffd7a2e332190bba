"""The lazily exporting packages bind each name to its module's object on first use and load nothing
else: reading a PLY file does not import OpenCV."""
import subprocess
import sys

import pytest

import dmvsnet.io
import dmvsnet.report
from dmvsnet.io import ply


def test_names_resolve_to_their_modules_objects():
    assert dmvsnet.io.read_ply is ply.read_ply
    assert set(dmvsnet.io.__all__) <= set(dir(dmvsnet.io))
    for package in (dmvsnet.io, dmvsnet.report):
        for name in package.__all__:
            assert getattr(package, name).__name__ == name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        dmvsnet.io.nothing  # noqa: B018


def test_one_reader_loads_only_its_module():
    code = ("import sys\nfrom dmvsnet.io import read_ply\nimport dmvsnet.report\n"
            "print(sorted(m for m in ('cv2', 'dmvsnet.io.images', 'dmvsnet.report.cloud_render') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
