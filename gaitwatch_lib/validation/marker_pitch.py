"""Segment pitch from Qualisys markers (manual section 5.1.1), and marker gaps.

Frames and signs: :mod:`gaitwatch_lib.conventions`. The lab frame is Z up.
The pitch of a segment is **0 deg upright, positive when the lower (distal)
end is forward** - the angle the GaitWatch leg unit reports. Two planes are
offered (``plane`` of :func:`segment_pitch`):

``plane="segment"`` (default): the segment's inclination in its OWN sagittal
plane, whatever the walking direction. The markers give a segment frame: ``z``
from the upper to the lower marker, ``y`` the medio-lateral axis (subject's
right), ``x = y x z`` forward, and the pitch is the formula of
:func:`gaitwatch_lib.conventions.segment_pitch_from_quat_deg` on that frame::

    z = unit(p_lower - p_upper),  y = unit(y_ml - (y_ml . z) z),  x = y x z
    pitch = atan2(-(x . d), z . d),  d = -up

``y_ml`` is taken per frame from the first source that has it:

1. ``"third"``: the segment's own triangle (lower, upper, third marker), its
   normal ``unit((p_third - p_upper) x (p_lower - p_upper))``. The third
   marker is posterior (the lab's ``back`` marker, :mod:`gaitwatch_lib.io.marker_sets`):
   distal cross posterior is then the subject's right for either leg;
2. ``"neighbour"``: the triangle of the other segment of the same leg (thigh
   and shank share the knee's flexion axis);
3. ``"pelvis"``: ``unit(p_right - p_left)`` of the marker set's pelvis markers;
4. ``"lab"``: the lab's fixed direction ``forward x up`` (the subject's right
   when walking along ``forward_axis``: ``-Y`` for ``+X`` forward and ``+Z`` up).
   In a trial whose markers give the axis elsewhere, a frame takes it only
   where it lies within :data:`MAX_LAB_DEVIATION_DEG` (45 deg) of the nearest
   frame's measured axis; otherwise that frame has no axis and no pitch (a gap):
   a few frames of it while the subject faced away put the pitch off by 110 deg
   (a simulated fast-walking trial of seed 31, its shank RMSE 6.3 deg).

A source whose direction is within about 6 deg of the segment axis (so that
``y`` cannot be made orthogonal to it) is passed over in that frame. A hole of
up to ``max_gap_s`` in the three measured sources (with measured frames on both
sides) is bridged by interpolating the measured direction (it turns at most ~180
deg/s), not filled with the lab's, the subject's right only while facing
``forward_axis``: for a subject facing ~150 deg away it flipped ``y`` and put
the triangle's remaining side off by twice its ~41 deg angle (-82 deg).

``plane="lab"``: the manual's projection on the lab's fixed forward-up plane
(eq. 5.1-5.3, with eq. 5.3's typo ``x_lower - x_lower`` fixed and the quadrant
kept): ``pitch = atan2(d . forward, -(d . up))`` with ``d = p_lower - p_upper``.
It equals the segment-plane pitch only while the subject walks along
``forward_axis`` with the segment unrolled; after a turn it does not
(:func:`plane_difference_deg`).

Methods: ``"line"`` uses the lower-upper line only; ``"triangle"`` (the lab's
triangle of lower, upper and third markers) takes the angle of each side of
the triangle in the chosen plane, refers each to its own angle over a static
(quiet standing) period, averages them and adds the lower-upper line's static
angle: three sides average out part of the marker noise and soft-tissue
motion, and a missing marker leaves the sides that remain. A segment without
a third marker (a *two-marker segment*) has the line only, with either method.

The default (``method="triangle"``, the medio-lateral axis per frame, not
low-passed) was chosen on simulated lab studies (``realism="lab"``: turns, any
heading, two-marker thighs, a back marker lost, back markers on wands wobbling
at 10-20 Hz), seeds 2 and 3, 2 trials per experiment (40 trial-segments each),
against the marker-axis truth on the GaitWatch clock; "aligned": each
trial-segment's mean error over the quiet standing removed (the protocol's
static alignment). RMSE (deg) raw / aligned / worst aligned trial-segment:

=====================================  =================  =================
method, medio-lateral axis             seed 2             seed 3
=====================================  =================  =================
triangle, per frame (the default)      0.975 0.662 1.084  0.987 0.617 1.471
line, per frame                        1.111 0.836 1.569  1.073 0.750 1.471
triangle, low-passed 2 Hz              0.975 0.660 1.070  0.989 0.619 1.474
line, low-passed 2 Hz                  1.114 0.841 1.606  1.077 0.757 1.474
triangle, low-passed 3 Hz              0.974 0.660 1.073  0.988 0.617 1.472
=====================================  =================  =================

The triangle beats the line by 0.13-0.17 deg aligned and is no worse in the
worst trial-segment: the wobble in its sides costs less than three sides
gain. Low-passing the axis (zero-phase Butterworth-2, renormalised) moves the
RMSE 0.002 deg at most: the axis enters the pitch only through its tilt from the
horizontal, so its wobble is second order; not done (no cutoff, no edge
effects). The script that reproduces the table is in ``docs/qualisys.md``,
"Choosing the marker pitch's defaults".

Gaps: short gaps (up to ``max_gap_s``) are filled by interpolation of the
marker coordinates; longer ones stay NaN and are excluded from the metrics.
Leading and trailing gaps are never extrapolated (the lab's filler ramped a
leading gap up from zero: a defect not copied). See ``docs/qualisys.md``,
"Segment pitch from markers (eq. 5.1-5.3)" and "Marker gaps".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.interpolate

from gaitwatch_lib import _checks
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET, MarkerSet, SegmentMarkers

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


def _average_sides(sides, static) -> np.ndarray:
    """The triangle's average: each side referred to its static angle, averaged, plus the line's static angle.

    ``sides[0]`` is the lower-upper line (deg, shape (n,)); the others are
    skipped where (and, when missing throughout the static period, wherever)
    they are NaN.
    """
    main = sides[0]
    ref = _circ_mean_deg(main[static])
    if not np.isfinite(ref):
        raise ValueError("triangle pitch: the lower and upper markers are missing throughout the static period "
                         "(static_s); a quiet standing with both markers is needed to refer the sides")
    rel = []
    for s in sides:
        s0 = _circ_mean_deg(s[static])
        if np.isfinite(s0):
            rel.append(_wrap(s - s0))
    rel = np.array(rel)
    count = np.isfinite(rel).sum(axis=0)
    mean_rel = np.where(count > 0, np.nansum(rel, axis=0) / np.maximum(count, 1), np.nan)
    return _wrap(ref + mean_rel)


def triangle_pitch_deg(lower_mm, upper_mm, back_mm, static, forward_axis="+x", up_axis="+z"):
    """Pitch from the lab's triangle of three markers in the lab's fixed plane (``plane="lab"``).

    Parameters
    ----------
    lower_mm, upper_mm, back_mm : array_like, shape (n, 3)
        Marker positions in mm in the lab frame; NaN where missing.
    static : slice or bool array (n,)
        Frames of quiet standing, used to refer each side to the segment axis.
    forward_axis, up_axis : see :func:`line_pitch_deg`

    Returns
    -------
    ndarray (n,)
        Pitch in degrees; where a marker is missing the sides that remain are
        averaged; NaN where no side remains.

    Raises
    ------
    ValueError
        The lower or upper marker is missing throughout ``static``.

    Notes
    -----
    With :math:`\\theta_k` the angle of side ``k`` (eq. 5.1-5.3) and
    :math:`\\bar\\theta_k` its circular mean over ``static``:
    :math:`\\theta = \\bar\\theta_{lower-upper} + \\operatorname{mean}_k(\\theta_k - \\bar\\theta_k)`.

    Examples
    --------
    >>> import numpy as np
    >>> upper = np.array([[0.0, 0.0, 500.0]] * 2)
    >>> lower = np.array([[0.0, 0.0, 260.0], [120.0, 0.0, 500.0 - 207.85]])  # 0 then 30 deg
    >>> back = upper + np.array([[-80.0, 0.0, -120.0], [-80.0 * 0.866 + 120.0 * 0.5, 0.0, -80.0 * 0.5 - 120.0 * 0.866]])
    >>> print(np.round(triangle_pitch_deg(lower, upper, back, slice(0, 1)), 1))
    [ 0. 30.]
    """
    return _average_sides([line_pitch_deg(lower_mm, upper_mm, forward_axis, up_axis),
                           line_pitch_deg(back_mm, upper_mm, forward_axis, up_axis),
                           line_pitch_deg(lower_mm, back_mm, forward_axis, up_axis)], static)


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


# --------------------------------------------------------------------------
# the segment's own sagittal plane (plane="segment")
# --------------------------------------------------------------------------

#: The planes :func:`segment_pitch` measures in.
PLANES = ("segment", "lab")
#: Where the medio-lateral axis of a frame comes from, in order of preference.
ML_SOURCES = ("third", "neighbour", "pelvis", "lab")
#: Smallest sine of the angle between a medio-lateral direction and the
#: segment axis (or between the triangle's sides) for the frame to be built (~6 deg).
MIN_SINE = 0.1
_NEIGHBOUR_PART = {"thigh": "shank", "shank": "thigh"}


def _dot(a, b) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _unit(v, min_norm) -> np.ndarray:
    """Rows of ``v`` divided by their norm; NaN where the norm is not above ``min_norm`` (or NaN)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > min_norm, v / n, np.nan)


