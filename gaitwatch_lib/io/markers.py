"""Marker trajectories in memory: :class:`MarkerData`, shared by every marker-file reader.

The readers of the Qualisys exports (manual section 5.1; the layouts are
described in ``docs/qualisys.md``) all return one :class:`MarkerData`:

- :mod:`gaitwatch_lib.io.qtm_mat`: QTM MATLAB export (v5 and v7.3/HDF5),
- :mod:`gaitwatch_lib.io.qtm_tsv`: QTM 3D TSV export (older and newer layout),
- :mod:`gaitwatch_lib.io.c3d`: C3D,
- :mod:`gaitwatch_lib.io.qualisys`: :func:`~gaitwatch_lib.io.qualisys.read_markers`,
  which picks one of them by the file's content.

This module reads no file. It holds what they share: the data class (labels,
positions in mm in the capture volume's frame, Z up, see
:mod:`gaitwatch_lib.conventions`, shape ``(n_markers, n_frames, 3)``, NaN where a
marker is missing), :class:`MarkerNotFoundError`, QTM's trajectory type codes
(:data:`QTM_TYPE_CODES`) and the QTM time stamp ``'YYYY-MM-DD, HH:MM:SS[.fff]<TAB><clock
s>'`` of the MAT ``Timestamp`` field and the TSV ``TIME_STAMP`` line
(:func:`parse_qtm_timestamp`, :func:`parse_qtm_clock`, :func:`format_qtm_timestamp`).

Examples
--------
>>> import numpy as np
>>> m = MarkerData(("knee", "ankle"), np.zeros((2, 5, 3)), 100.0, first_frame=3)
>>> m.n_markers, m.n_frames, float(m.time_s[0])
(2, 5, 0.02)
"""

from __future__ import annotations

import datetime as _dt
import difflib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.errors import FileFormatError

#: The kinds of marker file, as :attr:`MarkerData.kind` names them (and
#: :func:`gaitwatch_lib.io.qualisys.read_markers` understands).
MARKER_KINDS = ("qtm-mat", "qtm-tsv", "c3d")

#: QTM's per-frame trajectory type codes in a MAT export's ``.Type``.
QTM_TYPE_CODES = {0: "Missing", 1: "Measured", 2: "Gap-filled", 3: "Virtual"}


class MarkerNotFoundError(KeyError, ValueError):
    """A marker label that the file does not contain.

    ``str(exc)`` is the full message (KeyError would otherwise quote it).
    """

    def __str__(self):
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True, eq=False)
class MarkerData:
    """Labelled marker trajectories of one capture.

    Attributes
    ----------
    labels : tuple of str
        Marker labels, in file order.
    positions_mm : ndarray of float, shape (n_markers, n_frames, 3)
        X, Y, Z in mm in the capture volume's frame (Z up; see
        :mod:`gaitwatch_lib.conventions`). NaN where the marker is missing
        (TSV ``0, 0, 0`` or empty cells, C3D negative residual word, MAT NaN).
        Read-only.
    rate_hz : float
        Frame rate (Hz), finite and > 0.
    first_frame : int, default 1
        1-based number of the first frame as the file says (TSV: the first
        ``Frame`` value; MAT: ``StartFrame``; C3D: header word 4).
    timestamp : datetime or None
        Capture start from the TSV ``TIME_STAMP`` or MAT ``Timestamp``.
    residuals_mm : ndarray of float, shape (n_markers, n_frames), or None
        3D residual (mm), NaN where missing; None when the file has none (TSV).
    types : ndarray or None
        TSV: ``TRAJECTORY_TYPES``, str, shape (n_markers,). MAT: ``.Type``
        codes (see :data:`QTM_TYPE_CODES`), shape (n_markers, n_frames).
    path : Path or None
        The file the data were read from; None for data made in memory.
    kind : str
        ``'qtm-mat'``, ``'qtm-tsv'`` or ``'c3d'`` (``''`` for data made in memory).
    n_cameras : int or None
        ``NO_OF_CAMERAS`` of a TSV file.
    clock_s : float or None
        The time stamp's second value: seconds since the QTM computer
        started (TSV ``TIME_STAMP`` / MAT ``Timestamp`` after the tab).

    Raises
    ------
    ValueError
        ``positions_mm`` not of shape (len(labels), n_frames, 3),
        ``residuals_mm`` not of shape (n_markers, n_frames), or ``rate_hz``
        not a finite positive rate (:func:`gaitwatch_lib._checks.sampling_rate`).

    Notes
    -----
    Equality is identity (``eq=False``): compare arrays explicitly.
    """

    labels: tuple
    positions_mm: np.ndarray
    rate_hz: float
    first_frame: int = 1
    timestamp: _dt.datetime | None = None
    residuals_mm: np.ndarray | None = None
    types: np.ndarray | None = None
    path: Path | None = field(default=None, compare=False)
    kind: str = ""
    n_cameras: int | None = None
    clock_s: float | None = None

    def __post_init__(self):
        labels = tuple(str(x) for x in self.labels)
        object.__setattr__(self, "labels", labels)
        p = np.array(self.positions_mm, dtype=float)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] != len(labels):
            raise ValueError(f"positions_mm has shape {p.shape}; expected "
                             f"(n_markers={len(labels)}, n_frames, 3)")
        p.flags.writeable = False
        object.__setattr__(self, "positions_mm", p)
        object.__setattr__(self, "rate_hz", _checks.sampling_rate("rate_hz", self.rate_hz))
        object.__setattr__(self, "first_frame", int(self.first_frame))
        if self.residuals_mm is not None:
            r = np.array(self.residuals_mm, dtype=float)
            if r.shape != p.shape[:2]:
                raise ValueError(f"residuals_mm has shape {r.shape}; expected {p.shape[:2]}")
            r.flags.writeable = False
            object.__setattr__(self, "residuals_mm", r)
        if self.types is not None:
            t = np.array(self.types)
            t.flags.writeable = False
            object.__setattr__(self, "types", t)
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))

    @property
    def n_markers(self) -> int:
        return int(self.positions_mm.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.positions_mm.shape[1])

    @property
    def time_s(self) -> np.ndarray:
        """Time of every frame (s): ``(first_frame - 1 + arange(n_frames)) / rate_hz``.

        Frame 1 of the capture is t = 0 (the newer QTM TSV convention). This
        is computed, not read: the older TSV layout's Time column (which
        starts at 1/FREQUENCY) is ``time_s + 1 / rate_hz``.
        """
        return (self.first_frame - 1 + np.arange(self.n_frames)) / self.rate_hz

    def _index(self, label: str) -> int:
        try:
            return self.labels.index(label)
        except ValueError:
            pass
        where = f"in {self.path}" if self.path is not None else "found"
        close = difflib.get_close_matches(str(label), self.labels, n=1, cutoff=0.5)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise MarkerNotFoundError(
            f"marker {label!r} not {where}{hint}; labels are: {', '.join(self.labels) or 'none'}")

    def marker(self, label: str) -> np.ndarray:
        """Positions of one marker, shape (n_frames, 3), mm (NaN where missing).

        Raises
        ------
        MarkerNotFoundError
            (a KeyError and ValueError) naming the file, the closest label and
            every label there is.
        """
        return self.positions_mm[self._index(label)]

    def gap_fraction(self, label: str) -> float:
        """Fraction (0..1) of frames where marker ``label`` is missing."""
        p = self.marker(label)
        if p.shape[0] == 0:
            return 0.0
        return float(np.mean(np.isnan(p).any(axis=1)))


