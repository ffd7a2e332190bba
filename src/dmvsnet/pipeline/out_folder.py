"""The ``--out`` folder of a command that runs stages into it (``demo``, ``reconstruct``): one lock for
the whole folder, and a record of the files the command wrote there, so that it replaces and removes
its own files only.

``OUT/.dmvsnet_out.json`` lists, per command, the files (paths relative to ``OUT``) it wrote. Any other
file there is *foreign*: the user's, another program's, or another command's. A command refuses foreign
files where it would write or delete (``protected``), and, unless told to tolerate them, anywhere in the
folder; it never deletes them. The lock (``OUT/.lock``, :func:`~dmvsnet.inference.manifest.scene_lock`)
is taken before any stage, so a second run into the same folder is refused at once instead of
replacing what the first one is reading.
"""
from __future__ import annotations

import contextlib
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Sequence, Set, Tuple

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.inference.manifest import LOCK, scene_lock
from dmvsnet.pipeline.out_record import RECORD, read_record, shown, write_record

logger = logging.getLogger(__name__)

# (inode, mtime, size): a file rewritten during the run (atomic writes make a new inode) is the run's own
Stamp = Tuple[int, int, int]


def _stamp(st: os.stat_result) -> Stamp:
    return st.st_ino, st.st_mtime_ns, st.st_size


def list_files(root: Path, subtrees: Sequence[str]) -> Dict[str, Stamp]:
    """The entries of ``root`` by relative POSIX path: every file below the top-level folders
    ``subtrees`` (where the command writes; symbolic links as files, never followed), and each other
    top-level entry as one (a folder as ``NAME/``, not walked: an --out given as a home folder is not
    read through), without the folder's own lock and record."""
    found: Dict[str, Stamp] = {}
    if not root.is_dir():
        return found
    for entry in os.scandir(root):
        if entry.name in (LOCK, RECORD):
            continue
        if entry.name not in subtrees or not entry.is_dir(follow_symlinks=False):
            found[entry.name + ("/" if entry.is_dir(follow_symlinks=False) else "")] = \
                _stamp(entry.stat(follow_symlinks=False))
            continue
        for top, dirs, files in os.walk(entry.path, followlinks=False):
            here = Path(top)
            for name in files + [d for d in dirs if (here / d).is_symlink()]:
                found[(here / name).relative_to(root).as_posix()] = _stamp((here / name).lstat())
    return found


def _under(rel: str, prefix: str) -> bool:
    return rel == prefix or rel.startswith(prefix.rstrip("/") + "/")


@dataclass
class OutFolder:
    """An output folder as one command sees it: the files it owns and the foreign ones (with their
    stamps at the start, so that those the run rewrites become its own)."""

    root: Path
    command: str
    subtrees: Tuple[str, ...]
    owned: Set[str] = field(default_factory=set)
    foreign: Dict[str, Stamp] = field(default_factory=dict)

    def foreign_under(self, prefixes: Sequence[str]) -> List[str]:
        """The foreign files at or below any of ``prefixes`` (relative paths), and those in their way
        (a link or file where one of their folders goes), sorted."""
        return sorted(f for f in self.foreign if any(_under(f, p) or _under(p, f) for p in prefixes))

    def remove_owned(self, prefix: str) -> int:
        """Delete the files of this command at or below ``prefix``, then the folders that left empty
        (never a folder holding anything else); returns the count of files deleted."""
        emptied: Set[Path] = set()
        count = 0
        for rel in sorted(f for f in self.owned if _under(f, prefix)):
            with contextlib.suppress(FileNotFoundError):
                (self.root / rel).unlink()
                count += 1
            self.owned.discard(rel)
            parent = Path(rel).parent
            while parent != Path(".") and _under(parent.as_posix(), prefix):
                emptied.add(parent)
                parent = parent.parent
        for folder in sorted(emptied, key=lambda p: -len(p.parts)):  # deepest first
            with contextlib.suppress(OSError):  # not empty: files of someone else are there
                (self.root / folder).rmdir()
        return count

    def record(self) -> None:
        """Write the record: this command owns what it owned or wrote during the run, every other
        command keeps its entries (those still present); foreign files not rewritten stay foreign."""
        present = list_files(self.root, self.subtrees)
        # (inside a subtree: a path with a "/" before its end; other top-level entries are no one's)
        mine = sorted(f for f, st in present.items() if "/" in f.rstrip("/")
                      and (f not in self.foreign or self.foreign[f] != st))
        # (another command's files may lie where this one does not look)
        owners = {c: sorted(f for f in files if f not in mine and os.path.lexists(self.root / f))
                  for c, files in read_record(self.root).items() if c != self.command}
        owners[self.command] = mine
        write_record(self.root, owners)
        self.owned = set(mine)


