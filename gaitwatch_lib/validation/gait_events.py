"""Gait events: initial contact (IC), final contact (FC) and mid-swing, from a shank gyroscope or markers.

Two detectors give each leg's events as a :class:`SideEvents`: :func:`imu_gait_events` from one
shank's gyroscope Y (positive when the ankle swings forward, see :mod:`gaitwatch_lib.conventions`)
and accelerometer, after Aminian et al. 2002 and Salarian et al. 2004; :func:`marker_gait_events`
from a heel and toe (or ankle) marker and the pelvis, after Zeni et al. 2008, in the subject's own
walking direction (:func:`~gaitwatch_lib.validation.trial.capture_gait_events` finds the markers).
:func:`alternating` keeps what both legs do in turn (walking), :func:`strides` makes a stride table,
:func:`match_events` scores events against reference ones. Times in s on the input's clock.
The rules, their constants and their accuracy: ``docs/gait-events.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

#: Systematic lags of the IMU detector against the simulator's truth, removed: the impact's onset lags
#: the contact by 3.5 ms (s), the forward swing starts 0.069 stride after the toe-off; pooled medians of
#: the walking trials of the seed-11 study (2 subjects x 2 trials), scored on others (bench events).
IMU_IC_OFFSET_S, IMU_FC_LAG_STRIDES = 0.0035, 0.069
#: The same for markers with the shank's lower marker as the ankle: furthest forward 44 ms before the
#: heel strike, furthest back 16 ms before the toe-off (s).
ANKLE_IC_OFFSET_S, ANKLE_FC_OFFSET_S = -0.044, -0.016


@dataclass(frozen=True)
class SideEvents:
    """The gait events of one leg, in seconds, each array sorted.

    Attributes
    ----------
    ic_s, fc_s : ndarray, shape (k,) and (m,)
        Initial contacts (heel strikes) and final contacts (toe-offs).
    mid_swing_s : ndarray, shape (j,)
        Mid-swing (the shank's peak forward rate); empty from markers.
    source : str
        What the events come from, e.g. ``"imu"``, ``"markers: heel LHEE, toe LTOE"``
        or ``"markers: ankle left_lo_shank (no foot markers)"``.
    dropped_in_turns : int, default 0
        Marker events left out because the subject was turning.
    """

    ic_s: np.ndarray
    fc_s: np.ndarray
    mid_swing_s: np.ndarray
    source: str
    dropped_in_turns: int = 0


@dataclass(frozen=True)
class EventMatch:
    """Detected events paired with reference events (:func:`match_events`).

    Attributes
    ----------
    errors_s, reference_s : ndarray, shape (p,)
        Detected minus reference time of each pair and the paired reference
        times (s), in reference order.
    n_missed, n_extra : int
        Reference events without a detection, detections without a reference.
    """

    errors_s: np.ndarray
    reference_s: np.ndarray
    n_missed: int
    n_extra: int


def _positive(name: str, value) -> float:
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    return v


def _signal(name: str, x, ndim: int = 1, shape=None) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != ndim or (shape is not None and a.shape != shape):
        raise ValueError(f"{name} has shape {a.shape}: must be " + (f"{shape}" if shape else f"{ndim}-dimensional"))
    return a


def _lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 2nd-order Butterworth low-pass along axis 0 (short inputs returned as they are)."""
    if x.shape[0] < 16 or cutoff_hz >= 0.5 * fs_hz:
        return x
    sos = scipy.signal.butter(2, cutoff_hz, fs=fs_hz, output="sos")
    return scipy.signal.sosfiltfilt(sos, x, axis=0)


def _runs(ok: np.ndarray):
    """(start, stop) of the runs of True in ``ok``."""
    e = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    return zip(e[::2], e[1::2])


def _crossing(w: np.ndarray, i: int) -> float:
    """Fractional index of the zero crossing of ``w`` between samples ``i`` and ``i + 1``."""
    d = w[i + 1] - w[i]
    return i + (0.0 if d == 0 else float(np.clip(-w[i] / d, 0.0, 1.0)))


def imu_gait_events(gyro_y_dps, fs_hz: float, acc_xz_g=None, *, t0_s: float = 0.0, lowpass_hz: float = 5.0,
                    min_swing_dps: float = 50.0, min_swing_deg: float = 20.0, min_swing_s: float = 0.15,
                    max_swing_s: float = 1.0, max_stride_s: float = 2.5, ic_window_s: float = 0.15,
                    ic_offset_s: float = IMU_IC_OFFSET_S, fc_lag_strides: float = IMU_FC_LAG_STRIDES) -> SideEvents:
    """Mid-swing, initial and final contacts of one leg from its shank gyroscope.

    Parameters
    ----------
    gyro_y_dps : array_like, shape (n,)
        Calibrated shank gyroscope Y (deg/s), positive when the ankle swings
        forward (see :mod:`gaitwatch_lib.conventions`). NaN counts as 0.
    fs_hz : float
        Sampling rate (Hz), > 0.
    acc_xz_g : array_like, shape (n, 2), optional
        The shank's calibrated accelerometer X and Z (g): given, each initial
        contact is the foot's impact on it (Notes), else the gyroscope's.
    t0_s : float, default 0
        Time of sample 0 (s).
    lowpass_hz : float, default 5
        Cut-off of the zero-phase low-pass the swings are found on (Hz).
    min_swing_dps, min_swing_deg : float, default 50, 20
        Smallest mid-swing peak of the low-passed rate (deg/s) and smallest
        angle the shank sweeps forward in the swing (deg; trembling sweeps less).
    min_swing_s, max_swing_s : float, default 0.15, 1.0
        Shortest and longest forward swing (the positive lobe of the rate, s).
    max_stride_s : float, default 2.5
        A swing counts only with another within this time (s): walking bouts.
    ic_window_s : float, default 0.15
        The initial contact is searched from 0.05 s before the end of the
        forward swing to this long after it (s).
    ic_offset_s : float, default :data:`IMU_IC_OFFSET_S` (0.0035)
        Constant lag subtracted from the initial contacts (s).
    fc_lag_strides : float, default :data:`IMU_FC_LAG_STRIDES` (0.069)
        Lag of the start of the forward swing after the final contact, a
        fraction of the local stride time (between mid-swings), subtracted.

    Returns
    -------
    SideEvents
        ``source`` ``"imu"`` (``"imu (gyroscope only)"`` without ``acc_xz_g``).

    Raises
    ------
    ValueError
        A signal of the wrong shape, ``fs_hz`` or a duration not > 0.

    Notes
    -----
    After Salarian et al. 2004 (a simplification of Aminian et al. 2002's
    wavelet method): the shank's sagittal rate peaks once per stride, at
    mid-swing, inside the positive lobe of the forward swing. The final
    contact is the lobe's start less ``fc_lag_strides`` of a stride (Salarian
    takes the minimum before the swing, which is broad; the zero crossing is
    steep) and the initial contact follows the lobe's end: with the
    accelerometer, the foot's impact, the first sample of the window where
    the jerk ``|da/dt|`` reaches half its largest value there (the onset,
    before a clipped accelerometer saturates); without it, Salarian's first
    local minimum of the rate.

    Examples
    --------
    >>> w = 200 * np.sin(2 * np.pi * np.arange(0, 10, 1 / 200))  # one forward swing per second
    >>> ev = imu_gait_events(w, 200.0, ic_offset_s=0.0, fc_lag_strides=0.0)
    >>> print(len(ev.mid_swing_s), round(float(ev.fc_s[1]), 3))
    10 1.0
    """
    for name, v in (("fs_hz", fs_hz), ("lowpass_hz", lowpass_hz), ("min_swing_s", min_swing_s),
                    ("max_swing_s", max_swing_s), ("max_stride_s", max_stride_s), ("ic_window_s", ic_window_s)):
        _positive(name, v)
    w_raw = np.nan_to_num(_signal("gyro_y_dps", gyro_y_dps))
    acc = None if acc_xz_g is None else np.nan_to_num(_signal("acc_xz_g", acc_xz_g, 2, (w_raw.size, 2)))
    w, n, empty = _lowpass(w_raw, fs_hz, lowpass_hz), w_raw.size, np.zeros(0)
    source = "imu" if acc is not None else "imu (gyroscope only)"
    if n < 3:
        return SideEvents(empty, empty, empty, source)
    peaks, _ = scipy.signal.find_peaks(w, height=min_swing_dps)
    swings = []  # (peak, fractional start, fractional stop) of each positive lobe
    for a, b in _runs(w > 0):
        if a == 0 or b == n:
            continue  # a lobe cut by the recording's edge
        inside, dur = peaks[(peaks >= a) & (peaks < b)], (b - a) / fs_hz
        if inside.size == 0 or not min_swing_s <= dur <= max_swing_s or np.sum(w[a:b]) / fs_hz < min_swing_deg:
            continue
        swings.append((int(inside[np.argmax(w[inside])]), _crossing(w, a - 1), _crossing(w, b - 1)))
    # walking bouts: a swing needs a neighbour within max_stride_s
    p = np.array([s[0] for s in swings], dtype=float)
    gap = np.diff(p) / fs_hz <= max_stride_s
    near = np.r_[False, gap] | np.r_[gap, False]
    ic, fc, ms = [], [], []
    jerk = None if acc is None else np.linalg.norm(np.diff(acc, axis=0), axis=1)
    for i in np.flatnonzero(near):
        pk, a, b = swings[i]
        ms.append(pk)
        prev = p[i] - p[i - 1] if i > 0 and near[i - 1] else np.inf
        nxt = p[i + 1] - p[i] if i + 1 < p.size and near[i + 1] else np.inf
        stride = min(prev, nxt) if min(prev, nxt) <= max_stride_s * fs_hz else 0.0
        fc.append(a - fc_lag_strides * stride)
        lo = max(int(np.floor(b - 0.05 * fs_hz)), 0)
        hi = min(int(np.ceil(b + ic_window_s * fs_hz)), n - 1)
        if hi - lo < 2:
            continue
        if jerk is not None:
            j = jerk[lo:hi]
            k = lo + int(np.argmax(j >= 0.5 * j.max())) if j.max() > 0 else int(round(b))
        else:
            seg = w_raw[int(np.ceil(b)):hi + 1]
            mins = np.flatnonzero((seg[1:-1] <= seg[:-2]) & (seg[1:-1] < seg[2:])) + 1
            k = int(np.ceil(b)) + (int(mins[0]) if mins.size else int(np.argmin(seg)))
        ic.append(k - ic_offset_s * fs_hz)
    ic, fc, ms = (t0_s + np.asarray(x, dtype=float) / fs_hz for x in (ic, fc, ms))
    return SideEvents(np.sort(ic), np.sort(fc), ms, source)


def match_events(detected_s, reference_s, tolerance_s: float = 0.1) -> EventMatch:
    """Pair detected events with reference events of the same kind, one to one, within a tolerance.

    Parameters
    ----------
    detected_s, reference_s : array_like, shape (k,) and (m,)
        Event times (s) on one clock; NaN entries are ignored.
    tolerance_s : float, default 0.1
        Largest ``|detected - reference|`` of a pair (s).

    Returns
    -------
    EventMatch
        Pairs taken closest first (greedy on ``|error|``), each event in one pair at most.

    Raises
    ------
    ValueError
        ``tolerance_s`` not > 0, or an input not one-dimensional.

    Notes
    -----
    The scoring of Salarian et al. 2004 and Zeni et al. 2008: signed errors of
    the paired detections; unpaired references are missed, unpaired detections extra.

    Examples
    --------
    >>> m = match_events([1.01, 2.0, 5.0], [1.0, 2.02, 3.0])
    >>> print(np.round(m.errors_s, 3), m.n_missed, m.n_extra)
    [ 0.01 -0.02] 1 1
    """
    tol = _positive("tolerance_s", tolerance_s)
    d, r = _signal("detected_s", detected_s), _signal("reference_s", reference_s)
    d, r = np.sort(d[np.isfinite(d)]), np.sort(r[np.isfinite(r)])
    pairs = []
    if d.size and r.size:
        diff = np.abs(d[:, None] - r[None, :])
        i, j = np.nonzero(diff <= tol)
        used_d, used_r = set(), set()
        for k in np.argsort(diff[i, j], kind="stable"):
            if i[k] not in used_d and j[k] not in used_r:
                used_d.add(i[k])
                used_r.add(j[k])
                pairs.append((int(j[k]), int(i[k])))
    pairs.sort()
    err = np.array([d[b] - r[a] for a, b in pairs], dtype=float)
    ref = np.array([r[a] for a, _ in pairs], dtype=float)
    return EventMatch(err, ref, int(r.size - len(pairs)), int(d.size - len(pairs)))


def strides(events: SideEvents, max_stride_s: float = 2.5) -> list[dict]:
    """The strides of one leg: consecutive initial contacts with a final contact between them.

    Parameters
    ----------
    events : SideEvents
    max_stride_s : float, default 2.5
        Longer intervals between initial contacts are not strides (a pause).

    Returns
    -------
    list of dict
        One row per stride, in time order: ``ic_s``, ``fc_s``, ``next_ic_s``,
        ``stride_s``, ``stance_s``, ``swing_s`` (s), ``stance_fraction``. Standing gives none.

    Raises
    ------
    ValueError
        ``max_stride_s`` not > 0.

    Notes
    -----
    Perry's gait cycle: a stride runs from one initial contact of a foot to
    its next, its stance to the final contact between them.

    Examples
    --------
    >>> ev = SideEvents(np.array([0.0, 1.1, 2.2]), np.array([0.65, 1.75]), np.zeros(0), "example")
    >>> print([round(r["stance_fraction"], 3) for r in strides(ev)])
    [0.591, 0.591]
    """
    _positive("max_stride_s", max_stride_s)
    rows = []
    ic, fc = np.asarray(events.ic_s, float), np.asarray(events.fc_s, float)
    for a, b in zip(ic[:-1], ic[1:]):
        inside = fc[(fc > a) & (fc < b)]
        if b - a > max_stride_s or inside.size != 1:
            continue
        f = float(inside[0])
        rows.append({"ic_s": float(a), "fc_s": f, "next_ic_s": float(b), "stride_s": float(b - a),
                     "stance_s": f - float(a), "swing_s": float(b) - f, "stance_fraction": float((f - a) / (b - a))})
    return rows


def alternating(events: SideEvents, other: SideEvents, max_stride_s: float = 2.5,
                phase_range: tuple = (0.25, 0.75)) -> SideEvents:
    """One leg's IMU events without the swings the other leg does not alternate with (not walking).

    Parameters
    ----------
    events, other : SideEvents
        The two legs' events, from :func:`imu_gait_events` (their mid-swings
        alternate) or from markers (their initial contacts alternate).
    max_stride_s : float, default 2.5
        Longest stride (s) between neighbouring mid-swings.
    phase_range : (float, float), default (0.25, 0.75)
        Where in the stride (fraction) the other leg's mid-swing must be.

    Returns
    -------
    SideEvents
        Without every mid-swing (markers: initial contact) whose strides to its
        neighbours hold none of ``other``'s in ``phase_range``, and its contacts.

    Raises
    ------
    ValueError
        ``max_stride_s`` not > 0 or ``phase_range`` not within [0, 1] in order.

    Notes
    -----
    Walking alternates, each leg half a stride after the other (Perry's gait
    cycle); a leg swung while the other stands, or both at once (a jump), is not walking.

    Examples
    --------
    >>> one = SideEvents(np.zeros(0), np.zeros(0), np.array([1.0, 2.0, 3.0]), "imu")
    >>> two = SideEvents(np.zeros(0), np.zeros(0), np.array([1.5, 2.5]), "imu")
    >>> print(alternating(one, two).mid_swing_s, alternating(one, one).mid_swing_s)
    [1. 2. 3.] []
    """
    _positive("max_stride_s", max_stride_s)
    lo, hi = (float(x) for x in phase_range)
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"phase_range={phase_range!r}: must be (low, high) with 0 <= low < high <= 1")
    imu = np.size(events.mid_swing_s) > 0 or np.size(other.mid_swing_s) > 0
    ic, fc = np.asarray(events.ic_s, float), np.asarray(events.fc_s, float)
    m = np.asarray(events.mid_swing_s, float) if imu else ic
    o = np.asarray(other.mid_swing_s if imu else other.ic_s, float)
    keep = np.zeros(m.size, dtype=bool)
    for i in range(m.size - 1):
        stride = m[i + 1] - m[i]
        if stride <= max_stride_s:
            ph = (o - m[i]) / stride
            if np.any((ph >= lo) & (ph <= hi)):
                keep[i] = keep[i + 1] = True
    if not imu:  # markers: the alternating initial contacts, the final contacts near them
        near = np.array([np.any(np.abs(f - ic[keep]) <= 0.5 * max_stride_s) for f in fc], dtype=bool)
        return SideEvents(ic[keep], fc[near] if fc.size else fc, events.mid_swing_s,
                          events.source + ", legs alternating", events.dropped_in_turns)
    drop_ic, drop_fc = np.zeros(ic.size, bool), np.zeros(fc.size, bool)
    for i in np.flatnonzero(~keep):
        before = m[i - 1] if i > 0 else -np.inf
        after = m[i + 1] if i + 1 < m.size else np.inf
        k = np.flatnonzero((fc < m[i]) & (fc > before))
        if k.size:
            drop_fc[k[-1]] = True
        k = np.flatnonzero((ic > m[i]) & (ic < after))
        if k.size:
            drop_ic[k[0]] = True
    return SideEvents(ic[~drop_ic], fc[~drop_fc], m[keep], events.source + ", legs alternating",
                      events.dropped_in_turns)