# --------------------------------------------------------------------------
# the QTM time stamp (MAT ``Timestamp``, TSV ``TIME_STAMP``)
# --------------------------------------------------------------------------

def parse_qtm_timestamp(text) -> _dt.datetime | None:
    """The date and time of a QTM time stamp, or None when there is none.

    Parameters
    ----------
    text : str or None
        ``'YYYY-MM-DD, HH:MM:SS[.fff]<TAB><clock s>'`` (the MAT ``Timestamp``
        field, or the TSV ``TIME_STAMP`` line's values joined by a tab); the
        comma may be missing, the part after the tab is ignored.

    Returns
    -------
    datetime or None
        None for None or text in none of these forms.

    Examples
    --------
    >>> parse_qtm_timestamp("2014-06-17, 08:53:44\\t912.56663253")
    datetime.datetime(2014, 6, 17, 8, 53, 44)
    >>> parse_qtm_timestamp("yesterday") is None
    True
    """
    if text is None:
        return None
    s = str(text).split("\t")[0].strip()
    for fmt in ("%Y-%m-%d, %H:%M:%S.%f", "%Y-%m-%d, %H:%M:%S", "%Y-%m-%d %H:%M:%S.%f",
                "%Y-%m-%d %H:%M:%S"):
        try:
            return _dt.datetime.strptime(s, fmt)
        except ValueError:
            continue
    return None


def parse_qtm_clock(text) -> float | None:
    """The second value of a QTM time stamp: seconds since the QTM computer started.

    Parameters
    ----------
    text : str or None
        A QTM time stamp (see :func:`parse_qtm_timestamp`).

    Returns
    -------
    float or None
        The number after the tab (s); None without a tab or when it is not a number.

    Examples
    --------
    >>> parse_qtm_clock("2014-06-17, 08:53:44\\t912.56663253")
    912.56663253
    """
    parts = str(text or "").split("\t")
    try:
        return float(parts[1]) if len(parts) > 1 else None
    except ValueError:
        return None