def _orthogonal_unit(y, z) -> np.ndarray:
    """``unit(y - (y . z) z)`` for unit ``y`` and ``z``; NaN where ``y`` is within ~6 deg of ``z``."""
    return _unit(y - _dot(y, z)[..., None] * z, MIN_SINE)


def triangle_normal(lower_mm, upper_mm, third_mm) -> np.ndarray:
    """Medio-lateral axis (subject's right) of a segment from its triangle of markers.

    Parameters
    ----------
    lower_mm, upper_mm, third_mm : array_like, shape (n, 3)
        Lower (distal), upper (proximal) and third marker, mm in the lab
        frame (:mod:`gaitwatch_lib.conventions`); NaN where missing. The third
        marker is posterior on the segment (the lab's ``back`` marker).

    Returns
    -------
    ndarray, shape (n, 3)
        Unit vector, the subject's right for a left or a right leg alike; NaN
        where a marker is missing or the triangle is degenerate (angle at the
        upper marker below ~6 deg, :data:`MIN_SINE`).

    Notes
    -----
    .. math:: \\mathbf{y} = \\frac{(\\mathbf{p}_{third} - \\mathbf{p}_{upper}) \\times
              (\\mathbf{p}_{lower} - \\mathbf{p}_{upper})}{\\lVert\\cdot\\rVert}

    Distal (``z``) cross posterior (``-x``) is ``-y``, so posterior cross
    distal is ``+y``, the right, on either leg: mirroring the triangle to the
    other side does not change the sign of the normal's medio-lateral part.

    Examples
    --------
    >>> import numpy as np
    >>> upper, lower = np.array([[0.0, 0.0, 500.0]]), np.array([[0.0, 0.0, 260.0]])
    >>> back = np.array([[-80.0, 0.0, 380.0]])  # behind the segment, subject walking along +X
    >>> print(triangle_normal(lower, upper, back) + 0.0)  # the subject's right is -Y
    [[ 0. -1.  0.]]
    """
    lo = _checks.array_n3("lower_mm", lower_mm)
    up = _checks.array_n3("upper_mm", upper_mm)
    th = _checks.array_n3("third_mm", third_mm)
    _checks.same_length(lower_mm=lo, upper_mm=up, third_mm=th)
    a, b = th - up, lo - up
    scale = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    c = np.cross(a, b)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = np.linalg.norm(c, axis=1) > MIN_SINE * scale
    return np.where(ok[:, None], _unit(c, 0.0), np.nan)


