"""Atomic file writes: write to a temporary file beside the target, then rename over it.

A crash or a bad input never leaves a half-written output behind. Temporary names are
``.NAME.XXXXXXXX.tmp.EXT`` (what interrupted runs' cleanup looks for), with ``NAME`` shortened where the
whole would pass the file system's limit on a name's length; a target whose own name passes it is
refused before anything is written.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import IO, Iterator, Tuple

from dmvsnet.errors import DMVSNetError, PathLike


FALLBACK_NAME_MAX = 255  # bytes: ext4, XFS, btrfs, APFS, NTFS (in UTF-16 units)
_RANDOM = 8  # the characters tempfile adds to a prefix


def name_limit(folder: PathLike) -> int:
    """The longest file name (bytes) the file system under ``folder`` (or its nearest existing
    ancestor) allows."""
    folder = Path(folder)
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):  # not reported (or not POSIX): the common limit
        return FALLBACK_NAME_MAX


def check_name_length(path: PathLike) -> None:
    """Refuse an output whose file name is longer than its file system allows (the write would fail
    only at the end, after the work).

    Raises:
        DMVSNetError: naming the file, its length and the limit.
    """
    path = Path(path)
    size, limit = len(os.fsencode(path.name)), name_limit(path.parent)
    if size > limit:
        raise DMVSNetError(f"{path}: the file name is {size} bytes long, the file system allows at most "
                           f"{limit}; choose a shorter name")


def _cut(text: str, size: int) -> str:
    """``text`` shortened to at most ``size`` bytes, on a character boundary."""
    return os.fsencode(text)[:max(size, 0)].decode("utf-8", errors="ignore")


def temp_affixes(folder: PathLike, base: str, suffix: str) -> Tuple[str, str]:
    """``(prefix, suffix)`` for a temporary name ``.BASE.XXXXXXXX SUFFIX`` in ``folder`` that fits the
    name limit: ``base`` is cut to what the dots, ``suffix`` and tempfile's random characters leave."""
    limit = name_limit(folder)
    if len(os.fsencode(suffix)) > limit // 2:
        suffix = ".tmp"  # an "extension" that long is part of the name, not a format to dispatch on
    room = limit - len(os.fsencode(suffix)) - _RANDOM - 2
    return f".{_cut(base, room)}.", suffix


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def default_permissions(path: PathLike) -> None:
    """Give a file or folder made by ``tempfile`` (private: 0600 / 0700) the permissions a plain
    ``open()`` / ``mkdir()`` would have given it."""
    os.chmod(path, (0o777 if os.path.isdir(path) else 0o666) & ~_umask())


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it to ``path`` only on success.

    The temporary name keeps the target's suffix so writers that dispatch on it (cv2) still work.
    """
    path = Path(path)
    check_name_length(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix, suffix = temp_affixes(path.parent, path.stem, f".tmp{path.suffix}")
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        default_permissions(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file for writing that replaces ``path`` when the block exits cleanly."""
    with atomic_path(path) as tmp:
        with open(tmp, mode) as f:
            yield f


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


@contextlib.contextmanager
def atomic_dir(path: PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``path`` that becomes ``path`` only on success.

    For outputs made of many files: a failure removes the temporary folder and leaves ``path`` as it
    was. With ``overwrite`` an existing ``path`` is replaced as a whole after the new one is complete:
    the caller decides that nothing in it is the user's (commands do so through
    :mod:`dmvsnet.pipeline.whole_out`).

    Raises:
        DMVSNetError: before anything is written, when ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    check_name_length(path)  # first: exists() itself fails on a name that is too long
    if path.exists() and not overwrite:
        raise DMVSNetError(f"{path} already exists: choose another output or use --overwrite to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    prefix, suffix = temp_affixes(path.parent, path.name, ".tmp")
    tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=suffix, dir=path.parent))
    try:
        yield tmp
        default_permissions(tmp)
        if path.exists():
            # Move the old output aside first so the new one lands by a single rename.
            prefix, suffix = temp_affixes(path.parent, path.name, ".old")
            old = path.with_name(f"{prefix}{uuid.uuid4().hex[:_RANDOM]}{suffix}")
            os.replace(path, old)
            try:
                os.replace(tmp, path)
            except BaseException:
                os.replace(old, path)
                raise
            _remove(old)
        else:
            os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            _remove(tmp)
        raise
