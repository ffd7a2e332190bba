"""``dmvsnet mesh``: writes a .ply and a .glb that load back with their colours, decimates to --faces,
and refuses bad input with one line, exit 2 and nothing written."""
import logging
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from dmvsnet.cli.main import build_parser, main
from dmvsnet.io.ply import write_ply
from support.spheres import sphere_cloud


def _cloud(tmp_path, normals=True, n=2000):
    sphere = sphere_cloud(n)
    path = tmp_path / "cloud.ply"
    write_ply(path, sphere.points.astype(np.float32), sphere.colors, sphere.normals if normals else None)
    return path


def test_writes_ply_and_glb_that_load_back(tmp_path, capsys):
    cloud = _cloud(tmp_path)
    out_ply, out_glb = tmp_path / "m.ply", tmp_path / "m.glb"
    assert main(["mesh", str(cloud), "--out", str(out_ply), "--out", str(out_glb), "--depth", "5",
                 "--faces", "300", "-q"]) == 0
    meshes = [trimesh.load(p, force="mesh") for p in (out_ply, out_glb)]
    for mesh in meshes:
        assert 150 <= len(mesh.faces) <= 300
        assert np.abs(np.linalg.norm(mesh.vertices, axis=1) - 1).max() < 0.06
        colors = np.asarray(mesh.visual.vertex_colors)[:, :3]
        top = mesh.vertices[:, 2] > 0.2
        assert (colors[top] == [255, 0, 0]).all() and (colors[~top & (mesh.vertices[:, 2] < -0.2)]
                                                         == [0, 0, 255]).all()
    assert len(meshes[0].faces) == len(meshes[1].faces)
    assert f"{len(meshes[1].faces)} faces" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.ply", "m.glb", "m.ply"]  # no temporaries


def _bad_inputs(tmp_path):
    (tmp_path / "text.ply").write_text("hello, not a PLY")
    write_ply(tmp_path / "empty.ply", np.zeros((0, 3), np.float32))
    write_ply(tmp_path / "few.ply", np.random.default_rng(0).random((4, 3)).astype(np.float32))
    cloud = _cloud(tmp_path)
    out = str(tmp_path / "m.ply")
    return {
        "not a PLY": (["mesh", str(tmp_path / "text.ply"), "--out", out], "text.ply: not a readable PLY"),
        "missing": (["mesh", str(tmp_path / "none.ply"), "--out", out], "none.ply: file not found"),
        "no points": (["mesh", str(tmp_path / "empty.ply"), "--out", out], "empty.ply: the cloud has no "),
        "too few": (["mesh", str(tmp_path / "few.ply"), "--out", out], "few.ply: 4 points are too few"),
        "format": (["mesh", str(cloud), "--out", str(tmp_path / "m.obj")], "unknown mesh format '.obj'"),
        "folder": (["mesh", str(cloud), "--out", str(tmp_path / "no/m.ply")], "no such folder"),
        "input": (["mesh", str(cloud), "--out", str(cloud)], "is the input cloud"),
        "twice": (["mesh", str(cloud), "--out", out, "--out", out], "given twice"),
        "depth": (["mesh", str(cloud), "--out", out, "--depth", "20"], "mesh: depth must be at most 13"),
        "quantile": (["mesh", str(cloud), "--out", out, "--density-quantile", "1"], "density_quantile"),
    }


@pytest.mark.parametrize("case", ["not a PLY", "missing", "no points", "too few", "format", "folder", "input",
                                  "twice", "depth", "quantile"])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, caplog, case):
    argv, message = _bad_inputs(tmp_path)[case]
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with caplog.at_level(logging.ERROR):
        assert main(argv) == 2
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and message in errors[0], errors
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_a_cloud_without_normals_is_meshed(tmp_path):
    cloud = _cloud(tmp_path, normals=False)
    assert main(["mesh", str(cloud), "--out", str(tmp_path / "m.glb"), "--depth", "5", "-q"]) == 0
    mesh = trimesh.load(tmp_path / "m.glb", force="mesh")
    assert np.abs(np.linalg.norm(mesh.vertices, axis=1) - 1).max() < 0.05


def test_mesh_help_loads_no_heavy_library():
    probe = ("import sys\nfrom dmvsnet.cli.main import main\ntry:\n    main(['mesh', '--help'])\n"
             "except SystemExit:\n    pass\n"
             "heavy = ('open3d', 'trimesh', 'scipy', 'torch', 'numba')\n"
             "print('HEAVY', sorted(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    assert "--faces N" in out.stdout and "HEAVY []" in out.stdout, out.stdout + out.stderr


def test_help_defaults_are_the_options_defaults():
    from dmvsnet.cli.mesh import DEFAULTS
    from dmvsnet.mesh import MeshOptions

    assert DEFAULTS == {k: getattr(MeshOptions(), k) for k in DEFAULTS}
    sub = next(a for a in build_parser("mesh")._actions if a.dest == "command").choices["mesh"]
    assert {a.dest: a.default for a in sub._actions if a.dest in DEFAULTS} == DEFAULTS
