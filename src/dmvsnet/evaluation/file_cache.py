"""Cache entries of arrays derived from input files, keyed by those files.

A key changes with each file's resolved path, size and modification time and with the caller's own
fields (a layout version, a parameter), so a changed input or a new layout is never read from a stale
entry. Entries are ``.npz`` files written whole (temporary file, then rename); one that cannot be read
or whose key does not match is reported with a warning and treated as absent, and a cache that cannot
be written only costs time.
"""
from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np

from dmvsnet.errors import PathLike
from dmvsnet.io.atomic import atomic_open

logger = logging.getLogger(__name__)


def file_key(files: Sequence[PathLike], **fields) -> str:
    """A 24-hex-digit key of ``files`` (each one's resolved path, size and modification time) and
    ``fields`` (JSON-serialisable)."""
    stamps = []
    for f in files:
        path = Path(f).resolve()
        stat = path.stat()
        stamps.append({"path": str(path), "size": stat.st_size, "mtime_ns": stat.st_mtime_ns})
    blob = json.dumps({"files": stamps, **fields}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def read_entry(path: PathLike, key: str, what: str) -> Optional[Dict[str, np.ndarray]]:
    """The arrays of the entry ``path`` if it holds ``key``; None if it is absent, and None with a
    warning naming ``what`` it holds if it is unreadable or of other inputs."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                raise ValueError("its key does not match the input files")
            return {name: data[name] for name in data.files if name != "key"}
    except FileNotFoundError:
        return None
    except Exception as error:  # a truncated, foreign or stale file: the caller rebuilds it
        logger.warning("%s %s is unreadable (%s); rebuilding it", what, path, error)
        return None


def write_entry(path: PathLike, key: str, arrays: Dict[str, np.ndarray], what: str) -> None:
    """Write ``arrays`` under ``key`` to ``path`` whole; a failure is a warning naming ``what``."""
    try:
        with atomic_open(path) as f:
            np.savez(f, key=np.array(key), **arrays)
    except OSError as error:  # a read-only or full cache costs speed, never the result
        logger.warning("could not write the %s %s (%s); going on without it", what, path, error)


__all__ = ["file_key", "read_entry", "write_entry"]