def _fill_lowpass(x: np.ndarray, fs_hz: float, cutoff_hz: float, max_gap_s: float) -> np.ndarray:
    """Gaps up to ``max_gap_s`` interpolated, then each finite run low-passed; NaN stays in longer gaps."""
    x = np.array(x, dtype=float)
    ok, idx = np.all(np.isfinite(x), axis=1), np.arange(x.shape[0])
    for a, b in _runs(~ok):
        if a > 0 and b < x.shape[0] and (b - a) / fs_hz <= max_gap_s:  # a short gap between good frames
            x[a:b] = np.stack([np.interp(idx[a:b], idx[ok], x[ok, c]) for c in range(x.shape[1])], axis=1)
    for a, b in _runs(np.all(np.isfinite(x), axis=1)):
        x[a:b] = _lowpass(x[a:b], fs_hz, cutoff_hz)
    return x


def _extrema(y: np.ndarray, fs_hz: float, prominence: float, min_interval_s: float) -> np.ndarray:
    """Fractional indices of the maxima of ``y`` (NaN-free runs only), refined by a parabola."""
    out = []
    for a, b in _runs(np.isfinite(y)):
        seg = y[a:b]
        if seg.size < 3:
            continue
        pk, _ = scipy.signal.find_peaks(seg, prominence=prominence, distance=max(1, int(min_interval_s * fs_hz)))
        for k in pk:
            y0, y1, y2 = seg[k - 1], seg[k], seg[k + 1]
            den = y0 - 2 * y1 + y2
            out.append(a + k + (0.5 * (y0 - y2) / den if den != 0 else 0.0))
    return np.array(out, dtype=float)


