"""The ``--out`` folder of a command that writes it as a whole (``sfm``, ``import-colmap``, ``synth``):
built beside it, then put in its place; ``--overwrite`` replaces only a folder such a command wrote.

A folder may be replaced when every entry in it is the command's: recorded in its
``.dmvsnet_out.json`` (:mod:`~dmvsnet.pipeline.out_record`, written into each new folder) as written by
the command or one writing the same layout, or, for a folder of an earlier version (no record), named
as the command names its files (:class:`FolderLayout`), in a folder holding one of the files every
complete output of the layout has. Anything else (a home folder, a folder of photos, a scene with the
user's notes in it) is refused before any work, naming the folder and its first foreign entries, and
nothing is deleted. The inputs of the command (photos, a model, meshes) must not lie in ``--out``.
"""
from __future__ import annotations

import contextlib
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, ContextManager, Iterator, List, Sequence, Set, Tuple

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io.atomic import atomic_dir
from dmvsnet.pipeline.out_record import RECORD, read_record, shown, write_record

logger = logging.getLogger(__name__)

# a folder-swapping writer: (out, overwrite) -> a context yielding the new folder (atomic_dir's shape)
Stage = Callable[[Path, bool], ContextManager[Path]]


@dataclass(frozen=True)
class FolderLayout:
    """What a command writes as a whole folder.

    Attributes:
        command: its name in the record.
        patterns: the files it writes, as POSIX paths whose components are regular expressions (a
            component never holds "/"), e.g. ``r"images/\\d{8,}\\.jpg"``.
        markers: files (patterns, as above) every complete output holds; a folder without a record is
            taken for an earlier version's output only where one of them is there.
        kin: other commands writing the same layout, whose recorded folders this one may replace.
    """

    command: str
    patterns: Tuple[str, ...]
    markers: Tuple[str, ...]
    kin: Tuple[str, ...] = ()

    def parts(self, which: Sequence[str]) -> List[Tuple[re.Pattern, ...]]:
        """``which`` (patterns or markers) split into compiled components."""
        return [tuple(re.compile(c) for c in p.split("/")) for p in which]


def _matches(rel: Tuple[str, ...], patterns: Sequence[Tuple[re.Pattern, ...]], whole: bool) -> bool:
    """Whether the path components ``rel`` match a pattern (``whole``) or the start of a longer one."""
    return any((len(p) == len(rel) if whole else len(p) > len(rel))
               and all(c.fullmatch(name) for c, name in zip(p, rel)) for p in patterns)


def foreign_entries(root: Path, layout: FolderLayout, owned: Set[str]) -> List[str]:
    """The entries of ``root`` that are neither in ``owned`` (relative paths) nor named by the layout,
    sorted; a folder the layout has no files in is one entry (``NAME/``), not walked, so that a home
    folder given as --out is not read through. Links are entries, never followed."""
    patterns = layout.parts(layout.patterns)
    owned_dirs = {p.as_posix() for f in owned for p in Path(f).parents}
    found: List[str] = []

    def visit(folder: Path, rel: Tuple[str, ...]) -> None:
        for entry in sorted(os.scandir(folder), key=lambda e: e.name):
            path = rel + (entry.name,)
            key = "/".join(path)
            if not rel and entry.name == RECORD:
                continue
            if entry.is_dir(follow_symlinks=False):
                if _matches(path, patterns, whole=False) or key in owned_dirs:
                    visit(Path(entry.path), path)
                else:
                    found.append(key + "/")
            elif key not in owned and not _matches(path, patterns, whole=True):
                found.append(key)

    visit(root, ())
    return found


def _is_earlier_output(root: Path, layout: FolderLayout) -> bool:
    """Whether ``root`` holds one of the files every complete output of ``layout`` has."""
    markers = layout.parts(layout.markers)
    for top, dirs, files in os.walk(root):
        rel = Path(top).relative_to(root).parts
        if any(_matches(rel + (name,), markers, whole=True) for name in files):
            return True
        dirs[:] = [d for d in dirs if _matches(rel + (d,), markers, whole=False)]
    return False


