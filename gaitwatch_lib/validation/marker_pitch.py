"""Segment pitch from Qualisys markers (manual section 5.1.1), and marker gaps.

Frames and signs: :mod:`gaitwatch_lib.conventions`. The lab frame is Z up;
the subject walks along ``forward_axis`` (default ``+X``). The pitch of a
segment is its inclination from the vertical in the sagittal (forward-up)
plane, **0 deg upright, positive when the lower (distal) marker is forward
of the upper (proximal) one** - the same angle the GaitWatch leg unit
reports.

Two markers (manual eq. 5.1-5.3, with eq. 5.3's typo ``x_lower - x_lower``
fixed and the quadrant kept)::

    d = p_lower - p_upper
    pitch = atan2(d . forward, -(d . up))

Three markers (the lab's triangle of lower, upper and back markers): the
sagittal angle of each side of the triangle, each referred to its own angle
over a static (quiet standing) period, averaged, plus the lower-upper
line's static angle; three sides average out part of the marker noise and
soft-tissue motion, and a missing marker leaves two sides.

Gaps: short gaps (up to ``max_gap_s``) are filled by interpolation of the
marker coordinates; longer ones stay NaN and are excluded from the metrics.
Leading and trailing gaps are never extrapolated (the lab's filler ramped a
leading gap up from zero: a defect not copied).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate

from gaitwatch_lib import _checks

AXIS_VECTORS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

#: The lab's marker labels per segment: lower, upper, back.
SEGMENTS = ("left_thigh", "left_shank", "right_thigh", "right_shank")


def segment_marker_labels(segment: str) -> tuple[str, str, str]:
    """The lab's labels of a segment's triangle, e.g. ``('left_lo_shank', 'left_up_shank', 'left_back_shank')``."""
    side, part = segment.split("_", 1)
    return f"{side}_lo_{part}", f"{side}_up_{part}", f"{side}_back_{part}"


def _axis(spec) -> np.ndarray:
    if isinstance(spec, str):
        s = spec.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        key = s.lstrip("+-")
        if key not in AXIS_VECTORS:
            raise ValueError(f"forward_axis={spec!r}: must be one of +x, -x, +y, -y (or a 3-vector)")
        return sign * np.array(AXIS_VECTORS[key])
    v = np.asarray(spec, dtype=float).reshape(3)
    return v / np.linalg.norm(v)


def _sagittal_basis(forward_axis, up_axis="+z"):
    up = _axis(up_axis)
    fwd = _axis(forward_axis)
    fwd = fwd - fwd.dot(up) * up
    n = np.linalg.norm(fwd)
    if n < 1e-9:
        raise ValueError(f"forward_axis={forward_axis!r} is parallel to up_axis={up_axis!r}")
    return fwd / n, up


def line_pitch_deg(lower_mm, upper_mm, forward_axis="+x", up_axis="+z"):
    """Pitch of the line from the upper to the lower marker (eq. 5.1-5.3, signed).

    Parameters
    ----------
    lower_mm, upper_mm : array_like, shape (n, 3)
        Marker positions in mm in the lab frame; NaN where missing.
    forward_axis : str or (3,) array_like, default ``"+x"``
        The subject's walking direction in the lab frame.
    up_axis : str or (3,), default ``"+z"``

    Returns
    -------
    ndarray, shape (n,)
        Pitch in degrees (0 upright, positive with the lower marker forward);
        NaN where either marker is missing.

    Notes
    -----
    .. math:: \\theta = \\operatorname{atan2}(\\mathbf{d}\\cdot\\mathbf{f}, -\\mathbf{d}\\cdot\\mathbf{u}),
              \\quad \\mathbf{d} = \\mathbf{p}_{lower} - \\mathbf{p}_{upper}

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.validation.marker_pitch import line_pitch_deg
    >>> upper = np.array([[0.0, 0.0, 500.0]])
    >>> lower = np.array([[100.0, 0.0, 500.0 - 173.205]])  # 30 deg forward
    >>> print(np.round(line_pitch_deg(lower, upper), 2))
    [30.]
    """
    fwd, up = _sagittal_basis(forward_axis, up_axis)
    lower = _checks.array_n3("lower_mm", lower_mm)
    upper = _checks.array_n3("upper_mm", upper_mm)
    _checks.same_length(lower_mm=lower, upper_mm=upper)
    d = lower - upper
    return np.degrees(np.arctan2(d @ fwd, -(d @ up)))


def _circ_mean_deg(a) -> float:
    a = np.radians(a[np.isfinite(a)])
    if a.size == 0:
        return np.nan
    return float(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean())))


def _wrap(a):
    return (a + 180.0) % 360.0 - 180.0


def triangle_pitch_deg(lower_mm, upper_mm, back_mm, static, forward_axis="+x", up_axis="+z"):
    """Pitch from the lab's triangle of three markers (see the module docstring).

    Parameters
    ----------
    lower_mm, upper_mm, back_mm : array_like, shape (n, 3)
    static : slice or bool array (n,)
        Frames of quiet standing, used to refer each side to the segment axis.
    forward_axis, up_axis : see :func:`line_pitch_deg`

    Returns
    -------
    ndarray (n,)
        Pitch in degrees; where a marker is missing the sides that remain are
        averaged; NaN where fewer than one side remains.
    """
    main = line_pitch_deg(lower_mm, upper_mm, forward_axis, up_axis)
    sides = [main, line_pitch_deg(back_mm, upper_mm, forward_axis, up_axis),
             line_pitch_deg(lower_mm, back_mm, forward_axis, up_axis)]
    ref = _circ_mean_deg(main[static])
    if not np.isfinite(ref):
        raise ValueError("triangle_pitch_deg: the lower and upper markers are missing throughout the static period")
    rel = []
    for s in sides:
        s0 = _circ_mean_deg(s[static])
        if np.isfinite(s0):
            rel.append(_wrap(s - s0))
    rel = np.array(rel)
    count = np.isfinite(rel).sum(axis=0)
    mean_rel = np.where(count > 0, np.nansum(rel, axis=0) / np.maximum(count, 1), np.nan)
    return _wrap(ref + mean_rel)


@dataclass(frozen=True)
class GapReport:
    """What the gap filling did to one marker trajectory (fractions of all frames)."""

    missing_fraction: float  #: missing before filling
    filled_fraction: float  #: filled by interpolation (gaps up to max_gap_s)
    remaining_fraction: float  #: still missing (long gaps, leading/trailing)
    longest_gap_s: float


def fill_gaps(positions_mm, rate_hz: float, max_gap_s: float = 0.1, method: str = "cubic"):
    """Fill short gaps of a marker trajectory; leave long ones NaN.

    Parameters
    ----------
    positions_mm : array_like, shape (n, 3) or (n,)
    rate_hz : float
        Frame rate of the capture (Hz).
    max_gap_s : float, default 0.1
        Longest gap filled, in seconds; longer gaps stay NaN.
    method : {"cubic", "linear"}, default "cubic"

    Returns
    -------
    filled : ndarray, same shape
    report : GapReport
    """
    _checks.sampling_rate("rate_hz", rate_hz)
    _checks.nonnegative("max_gap_s", max_gap_s)
    if method not in ("cubic", "linear"):
        raise ValueError(f"method={method!r}: must be 'cubic' or 'linear'")
    x = np.array(positions_mm, dtype=float, copy=True)
    flat = x.reshape(len(x), -1)
    missing = ~np.all(np.isfinite(flat), axis=1)
    n = len(x)
    report_missing = float(missing.mean()) if n else 0.0
    if not missing.any() or missing.all():
        longest = n / rate_hz if missing.all() and n else 0.0
        return x, GapReport(report_missing, 0.0, report_missing, longest)
    good = np.flatnonzero(~missing)
    # runs of missing frames
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    max_gap = int(np.floor(max_gap_s * rate_hz + 1e-9))
    fill = np.zeros(n, bool)
    for a, b in zip(starts, stops):
        if a > 0 and b < n and (b - a) <= max_gap:
            fill[a:b] = True
    if fill.any():
        t = np.arange(n, dtype=float)
        for k in range(flat.shape[1]):
            if method == "cubic" and good.size >= 4:
                f = scipy.interpolate.CubicSpline(t[good], flat[good, k])
            else:
                f = scipy.interpolate.interp1d(t[good], flat[good, k], assume_sorted=True)
            flat[fill, k] = f(t[fill])
    longest = float((stops - starts).max() / rate_hz)
    remaining = missing & ~fill
    return flat.reshape(x.shape), GapReport(report_missing, float(fill.mean()), float(remaining.mean()), longest)


@dataclass(frozen=True)
class MarkerPitch:
    """Pitch of one segment from the markers, on the capture's own time axis."""

    segment: str
    time_s: np.ndarray  #: Qualisys clock, seconds from its first frame
    pitch_deg: np.ndarray  #: NaN where the markers do not allow an angle
    method: str  #: "line" or "triangle"
    gaps: dict  #: marker label -> GapReport

    @property
    def missing_fraction(self) -> float:
        return float(np.mean(~np.isfinite(self.pitch_deg)))


