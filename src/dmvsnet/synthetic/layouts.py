"""Writers of the three dataset layouts, byte-compatible with the real datasets' readers.

dtu-train (the MVSNet-preprocessed DTU training set)::

    Rectified/scanN_train/rect_{v+1:03d}_{light}_r5000.png   RGB, H x W, lights 0 .. L-1
    Depths_raw/scanN/depth_map_{v:04d}.pfm                   raw size (1200x1600 for 512x640), 0 = invalid
    Depths_raw/scanN/depth_visual_{v:04d}.png                grey, raw size, 255 = valid depth
    Cameras/train/{v:08d}_cam.txt                           K of the image downsampled 4x, one set for all
    Cameras/pair.txt                                        one for all scans
    train.txt, val.txt                                      scan lists

  The rig is shared by all scans (as DTU's is), so pair scores are summed and depth ranges taken over
  all scans. Raw depth pixel (2(y + start_h), 2(x + start_w)) sees along image pixel (x, y)'s ray, so the
  reference loader's nearest-neighbour halving and centre crop give the image's exact depth.

dtu-test (the MVSNet DTU test set)::

    scanN/images/{v:08d}.jpg, scanN/cams/{v:08d}_cam.txt (K at image resolution), scanN/pair.txt
    scanN/depth_gt/{v:08d}.pfm                              exact z-depth at image resolution (our extra)
    test.txt

  Images use light condition ``options.render_test_light`` (3 = all lights on, as DTU's test images).

blendedmvs (low-res set)::

    ID/blended_images/{v:08d}.jpg, ID/cams/{v:08d}_cam.txt (depth line: min interval num max),
    ID/cams/pair.txt, ID/rendered_depth_maps/{v:08d}.pfm (0 where no surface)
    training_list.txt, validation_list.txt, all_list.txt

DTU layouts also get the evaluation assets of every scan (see :mod:`.eval_assets`).
"""
from __future__ import annotations

import hashlib
import logging
from pathlib import Path
from typing import Callable, Dict, List, Sequence

import numpy as np

from dmvsnet.synthetic.cameras import dtu_raw_layout, raw_pixel_coordinates
from dmvsnet.synthetic.eval_assets import compute_eval_assets, write_eval_assets
from dmvsnet.synthetic.options import SynthOptions
from dmvsnet.synthetic.render import ViewRender, cast_depth
from dmvsnet.synthetic.view_files import cam_file, view_pairs
from dmvsnet.io.atomic import atomic_open
from dmvsnet.io.cams import write_cam
from dmvsnet.io.images import write_image
from dmvsnet.io.pair import write_pair
from dmvsnet.io.pfm import write_pfm

logger = logging.getLogger(__name__)


def scan_name(scan_id) -> str:
    return f"scan{scan_id}"


def blendedmvs_id(seed: int, index: int) -> str:
    """A 24-hex-character scene id (BlendedMVS style) derived from the seed and the scene index."""
    return hashlib.sha256(f"dmvsnet-synth:{int(seed)}:{int(index)}".encode()).hexdigest()[:24]


def write_list(path: Path, names: Sequence[str]) -> None:
    with atomic_open(path, "w") as f:
        f.write("".join(f"{n}\n" for n in names))


