"""Ground-truth files of a simulated study: a ``.toml`` document and its ``.npz`` arrays.

The simulator (:mod:`gaitwatch_lib.simulate.study`) writes one truth file per
trial and manoeuvre; the validation reads it, where a trial has one, to score
both systems against what really happened. A real study has no truth files.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.files import read_bytes, regular_file

#: The ``format`` entry of every truth document.
TRUTH_FORMAT = "gaitwatch-simulation-truth"


def load_truth(path) -> dict:
    """Read a truth ``.toml`` and its ``.npz`` arrays into one dict (for tests and reports).

    Returns the TOML document with an ``"arrays"`` entry replaced by a dict
    ``name -> ndarray`` (names like ``"pitch_deg/left_shank"``). A trial's
    ``heel_strikes_s`` and ``toe_offs_s`` (side -> list of s, GaitWatch clock)
    are its true initial and final contacts; a truth file written before
    toe-offs were recorded loads with ``toe_offs_s`` None (and a manoeuvre's,
    which has neither, with both None).

    Raises
    ------
    FileFormatError
        Not a regular file, not valid TOML, a ``format`` other than
        :data:`TRUTH_FORMAT`, or no ``arrays`` file name.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(read_bytes(path).decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise FileFormatError(path, f"not valid TOML: {exc}") from None
    if doc.get("format") != TRUTH_FORMAT:
        raise FileFormatError(path, f"format is {doc.get('format')!r}; expected {TRUTH_FORMAT!r}")
    if not isinstance(doc.get("arrays"), str):
        raise FileFormatError(path, f"arrays is {doc.get('arrays')!r}; expected the name of the .npz file")
    with np.load(regular_file(path.parent / doc["arrays"])) as z:
        doc["arrays"] = {k: z[k] for k in z.files}
    for key in ("heel_strikes_s", "toe_offs_s"):
        doc.setdefault(key, None)
    return doc


def truth_contacts(doc: dict, side: str) -> tuple:
    """A trial's true initial and final contacts of one leg, ``(ic_s, fc_s)``.

    Parameters
    ----------
    doc : dict
        A truth document from :func:`load_truth`.
    side : {"left", "right"}

    Returns
    -------
    ic_s, fc_s : ndarray, shape (k,), or None
        Sorted times in s on the GaitWatch clock; None where the file does
        not hold them (no ``toe_offs_s`` in a file written before they were).

    Raises
    ------
    ValueError
        ``side`` not ``"left"`` or ``"right"``.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side={side!r}: must be 'left' or 'right'")
    out = []
    for key in ("heel_strikes_s", "toe_offs_s"):
        table = doc.get(key)
        out.append(None if table is None else np.sort(np.asarray(table.get(side, []), dtype=float)))
    return tuple(out)