def marker_gait_events(time_s, ic_marker_mm, fc_marker_mm, pelvis_left_mm, pelvis_right_mm, *,
                       lowpass_hz: float = 6.0, direction_lowpass_hz: float = 0.5, min_excursion_mm: float = 100.0,
                       min_interval_s: float = 0.4, max_turn_dps: float = 30.0, max_gap_s: float = 0.1,
                       ic_offset_s: float = 0.0, fc_offset_s: float = 0.0, source: str = "markers") -> SideEvents:
    """Initial and final contacts of one leg from markers, after Zeni et al. 2008.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Frame times (s), increasing at a constant rate.
    ic_marker_mm, fc_marker_mm : array_like, shape (n, 3)
        The heel and the toe marker (or both the ankle marker), lab frame mm,
        Z up (see :mod:`gaitwatch_lib.conventions`), NaN where missing.
    pelvis_left_mm, pelvis_right_mm : array_like, shape (n, 3)
        Left and right pelvis markers (mm): their midpoint is the pelvis,
        ``(left - right) x Z`` the subject's forward direction.
    lowpass_hz, direction_lowpass_hz : float, default 6, 0.5
        Zero-phase low-passes (Hz) of the positions and of the forward
        direction (the pelvis's yaw within a stride is no turn).
    min_excursion_mm : float, default 100
        Smallest prominence of an extremum of the foot's anterior position (mm).
    min_interval_s : float, default 0.4
        Shortest interval between events of one kind (s).
    max_turn_dps : float, default 30
        Events where the forward direction turns faster (deg/s) are dropped
        and counted in ``dropped_in_turns``.
    max_gap_s : float, default 0.1
        Longest marker gap interpolated (s); no event falls in a longer one.
    ic_offset_s, fc_offset_s : float, default 0
        Constant lags subtracted from the events (s).
    source : str, default "markers"
        The result's ``source``.

    Returns
    -------
    SideEvents
        ``mid_swing_s`` empty, ``dropped_in_turns`` counted.

    Raises
    ------
    ValueError
        Arrays of the wrong shapes, or a rate, cut-off or length not > 0.

    Notes
    -----
    Zeni et al. 2008: along the walking direction, the initial contact is the
    heel's most anterior position relative to the pelvis, the final contact
    the toe's most posterior. The direction is the pelvis's own forward axis,
    whatever the lab's axes; in turns it is ill-defined and events are dropped.

    Examples
    --------
    >>> t = np.arange(0, 10, 0.01)
    >>> foot = np.stack([400 * np.cos(2 * np.pi * t), 100 + 0 * t, 50 + 0 * t], axis=1)
    >>> left, right = np.tile([0, 150, 900], (t.size, 1)), np.tile([0, -150, 900], (t.size, 1))
    >>> ev = marker_gait_events(t, foot, foot, left, right)
    >>> print(np.round(ev.ic_s[:2], 3), np.round(ev.fc_s[:2], 3))
    [1. 2.] [0.5 1.5]
    """
    t = _signal("time_s", time_s)
    arrays = [_signal(name, v, 2, (t.size, 3)) for name, v in (
        ("ic_marker_mm", ic_marker_mm), ("fc_marker_mm", fc_marker_mm), ("pelvis_left_mm", pelvis_left_mm),
        ("pelvis_right_mm", pelvis_right_mm))]
    for name, v in (("lowpass_hz", lowpass_hz), ("direction_lowpass_hz", direction_lowpass_hz),
                    ("min_excursion_mm", min_excursion_mm), ("min_interval_s", min_interval_s),
                    ("max_turn_dps", max_turn_dps), ("max_gap_s", max_gap_s)):
        _positive(name, v)
    empty = np.zeros(0)
    if t.size < 3:
        return SideEvents(empty, empty, empty, source)
    fs = _positive("time_s rate", 1.0 / float(np.median(np.diff(t))))
    heel, toe, left, right = (_fill_lowpass(a, fs, lowpass_hz, max_gap_s) for a in arrays)
    pelvis = 0.5 * (left + right)
    lat = _fill_lowpass(left - right, fs, direction_lowpass_hz, max_gap_s)
    fwd = np.stack([lat[:, 1], -lat[:, 0]], axis=1)
    fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
    turn_dps = np.full(t.size, np.nan)
    for a, b in _runs(np.all(np.isfinite(fwd), axis=1)):
        if b - a >= 2:
            turn_dps[a:b] = np.gradient(np.unwrap(np.arctan2(fwd[a:b, 1], fwd[a:b, 0])), t[a:b]) * 180 / np.pi
    dropped, times = 0, []
    for marker, sign, offset in ((heel, 1.0, ic_offset_s), (toe, -1.0, fc_offset_s)):
        ap = np.einsum("ij,ij->i", marker[:, :2] - pelvis[:, :2], fwd)
        k = _extrema(sign * ap, fs, min_excursion_mm, min_interval_s)
        near = np.clip(np.round(k).astype(int), 0, t.size - 1)
        calm = np.abs(turn_dps[near]) <= max_turn_dps
        dropped += int(np.sum(~calm))
        times.append(np.interp(k[calm], np.arange(t.size), t) - offset)
    return SideEvents(np.sort(times[0]), np.sort(times[1]), empty, source, dropped)
