"""The size weights declare they are meant for (``inference_size`` in the file): one rule for writing it
(``export-weights --inference-size``) and for reading it (``predict`` shrinks its size to it)."""
from __future__ import annotations

from typing import List, Optional

from dmvsnet.errors import DMVSNetError, FormatError, PathLike

MIN_SIDE = 32  # the network's coarsest scale: smaller images have no depth map


def check_inference_size(value: object, name: str = "inference_size",
                         source: Optional[PathLike] = None) -> List[int]:
    """``value`` as ``[height, width]``, each an integer of at least :data:`MIN_SIDE`.

    Raises:
        FormatError: naming ``source``, where the value was read from that file.
        DMVSNetError: naming ``name`` (the setting or flag), where it was given.
    """
    try:
        size = [int(v) for v in value]  # (a list when read back from a file, a tuple when given)
        exact = all(float(v) == s for v, s in zip(value, size))
    except (TypeError, ValueError):
        size, exact = [], False
    if len(size) != 2 or not exact or min(size) < MIN_SIDE:
        message = f"{name} must be [height, width], each at least {MIN_SIDE}, got {value!r}"
        raise DMVSNetError(message) if source is None else FormatError(source, message)
    return size


__all__ = ["MIN_SIDE", "check_inference_size"]
