"""The scene's note of how well its photos determine the cameras (dmvsnet.sfm.camera_checks)."""
import json

from dmvsnet.sfm.camera_checks import CAMERA_CHECKS, focal_determined, write_camera_checks
from dmvsnet.sfm.focal_profile import FocalProfile


def test_the_verdict_round_trips_and_a_missing_or_broken_note_is_none(tmp_path):
    assert focal_determined(tmp_path) is None  # (another tool's scene)
    write_camera_checks(tmp_path, FocalProfile(0.05, 0.2, 0.25, 0.27))
    assert json.loads((tmp_path / CAMERA_CHECKS).read_text()) == {"focal_rise": 0.3, "focal_determined": True}
    assert focal_determined(tmp_path) is True
    write_camera_checks(tmp_path, FocalProfile(0.05, 0.2, 0.2, 0.201))
    assert focal_determined(tmp_path) is False
    write_camera_checks(tmp_path, None)
    assert focal_determined(tmp_path) is None
    (tmp_path / CAMERA_CHECKS).write_text("{not json")
    assert focal_determined(tmp_path) is None
    (tmp_path / CAMERA_CHECKS).write_text('{"focal_determined": "yes"}')
    assert focal_determined(tmp_path) is None