def check_replaceable(out: PathLike, layout: FolderLayout) -> None:
    """Refuse to replace ``out`` unless it is absent, empty, or an output of ``layout``'s command (see
    the module's docstring); reads only.

    Raises:
        DMVSNetError: ``out`` is a file, or holds entries the command did not write (naming the folder
            and the first of them).
    """
    out = Path(out)
    if not out.exists() and not out.is_symlink():
        return
    if out.is_symlink() or not out.is_dir():
        raise DMVSNetError(f"{out}: is {'a link' if out.is_symlink() else 'a file'}, not a folder "
                           f"`dmvsnet {layout.command}` wrote; --overwrite replaces only those")
    record = read_record(out)
    writers = (layout.command,) + layout.kin
    owned = {f for c in writers for f in record.get(c, [])}
    foreign = foreign_entries(out, layout, owned)
    earlier = bool(owned) or not any(out.iterdir()) or _is_earlier_output(out, layout)
    if not foreign and earlier:
        return
    name = f"`dmvsnet {layout.command}`"
    if foreign:
        raise DMVSNetError(f"{out}: holds {len(foreign)} entr{'y' if len(foreign) == 1 else 'ies'} {name} "
                           f"did not write ({shown(foreign)}); --overwrite replaces only a folder {name} "
                           "wrote, so nothing was deleted: move them away or choose another --out")
    markers = ", ".join(m.replace("\\", "") for m in layout.markers)  # (the patterns' plain text)
    raise DMVSNetError(f"{out}: is not a folder {name} wrote (it has no record and none of {markers}); "
                       "--overwrite replaces only those, so nothing was deleted: choose another --out")


def refuse_inputs_inside(out: PathLike, inputs: Sequence[Tuple[str, PathLike]]) -> None:
    """Refuse an ``out`` that is an input folder or a folder above one: replacing it would delete the
    input (``inputs``: (option, path) pairs, e.g. ``("--images", photos)``).

    Raises:
        DMVSNetError: naming --out, the option and its path.
    """
    target = Path(out).resolve()
    for option, path in inputs:
        where = Path(path).resolve()
        if where == target or target in where.parents:
            how = "is" if where == target else "holds"
            raise DMVSNetError(f"{out}: --out {how} the {option} input ({path}); the command replaces "
                               f"--out as a whole, so choose an --out outside {path}")


def _files_below(root: Path) -> List[str]:
    """Every file (and link) below ``root``, relative, sorted."""
    found = []
    for top, dirs, files in os.walk(root):
        here = Path(top)
        found += [(here / n).relative_to(root).as_posix() for n in files + [d for d in dirs
                                                                             if (here / d).is_symlink()]]
    return sorted(f for f in found if f != RECORD)


@contextlib.contextmanager
def whole_out_folder(out: PathLike, layout: FolderLayout, overwrite: bool,
                     inputs: Sequence[Tuple[str, PathLike]] = (),
                     stage: Stage = atomic_dir) -> Iterator[Path]:
    """Yield the folder to build the new ``out`` in (``stage``, :func:`~dmvsnet.io.atomic.atomic_dir` or
    a writer of the same shape, puts it in place when the block succeeds), with the record of the files
    written there; with ``overwrite`` the old ``out`` must be replaceable (:func:`check_replaceable`),
    before any work and again before it is replaced (the block may run for a long time).

    Raises:
        DMVSNetError: before anything is written: an input lies in ``out``, ``out`` is not replaceable
            (or, without ``overwrite``, exists: ``stage`` says so); after the block: ``out`` gained
            entries that are not the command's (the new folder is then discarded, ``out`` left as it was).
    """
    out = Path(out)
    refuse_inputs_inside(out, inputs)
    if overwrite:
        check_replaceable(out, layout)
    with stage(out, overwrite) as tmp:
        yield tmp
        write_record(tmp, {layout.command: _files_below(tmp)})
        if overwrite:
            check_replaceable(out, layout)
    logger.debug("%s: written as a whole by `%s`", out, layout.command)


__all__ = ["FolderLayout", "foreign_entries", "check_replaceable", "refuse_inputs_inside",
           "whole_out_folder"]
