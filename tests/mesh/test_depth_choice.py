"""The Poisson depth chosen from the cloud: the finest whose occupied cells hold enough points, one
level finer for a cloud sampled twice as densely along the surface; what the mesh records and the
stage reports."""
import json

import numpy as np
import pytest

from dmvsnet.io import write_ply
from dmvsnet.mesh import MeshOptions, mesh_cloud
from dmvsnet.mesh.depth_choice import MIN_DEPTH, cell_occupancy, choose_depth
from dmvsnet.pipeline.mesh_step import MeshFiles, mesh_stage
from support.spheres import sphere_cloud


def _square(per_side):
    """A unit square in z = 0 sampled on a ``per_side`` x ``per_side`` grid, (N, 3)."""
    u = np.linspace(0.0, 1.0, per_side)
    x, y = np.meshgrid(u, u)
    return np.c_[x.ravel(), y.ravel(), np.zeros(x.size)]


def test_occupancy_falls_with_depth_to_one_point_per_cell():
    points = _square(200)  # 0.005 apart; cells of 1.1 / 2^depth
    occupancy = [cell_occupancy(points, d) for d in range(5, 10)]
    assert all(a > b for a, b in zip(occupancy[:4], occupancy[1:4]))
    # depth 5: cells of 0.034, about 6.8 x 6.8 points each; from depth 8 (cells of 0.0043) on, cells
    # finer than the spacing: one point in each occupied one
    assert occupancy[0] == pytest.approx((1.1 / 32 / (1 / 199)) ** 2, rel=0.15)
    assert occupancy[3] == occupancy[4] == 1.0


def test_the_depth_follows_the_sampling_density():
    sparse, dense = _square(100), _square(200)  # twice the points per side
    assert choose_depth(sparse, 1.2, 9) == 6  # depth 6: 1.7 x 1.7 points a cell; depth 7: one each
    assert choose_depth(dense, 1.2, 9) == choose_depth(sparse, 1.2, 9) + 1
    assert cell_occupancy(dense, 7) >= 1.2 > cell_occupancy(dense, 8)
    assert choose_depth(dense, 1.2, 6) == 6  # the cap holds
    assert choose_depth(dense, 1000.0, 9) == MIN_DEPTH  # nothing that coarse: the coarsest


def test_options_without_a_depth_mesh_at_the_chosen_one(tmp_path):
    cloud = sphere_cloud(2000)
    chosen = choose_depth(cloud.points, 1.2, 9)
    assert chosen < 9  # 2000 points are too few for 512 cells a side
    mesh = mesh_cloud(cloud, MeshOptions.from_points(threads=1))
    assert mesh.stats["depth"] == chosen
    given = mesh_cloud(cloud, MeshOptions(depth=chosen, threads=1))
    assert len(mesh.faces) == len(given.faces)
    assert mesh_cloud(cloud, MeshOptions.from_points(max_depth=5, threads=1)).stats["depth"] == 5
    # the stage states and stamps the depth solved at
    (tmp_path / "report").mkdir()
    files = MeshFiles.for_cloud(tmp_path / "report" / "scene.ply")
    write_ply(files.cloud, cloud.points, cloud.colors, cloud.normals)
    step = mesh_stage(cloud, files, MeshOptions.from_points(threads=1))
    assert f"octree depth {chosen}," in step.describe()
    assert json.loads(files.stamp.read_text())["stats"]["depth"] == chosen
    reused = mesh_stage(cloud, files, MeshOptions.from_points(threads=1))
    assert reused.reused and f"octree depth {chosen}," in reused.describe()


def test_reconstruct_and_demo_choose_the_depth():
    from dmvsnet.pipeline.demo import DEMO_MESH_DEPTH, DemoOptions
    from dmvsnet.pipeline.reconstruct import ReconstructOptions

    assert ReconstructOptions().mesh.depth is None and ReconstructOptions().mesh.max_depth == 9
    assert DemoOptions().mesh.depth is None and DemoOptions().mesh.max_depth == DEMO_MESH_DEPTH
    assert MeshOptions().depth == 9  # `dmvsnet mesh` keeps its fixed default
