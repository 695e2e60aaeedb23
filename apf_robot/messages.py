"""The text of one-line messages: escaping, did-you-mean suggestions, sizes and limits.

Every message a user sees (an [`InputError`][apf_robot.errors.InputError]'s, a progress line) is
one line; these helpers make it so, and state sizes the way the docs do.
"""

from __future__ import annotations

import re


def one_line(text: str) -> str:
    """``text`` with control characters, line breaks and other unprintable characters
    escaped (``\\n``, ``\\x1b``, ``\\u2028``), so that it prints as one line and sends
    nothing to the terminal but text."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def closest(word: str, valid) -> str | None:
    """The valid name most like ``word`` (a misspelling's likely intent), or None."""
    import difflib

    found = difflib.get_close_matches(str(word), [str(v) for v in valid], n=1, cutoff=0.6)
    return found[0] if found else None


def suggest(word: str, valid, otherwise: str = "") -> str:
    """``did you mean 'x'?`` for the closest valid name, else ``otherwise``."""
    close = closest(word, valid)
    return f"did you mean '{close}'?" if close else otherwise


_QUOTED_CHAR = re.compile(r"'([^\x00-\x7f])'")


def code_points(text: str) -> str:
    """A single quoted character outside ASCII followed by its code point: ``'\u0405'`` is
    shown ``'Ѕ' (U+0405)``, so a look-alike (a Cyrillic Ѕ, a fullwidth Ｇ, a lone
    combining accent) can be told from the letter it imitates."""
    return _QUOTED_CHAR.sub(lambda m: f"'{m.group(1)}' (U+{ord(m.group(1)):04X})", text)


def limit(n: int) -> str:
    """A size limit as the docs state it: binary units for the power-of-two limits
    (``64 MiB``, ``1 GiB``), decimal ones otherwise (``1 MB``), so that a message and the
    docs never round the same limit differently."""
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20)):
        if n >= scale and n % scale == 0:
            return f"{n // scale} {unit}"
    return size(n)


def size(n: float) -> str:
    """A byte count for people: ``3.2 GB``, ``41 MB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


ECHO_CHARS = 80  # the most of an echoed input a message shows


def cut(value: object, n: int = ECHO_CHARS, quote: bool = True) -> str:
    """``repr(value)`` (a ``str`` as its own text if not ``quote``) cut to ``n``
    characters, followed by its full length when cut: a message that echoes a huge input
    (a 300,000-element list, a 5,000-digit number, a 100 K-character key) stays one short
    line. The text is escaped to one line (`one_line`). A number too large to convert to
    text at all (an int past Python's digit limit) is described by its size instead."""
    try:
        text = value if isinstance(value, str) and not quote else repr(value)
    except ValueError:  # int.__repr__ past sys.get_int_max_str_digits()
        bits = value.bit_length() if isinstance(value, int) else 0
        return f"<a whole number of {bits:,} bits>"
    except RecursionError:  # a list nested thousands deep
        return f"<a {type(value).__name__} nested too deep to show>"
    if len(text) <= n:
        return one_line(text)
    return f"{one_line(text[:n])}... ({len(text):,} characters)"


def cut_path(path: object, n: int = ECHO_CHARS) -> str:
    """A path for a message: whole if at most ``n`` characters, else its full length and
    its last ``n`` characters (the file's own name is what tells it apart):
    ``[5,000 characters] ...xxxx/m.pgm``."""
    text = str(path)
    if len(text) <= n:
        return one_line(text)
    return f"[{len(text):,} characters] ...{one_line(text[-n:])}"