def split_train_val(names: Sequence[str]) -> tuple:
    """Last fifth (at least one) for validation; a single scene serves both."""
    names = list(names)
    if len(names) < 2:
        return names, names
    k = max(1, len(names) // 5)
    return names[:-k], names[-k:]


# ---- paths (the exact names the reference loaders build) -----------------------------------------
def dtu_train_image_path(root, scan: str, view: int, light: int) -> Path:
    return Path(root) / "Rectified" / f"{scan}_train" / f"rect_{view + 1:03d}_{light}_r5000.png"


def dtu_train_depth_path(root, scan: str, view: int) -> Path:
    return Path(root) / "Depths_raw" / scan / f"depth_map_{view:04d}.pfm"


def dtu_train_mask_path(root, scan: str, view: int) -> Path:
    return Path(root) / "Depths_raw" / scan / f"depth_visual_{view:04d}.png"


def dtu_train_cam_path(root, view: int) -> Path:
    return Path(root) / "Cameras" / "train" / f"{view:08d}_cam.txt"


def dtu_test_paths(scene_dir, view: int) -> Dict[str, Path]:
    d = Path(scene_dir)
    return {"image": d / "images" / f"{view:08d}.jpg", "cam": d / "cams" / f"{view:08d}_cam.txt",
            "depth": d / "depth_gt" / f"{view:08d}.pfm"}


def blendedmvs_paths(scene_dir, view: int) -> Dict[str, Path]:
    d = Path(scene_dir)
    return {"image": d / "blended_images" / f"{view:08d}.jpg", "cam": d / "cams" / f"{view:08d}_cam.txt",
            "depth": d / "rendered_depth_maps" / f"{view:08d}.pfm"}


class LayoutWriter:
    """Receives rendered views and finished scenes and writes one layout under ``root``.

    Subclasses set ``lights`` (conditions to render) and ``shared_rig`` (one rig for all scenes).
    """

    layout = ""
    shared_rig = True

    def __init__(self, root: Path, options: SynthOptions, seed: int):
        self.root = Path(root)
        self.options = options
        self.seed = seed
        self.lights = (options.render_test_light,)
        self.names: List[str] = []

    def scene_name(self, scene_id, index: int) -> str:
        return scan_name(scene_id)

    def view_sink(self, name: str, geometry, cameras) -> Callable[[int, ViewRender], None]:
        raise NotImplementedError

    def add_scene(self, name: str, scene_id, scene) -> None:
        self.names.append(name)
        if self.options.eval_assets and self.layout.startswith("dtu"):
            write_eval_assets(self.root, int(scene_id), compute_eval_assets(scene))

    def finish(self) -> None:
        pass


class DtuTestWriter(LayoutWriter):
    layout = "dtu-test"
    full_depth_line = False

    def paths(self, name: str, view: int) -> Dict[str, Path]:
        return dtu_test_paths(self.root / name, view)

    def pair_path(self, name: str) -> Path:
        return self.root / name / "pair.txt"

    def view_sink(self, name, geometry, cameras):
        q = self.options.jpeg_quality

        def sink(v: int, view: ViewRender) -> None:
            p = self.paths(name, v)
            write_image(p["image"], view.images[0], jpeg_quality=q)
            write_pfm(p["depth"], view.depth)
        return sink

    def add_scene(self, name, scene_id, scene):
        o = self.options
        for v, (camera, (lo, hi)) in enumerate(zip(scene.cameras, scene.depth_bounds)):
            cam = cam_file(camera, lo, hi, o.num_depth, o.depth_margin, full_depth_line=self.full_depth_line)
            write_cam(self.paths(name, v)["cam"], cam)
        write_pair(self.pair_path(name), scene.pairs)
        super().add_scene(name, scene_id, scene)

    def finish(self):
        write_list(self.root / "test.txt", self.names)


class BlendedMVSWriter(DtuTestWriter):
    layout = "blendedmvs"
    shared_rig = False  # every BlendedMVS scene has its own cameras
    full_depth_line = True

    def scene_name(self, scene_id, index):
        return blendedmvs_id(self.seed, index)

    def paths(self, name, view):
        return blendedmvs_paths(self.root / name, view)

    def pair_path(self, name):
        return self.root / name / "cams" / "pair.txt"

    def finish(self):
        train, val = split_train_val(self.names)
        write_list(self.root / "training_list.txt", train)
        write_list(self.root / "validation_list.txt", val)
        write_list(self.root / "all_list.txt", self.names)


class DtuTrainWriter(LayoutWriter):
    layout = "dtu-train"

    def __init__(self, root, options, seed):
        super().__init__(root, options, seed)
        self.lights = tuple(range(options.num_lights))
        self.raw = dtu_raw_layout(options.height, options.width)
        self.cameras = None
        self.scores = None
        self.bounds = None

    def view_sink(self, name, geometry, cameras):
        xs, ys = raw_pixel_coordinates(self.raw)
        shape = (self.raw.raw_height, self.raw.raw_width)

        def sink(v: int, view: ViewRender) -> None:
            for light, image in zip(self.lights, view.images):
                write_image(dtu_train_image_path(self.root, name, v, light), image)
            raw_depth = cast_depth(geometry.caster, cameras[v], xs, ys)[0].reshape(shape)
            write_pfm(dtu_train_depth_path(self.root, name, v), raw_depth)
            visual = np.where(raw_depth > 0, 255, 0).astype(np.uint8)
            write_image(dtu_train_mask_path(self.root, name, v), visual)
        return sink

    def add_scene(self, name, scene_id, scene):
        if self.scores is None:
            self.cameras, self.bounds = scene.cameras, scene.depth_bounds.copy()
            self.scores = np.zeros_like(scene.scores)
        self.scores += scene.scores
        self.bounds[:, 0] = np.minimum(self.bounds[:, 0], scene.depth_bounds[:, 0])
        self.bounds[:, 1] = np.maximum(self.bounds[:, 1], scene.depth_bounds[:, 1])
        super().add_scene(name, scene_id, scene)

    def finish(self):
        o = self.options
        for v, (camera, (lo, hi)) in enumerate(zip(self.cameras, self.bounds)):
            write_cam(dtu_train_cam_path(self.root, v),
                      cam_file(camera, lo, hi, o.num_depth, o.depth_margin, intrinsic_scale=0.25))
        write_pair(self.root / "Cameras" / "pair.txt", view_pairs(self.scores, o.num_src))
        train, val = split_train_val(self.names)
        write_list(self.root / "train.txt", train)
        write_list(self.root / "val.txt", val)


WRITERS = {"dtu-train": DtuTrainWriter, "dtu-test": DtuTestWriter, "blendedmvs": BlendedMVSWriter}

# The files the writers above write (and the evaluation assets, dmvsnet.evaluation.dtu_assets), as
# paths of regular expressions: ``synth --overwrite`` replaces a dataset of an earlier version (no
# record) only where every file is one of them (dmvsnet.pipeline.whole_out).
_SCAN, _BLENDED = r"scan\d+", r"[0-9a-f]{24}"
DATASET_FILES = (
    rf"{_SCAN}/images/\d{{8,}}\.jpg", rf"{_SCAN}/cams/\d{{8,}}_cam\.txt", rf"{_SCAN}/pair\.txt",
    rf"{_SCAN}/depth_gt/\d{{8,}}\.pfm", r"test\.txt",
    rf"{_BLENDED}/blended_images/\d{{8,}}\.jpg", rf"{_BLENDED}/cams/(\d{{8,}}_cam|pair)\.txt",
    rf"{_BLENDED}/rendered_depth_maps/\d{{8,}}\.pfm", r"(training|validation|all)_list\.txt",
    rf"Rectified/{_SCAN}_train/rect_\d{{3,}}_\d+_r5000\.png", rf"Depths_raw/{_SCAN}/depth_map_\d{{4,}}\.pfm",
    rf"Depths_raw/{_SCAN}/depth_visual_\d{{4,}}\.png", r"Cameras/train/\d{8,}_cam\.txt", r"Cameras/pair\.txt",
    r"(train|val)\.txt",
    r"Points/stl/stl\d{3,}_total\.ply", r"ObsMask/ObsMask\d+_\d+\.mat", r"ObsMask/Plane\d+\.mat",
)
# the list each layout's finish() writes last: a complete dataset of any layout has one
DATASET_MARKERS = (r"test\.txt", r"all_list\.txt", r"train\.txt")


def make_writer(layout: str, root: Path, options: SynthOptions, seed: int) -> LayoutWriter:
    return WRITERS[layout](root, options, seed)


__all__ = ["LayoutWriter", "DtuTrainWriter", "DtuTestWriter", "BlendedMVSWriter", "WRITERS", "make_writer",
           "scan_name", "blendedmvs_id", "dtu_train_image_path", "dtu_train_depth_path",
           "dtu_train_mask_path", "dtu_train_cam_path", "dtu_test_paths", "blendedmvs_paths",
           "split_train_val", "DATASET_FILES", "DATASET_MARKERS"]
