"""TOML output: the one string escaper every hand-made TOML writer of the library uses.

The library writes its TOML files (device profiles, study manifests,
parameter files) line by line, so that they keep their layout, comments and
float formatting (``repr``, an exact round trip). The only part of that
which is easy to get wrong is a string: TOML 1.0 basic strings (``"..."``)
may not contain a backslash, a double quote or a control character
(U+0000-U+001F, U+007F) unescaped, and a name with a newline in it gives a
file that no TOML reader accepts. :func:`toml_string` writes any string as a
valid basic string; :func:`toml_key` writes a key bare when TOML allows it
and quoted otherwise; :func:`toml_comment_lines` writes free text (a command
line, a file name) as comment lines.

Examples
--------
>>> import tomllib
>>> print(toml_string('tab\\there, "quoted", back\\\\slash'))
"tab\\there, \\"quoted\\", back\\\\slash"
>>> tomllib.loads(f"name = {toml_string('line 1' + chr(10) + 'line 2')}")["name"].splitlines()
['line 1', 'line 2']
>>> toml_key("left_shank"), toml_key("left shank")
('left_shank', '"left shank"')
"""

from __future__ import annotations

import re

#: The short escapes of TOML 1.0 (section "String"); every other control character is written \\uXXXX.
_SHORT_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r", '"': '\\"', "\\": "\\\\"}
_NEEDS_ESCAPE = re.compile(r'[\x00-\x1f\x7f"\\]')
_SURROGATE = re.compile("[\ud800-\udfff]")
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_COMMENT_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")


def _escape(match: re.Match) -> str:
    c = match.group(0)
    return _SHORT_ESCAPES.get(c) or f"\\u{ord(c):04X}"


def toml_string(value: str) -> str:
    """``value`` as a TOML 1.0 basic string, quotes included.

    Parameters
    ----------
    value : str
        Any text. Backslash and double quote are escaped (``\\\\``, ``\\"``),
        the control characters U+0000-U+001F and U+007F too (``\\b``,
        ``\\t``, ``\\n``, ``\\f``, ``\\r``, the others as ``\\uXXXX``);
        everything else, non-ASCII letters and emoji included, is written as
        it is (the files are UTF-8).

    Returns
    -------
    str
        ``"..."``, which ``tomllib`` reads back equal to ``value``. A string
        without any of those characters is only put between quotes, so the
        files written for ordinary names are what they always were.

    Raises
    ------
    ValueError
        ``value`` is not a str, or holds a lone surrogate (U+D800-U+DFFF),
        which is no Unicode scalar value: neither UTF-8 nor TOML can hold it.

    Examples
    --------
    >>> print(toml_string("S01"), toml_string("bell" + chr(7)), toml_string(chr(0x7F)))
    "S01" "bell\\u0007" "\\u007F"
    """
    if not isinstance(value, str):
        raise ValueError(f"value must be a str to be written as a TOML string, got {type(value).__name__} "
                         f"{value!r}")
    bad = _SURROGATE.search(value)
    if bad:
        raise ValueError(f"value {value!r} holds the lone surrogate U+{ord(bad.group(0)):04X} at index "
                         f"{bad.start()}: not text that a TOML (UTF-8) file can hold")
    return '"' + _NEEDS_ESCAPE.sub(_escape, value) + '"'


def toml_key(key: str) -> str:
    """``key`` as a TOML key: bare (``A-Za-z0-9_-``) when it can be, else a quoted basic string.

    Parameters
    ----------
    key : str
        A table or key name, e.g. a unit (``left_shank``).

    Returns
    -------
    str

    Examples
    --------
    >>> print(toml_key("trunk"), toml_key("a.b"), toml_key(""))
    trunk "a.b" ""
    """
    if isinstance(key, str) and _BARE_KEY.fullmatch(key):
        return key
    return toml_string(key)


def toml_comment_lines(text: str) -> list[str]:
    """``text`` as TOML comment lines, ``# `` before each of its lines.

    Parameters
    ----------
    text : str
        Free text, e.g. the command that wrote the file; split into lines by
        :meth:`str.splitlines`. A control character TOML does not allow in a
        comment (U+0000-U+001F but the tab, and U+007F) is written as the
        visible text ``\\uXXXX``, so the file stays valid TOML.

    Returns
    -------
    list of str
        One ``# ...`` line per line of ``text`` (none for an empty text).

    Examples
    --------
    >>> toml_comment_lines("written by" + chr(10) + "gaitwatch calibrate gyro a" + chr(0) + ".mat")
    ['# written by', '# gaitwatch calibrate gyro a\\\\u0000.mat']
    """
    return ["# " + _COMMENT_CONTROL.sub(lambda m: f"\\u{ord(m.group(0)):04X}", line)
            for line in str(text).splitlines()]
