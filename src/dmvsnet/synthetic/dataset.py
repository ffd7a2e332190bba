"""Writing whole synthetic datasets (and single scenes) to disk, all-or-nothing.

Everything is validated before anything is rendered (sizes, view counts, scan ids, user meshes), the
tree is built in a hidden staging folder beside the target and moved into place only when complete, so
a bad input or a crash never leaves partial output.
"""
from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator, List, Optional, Sequence

from tqdm import tqdm

from dmvsnet.synthetic.layouts import DATASET_FILES, DATASET_MARKERS, make_writer
from dmvsnet.synthetic.options import LAYOUTS, SynthOptions
from dmvsnet.synthetic.scene import generate_scene, load_user_parts, rig_for, scene_geometry
from dmvsnet.io.atomic import default_permissions
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.pipeline.whole_out import FolderLayout, whole_out_folder

logger = logging.getLogger(__name__)

SYNTH_DATASET = FolderLayout("synth", DATASET_FILES, DATASET_MARKERS)


def default_options(layout: str) -> SynthOptions:
    """The preset a layout gets when no options are given."""
    return SynthOptions.blendedmvs() if layout == "blendedmvs" else SynthOptions.dtu()


def _scene_ids(layout: str, num_scenes: int, scan_ids: Optional[Sequence[int]]) -> List[int]:
    if isinstance(num_scenes, bool) or not isinstance(num_scenes, int) or num_scenes < 1:
        raise DMVSNetError(f"synth: need at least one scene, got {num_scenes!r}")
    if scan_ids is None:
        return list(range(1, num_scenes + 1))
    ids = [int(i) for i in scan_ids]
    if len(ids) != num_scenes:
        raise DMVSNetError(f"synth: {len(ids)} scan ids given for {num_scenes} scenes")
    if len(set(ids)) != len(ids) or min(ids) < 1:
        raise DMVSNetError(f"synth: scan ids must be distinct positive integers, got {ids}")
    if layout == "blendedmvs":
        raise DMVSNetError("synth: blendedmvs scene ids are derived from the seed; scan ids do not apply")
    return ids


def _check_target(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise DMVSNetError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise DMVSNetError(f"{out}: exists and is not empty; choose a new folder or allow overwriting")


@contextlib.contextmanager
def staged_directory(out: PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield a staging folder beside ``out`` that replaces ``out`` when the block succeeds."""
    out = Path(out)
    _check_target(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    default_permissions(tmp)
    old = None
    if out.is_dir():
        if any(out.iterdir()):
            old = Path(f"{tmp}.old")
            os.replace(out, old)
        else:
            out.rmdir()
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def staged_merge(root: PathLike, expected: Sequence[str] = ()) -> Iterator[Path]:
    """Yield a staging folder inside ``root`` whose files are moved into ``root`` when the block succeeds.

    Raises DMVSNetError before the block runs if one of the ``expected`` top-level names already exists,
    and after it (moving nothing) if any staged file would replace an existing one.
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DMVSNetError(f"{root}: exists and is not a directory")
    for name in expected:
        if (root / name).exists():
            raise DMVSNetError(f"{root / name}: already exists")
    created = not root.exists()
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".synth.", suffix=".partial", dir=root))
    try:
        yield tmp
        files = sorted(p for p in tmp.rglob("*") if p.is_file())
        clash = [p for p in files if (root / p.relative_to(tmp)).exists()]
        if clash:
            raise DMVSNetError(f"{root / clash[0].relative_to(tmp)}: already exists")
        for p in files:
            target = root / p.relative_to(tmp)
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if created and not any(root.iterdir()):
            root.rmdir()


def _write_scenes(writer, options: SynthOptions, ids: Sequence[int], seed: int, user_parts, progress: bool,
                  lists: bool = True) -> None:
    """Render and write the scenes ``ids`` through ``writer``; ``lists``: also write its list files."""
    layout = writer.layout
    shared = rig_for(options, seed) if writer.shared_rig else None
    with tqdm(total=len(ids) * options.num_views, unit="view", desc=f"synth {layout}", disable=not progress,
              leave=False) as bar:
        for index, scene_id in enumerate(ids):
            name = writer.scene_name(scene_id, index)
            bar.set_postfix_str(name)
            # A DTU scan is the same scene whatever else is written with it.
            key = index if layout == "blendedmvs" else scene_id
            cameras = shared if shared is not None else rig_for(options, seed, key)
            geometry = scene_geometry(options, seed, key, user_parts)
            scene = generate_scene(options, seed, key, cameras=cameras, lights=writer.lights,
                                   keep_images=False, on_view=writer.view_sink(name, geometry, cameras),
                                   user_parts=user_parts, progress=bar.update, geometry=geometry)
            writer.add_scene(name, scene_id, scene)
            logger.info("%s: %s written", layout, name)
    if lists:
        writer.finish()


