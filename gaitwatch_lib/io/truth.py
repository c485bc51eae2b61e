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

#: The ``format`` entry of every truth document.
TRUTH_FORMAT = "gaitwatch-simulation-truth"


def load_truth(path) -> dict:
    """Read a truth ``.toml`` and its ``.npz`` arrays into one dict (for tests and reports).

    Returns the TOML document with an ``"arrays"`` entry replaced by a dict
    ``name -> ndarray`` (names like ``"pitch_deg/left_shank"``).

    Raises
    ------
    FileFormatError
        If the document's ``format`` is not :data:`TRUTH_FORMAT`.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    if doc.get("format") != TRUTH_FORMAT:
        raise FileFormatError(path, f"format is {doc.get('format')!r}; expected {TRUTH_FORMAT!r}")
    with np.load(path.parent / doc["arrays"]) as z:
        doc["arrays"] = {k: z[k] for k in z.files}
    return doc
