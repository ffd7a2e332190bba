import math
import re

from dmvsnet.cli.main import main
from dmvsnet.io import read_ply


def test_demo_writes_a_self_contained_report(parity_dir, tmp_path, capsys):
    out = tmp_path / "demo"
    rc = main(["-q", "demo", "--out", str(out), "--checkpoint", str(parity_dir / "checkpoint.ckpt"),
               "--views", "6", "--height", "128", "--width", "160", "--threads", "1"])
    assert rc == 0
    html = (out / "report/index.html").read_text()
    # every picture embedded, nothing fetched from elsewhere
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) >= 12
    assert not re.search(r'<img src="(?!data:)', html) and "http" not in html
    assert "saddle-cell ratio" in html and "accuracy (mm)" in html
    assert len(read_ply(out / "report/scan1.ply")) > 0
    summary = capsys.readouterr().out
    assert "report:" in summary
    acc = float(re.search(r"accuracy ([0-9.]+) mm", summary).group(1))
    assert math.isfinite(acc)


def test_demo_rejects_bad_size(tmp_path, caplog):
    rc = main(["-q", "demo", "--out", str(tmp_path / "d"), "--height", "100", "--width", "160"])
    assert rc == 2 and "32" in caplog.text
    assert not (tmp_path / "d" / "report").exists()
