"""Text put inside a page's ``<script>`` elements, where ``html.escape`` does not apply.

The HTML parser reads a script's content as raw text until ``</script``, and ``<!--`` followed by
``<script`` switches it into a state where the next ``</script>`` no longer ends the element: a photo
named ``<!--<script>a.jpg`` in the viewer's JSON swallowed the scripts after it and the rest of the
page. So JSON goes in with every ``<``, ``>`` and ``&`` written as a ``\\u`` escape, which JSON reads
back as the same character and the HTML parser never sees; code (our own assets) is refused if it
holds one of these sequences rather than silently altered.
"""
from __future__ import annotations

import base64
import json
import re
from typing import Any

import numpy as np

from dmvsnet.errors import DMVSNetError

_JSON_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026"}
_SCRIPT_BREAKERS = re.compile(r"</script|<!--|<script", re.IGNORECASE)


def inline_json(data: Any) -> str:
    """``data`` as compact JSON safe between ``<script type="application/json">`` and ``</script>``:
    no ``<``, ``>`` or ``&`` (nor any non-ASCII character) appears in it, and ``JSON.parse`` /
    ``json.loads`` of it give ``data`` back."""
    text = json.dumps(data, separators=(",", ":"))  # ensure_ascii: U+2028/9 etc. come out escaped too
    # Outside strings JSON has none of these characters, so each one found is inside a string.
    return re.sub("[<>&]", lambda m: _JSON_ESCAPES[m.group()], text)


def inline_script(code: str, name: str = "script") -> str:
    """``code`` wrapped in a ``<script>`` element.

    Raises:
        DMVSNetError: when ``code`` holds ``</script``, ``<script`` or ``<!--``, which would end the
            element early or make the parser run past its end (``name`` says which asset).
    """
    found = _SCRIPT_BREAKERS.search(code)
    if found:
        raise DMVSNetError(f"{name} cannot be inlined in a page: it holds {found.group()!r} at character "
                           f"{found.start()}")
    return f"<script>{code}</script>"


def b64_array(array: np.ndarray) -> str:
    """The bytes of ``array`` (C order, its own dtype) as base64 text, which JSON strings and the
    HTML parser take as they are; the viewer script reads them back into a typed array."""
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


__all__ = ["inline_json", "inline_script", "b64_array"]
