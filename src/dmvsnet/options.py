"""The base of every options struct: frozen, checked at construction (COLMAP's ``Check()``), changed
only through a re-checked copy.

A struct derives from :class:`Options`, overrides :meth:`Options.check` with its rules and names
itself in ``PREFIX`` (``"predict"``: messages read ``predict: max_h must ...``)::

    @dataclass(frozen=True)
    class PredictOptions(Options):
        PREFIX = "predict"
        max_h: int = 864

        def check(self) -> "PredictOptions":
            self.require_int("max_h", at_least=32)
            return self

Checking in ``__post_init__`` means no struct holding an impossible value ever exists, so code that
receives one need not check it again; a struct that must change is copied with :meth:`Options.with_`
(or :func:`dataclasses.replace`, the same thing), which checks the copy.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar, NoReturn, Optional, Sequence, Tuple, Type, TypeVar, Union

from dmvsnet.device import check_device
from dmvsnet.errors import DMVSNetError

OptionsT = TypeVar("OptionsT", bound="Options")
Number = Union[int, float]


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)  # True is an int to Python, not to users


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# (frozen in the base too: a subclass that is not frozen is refused by dataclasses when it is defined)
@dataclass(frozen=True)
class Options:
    """Base of the frozen options dataclasses: :meth:`check` runs at construction, :meth:`with_`
    returns a checked copy, and the ``require_*`` validators raise one :class:`DMVSNetError` that
    names the setting, prefixed with ``PREFIX``."""

    PREFIX: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self.check()

    def check(self: OptionsT) -> OptionsT:
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        return self

    def with_(self: OptionsT, **changes: Any) -> OptionsT:
        """A copy with ``changes``, checked as any new struct is."""
        return dataclasses.replace(self, **changes)

    # ---- validators (each reads the field ``name``) ----------------------------------------------
    def fail(self, message: str) -> NoReturn:
        """Raise the :class:`DMVSNetError` of ``message``, prefixed with the struct's ``PREFIX``."""
        raise DMVSNetError(f"{self.PREFIX}: {message}" if self.PREFIX else message)

    def require_int(self, name: str, at_least: Optional[int] = None, optional: bool = False,
                    why: str = "") -> None:
        """``name`` is an integer (not a bool), at least ``at_least`` where given; None too where
        ``optional``. ``why`` is added to the message (what the bound protects)."""
        value = getattr(self, name)
        if optional and value is None:
            return
        if not _is_int(value) or (at_least is not None and value < at_least):
            bound = "" if at_least is None else f" of at least {at_least}"
            self.fail(f"{name} must be {'None or ' if optional else ''}an integer{bound}{why}, got {value!r}")

    def require_threads(self, name: str = "num_threads") -> None:
        """``name`` is a thread count in COLMAP's convention: -1 (all cores) or at least 1."""
        value = getattr(self, name)
        if not _is_int(value) or value == 0 or value < -1:
            self.fail(f"{name} must be -1 (all cores) or at least 1, got {value!r}")

    def require_positive(self, *names: str) -> None:
        """Each of ``names`` is a finite number above 0."""
        for name in names:
            value = getattr(self, name)
            if not (_is_number(value) and value > 0):
                self.fail(f"{name} must be positive, got {value!r}")

    def require_non_negative(self, *names: str) -> None:
        """Each of ``names`` is a finite number of at least 0."""
        for name in names:
            value = getattr(self, name)
            if not (_is_number(value) and value >= 0):
                self.fail(f"{name} must be a number of at least 0, got {value!r}")

    def require_in_range(self, name: str, low: Number, high: Number, values: Optional[Sequence] = None,
                         unit: str = "") -> None:
        """``name`` (or each of ``values``, when the field holds several) is a number in
        [``low``, ``high``]; ``unit`` follows the range in the message."""
        value = getattr(self, name)
        items = (value,) if values is None else tuple(values)
        if not items or not all(_is_number(v) and low <= v <= high for v in items):
            shown = value if values is None else list(items)
            self.fail(f"{name} must be in [{low}, {high}]{unit}, got {shown!r}")

    def require_one_of(self, name: str, choices: Sequence[str], what: Optional[str] = None) -> None:
        """``name`` is one of ``choices`` (``what`` names it in the message; default ``name``)."""
        value = getattr(self, name)
        if value not in choices:
            self.fail(f"unknown {what or name} {value!r}; choose from {', '.join(choices)}")

    def require_type(self, name: str, kind: Union[Type, Tuple[Type, ...]]) -> None:
        """``name`` holds an instance of ``kind`` (a nested options struct, already checked)."""
        value = getattr(self, name)
        if not isinstance(value, kind):
            kinds = kind if isinstance(kind, tuple) else (kind,)
            self.fail(f"{name} must be a {' or '.join(k.__name__ for k in kinds)}, "
                      f"got {type(value).__name__}")

    def require_device(self, name: str = "device") -> None:
        """``name`` is a device name (:func:`dmvsnet.device.check_device`: cpu, cuda or cuda:N)."""
        try:
            check_device(getattr(self, name), name)
        except DMVSNetError as e:
            self.fail(str(e))


__all__ = ["Options"]
