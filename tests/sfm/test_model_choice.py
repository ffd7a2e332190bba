"""Mapping more than once and keeping the model that explains the dense tracks (dmvsnet.sfm.model_choice)."""
import numpy as np
import pycolmap
import pytest
from scipy.spatial.transform import Rotation

from support.sweeps import exact_tracks, surface_points, sweep, sweep_model

from dmvsnet.sfm import model_choice
from dmvsnet.sfm.model_choice import choose_model, initial_pairs


def bent(extrinsics, degrees, seed):
    """The sweep with every camera but the first turned by about ``degrees``: a model from a poor start."""
    rng = np.random.default_rng(seed)
    out = [extrinsics[0]]
    for e in extrinsics[1:]:
        turn = Rotation.from_rotvec(rng.normal(0, np.radians(degrees), 3)).as_matrix()
        m = e.copy()
        m[:3] = turn @ m[:3]
        out.append(m)
    return out


@pytest.fixture
def sweep_runs():
    """The true model, models bent by 0.3, 0.2 and 0.1 degrees, and tracks that the true one explains."""
    truth = sweep()
    models = {"truth": sweep_model(truth)}
    for k, degrees in enumerate((0.3, 0.2, 0.1)):
        models[degrees] = sweep_model(bent(truth, degrees, seed=k))
    tracks = exact_tracks(models["truth"], surface_points(n=400), noise=0.2)
    return models, tracks


def runner(order):
    asked = []

    def again(run):
        asked.append(run)
        return order[run - 1]
    return again, asked


def test_mapping_stops_once_two_runs_agree_and_keeps_the_best(sweep_runs):
    models, tracks = sweep_runs
    twin = sweep_model(sweep())  # a second run landing on the same cameras
    again, asked = runner([models[0.2], models["truth"], twin, models[0.1]])
    kept, choice = choose_model(models[0.3], again, None, runs=8, track_source=lambda rec: tracks)
    assert asked == [1, 2, 3]  # the fourth run agreed with the third: no fifth
    assert kept is models["truth"] and choice.kept == 2
    assert choice.costs[0] > choice.costs[1] > choice.costs[2]
    assert np.isclose(choice.costs[2], choice.costs[3])
    assert choice.tracks == 400 and "mapped 4 times" in choice.describe()
    assert "kept run 3" in choice.describe()


def test_without_agreement_every_run_is_made_and_the_lowest_cost_kept(sweep_runs):
    models, tracks = sweep_runs
    again, asked = runner([models[0.2], models[0.1]])
    kept, choice = choose_model(models[0.3], again, None, runs=3, track_source=lambda rec: tracks)
    assert asked == [1, 2] and kept is models[0.1] and choice.kept == 2


def test_a_run_without_a_model_or_with_cameras_no_lens_has_is_passed_over(sweep_runs, monkeypatch):
    models, tracks = sweep_runs
    # the truth's cameras called implausible: the bent model with cameras a lens could have is kept
    monkeypatch.setattr(model_choice, "implausible",
                        lambda rec: "a focal length past any lens" if rec is models["truth"] else None)
    again, asked = runner([None, models["truth"], models[0.2]])
    kept, choice = choose_model(models[0.3], again, None, runs=4, track_source=lambda rec: tracks)
    assert asked == [1, 2, 3] and kept is models[0.2]
    assert choice.costs[1] is None and "not scored" in choice.describe()
    assert choice.costs[2] < choice.costs[3]  # (lower, yet not kept)


def test_the_tracks_come_from_the_model_placing_the_most_photos(sweep_runs):
    models, tracks = sweep_runs
    few = sweep_model(sweep()[:2], names=["0.jpg", "1.jpg"])  # places 2 photos: no tracks from it
    sources = []

    def source(rec):
        sources.append(len(rec.images))
        return tracks
    again, _ = runner([models[0.2], models["truth"], models["truth"]])
    kept, choice = choose_model(few, again, None, runs=5, track_source=source)
    assert sources == [5] and kept is models["truth"]
    # scored once the tracks are there: the 3 photos of 5 it leaves out cost it the cap on 3/5 of them
    assert np.isclose(choice.costs[0], 0.6 * model_choice.OUTLIER_PX ** 2, rtol=0.02)
    assert choice.costs[2] < 0.1


def test_one_run_maps_once():
    first = object()
    kept, choice = choose_model(first, lambda run: pytest.fail("mapped again"), None, runs=1)
    assert kept is first and choice is None


def test_starts_are_the_best_matched_pairs_spread_over_the_photos(tmp_path):
    db = pycolmap.Database.open(tmp_path / "database.db")
    camera = db.write_camera(pycolmap.Camera.create_from_model_name(1, "SIMPLE_PINHOLE", 500.0, 64, 48))
    ids = [db.write_image(pycolmap.Image(name=f"{k}.jpg", camera_id=camera)) for k in range(5)]
    inliers = {(0, 1): 500, (1, 2): 450, (2, 3): 400, (0, 3): 300, (3, 4): 200, (0, 4): 150, (1, 4): 60}
    for (a, b), count in inliers.items():
        geometry = pycolmap.TwoViewGeometry()
        geometry.inlier_matches = np.tile(np.arange(count)[:, None], (1, 2)).astype(np.uint32)
        db.write_two_view_geometry(ids[a], ids[b], geometry)
    db.close()
    index = {i: k for k, i in enumerate(ids)}
    order = [tuple(sorted(index[i] for i in pair)) for pair in initial_pairs(tmp_path / "database.db")]
    # the best matched pair, then the best one sharing no photo with it, then (none left) by matches
    assert order == [(0, 1), (2, 3), (1, 2), (0, 3), (3, 4), (0, 4)]  # (1, 4): too few matches


def test_a_kept_model_that_explains_the_tracks_poorly_is_said_to(sweep_runs, caplog):
    models, tracks = sweep_runs
    again, _ = runner([models[0.3]])
    with caplog.at_level("WARNING", logger="dmvsnet.sfm.model_choice"):
        _, choice = choose_model(models[0.3], again, None, runs=2, track_source=lambda rec: tracks)
    assert min(choice.costs) > model_choice.POOR_COST and choice.poor
    assert "no run explains the photos well" in choice.describe()
    assert any("no run explains" in r.message for r in caplog.records if r.levelname == "WARNING")
    again, _ = runner([models["truth"]])
    _, good = choose_model(models["truth"], again, None, runs=2, track_source=lambda rec: tracks)
    assert not good.poor and "explains the photos well" not in good.describe()