def sagittal_pitch_deg(lower_mm, upper_mm, right, up_axis="+z") -> np.ndarray:
    """Pitch of the line from the upper to the lower marker in the segment's own sagittal plane.

    Parameters
    ----------
    lower_mm, upper_mm : array_like, shape (n, 3)
        Marker positions in mm in the lab frame; NaN where missing.
    right : array_like, shape (n, 3) or (3,)
        The segment's medio-lateral axis (subject's right), unit or not; made
        orthogonal to the line.
    up_axis : str or (3,), default ``"+z"``
        The lab's up direction (:mod:`gaitwatch_lib.conventions`).

    Returns
    -------
    ndarray, shape (n,)
        Pitch in degrees, 0 upright, positive with the lower marker forward;
        NaN where a marker or ``right`` is missing, or ``right`` is within
        ~6 deg of the line (:data:`MIN_SINE`).

    Notes
    -----
    The formula of :func:`gaitwatch_lib.conventions.segment_pitch_from_quat_deg`
    on the frame :math:`\\mathbf{z} = \\mathbf{d}/\\lVert\\mathbf{d}\\rVert`,
    :math:`\\mathbf{d} = \\mathbf{p}_{lower} - \\mathbf{p}_{upper}`,
    :math:`\\mathbf{y} \\propto \\mathbf{r} - (\\mathbf{r}\\cdot\\mathbf{z})\\mathbf{z}`,
    :math:`\\mathbf{x} = \\mathbf{y}\\times\\mathbf{z}`, down :math:`\\mathbf{g} = -\\mathbf{u}`:

    .. math:: \\theta = \\operatorname{atan2}(-\\mathbf{x}\\cdot\\mathbf{g}, \\mathbf{z}\\cdot\\mathbf{g})

    It does not depend on the heading. With ``right = forward x up`` it is
    :func:`line_pitch_deg` for a line in the forward-up plane.

    Examples
    --------
    >>> import numpy as np
    >>> upper = np.array([[0.0, 0.0, 500.0]])
    >>> lower = np.array([[-100.0, 0.0, 500.0 - 173.205]])  # 30 deg forward walking along -X
    >>> print(np.round(sagittal_pitch_deg(lower, upper, [0.0, 1.0, 0.0]), 2))  # right is +Y
    [30.]
    """
    lo = _checks.array_n3("lower_mm", lower_mm)
    up = _checks.array_n3("upper_mm", upper_mm)
    n = _checks.same_length(lower_mm=lo, upper_mm=up)
    r = np.asarray(right, dtype=float)
    if r.shape not in ((3,), (n, 3)):
        raise ValueError(f"right must have shape (3,) or ({n}, 3), got shape {r.shape}")
    u = _axis(up_axis)
    z = _unit(lo - up, 0.0)
    y = _orthogonal_unit(_unit(np.broadcast_to(r, z.shape), 0.0), z)
    x = np.cross(y, z)
    return np.degrees(np.arctan2(x @ u, -(z @ u)))


