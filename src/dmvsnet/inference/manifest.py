"""What an output folder of ``dmvsnet predict`` was made with, so a rerun resumes only what is current.

Each ``OUT/SCENE`` holds ``.dmvsnet_predict.json``: the weights' SHA-256, the inference size, the
views per prediction and the depth sampling. A rerun with the same settings skips views whose files
are complete (a PFM's size must match its header); other settings are refused (or, with overwrite,
every view is redone), never mixed. ``.lock`` keeps a second process out while one writes, and
temporary files an interrupted run left are removed.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import logging
import os
import re
from pathlib import Path
from typing import Dict, Iterator, Optional

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io.atomic import atomic_open

logger = logging.getLogger(__name__)

MANIFEST = ".dmvsnet_predict.json"
LOCK = ".lock"


def file_digest(path: PathLike) -> str:
    """SHA-256 of a file (the weights' identity)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def settings_of(options, size) -> Dict:
    """The settings that decide a scene's outputs (``options``: PredictOptions; ``size``: (H, W))."""
    m = options.model
    return {"weights_sha256": options.weights, "size": [int(size[0]), int(size[1])],
            "num_views": options.num_views, "ndepths": list(m.ndepths),
            "interval_ratios": list(m.interval_ratios),
            "num_depth": m.num_depth, "interval_scale": m.interval_scale, "inverse_depth": m.inverse_depth,
            "selection": m.selection, "variant": m.variant,
            # (fp32 outputs keep the key of earlier versions, so their folders stay current)
            "amp": options.precision != "fp32",
            **({"precision": options.precision} if options.precision != "fp32" else {}),
            # (outputs of the network as trained keep the manifest of earlier versions)
            **({"adapt": _adapt_settings(options.adapt)} if options.adapt.enabled else {})}


def _adapt_settings(adapt) -> Dict:
    return {"steps": adapt.steps, "lr": adapt.lr, "ssim_weight": adapt.ssim_weight,
            "stage_weights": list(adapt.stage_weights), "smooth_weight": adapt.smooth_weight,
            "seed": adapt.seed, **({"size": [adapt.max_h, adapt.max_w]} if adapt.max_h else {})}


def read_manifest(out_scene: Path) -> Optional[Dict]:
    path = out_scene / MANIFEST
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # unreadable: as if absent, every view is redone


def check_current(out_scene: Path, settings: Dict, overwrite: bool) -> bool:
    """Whether views already in ``out_scene`` may be kept (same settings); refuse a mix.

    Raises:
        DMVSNetError: ``out_scene`` holds outputs of other settings and ``overwrite`` is off.
    """
    stored = read_manifest(out_scene)
    if stored is None:
        return False
    # both ways: a setting only the stored outputs name (adapted, reduced precision) differs as much as one
    # only these settings name; settings at their defaults are left out of both (settings_of)
    differ = [k for k in {**stored, **settings} if stored.get(k) != settings.get(k)]
    if not differ:
        return True
    if overwrite:
        logger.info("%s: settings changed (%s); every view is redone", out_scene, ", ".join(differ))
        return False
    shown = "; ".join(f"{k}: {stored.get(k, 'not set')} there, {settings.get(k, 'not set')} now"
                      for k in differ)
    raise DMVSNetError(f"{out_scene}: holds depth maps made with other settings ({shown}); use another --out "
                       f"or --overwrite to redo them")


def write_manifest(out_scene: Path, settings: Dict) -> None:
    out_scene.mkdir(parents=True, exist_ok=True)
    with atomic_open(out_scene / MANIFEST, "w") as f:
        json.dump(settings, f, indent=1)


def pfm_complete(path: Path) -> bool:
    """The PFM exists and its size is its header's plus width x height x channels floats."""
    try:
        with open(path, "rb") as f:
            magic = f.readline().strip()
            dims = f.readline().split()
            f.readline()
            header = f.tell()
        channels = {b"Pf": 1, b"PF": 3}.get(magic)
        width, height = int(dims[0]), int(dims[1])
    except (OSError, ValueError, IndexError):
        return False
    return channels is not None and os.path.getsize(path) == header + 4 * channels * width * height


# The temporary files predict's atomic writes make (io/atomic.py: ".NAME.XXXXXXXX.tmp.EXT", tempfile's 8
# random characters), in the folders predict writes, with the extensions it writes: only those are an
# interrupted run's; a user's ".notes.tmp.txt" beside them is not, and is left alone.
_LEFTOVER = re.compile(r"\..+\.[a-z0-9_]{8}\.tmp\.(pfm|txt|jpg|json)")
_OUTPUT_DIRS = ("", "depth_est", "confidence", "cams", "images")


def remove_leftovers(out_scene: Path) -> int:
    """Delete the temporary files (``.NAME.XXXXXXXX.tmp.EXT``) an interrupted run of predict left in the
    folders it writes; their count."""
    count = 0
    for sub in _OUTPUT_DIRS:
        folder = out_scene / sub
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if _LEFTOVER.fullmatch(p.name) and p.is_file() and not p.is_symlink():
                p.unlink()
                count += 1
    return count


@contextlib.contextmanager
def scene_lock(out_scene: Path) -> Iterator[None]:
    """Hold ``out_scene/.lock`` while writing.

    Raises:
        DMVSNetError: another process holds it.
    """
    out_scene.mkdir(parents=True, exist_ok=True)
    with open(out_scene / LOCK, "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno in (errno.EAGAIN, errno.EACCES):
                raise DMVSNetError(f"{out_scene}: another dmvsnet process is writing this folder (it "
                                   f"holds the lock {out_scene / LOCK}); wait for it or use another "
                                   "--out") from None
            raise
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


__all__ = ["MANIFEST", "LOCK", "file_digest", "settings_of", "read_manifest", "check_current",
           "write_manifest", "pfm_complete", "remove_leftovers", "scene_lock"]
