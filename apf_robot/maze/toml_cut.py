"""A faster ``tomllib.loads`` for world files with a large map picture.

tomllib reads a multi-line basic string one character at a time in Python; a world's map
is by far its largest string, so it is cut out before tomllib parses the rest (see
:func:`toml_loads`). Behaviour is tomllib's, value for value and error for error.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

_MAP_OPEN = re.compile(r'^[ \t]*map[ \t]*=[ \t]*"""', re.MULTILINE)
_TABLE_LINE = re.compile(r"^[ \t]*\[", re.MULTILINE)
_NOT_IN_BASIC = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\\]")  # controls but tab/newline; \


def toml_loads(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``, faster for a world with a large map.

    tomllib reads a basic string (``\"\"\"...\"\"\"``) one character at a time in Python,
    about 0.1 s per million cells. When the file's first triple quote opens a top-level
    ``map = \"\"\"`` whose picture holds no escapes, quotes or control characters, the
    picture is cut out and tomllib parses the rest with blank lines in its place (so error
    positions do not move); the picture is then put back as it was. Anything else goes to
    tomllib as it is.
    """
    src = text.replace("\r\n", "\n")  # as tomllib does first
    cut = _cut_map(src)
    if cut is None:
        return tomllib.loads(text)
    rest, picture = cut
    data = tomllib.loads(rest)
    data["map"] = picture
    return data


def _cut_map(src: str) -> tuple[str, str] | None:
    quotes = [i for i in (src.find('"""'), src.find("'''")) if i >= 0]
    m = _MAP_OPEN.search(src)
    if m is None or not quotes or m.end() - 3 != min(quotes):
        return None  # a triple quote before the map's: it may open a string, keep out
    if _TABLE_LINE.search(src, 0, m.start()):
        return None  # the key would belong to a table
    start = m.end()
    end = src.find('"""', start)
    if end < 0 or src.startswith('"', end + 3):
        return None  # unterminated, or quotes that end the picture itself
    picture = src[start:end]
    if _NOT_IN_BASIC.search(picture):
        return None
    last = picture.rsplit("\n", 1)[-1]
    blank = "\n" * picture.count("\n") + " " * len(last)
    # tomllib drops a newline right after the opening quotes; so does the picture
    return src[:start] + blank + src[end:], picture[1:] if picture.startswith("\n") else picture