def _neighbour_segment(segment: str) -> str | None:
    side, _, part = segment.partition("_")
    other = _NEIGHBOUR_PART.get(part)
    return f"{side}_{other}" if other else None


class _Filled:
    """Gap-filled trajectories of a capture, each marker filled once."""

    def __init__(self, markers, max_gap_s):
        self.markers, self.max_gap_s, self.gaps, self._pos = markers, max_gap_s, {}, {}

    def has(self, *labels) -> bool:
        return all(lab is not None and lab in self.markers.labels for lab in labels)

    def __getitem__(self, label) -> np.ndarray:
        if label not in self._pos:
            self._pos[label], self.gaps[label] = fill_gaps(self.markers.marker(label), self.markers.rate_hz,
                                                           self.max_gap_s)
        return self._pos[label]


def _ml_candidates(filled, own, segment, marker_set, forward_axis, up_axis) -> dict:
    """Medio-lateral directions per source (shape (n, 3), or (3,) for the lab's), the sources available."""
    out = {}
    if own.third is not None:
        out["third"] = triangle_normal(filled[own.lower], filled[own.upper], filled[own.third])
    nb = _neighbour_segment(segment)
    sm = marker_set.segments.get(nb) if nb else None
    if sm is not None and sm.third is not None and filled.has(*sm.labels):
        out["neighbour"] = triangle_normal(filled[sm.lower], filled[sm.upper], filled[sm.third])
    if marker_set.pelvis and filled.has(*marker_set.pelvis):
        left, right = marker_set.pelvis
        out["pelvis"] = _unit(filled[right] - filled[left], 0.0)
    fwd, up = _sagittal_basis(forward_axis, up_axis)
    out["lab"] = np.cross(fwd, up)
    return out


