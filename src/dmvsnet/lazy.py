"""Package namespaces whose names load their module on first use (PEP 562).

``dmvsnet.io`` and ``dmvsnet.report`` re-export the functions of their modules, but a command that
needs one reader should not pay for the others' imports (OpenCV, the cloud renderer): importing the
package binds nothing, and ``from dmvsnet.io import read_ply`` loads ``dmvsnet.io.ply`` alone.
"""
from __future__ import annotations

import importlib
from typing import Callable, Dict, List, Tuple


Getter = Callable[[str], object]


def lazy_exports(package: str, exports: Dict[str, str]) -> Tuple[Getter, Callable[[], List[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package`` whose public ``name`` lives in the submodule
    ``exports[name]``; a loaded name is bound in the package, so each is looked up once."""
    namespace = importlib.import_module(package).__dict__

    def getattr_(name: str) -> object:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def dir_() -> List[str]:
        return sorted(set(namespace) | set(exports))

    return getattr_, dir_


__all__ = ["lazy_exports"]
