import json

import numpy as np
import pytest

from dmvsnet.cli.main import main
from dmvsnet.errors import DMVSNetError
from dmvsnet.evaluation.depth_metrics import depth_stats
from dmvsnet.evaluation.dtu_assets import load_dtu_assets
from dmvsnet.experiments.depth_geometry import (DepthGeometryOptions, ErrorModel, checkerboard_signs,
                                                geometry_variants, load_geometry_scene, run_depth_geometry)


def test_variants_share_the_absolute_error():
    rng = np.random.default_rng(0)
    truth = rng.uniform(500, 700, (9, 12))
    e = rng.normal(0, 3, truth.shape)
    valid = rng.random(truth.shape) > 0.1
    maps = geometry_variants(truth, np.abs(e), np.sign(e), valid)
    stats = {name: depth_stats(d, truth, valid) for name, d in maps.items()}
    for d in maps.values():
        np.testing.assert_allclose(np.abs(d - truth)[valid], np.abs(e)[valid], atol=1e-4)  # float32 storage
        assert (d[~valid] == 0).all()
    np.testing.assert_allclose(maps["as given"][valid], (truth + e)[valid], atol=1e-4)
    assert stats["one-sided"].one_sided_ratio == 1.0 and stats["saddle"].saddle_ratio == 1.0
    # Phase -1 (default): even-parity pixels lie below the truth, like the checkerboard selection.
    assert maps["saddle"][0, 0] < truth[0, 0] or not valid[0, 0]
    assert checkerboard_signs((2, 2)).tolist() == [[-1, 1], [1, -1]]
    assert checkerboard_signs((2, 2), 1).tolist() == [[1, -1], [-1, 1]]


@pytest.mark.parametrize("kind", ["constant", "gaussian"])
def test_paper_ordering_on_a_synthetic_scene(synthetic_scan, kind):
    """Same |error| everywhere, same fusion (the DTU preset): saddle < as given < one-sided overall."""
    scene_dir, gt_root = synthetic_scan
    scene = load_geometry_scene(scene_dir)
    results = {r.name: r for r in run_depth_geometry(scene, load_dtu_assets(gt_root, 1),
                                                     DepthGeometryOptions.dtu(), ErrorModel(kind, 2.0))}
    errors = {name: r.depth.mean_abs_error for name, r in results.items()}
    assert errors["saddle"] == pytest.approx(errors["as given"], rel=1e-6)
    assert errors["one-sided"] == pytest.approx(errors["as given"], rel=1e-6)
    overall = {name: r.dtu.overall for name, r in results.items()}
    assert overall["saddle"] < overall["as given"] < overall["one-sided"], overall


def test_cli_with_estimated_maps(synthetic_scan, tmp_path, capsys):
    scene_dir, gt_root = synthetic_scan
    from dmvsnet.io import read_pfm, write_pfm
    # "Estimated" maps: ground truth plus a smooth bias, so the as-given map is mostly one-sided.
    for v in range(8):
        gt = read_pfm(scene_dir / "depth_gt" / f"{v:08d}.pfm")
        est = np.where(gt > 0, gt + 1.5 + np.sin(np.arange(gt.shape[1]) / 7.0)[None, :], 0)
        write_pfm(tmp_path / "pred" / "scan1" / "depth_est" / f"{v:08d}.pfm", est.astype(np.float32))
    args = ["experiment", "depth-geometry", "--scene", str(scene_dir), "--gt-root", str(gt_root),
            "--pred", str(tmp_path / "pred"), "--min-views", "3", "--plot", str(tmp_path / "g.png"),
            "--json", str(tmp_path / "g.json")]
    assert main(args) == 0
    rows = {r["variant"]: r for r in json.loads((tmp_path / "g.json").read_text())["rows"]}
    assert rows["saddle"]["depth_error"] == pytest.approx(rows["one-sided"]["depth_error"], rel=1e-6)
    assert rows["saddle"]["overall"] < rows["one-sided"]["overall"]
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"
    assert "one-sided" in capsys.readouterr().out
    assert main(args[:6]) == 2  # neither --pred nor --sigma


def test_missing_ground_truth_names_the_file(synthetic_scan, tmp_path):
    import shutil
    scene_dir, _ = synthetic_scan
    copy = tmp_path / "scan1"
    shutil.copytree(scene_dir, copy)
    (copy / "depth_gt" / "00000003.pfm").unlink()
    with pytest.raises(DMVSNetError, match="00000003.pfm"):
        load_geometry_scene(copy)