def _medio_lateral(candidates: dict, axis_mm, rate_hz: float, max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per frame the first usable source: direction (n, 3) and the source's index in ML_SOURCES (-1: none).

    A hole of up to ``max_gap_s`` in the measured sources (all but ``"lab"``),
    with measured frames on both sides, is bridged by interpolating the
    measured direction (counted under the source before the hole) instead of
    taking the lab's fixed direction, which is the subject's right only while
    facing ``forward_axis``.
    """
    z = _unit(axis_mm, 0.0)
    n = len(z)
    y, src = np.full((n, 3), np.nan), np.full(n, -1)
    has_axis = np.isfinite(z).all(axis=1)
    lab = ML_SOURCES.index("lab")

    def usable(cand):
        return np.isfinite(cand).all(axis=1) & (~has_axis | np.isfinite(_orthogonal_unit(cand, z)).all(axis=1))

    for k, name in enumerate(ML_SOURCES):
        if name not in candidates:
            continue
        cand = np.broadcast_to(candidates[name], (n, 3))
        if name == "lab":
            measured = (src >= 0) & (src < lab)
            bridged = _unit(fill_gaps(np.where(measured[:, None], y, np.nan), rate_hz, max_gap_s, "linear")[0], 0.0)
            take = ~measured & usable(bridged)
            before = np.maximum.accumulate(np.where(measured, np.arange(n), 0))
            y[take], src[take] = bridged[take], src[before[take]]
        take = usable(cand) & (src < 0)
        y[take], src[take] = cand[take], k
    return _check_lab_direction(y, src, lab)


#: The lab's fixed direction is refused in a frame where it is further than this (deg) from the
#: nearest frame's measured medio-lateral axis: the subject does not face the lab's forward axis.
MAX_LAB_DEVIATION_DEG = 45.0


def _check_lab_direction(y, src, lab: int):
    """Frames on the lab's direction that disagree with the nearest measured axis: no axis (``src`` -2).

    The lab's direction is the subject's right only while facing the lab's
    forward axis; a few frames of it inside a trial whose own markers give the
    axis elsewhere (a hole too long to bridge) put the pitch off by up to 180
    deg when the subject faces another way. Where the trial has no measured
    axis at all, the lab's direction stays the last resort (the report says so).
    """
    on_lab = src == lab
    measured = (src >= 0) & (src < lab)
    if not on_lab.any() or not measured.any():
        return y, src
    n = len(src)
    idx = np.arange(n)
    before = np.maximum.accumulate(np.where(measured, idx, -1))
    after = np.minimum.accumulate(np.where(measured, idx, n)[::-1])[::-1]
    near = np.where(before < 0, after, np.where((after >= n) | (idx - before <= after - idx), before, after))
    agree = np.einsum("ij,ij->i", y, y[np.clip(near, 0, n - 1)]) >= np.cos(np.radians(MAX_LAB_DEVIATION_DEG))
    refuse = on_lab & ~agree
    y, src = y.copy(), src.copy()
    y[refuse], src[refuse] = np.nan, -2
    return y, src


def _pitch_in_segment_plane(lo, up, third, y, static, method, up_axis) -> np.ndarray:
    """The line's pitch (``"line"``) or the triangle's sides averaged (``"triangle"``) about the axis ``y`` (n, 3)."""
    main = sagittal_pitch_deg(lo, up, y, up_axis)
    if method == "line":
        return main
    return _average_sides([main, sagittal_pitch_deg(third, up, y, up_axis), sagittal_pitch_deg(lo, third, y, up_axis)],
                          static)


@dataclass(frozen=True)
class MarkerPitch:
    """Pitch of one segment from the markers, on the capture's own time axis."""

    segment: str
    time_s: np.ndarray  #: Qualisys clock, seconds from its first frame
    pitch_deg: np.ndarray  #: NaN where the markers do not allow an angle
    method: str  #: "line" or "triangle"
    gaps: dict  #: marker label -> GapReport, for the segment's own markers
    plane: str = "segment"  #: "segment" (its own sagittal plane) or "lab" (the fixed forward-up plane)
    #: source of the medio-lateral axis ("third", "neighbour", "pelvis", "lab") -> fraction of
    #: the frames with a pitch (all four keys; "lab": 1 for plane="lab")
    ml_source: dict = field(default_factory=dict)
    labels: tuple = ()  #: (lower, upper, third or None) as used; third None for a two-marker segment
    #: frames where the lab's fixed direction was refused (:data:`MAX_LAB_DEVIATION_DEG`): no pitch there
    lab_refused_frames: int = 0

    @property
    def missing_fraction(self) -> float:
        return float(np.mean(~np.isfinite(self.pitch_deg)))

    def describe(self) -> str:
        """One sentence for a report: the kind of segment and where its medio-lateral axis came from.

        Returns
        -------
        str
            E.g. ``"left thigh: two-marker segment, medio-lateral axis from the
            shank triangle in 97 % of frames, the lab's fixed direction in 3 %"``,
            sources by decreasing share (of the frames with a pitch), and
            ``"; no pitch in 2 % of frames"`` where the markers allow none.
        """
        name = self.segment.replace("_", " ")
        kind = "two-marker segment" if len(self.labels) < 3 or self.labels[2] is None else "three-marker segment"
        if self.plane == "lab":
            text = f"{name}: {kind}, pitch in the lab's fixed forward-up plane (eq. 5.1-5.3)"
        else:
            nb = _neighbour_segment(self.segment)
            words = {"third": "its own triangle", "pelvis": "the pelvis markers", "lab": "the lab's fixed direction",
                     "neighbour": f"the {nb.split('_', 1)[1]} triangle" if nb else "the neighbouring triangle"}
            used = sorted(((f, s) for s, f in self.ml_source.items() if f > 0), key=lambda fs: -fs[0])
            parts = [f"{words[s]} in {_percent(f)}" + (" of frames" if i == 0 else "") for i, (f, s) in enumerate(used)]
            text = f"{name}: {kind}, medio-lateral axis from " + (", ".join(parts) or "no source")
        if self.missing_fraction > 0:
            text += f"; no pitch in {_percent(self.missing_fraction)} of frames"
        if self.lab_refused_frames:
            text += (f" ({self.lab_refused_frames} of them with no medio-lateral axis: the lab's fixed direction "
                     f"was more than {MAX_LAB_DEVIATION_DEG:g} deg from the markers' nearest axis)")
        return text


def _percent(fraction: float) -> str:
    pct = 100.0 * fraction
    return "<1 %" if 0 < pct < 0.5 else (">99 %" if 99.5 <= pct < 100 else f"{pct:.0f} %")


def _segment_labels(markers, segment, labels, marker_set) -> SegmentMarkers:
    if labels is None:
        own = marker_set.segment(segment)
    else:
        if isinstance(labels, str) or len(labels) not in (2, 3):
            raise ValueError(f"labels={labels!r}: must be (lower, upper) or (lower, upper, third); third may be None")
        own = SegmentMarkers(*labels)
    for lab in (own.lower, own.upper):
        markers.marker(lab)  # MarkerNotFoundError naming the capture's labels
    if own.third is not None and own.third not in markers.labels:
        own = SegmentMarkers(own.lower, own.upper, None)  # a two-marker segment
    return own


def segment_pitch(markers, segment: str, method: str = "triangle", max_gap_s: float = 0.1,
                  static_s: tuple[float, float] = (0.0, 2.0), forward_axis="+x", up_axis="+z",
                  labels: tuple | None = None, *, plane: str = "segment", marker_set=None) -> MarkerPitch:
    """Pitch of a leg segment from a :class:`~gaitwatch_lib.io.markers.MarkerData` capture.

    Parameters
    ----------
    markers : MarkerData
        Positions in mm in the lab frame, Z up (:mod:`gaitwatch_lib.conventions`).
    segment : str
        A segment of ``marker_set``, e.g. ``"left_thigh"`` (:data:`SEGMENTS`).
    method : {"triangle", "line"}, default "triangle"
        ``"line"``: the lower-upper line only; ``"triangle"``: the sides of the
        triangle referred to the static period (module docstring).
    max_gap_s : float, default 0.1
        Gaps up to this length are interpolated (s), in every marker and medio-lateral source used.
    static_s : (float, float), default (0, 2)
        Quiet-standing window (s, capture clock) for the triangle's reference.
    forward_axis, up_axis : str or (3,), default ``"+x"``, ``"+z"``
        See :func:`line_pitch_deg`. With ``plane="segment"`` the forward axis
        only gives the last-resort medio-lateral direction ``forward x up``.
    labels : (lower, upper) or (lower, upper, third), optional
        Marker labels of this segment, overriding ``marker_set``'s; third may be None.
    plane : {"segment", "lab"}, default "segment"
        ``"segment"``: in the segment's own sagittal plane, whatever the
        heading; ``"lab"``: the lab's fixed forward-up plane (the manual's).
    marker_set : MarkerSet, optional
        Names the labels (segments, neighbour, pelvis); default
        :data:`gaitwatch_lib.io.marker_sets.LAB_MARKER_SET`.

    Returns
    -------
    MarkerPitch
        ``time_s`` is ``arange(n_frames) / rate_hz``; ``ml_source`` says where
        the medio-lateral axis came from (:meth:`MarkerPitch.describe`).

    Raises
    ------
    MarkerNotFoundError (a KeyError)
        The lower or upper label is not in the capture (the message lists those
        that are). A third label not in the capture makes a two-marker segment.
    KeyError
        ``segment`` is not in ``marker_set`` (and no ``labels``).
    ValueError
        ``method``, ``plane``, ``labels``, ``marker_set`` or an axis not
        allowed; the triangle's lower or upper marker missing throughout ``static_s``.

    Notes
    -----
    Segment plane: :math:`\\theta = \\operatorname{atan2}(-\\mathbf{x}\\cdot\\mathbf{g}, \\mathbf{z}\\cdot\\mathbf{g})`
    on the marker frame (:func:`sagittal_pitch_deg`, the medio-lateral axis
    from the sources of the module docstring, per frame). Lab plane:
    eq. 5.1-5.3 (:func:`line_pitch_deg`, :func:`triangle_pitch_deg`).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.io.markers import MarkerData
    >>> upper = np.array([[0.0, 0.0, 500.0]] * 3)
    >>> lower = upper + [-120.0, 0.0, -207.85]  # 30 deg forward, walking along -X
    >>> back = upper + [9.28, 0.0, -143.92]  # the posterior marker, 80 mm behind the axis
    >>> m = MarkerData(("left_lo_shank", "left_up_shank", "left_back_shank"), np.stack([lower, upper, back]), 100.0)
    >>> seg = segment_pitch(m, "left_shank", "line")
    >>> print(np.round(seg.pitch_deg[0], 1), np.round(segment_pitch(m, "left_shank", "line", plane="lab").pitch_deg[0], 1))
    30.0 -30.0
    >>> print(seg.describe())
    left shank: three-marker segment, medio-lateral axis from its own triangle in 100 % of frames
    >>> two = MarkerData(m.labels[:2], m.positions_mm[:2], 100.0)  # no third marker, neighbour or pelvis
    >>> print(segment_pitch(two, "left_shank", "line").describe())  # the last resort: walking along +X assumed
    left shank: two-marker segment, medio-lateral axis from the lab's fixed direction in 100 % of frames
    """
    if method not in ("triangle", "line"):
        raise ValueError(f"method={method!r}: must be 'triangle' or 'line'")
    if plane not in PLANES:
        raise ValueError(f"plane={plane!r}: must be one of {PLANES}")
    marker_set = LAB_MARKER_SET if marker_set is None else _checks.instance("marker_set", marker_set, MarkerSet)
    _sagittal_basis(forward_axis, up_axis)  # checks both axes
    own = _segment_labels(markers, segment, labels, marker_set)
    filled = _Filled(markers, max_gap_s)
    lo, up = filled[own.lower], filled[own.upper]
    third = filled[own.third] if own.third is not None else np.full_like(lo, np.nan)
    gaps = dict(filled.gaps)
    t = np.arange(markers.n_frames) / markers.rate_hz
    static = (t >= static_s[0]) & (t < static_s[1])
    counts = dict.fromkeys(ML_SOURCES, 0)
    lab_refused = 0
    if plane == "lab":
        if method == "line":
            pitch = line_pitch_deg(lo, up, forward_axis, up_axis)
        else:
            pitch = triangle_pitch_deg(lo, up, third, static, forward_axis, up_axis)
        counts["lab"] = int(np.isfinite(pitch).sum())
    else:
        cands = _ml_candidates(filled, own, segment, marker_set, forward_axis, up_axis)
        y, src = _medio_lateral(cands, lo - up, markers.rate_hz, max_gap_s)
        pitch = _pitch_in_segment_plane(lo, up, third, y, static, method, up_axis)
        lab_refused = int(np.sum(src == -2))
        ok = np.isfinite(pitch)
        for k, name in enumerate(ML_SOURCES):
            counts[name] = int(np.sum(ok & (src == k)))
    total = sum(counts.values())
    ml = {s: (c / total if total else 0.0) for s, c in counts.items()}
    return MarkerPitch(segment, t, pitch, method, gaps, plane, ml, (own.lower, own.upper, own.third),
                       lab_refused)


class PlaneComparison(NamedTuple):
    """A segment's marker pitch in its own sagittal plane and in the lab's fixed plane (deg)."""

    time_s: np.ndarray  #: Qualisys clock, seconds from its first frame
    segment_plane_pitch_deg: np.ndarray
    lab_plane_pitch_deg: np.ndarray

    @property
    def difference_deg(self) -> np.ndarray:
        """``segment_plane - lab_plane``, wrapped to [-180, 180); NaN where either is missing."""
        return _wrap(self.segment_plane_pitch_deg - self.lab_plane_pitch_deg)


def plane_difference_deg(markers, segment: str, method: str = "triangle", max_gap_s: float = 0.1,
                         static_s: tuple[float, float] = (0.0, 2.0), forward_axis="+x", up_axis="+z",
                         labels: tuple | None = None, *, marker_set=None) -> PlaneComparison:
    """The two planes of :func:`segment_pitch` side by side, for the Qualisys report.

    Parameters
    ----------
    markers, segment, method, max_gap_s, static_s, forward_axis, up_axis, labels, marker_set
        As :func:`segment_pitch` (same defaults).

    Returns
    -------
    PlaneComparison
        ``(time_s, segment_plane_pitch_deg, lab_plane_pitch_deg)``, each shape
        (n_frames,), with ``difference_deg``. The two agree while the subject
        walks along ``forward_axis`` with the segment unrolled; after a turn
        the lab's plane does not measure what the leg unit measures.

    Notes
    -----
    :math:`\\Delta\\theta = \\operatorname{wrap}(\\theta_{segment} - \\theta_{lab})`.

    Examples
    --------
    A shank 30 deg forward while the subject walks across the lab, along +Y:

    >>> import numpy as np
    >>> from gaitwatch_lib.io.markers import MarkerData
    >>> offsets = np.array([[0.0, 120.0, -207.85], [0.0, 0.0, 0.0], [0.0, -9.28, -143.92]])  # lo, up, back
    >>> m = MarkerData(("right_lo_shank", "right_up_shank", "right_back_shank"),
    ...                (offsets + [500.0, 0.0, 480.0])[:, None, :], 200.0)
    >>> cmp = plane_difference_deg(m, "right_shank", "line")
    >>> print(np.round(cmp.segment_plane_pitch_deg, 1), np.round(cmp.lab_plane_pitch_deg, 1) + 0.0)
    [30.] [0.]
    """
    kw = dict(method=method, max_gap_s=max_gap_s, static_s=static_s, forward_axis=forward_axis, up_axis=up_axis,
              labels=labels, marker_set=marker_set)
    seg = segment_pitch(markers, segment, plane="segment", **kw)
    lab = segment_pitch(markers, segment, plane="lab", **kw)
    return PlaneComparison(seg.time_s, seg.pitch_deg, lab.pitch_deg)


def gap_table(markers, max_gap_s: float = 0.1):
    """Per marker: missing fraction, what gap filling fills and leaves, longest gap (DataFrame)."""
    import pandas as pd

    rows = []
    for lab in markers.labels:
        _, rep = fill_gaps(markers.marker(lab), markers.rate_hz, max_gap_s)
        rows.append({"marker": lab, "missing": rep.missing_fraction, "filled": rep.filled_fraction,
                     "still missing": rep.remaining_fraction, "longest gap (s)": rep.longest_gap_s})
    return pd.DataFrame(rows).set_index("marker")
