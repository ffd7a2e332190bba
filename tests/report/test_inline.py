import json

import pytest

from dmvsnet.errors import DMVSNetError
from dmvsnet.report.inline import inline_json, inline_script

HOSTILE = ["<!--<script>a.jpg", "</script><b>x", "a&b", "-->", "<\\/script>", "&lt;", "\u2028 \u2029",
           "café 写真", "\"'\n\t"]


def test_inline_json_has_no_markup_characters_and_parses_back():
    data = {"cameras": [{"name": n, "centre": [0.5, -1e-9, 3]} for n in HOSTILE], "<key>": "&", "n": None}
    text = inline_json(data)
    assert not set(text) & set("<>&")
    assert text.isascii()  # U+2028/9 (line breaks to JavaScript) come out escaped as well
    assert json.loads(text) == data
    assert "\\u003c!--\\u003cscript\\u003ea.jpg" in text


def test_inline_script_refuses_code_that_would_end_or_extend_the_element():
    assert inline_script("var a = 1 < 2;") == "<script>var a = 1 < 2;</script>"
    for code in ("x = '</script>'", "x = '</SCRIPT '", "x = '<!--'", "x = '<script>'"):
        with pytest.raises(DMVSNetError, match="bundle.js cannot be inlined in a page: it holds"):
            inline_script(code, "bundle.js")