def format_qtm_timestamp(t: _dt.datetime | None, millis: bool) -> str:
    """The date and time part of a QTM time stamp, as the writers put it.

    Parameters
    ----------
    t : datetime or None
        The capture start; None is written as 2000-01-01 00:00:00.
    millis : bool
        Append ``.fff`` (milliseconds, truncated): the newer TSV layout and
        the MAT export do, the older TSV layout does not.

    Returns
    -------
    str
        ``'YYYY-MM-DD, HH:MM:SS[.fff]'`` (without the clock value).

    Examples
    --------
    >>> import datetime as dt
    >>> format_qtm_timestamp(dt.datetime(2026, 1, 19, 10, 19, 43, 755900), millis=True)
    '2026-01-19, 10:19:43.755'
    """
    if t is None:
        t = _dt.datetime(2000, 1, 1)
    s = t.strftime("%Y-%m-%d, %H:%M:%S")
    if millis:
        s += f".{t.microsecond // 1000:03d}"
    return s



# --------------------------------------------------------------------------
# checks every marker-file reader makes (the message names the file and the field)
# --------------------------------------------------------------------------

#: Frame rates a marker file may declare, Hz (motion capture runs at tens to thousands of Hz;
#: a rate outside these is a misread field, e.g. the wrong number format).
FRAME_RATE_RANGE_HZ = (1.0, 100000.0)


def check_frame_rate(path, field_name: str, value, hint: str = "") -> float:
    """A marker file's frame rate as a float; FileFormatError unless a number in :data:`FRAME_RATE_RANGE_HZ`.

    Parameters
    ----------
    path : str, Path or None
        The file (named in the message).
    field_name : str
        The field that holds the rate (``'FREQUENCY'``, ``'POINT:RATE'``, ``'FrameRate'``).
    value : float
        The rate as read, Hz.
    hint : str, default ""
        Appended to the message (e.g. what else may be wrong).

    Returns
    -------
    float

    Examples
    --------
    >>> from gaitwatch_lib.errors import FileFormatError
    >>> check_frame_rate("walk.tsv", "FREQUENCY", 120)
    120.0
    >>> try:
    ...     check_frame_rate("walk.tsv", "FREQUENCY", float("inf"))
    ... except FileFormatError as exc:
    ...     print(exc)
    walk.tsv: FREQUENCY is inf; expected a frame rate of 1..100000 Hz
    """
    lo, hi = FRAME_RATE_RANGE_HZ
    try:
        rate = float(value)
    except (TypeError, ValueError):
        rate = float("nan")
    if isinstance(value, (str, bytes, bool, np.bool_)) or not lo <= rate <= hi:
        raise FileFormatError(path, f"{field_name} is {value!r}; expected a frame rate of {lo:g}..{hi:g} Hz{hint}")
    return rate


def check_labels(path, labels, field_name: str) -> tuple:
    """Marker labels as a tuple of str; FileFormatError for an empty or a repeated label.

    A repeated label would make :meth:`MarkerData.marker` return the first
    of two trajectories silently; an empty one cannot be asked for.

    Examples
    --------
    >>> from gaitwatch_lib.errors import FileFormatError
    >>> try:
    ...     check_labels("walk.tsv", ["knee", "toe", "knee"], "MARKER_NAMES")
    ... except FileFormatError as exc:
    ...     print(exc)
    walk.tsv: MARKER_NAMES: label 'knee' is given to markers 1 and 3; labels must be unique
    """
    labels = tuple(str(x) for x in labels)
    first: dict[str, int] = {}
    for k, lab in enumerate(labels):
        if not lab.strip():
            raise FileFormatError(path, f"{field_name}: marker {k + 1} has an empty label")
        if lab in first:
            raise FileFormatError(path, f"{field_name}: label {lab!r} is given to markers {first[lab] + 1} and "
                                        f"{k + 1}; labels must be unique")
        first[lab] = k
    return labels


def check_coordinates(path, positions_mm: np.ndarray, labels, field_name: str, first_frame: int = 1) -> None:
    """FileFormatError if a coordinate is infinite (NaN marks a missing marker; infinity is no position).

    Parameters
    ----------
    path : str, Path or None
    positions_mm : ndarray, shape (n_markers, n_frames, 3)
    labels : sequence of str
    field_name : str
        Where the coordinates are in the file (for the message).
    first_frame : int, default 1
        Number of the first frame (the message gives the frame's number).

    Examples
    --------
    >>> from gaitwatch_lib.errors import FileFormatError
    >>> p = np.zeros((1, 3, 3)); p[0, 1, 2] = np.inf
    >>> try:
    ...     check_coordinates("walk.tsv", p, ["knee"], "data rows")
    ... except FileFormatError as exc:
    ...     print(exc)
    walk.tsv: data rows: marker 'knee' has Z = inf at frame 2 (an overflow?); a coordinate must be finite
    """
    bad = np.isinf(positions_mm)
    if bad.any():
        i, k, ax = np.argwhere(bad)[0]
        raise FileFormatError(path, f"{field_name}: marker {labels[i]!r} has {'XYZ'[ax]} = "
                                    f"{positions_mm[i, k, ax]} at frame {first_frame + k} (an overflow?); "
                                    "a coordinate must be finite")
