"""Fusion settings check themselves: out-of-range values are refused with the setting named, and the
CLI turns them into one line and exit code 2 before anything is written."""
import pytest

from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FusionOptions


@pytest.mark.parametrize("changes,fragment", [
    ({"min_views": 0}, "min_views must be an integer of at least 1"),
    ({"min_views": -2}, "min_views"),
    ({"conf": (0.0, 0.0, -0.5)}, r"must be in \[0, 1\]"),
    ({"conf": (0.0, 0.0, 1.5)}, r"must be in \[0, 1\]"),
    ({"pix_thresh": 0.0}, "pix_thresh must be positive"),
    ({"method": "median"}, "unknown method"),
    ({"device": "bogus"}, "device must be cpu, cuda or cuda:N"),
])
def test_bad_settings_name_the_setting(changes, fragment):
    with pytest.raises(DMVSNetError, match=fragment):
        FusionOptions(**changes)


@pytest.mark.parametrize("flags,fragment", [(["--min-views", "0"], "min_views"),
                                            (["--conf", "-0.5"], "[0, 1]")])
def test_cli_exits_2_and_writes_nothing(parity_dir, tmp_path, caplog, flags, fragment):
    rc = main(["-q", "fuse", "--data", str(parity_dir / "data"), "--depths", str(parity_dir / "fusion"),
               "--out", str(tmp_path / "ply"), *flags])
    assert rc == 2 and fragment in caplog.text and "Traceback" not in caplog.text
    assert not (tmp_path / "ply").exists()
