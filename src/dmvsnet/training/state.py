"""Training checkpoints: the released layout (``model``, ``optimizer``, ``lr_scheduler``, ``epoch`` = last
completed epoch) plus what an exact resume needs: the position to continue from, the run's settings,
the variant, and the random generators' states. Written atomically.

Files in the output folder: ``model_{epoch:06d}.ckpt`` after each epoch (the release's names) and
``last.ckpt``, rewritten at each epoch end and every ``checkpoint_every`` steps within an epoch;
with ``keep_step_checkpoints`` each of those step checkpoints also stays as ``step_{global_step:07d}.ckpt``
(for averaging the last ones of a run, or judging its learning curve).
"""
from __future__ import annotations

import logging
import os
import random
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np
import torch

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io.atomic import atomic_path
from dmvsnet.model.checkpoint import extract_state_dict, infer_options, read_checkpoint, save_checkpoint
from dmvsnet.training.config import TrainConfig

logger = logging.getLogger(__name__)

LAST = "last.ckpt"


def epoch_checkpoint_name(epoch: int) -> str:
    return f"model_{epoch:06d}.ckpt"


def step_checkpoint_name(global_step: int) -> str:
    return f"step_{global_step:07d}.ckpt"


@dataclass(frozen=True)
class Progress:
    """Where training continues: ``step`` optimizer steps of ``epoch`` are done; ``global_step`` in all."""

    epoch: int = 0
    step: int = 0
    global_step: int = 0


def rng_state() -> Dict[str, Any]:
    """torch / numpy / python generator states, in types a weights-only load accepts."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_py = random.getstate()
    return {"torch": torch.get_rng_state(), "numpy_keys": torch.from_numpy(keys.astype(np.int64)),
            "numpy": [kind, int(pos), int(has_gauss), float(gauss)],
            "python": [version, list(internal), gauss_py]}


def set_rng_state(state: Dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    kind, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, state["numpy_keys"].numpy().astype(np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_py = state["python"]
    random.setstate((version, tuple(internal), gauss_py))


def save_training_state(path: Path, model: torch.nn.Module, optimizer, scheduler, config: TrainConfig,
                        progress: Progress, world_size: int, scaler=None,
                        metrics: Optional[Dict[str, float]] = None) -> None:
    """Write a training checkpoint atomically (``epoch``: the last completed epoch, -1 if none)."""
    completed = progress.epoch - 1  # mid-epoch, the epoch in progress is not complete either
    extra = {"variant": config.model.variant, "options": config.to_dict()["model"],
             "config": config.to_dict(),
             "progress": {"epoch": progress.epoch, "step": progress.step,
                          "global_step": progress.global_step},
             "world_size": int(world_size), "rng": rng_state(), "metrics": dict(metrics or {})}
    if scaler is not None:
        extra["grad_scaler"] = scaler.state_dict()
    save_checkpoint(path, model, completed, optimizer, scheduler, extra)


def keep_copy(path: Path, copy: Path) -> None:
    """``copy`` of the checkpoint ``path`` as it is now: a hard link (``path`` is only ever replaced,
    never rewritten in place, so the link keeps this version), or a copy where links are not possible."""
    copy.unlink(missing_ok=True)
    try:
        os.link(path, copy)
    except OSError:
        with atomic_path(copy) as tmp:
            shutil.copyfile(path, tmp)


def resolve_resume_path(path: PathLike) -> Path:
    """A checkpoint file, or a training output folder (its ``last.ckpt``)."""
    p = Path(path)
    if p.is_dir():
        if not (p / LAST).is_file():
            raise DMVSNetError(f"{p}: no {LAST} to resume from")
        return p / LAST
    if not p.is_file():
        raise DMVSNetError(f"{p}: resume checkpoint not found")
    return p


def resume_progress(ckpt: Dict[str, Any], steps_per_epoch: int) -> Progress:
    """The position to continue from: the stored one, or (a checkpoint without it, e.g. the
    release's) the start of the epoch after ``epoch``."""
    stored = ckpt.get("progress")
    if isinstance(stored, dict):
        return Progress(int(stored["epoch"]), int(stored["step"]), int(stored["global_step"]))
    epoch = int(ckpt.get("epoch", -1)) + 1
    return Progress(epoch, 0, epoch * steps_per_epoch)


def check_resumable(ckpt: Dict[str, Any], config: TrainConfig, path: PathLike) -> None:
    """Refuse a checkpoint of another variant (stored name or, failing that, the weights' architecture)."""
    if not all(k in ckpt for k in ("model", "optimizer", "lr_scheduler")):
        raise FormatError(path, "not a training checkpoint (needs model, optimizer and lr_scheduler); "
                                "use it as initial weights (--init) instead")
    want = config.model.variant
    stored = ckpt.get("variant")
    found = stored if isinstance(stored, str) else \
        infer_options(extract_state_dict(ckpt, path), path=path).variant
    if found != want:
        raise DMVSNetError(f"{path}: checkpoint is of variant {found!r}, this run trains {want!r}; resume "
                           f"with --variant {found} or start a new run")


def load_resume(path: PathLike, config: TrainConfig) -> Dict[str, Any]:
    """Read and check a checkpoint to resume ``config`` from."""
    ckpt = read_checkpoint(path)
    check_resumable(ckpt, config, path)
    return ckpt


__all__ = ["LAST", "Progress", "epoch_checkpoint_name", "rng_state", "set_rng_state", "save_training_state",
           "resolve_resume_path", "resume_progress", "check_resumable", "load_resume"]
