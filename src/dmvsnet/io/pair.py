"""MVSNet view-selection files (``pair.txt``)::

    N                       number of reference views
    ref_id
    k src_1 score_1 ... src_k score_k
    ... (N blocks)
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Collection, List, Optional

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_open


@dataclass
class ViewPair:
    """One reference view with its source views, best first."""

    ref: int
    srcs: List[int]
    scores: List[float]


def read_pair(path: PathLike, existing_views: Optional[Collection[int]] = None) -> List[ViewPair]:
    """Read and validate a pair file.

    Args:
        existing_views: if given, every view id named must be in it (else an error names the line).
    Raises:
        FormatError: naming the file and line on a wrong count, a non-integer id, a bad score, a
            duplicate reference view, a view that does not exist, a view listed as its own source or a
            source listed twice.
    """
    try:
        with open(path, "r") as f:
            lines = [(no, ln.strip()) for no, ln in enumerate(f.read().splitlines(), start=1)]
    except OSError as e:
        raise FormatError(path, f"cannot open: {e.strerror}") from None
    except UnicodeDecodeError:
        raise FormatError(path, "not a text file") from None
    lines = [(no, ln) for no, ln in lines if ln]
    if not lines:
        raise FormatError(path, "empty pair file")

    def integer(text: str, no: int, what: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise FormatError(path, f"{what} {text!r} is not an integer", no) from None

    no, first = lines[0]
    count = integer(first, no, "view count")
    if count < 0:
        raise FormatError(path, f"view count must not be negative, got {count}", no)
    if len(lines) - 1 < 2 * count:
        raise FormatError(path, f"declares {count} views but holds {(len(lines) - 1) // 2} (truncated?)",
                          lines[-1][0])
    if len(lines) - 1 > 2 * count:
        raise FormatError(path, f"declares {count} views but has extra lines", lines[1 + 2 * count][0])
    existing = set(existing_views) if existing_views is not None else None
    pairs: List[ViewPair] = []
    seen = set()
    for i in range(count):
        rno, rline = lines[1 + 2 * i]
        sno, sline = lines[2 + 2 * i]
        ref = integer(rline, rno, "reference view id")
        if ref in seen:
            raise FormatError(path, f"reference view {ref} is listed twice", rno)
        seen.add(ref)
        if existing is not None and ref not in existing:
            raise FormatError(path, f"reference view {ref} does not exist in the scene", rno)
        toks = sline.split()
        k = integer(toks[0], sno, "source count")
        if len(toks) != 1 + 2 * k:
            raise FormatError(path, f"view {ref}: declares {k} source views but the line holds "
                                    f"{(len(toks) - 1) / 2:g} id/score pairs", sno)
        srcs, scores = [], []
        for j in range(k):
            src = integer(toks[1 + 2 * j], sno, "source view id")
            try:
                score = float(toks[2 + 2 * j])
            except ValueError:
                raise FormatError(path, f"score {toks[2 + 2 * j]!r} is not a number", sno) from None
            if not math.isfinite(score):
                raise FormatError(path, f"score {toks[2 + 2 * j]!r} is not finite", sno)
            if existing is not None and src not in existing:
                raise FormatError(path, f"view {ref}: source view {src} does not exist in the scene", sno)
            if src == ref:  # matching a view with itself: every depth is photo-consistent
                raise FormatError(path, f"view {ref} lists itself as a source view", sno)
            if src in srcs:
                raise FormatError(path, f"view {ref}: source view {src} is listed twice", sno)
            srcs.append(src)
            scores.append(score)
        pairs.append(ViewPair(ref, srcs, scores))
    return pairs


def format_pair(pairs: List[ViewPair]) -> str:
    out = [str(len(pairs))]
    for p in pairs:
        out.append(str(p.ref))
        items = " ".join(f"{s} {sc:.6g}" if isinstance(sc, float) else f"{s} {sc}"
                         for s, sc in zip(p.srcs, p.scores))
        out.append(f"{len(p.srcs)} {items}".rstrip())
    return "\n".join(out) + "\n"


def write_pair(path: PathLike, pairs: List[ViewPair]) -> None:
    """Write a pair file atomically (scores with 6 significant digits)."""
    with atomic_open(path, "w") as f:
        f.write(format_pair(pairs))


__all__ = ["ViewPair", "read_pair", "write_pair", "format_pair"]