def segment_pitch(markers, segment: str, method: str = "triangle", max_gap_s: float = 0.1,
                  static_s: tuple[float, float] = (0.0, 2.0), forward_axis="+x", up_axis="+z",
                  labels: tuple[str, str, str] | None = None) -> MarkerPitch:
    """Pitch of a leg segment from a :class:`~gaitwatch_lib.io.qualisys.MarkerData` capture.

    Parameters
    ----------
    markers : MarkerData
    segment : str
        One of :data:`SEGMENTS`.
    method : {"triangle", "line"}, default "triangle"
    max_gap_s : float, default 0.1
        Gaps up to this length are interpolated (s).
    static_s : (float, float), default (0, 2)
        Quiet-standing window (s, capture clock) for the triangle's reference.
    forward_axis, up_axis : see :func:`line_pitch_deg`
    labels : (lower, upper, back), optional
        Marker labels; default :func:`segment_marker_labels`.

    Raises
    ------
    MarkerNotFoundError (a KeyError)
        A label is not in the capture (the message lists those that are).
    """
    if method not in ("triangle", "line"):
        raise ValueError(f"method={method!r}: must be 'triangle' or 'line'")
    lo, up, back = labels or segment_marker_labels(segment)
    gaps = {}
    pos = {}
    needed = (lo, up, back) if method == "triangle" else (lo, up)
    for lab in needed:
        filled, rep = fill_gaps(markers.marker(lab), markers.rate_hz, max_gap_s)
        pos[lab], gaps[lab] = filled, rep
    t = np.arange(markers.n_frames) / markers.rate_hz
    if method == "line":
        pitch = line_pitch_deg(pos[lo], pos[up], forward_axis, up_axis)
    else:
        static = (t >= static_s[0]) & (t < static_s[1])
        pitch = triangle_pitch_deg(pos[lo], pos[up], pos[back], static, forward_axis, up_axis)
    return MarkerPitch(segment, t, pitch, method, gaps)


def gap_table(markers, max_gap_s: float = 0.1):
    """Per marker: missing fraction, what gap filling fills and leaves, longest gap (DataFrame)."""
    import pandas as pd

    rows = []
    for lab in markers.labels:
        _, rep = fill_gaps(markers.marker(lab), markers.rate_hz, max_gap_s)
        rows.append({"marker": lab, "missing": rep.missing_fraction, "filled": rep.filled_fraction,
                     "still missing": rep.remaining_fraction, "longest gap (s)": rep.longest_gap_s})
    return pd.DataFrame(rows).set_index("marker")
