"""``OUT/.dmvsnet_out.json``: which command wrote which files of an output folder.

The record lists, per command, the files (POSIX paths relative to the folder) it wrote there; any other
file is foreign to it. :mod:`~dmvsnet.pipeline.out_folder` (commands that write into a folder:
``demo``, ``reconstruct``) and :mod:`~dmvsnet.pipeline.whole_out` (commands that write a folder as a
whole: ``sfm``, ``import-colmap``, ``synth``) keep it. This module stays light (no torch): ``synth``
reads and writes it without loading the network code.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Mapping, Sequence

from dmvsnet.io.atomic import atomic_open

RECORD = ".dmvsnet_out.json"
SHOWN = 5  # foreign entries a refusal names


def read_record(root: Path) -> Dict[str, List[str]]:
    """Command -> the files it recorded writing in ``root`` (empty when there is no readable record:
    then nothing there counts as written by a command)."""
    try:
        owners = json.loads((Path(root) / RECORD).read_text()).get("owners", {})
    except (OSError, ValueError, AttributeError):
        return {}
    return {str(c): [str(f) for f in files] for c, files in owners.items() if isinstance(files, list)}


def write_record(root: Path, owners: Mapping[str, Sequence[str]]) -> None:
    """Write ``root``'s record (atomically): command -> the files it wrote, relative to ``root``."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    with atomic_open(root / RECORD, "w") as f:
        json.dump({"owners": {c: list(files) for c, files in owners.items()}}, f, indent=0)


def shown(entries: Sequence[str]) -> str:
    """The first few of ``entries`` for a message, and how many more there are."""
    more = f" and {len(entries) - SHOWN} more" if len(entries) > SHOWN else ""
    return ", ".join(entries[:SHOWN]) + more


__all__ = ["RECORD", "SHOWN", "read_record", "write_record", "shown"]
