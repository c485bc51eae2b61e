"""Help texts from docstrings: reStructuredText markup turned into plain text for ``--help``."""

from __future__ import annotations

import re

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
