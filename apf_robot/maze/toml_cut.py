"""A faster ``tomllib.loads`` for world files with a large map picture.

tomllib reads a multi-line basic string one character at a time in Python; a world's map
is by far its largest string, so it is cut out before tomllib parses the rest (see
`toml_loads`). Behaviour is tomllib's, value for value and error for error.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

_MAP_OPEN = re.compile(r'^[ \t]*map[ \t]*=[ \t]*"""', re.MULTILINE)
_TABLE_LINE = re.compile(r"^[ \t]*\[", re.MULTILINE)
_NOT_IN_BASIC = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\\]")  # controls but tab/newline; \
# the ASCII characters that are not in _NOT_IN_BASIC, but the newline (a check with
# bytes.translate takes a tenth of the regex's time on a picture, and counts the newlines)
_ALLOWED_ASCII = bytes([9] + [c for c in range(32, 127) if c != ord("\\")])


def toml_loads(text: str) -> dict[str, Any]:
    """``tomllib.loads(text)``, faster for a world with a large map.

    tomllib reads a basic string (``\"\"\"...\"\"\"``) one character at a time in Python,
    which dominates the reading of a large map. When the file's first triple quote opens a top-level
    ``map = \"\"\"`` whose picture holds no escapes, quotes or control characters, the
    picture is cut out and tomllib parses the rest with blank lines in its place (so error
    positions do not move); the picture is then put back as it was. Anything else goes to
    tomllib as it is.
    """
    # as tomllib does first (a one-character search first: a pass of a large picture is
    # several times cheaper than a replace's)
    src = text.replace("\r\n", "\n") if "\r" in text else text
    cut = _cut_map(src)
    if cut is None:
        return tomllib.loads(text)
    rest, picture = cut
    data = tomllib.loads(rest)
    data["map"] = picture
    return data


def _cut_map(src: str) -> tuple[str, str] | None:
    # each pass over a large picture counts (a 64 MB one takes about 0.1 s a pass here):
    # the searches stop at the map's opening, the picture is copied once
    m = _MAP_OPEN.search(src)
    if m is None:
        return None
    opening = m.end() - 3
    if src.find('"""', 0, opening + 2) >= 0 or src.find("'''", 0, opening + 2) >= 0:
        return None  # a triple quote before the map's: it may open a string, keep out
    if _TABLE_LINE.search(src, 0, m.start()):
        return None  # the key would belong to a table
    start = m.end()
    end = src.find('"""', start)
    if end < 0 or src.startswith('"', end + 3):
        return None  # unterminated, or quotes that end the picture itself
    # tomllib drops a newline right after the opening quotes; so does the picture
    first = start + 1 if src.startswith("\n", start) else start
    picture = src[first:end]
    if picture.isascii():  # the usual case: deleting every allowed byte but the newlines
        left = picture.encode("ascii").translate(None, _ALLOWED_ASCII)  # leaves only those
        if left.count(b"\n") != len(left):
            return None
        newlines = len(left) + (first - start)
    elif _NOT_IN_BASIC.search(picture):
        return None
    else:
        newlines = picture.count("\n") + (first - start)
    last = end - (src.rfind("\n", start, end) + 1) if newlines else end - start
    blank = "\n" * newlines + " " * last
    return src[:start] + blank + src[end:], picture