def survey(root: PathLike, command: str, subtrees: Sequence[str]) -> OutFolder:
    """What ``command``, writing below the top-level folders ``subtrees``, owns in ``root`` and what
    is foreign to it (reads only)."""
    root = Path(root)
    present = list_files(root, subtrees)
    recorded = set(read_record(root).get(command, []))
    return OutFolder(root, command, tuple(subtrees), {f for f in present if f in recorded},
                     {f: st for f, st in present.items() if f not in recorded})


def check_foreign(folder: OutFolder, protected: Sequence[str], tolerate: bool) -> None:
    """Refuse foreign files in ``protected`` paths, and (unless ``tolerate``) anywhere.

    Raises:
        DMVSNetError: naming the folder, the count of foreign files, the first of them and what to do.
    """
    name = f"`dmvsnet {folder.command}`"
    blocking = folder.foreign_under(protected)
    if blocking:
        raise DMVSNetError(f"{folder.root}: {len(blocking)} file(s) where {name} writes are not its own "
                           f"({shown(blocking)}); it replaces and deletes only files it wrote (a folder "
                           "of an earlier dmvsnet version has no record of them): move them away or "
                           "choose another --out")
    if folder.foreign and not tolerate:
        files = sorted(folder.foreign)
        raise DMVSNetError(f"{folder.root}: holds {len(files)} file(s) that {name} did not write "
                           f"({shown(files)}); choose another --out, or give --overwrite to write beside "
                           "them (they are left as they are)")


@contextlib.contextmanager
def claim_out_folder(root: PathLike, command: str, subtrees: Sequence[str], protected: Sequence[str] = (),
                     tolerate: bool = False) -> Iterator[OutFolder]:
    """Hold ``root``'s lock for the block and yield what ``command`` owns there; the record of its
    files is written when the block ends, also on failure (a rerun then finds them its own).

    ``subtrees``: the top-level folders the command writes below (its files are recorded there only);
    ``protected``: relative paths the command writes or deletes, where foreign files are refused
    always; ``tolerate``: accept foreign files elsewhere (they are left as they are; ``--overwrite``
    of the command).

    Raises:
        DMVSNetError: before anything is written: another process holds the lock, or foreign files
            (see :func:`check_foreign`).
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise DMVSNetError(f"{root}: is a file, not a folder")
    if not (root / LOCK).exists():
        # no run holds the folder (each one makes the lock file): refused here, no lock file is left
        # behind; where one exists, a run that holds it is named first, not the files it is writing
        check_foreign(survey(root, command, subtrees), protected, tolerate)
    with scene_lock(root):
        folder = survey(root, command, subtrees)  # again, now that no other run can change it
        check_foreign(folder, protected, tolerate)
        try:
            yield folder
        finally:
            folder.record()
            logger.debug("%s: %d files of `%s` recorded", root, len(folder.owned), command)


__all__ = ["RECORD", "OutFolder", "list_files", "read_record", "survey", "check_foreign",
           "claim_out_folder"]
