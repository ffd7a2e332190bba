"""Small file helpers for tests that build and inspect output folders."""
from pathlib import Path
from typing import List


def write_file(path: Path, text: str = "x") -> Path:
    """``text`` written at ``path``, its folders made."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def tree(root: Path) -> List[str]:
    """Every path under ``root``, relative and sorted (folders too)."""
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))