def prepare(options: Optional[SynthOptions], layout: str, num_scenes: int, scan_ids=None):
    """Validate everything a write needs: ``(options, ids, user_parts)``; raises DMVSNetError/FormatError."""
    if layout not in LAYOUTS:
        raise DMVSNetError(f"synth: unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
    options = default_options(layout) if options is None else options
    options.check(layout)
    ids = _scene_ids(layout, num_scenes, scan_ids)
    if layout == "dtu-train" and options.num_lights != 7:
        logger.warning("dtu-train with %d light conditions: the reference loader reads lights 0..6",
                       options.num_lights)
    if layout == "dtu-train" and (options.height, options.width) != (512, 640):
        logger.warning("dtu-train at %dx%d: the reference loader crops 512x640; loaders that crop to the "
                       "image size read it", options.height, options.width)
    return options, ids, load_user_parts(options)


def write_dataset(out: PathLike, options: Optional[SynthOptions] = None, layout: str = "dtu-test",
                  num_scenes: int = 1, seed: int = 0, scan_ids: Optional[Sequence[int]] = None,
                  overwrite: bool = False, progress: bool = False) -> Path:
    """Write ``num_scenes`` scenes in ``layout`` under ``out`` (a new or empty folder; with
    ``overwrite``, replaced as a whole where it is a dataset ``synth`` wrote: nothing else is ever
    deleted, :mod:`~dmvsnet.pipeline.whole_out`). DTU layouts name scans ``scan{id}`` for ids 1..N (or
    ``scan_ids``).

    Returns ``out``. Raises DMVSNetError/FormatError on bad input (also a user mesh inside ``out``),
    before anything is written.
    """
    options, ids, parts = prepare(options, layout, num_scenes, scan_ids)
    out = Path(out)
    meshes = [("--mesh", mesh) for mesh in options.meshes]
    with whole_out_folder(out, SYNTH_DATASET, overwrite, meshes, stage=staged_directory) as tmp:
        _write_scenes(make_writer(layout, tmp, options, seed), options, ids, seed, parts, progress)
    return out


def write_dtu_test_scene(root: PathLike, options: Optional[SynthOptions] = None, seed: int = 0,
                         scan_id: int = 1) -> Path:
    """Write one dtu-test scene ``root/scan{scan_id}`` (and its evaluation assets under ``root`` when
    ``options.eval_assets``) into ``root``, which may already hold other scans. Returns the scan folder.

    The scene equals scan ``scan_id`` of ``write_dataset(..., layout="dtu-test", seed=seed)`` and of
    ``generate_scene(options, seed, scan_id)``. Default options: :meth:`SynthOptions.tiny`.
    """
    options = SynthOptions.tiny() if options is None else options
    options, ids, parts = prepare(options, "dtu-test", 1, [scan_id])
    with staged_merge(root, expected=[f"scan{scan_id}"]) as tmp:
        _write_scenes(make_writer("dtu-test", tmp, options, seed), options, ids, seed, parts, progress=False,
                      lists=False)
    return Path(root) / f"scan{scan_id}"


def write_dtu_train_tree(root: PathLike, options: Optional[SynthOptions] = None, num_scenes: int = 2,
                         seed: int = 0, scan_ids: Optional[Sequence[int]] = None,
                         overwrite: bool = False) -> Path:
    """Write a dtu-train tree (default options :meth:`SynthOptions.tiny` without evaluation assets) at
    ``root``; ``train.txt``/``val.txt`` list the scans. Returns ``root``."""
    options = SynthOptions.tiny(eval_assets=False) if options is None else options
    return write_dataset(root, options, "dtu-train", num_scenes, seed, scan_ids, overwrite)


__all__ = ["write_dataset", "write_dtu_test_scene", "write_dtu_train_tree", "prepare", "default_options",
           "staged_directory", "staged_merge", "SYNTH_DATASET"]
