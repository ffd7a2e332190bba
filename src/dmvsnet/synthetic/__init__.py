"""Synthetic multi-view scenes with exact ground truth, written in the DTU and BlendedMVS layouts.

In memory::

    scene = generate_scene(SynthOptions.tiny(), seed=0)        # images, depths, cams, pairs, mesh
    points = scene.sample_surface(spacing=1.0)                 # true surface samples seen by the cameras

On disk::

    write_dataset(out, SynthOptions.dtu(), "dtu-train", num_scenes=4, seed=0)
    scan_dir = write_dtu_test_scene(tmp_path, SynthOptions.tiny(), seed=0)   # tmp_path/scan1 + eval assets
    root = write_dtu_train_tree(tmp_path / "train", num_scenes=2)
"""
from dmvsnet.synthetic.cameras import Camera, dtu_raw_intrinsic, dtu_raw_layout, make_rig
from dmvsnet.synthetic.dataset import write_dataset, write_dtu_test_scene, write_dtu_train_tree
from dmvsnet.synthetic.eval_assets import EvalAssets, compute_eval_assets, write_eval_assets
from dmvsnet.synthetic.scene_mesh import SceneGeometry
from dmvsnet.synthetic.options import LAYOUTS, SynthOptions
from dmvsnet.synthetic.render import ViewRender, render_view
from dmvsnet.synthetic.scene import SyntheticScene, generate_scene, rig_for, scene_geometry

__all__ = [
    "SynthOptions", "LAYOUTS", "SyntheticScene", "generate_scene", "scene_geometry", "rig_for",
    "SceneGeometry", "Camera", "make_rig", "dtu_raw_layout", "dtu_raw_intrinsic", "ViewRender", "render_view",
    "EvalAssets", "compute_eval_assets", "write_eval_assets", "write_dataset", "write_dtu_test_scene",
    "write_dtu_train_tree",
]
