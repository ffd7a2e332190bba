"""A scene's ``image_names.json``: the user's file name of each view, a JSON list indexed by view id,
written by ``dmvsnet import-colmap`` and ``dmvsnet sfm`` so reports and viewers can show the user's names.

JSON, not one name per line: a file name may hold a newline, a tab or any other character but "/" and
NUL, and JSON strings hold them all. The one thing it cannot hold is a name that is not text: bytes the
file system gave Python as surrogate escapes (not valid UTF-8); those are refused when written.
Scenes written by earlier versions have ``image_names.txt`` (``00000000 <name>`` per line) instead;
it is still read when no JSON file exists.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Dict, List, Sequence

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io.atomic import atomic_open

NAMES_FILE = "image_names.json"
LEGACY_NAMES_FILE = "image_names.txt"

logger = logging.getLogger(__name__)


def unstorable_name(name: Any) -> str:
    """Why ``name`` cannot be stored as a view's name, or "" when it can."""
    if not isinstance(name, str):
        return f"{name!r} is not a string"
    if not name:
        return "the name is empty"
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return (f"{name!r} is not valid UTF-8 (the file system holds bytes that are not text in this "
                "name): rename the file")
    return ""


def check_image_names(names: Sequence[str], where: PathLike) -> None:
    """Refuse, before any work, names :func:`write_image_names` could not store.

    Raises:
        DMVSNetError: naming ``where`` (the photo folder or model) and the first bad name.
    """
    for name in names:
        reason = unstorable_name(name)
        if reason:
            raise DMVSNetError(f"{where}: photo name {reason}")


def write_image_names(scene: PathLike, names: Sequence[str]) -> None:
    """Write the file name of each view, indexed by view id, as ``scene/image_names.json``.

    Raises:
        FormatError: naming the file, when a name is not a non-empty valid Unicode string (nothing written).
    """
    path = Path(scene) / NAMES_FILE
    for v, name in enumerate(names):
        reason = unstorable_name(name)
        if reason:
            raise FormatError(path, f"cannot store the name of view {v}: {reason}")
    # UTF-8 bytes, not the locale's text encoding, so the file reads back the same on any machine.
    text = json.dumps(list(names), ensure_ascii=False, indent=1) + "\n"
    with atomic_open(path, "wb") as f:
        f.write(text.encode("utf-8"))


def _read_json(path: Path) -> List[str]:
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise FormatError(path, f"cannot open: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise FormatError(path, f"not UTF-8 text (byte {e.start})") from None
    try:
        names = json.loads(text)
    except json.JSONDecodeError as e:
        raise FormatError(path, f"not JSON: {e.msg}", e.lineno) from None
    if not isinstance(names, list):
        raise FormatError(path, f"expected a JSON list of names, got {type(names).__name__}")
    for v, name in enumerate(names):
        reason = unstorable_name(name)
        if reason:  # e.g. a "\ud800" escape: valid JSON, but no file's name
            raise FormatError(path, f"view {v}: {reason}")
    return names


def _read_legacy_txt(path: Path) -> List[str]:
    """``00000000 <name>`` per line, as versions before the JSON file wrote it."""
    try:
        lines = path.read_bytes().decode("utf-8").splitlines()
    except OSError as e:
        raise FormatError(path, f"cannot open: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise FormatError(path, f"not UTF-8 text (byte {e.start})") from None
    names: List[str] = []
    for no, line in enumerate(lines, start=1):
        vid, _, name = line.partition(" ")
        if not vid.isdigit() or int(vid) != len(names) or not name:
            raise FormatError(path, f"expected '{len(names):08d} <name>', got {line!r}", no)
        names.append(name)
    return names


def read_image_names(scene: PathLike) -> List[str]:
    """The file names of a scene's views, indexed by view id: ``image_names.json``, else an earlier
    version's ``image_names.txt``; a missing or malformed file is an error (naming the JSON file when
    neither exists)."""
    path = Path(scene) / NAMES_FILE
    legacy = Path(scene) / LEGACY_NAMES_FILE
    if not path.exists() and legacy.exists():
        return _read_legacy_txt(legacy)
    return _read_json(path)


def view_names(scene: PathLike) -> Dict[int, str]:
    """View id -> file name for labels; empty when the scene has no readable names file (scenes made
    by other tools), since a label is never worth failing a report for."""
    try:
        return dict(enumerate(read_image_names(scene)))
    except FormatError as e:
        if Path(e.path).exists():  # a missing file is normal (other tools' scenes); a broken one is news
            logger.warning("%s; views are labelled by number", e)
        return {}


__all__ = ["NAMES_FILE", "LEGACY_NAMES_FILE", "unstorable_name", "check_image_names", "write_image_names",
           "read_image_names", "view_names"]
