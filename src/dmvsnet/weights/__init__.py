"""The weights shipped with the package: the one handle on them (:data:`SHIPPED_WEIGHTS`,
:func:`checkpoint_or_shipped`), and the export that makes such a file from a training checkpoint
(:mod:`dmvsnet.weights.export`, loaded on first use).

``dmvsnet_synthetic.pt`` holds the full model trained **on synthetic scenes only** (see its
``training`` entry for the command and data); it exists so the demo and ``dmvsnet predict`` work out of
the box. For real data use the released DTU / Tanks and Temples checkpoints (``--checkpoint``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.lazy import lazy_exports

SHIPPED_WEIGHTS = Path(__file__).resolve().parent / "dmvsnet_synthetic.pt"


def checkpoint_or_shipped(checkpoint: Optional[PathLike]) -> Path:
    """``checkpoint``, or the shipped weights where none is given (None or empty).

    Raises:
        FormatError: none is given and this installation lacks the shipped file.
    """
    if checkpoint:
        return Path(checkpoint)
    if not SHIPPED_WEIGHTS.is_file():
        raise FormatError(SHIPPED_WEIGHTS, "the weights shipped with dmvsnet are missing from this "
                                           "installation; reinstall dmvsnet or give a checkpoint")
    return SHIPPED_WEIGHTS


# the export needs the model package, which needs this handle: loading it on first use breaks the cycle
_EXPORTS = {"export_weights": "export", "average_state_dicts": "export"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = ["SHIPPED_WEIGHTS", "checkpoint_or_shipped", *_EXPORTS]
