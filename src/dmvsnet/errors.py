"""Error types. Every user-facing failure is a :class:`DMVSNetError` with one clear message."""
from __future__ import annotations

import os
from typing import Optional, Union

PathLike = Union[str, "os.PathLike[str]"]


class DMVSNetError(Exception):
    """A failure caused by the user's input or environment (reported without a traceback)."""


class FormatError(DMVSNetError):
    """A file that cannot be read as its format says: names the file and, where known, the line/field."""

    def __init__(self, path: PathLike, message: str, line: Optional[int] = None):
        self.path = os.fspath(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")
