"""Help texts from docstrings: reStructuredText markup turned into plain text for ``--help``."""

from __future__ import annotations

import os
import re
import sys

_ROLE = re.compile(r":(?:func|mod|class|data|meth|attr|obj|ref):`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")
_UNDERLINE = re.compile(r"^(\S[^\n]*)\n-{3,}$", re.M)


def plain(doc: str | None) -> str:
    """``doc`` without reST roles and double backquotes.

    Examples
    --------
    >>> plain("``gaitwatch reports``: see :mod:`~gaitwatch_lib.reports.runner`")
    'gaitwatch reports: see gaitwatch_lib.reports.runner'
    """
    text = _ROLE.sub(lambda m: m.group(1), doc or "")
    text = _UNDERLINE.sub(lambda m: m.group(1) + ":", text)  # numpydoc section headings
    return _LITERAL.sub(lambda m: m.group(1), text)


def end_interrupted(code: int) -> int:
    """``code``; for an interrupted build (130) end the process at once, without Python's exit clean-up.

    The stopped notebooks' threads and their kernel clients' sockets would
    otherwise hold the exit (a ZeroMQ context waits for its open sockets);
    every output was written atomically, and the index says the build was
    interrupted, so nothing is lost.
    """
    if code == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return code
