"""Gyroscope calibration (manual section 3.0.6): bias from every rest, signed scale from 180-degree turns.

:func:`calibrate_gyro`: bias = clipped mean of every detected rest (the
static period before the turns and the rests between them; the lab's mode
of the static period is an option); scale ``k`` (counts per deg/s, signed
as the manual's table 3.2) = mean over the detected positive 180-degree
turns of ``trapz(raw - b_turn) / (sense * 180 deg)`` with ``b_turn`` the
bias local to the turn, interpolated between the rests before and after it
(eq. 3.13-3.20). :func:`calibrate_gyro_recording` does it on the channel a
device profile maps to a unit's axis.

Units: raw ADC counts in, deg/s out; body axes and signs as in
:mod:`gaitwatch_lib.conventions` (the gyroscope's sense compensation is the
sign of ``k``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.calibration.common import (AUTO_CAP_DPS, MAX_SCALE_CHANGE, check_channel_kind, clipped_mean,
    resolve_tolerance, saturated_counts)
from gaitwatch_lib.calibration.quasi_static import (LAB_TOLERANCE_COUNTS, QuasiStaticPositions,
    detect_quasi_static, mode_1d, positions_from_ranges)
from gaitwatch_lib.device.profile import DeviceProfile, LinearCal, default_profile
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import GaitWatchRecording

#: The manual asks for at least 5 turns per gyroscope axis.
MIN_RECOMMENDED_TURNS = 5


def _runs(mask) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) stops of the True runs of a 1-D boolean mask."""
    m = np.asarray(mask, dtype=np.int8)
    d = np.diff(np.r_[0, m, 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


@dataclass(frozen=True, eq=False)
class GyroCalibration:
    """Bias and scale factor of one gyroscope axis, with what was found.

    Attributes
    ----------
    bias : float
        ``b`` in counts: the clipped mean of every rest (``bias_method="rests"``)
        or the lab's mode of the static periods (``"mode"``).
    scale : float
        ``k`` in counts per deg/s, signed: ``w[deg/s] = (raw - b) / k``
        (table 3.2; negative where the sense compensation is -1).
    sense : int
        Sense compensation used (+1 or -1).
    static_intervals : tuple of (int, int)
        Sample ranges (stop exclusive) whose samples gave the bias: every
        trimmed rest with ``bias_method="rests"``, the static periods of at
        least ``min_static_s`` with ``"mode"``.
    turns : tuple of (int, int)
        Sample ranges of the positive turns used for the scale.
    turn_scales : ndarray, shape (n_turns,)
        ``k`` of each used turn, counts per deg/s.
    rejected_turns : tuple of (int, int)
        Positive turns left out: saturated, or ``k`` off the median by more
        than ``max_turn_deviation``.
    n_negative_turns : int
        Turns in the other sense (not used, as in the manual).
    noise_counts : float
        Standard deviation of the static samples, counts.
    n_saturated : int
        Saturated samples (excluded from the bias; a turn holding one is rejected).
    scale_spread_pct : float
        Standard deviation of ``turn_scales`` over ``|scale|``, percent.
    turn_angle_deg : float
        Angle of each turn, degrees (180 on the manual's device).
    fs_hz : float
        Sampling rate of the signal, Hz.
    channel : int or None
    flags : tuple of str
        Warnings a person should read (few turns, rejected turns, ...).
    """

    bias: float
    scale: float
    sense: int
    static_intervals: tuple[tuple[int, int], ...]
    turns: tuple[tuple[int, int], ...]
    turn_scales: np.ndarray
    rejected_turns: tuple[tuple[int, int], ...]
    n_negative_turns: int
    noise_counts: float
    n_saturated: int
    scale_spread_pct: float
    turn_angle_deg: float
    fs_hz: float
    channel: int | None = None
    flags: tuple[str, ...] = ()

    @property
    def n_turns(self) -> int:
        return len(self.turns)

    def as_linear(self) -> LinearCal:
        """The profile's :class:`~gaitwatch_lib.device.profile.LinearCal` (``k`` = scale, ``b`` = bias)."""
        return LinearCal(k=float(self.scale), b=float(self.bias))

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``gaitwatch calibrate gyro --json`` prints)."""
        return {"kind": "gyro", "channel": self.channel, "bias": self.bias, "scale": self.scale,
                "sense": self.sense, "turns": [list(t) for t in self.turns],
                "turn_scales": [float(x) for x in self.turn_scales],
                "scale_spread_pct": self.scale_spread_pct,
                "rejected_turns": [list(t) for t in self.rejected_turns],
                "n_negative_turns": self.n_negative_turns,
                "static_intervals": [list(t) for t in self.static_intervals],
                "noise_counts": self.noise_counts, "n_saturated": self.n_saturated,
                "fs_hz": self.fs_hz, "flags": list(self.flags)}


def find_static_samples(raw, fs_hz: float, *, tolerance_counts=LAB_TOLERANCE_COUNTS,
                        min_duration_s: float = 1.0, valid=None) -> QuasiStaticPositions:
    """Static periods of one gyroscope channel (every long quasi-static interval).

    Parameters
    ----------
    raw : array_like, shape (n,)
        Raw counts.
    fs_hz : float
        Sampling rate, Hz.
    tolerance_counts : float, default 30
        Detector tolerance ``dmax``, counts (see :func:`~gaitwatch_lib.calibration.common.resolve_tolerance`).
    min_duration_s : float, default 1.0
        Shortest static period, seconds.
    valid : array_like of bool, shape (n,), optional
        False for samples to leave out (saturated).

    Returns
    -------
    QuasiStaticPositions
        Every interval long enough (no distinctness filter:
        ``min_separation = 0``), so all rests between turns count.
    """
    return detect_quasi_static(raw, fs_hz, tolerance=resolve_tolerance(tolerance_counts, raw, fs_hz),
                               min_duration_s=min_duration_s,
                               min_separation=0.0, valid=valid)


def gyro_rests(raw, fs_hz: float, *, level: float, tolerance_counts: float, min_rest_s: float = 0.3,
               edge_s: float = 0.05, valid=None) -> list[tuple[int, int]]:
    """Every rest of a gyroscope channel: runs within ``tolerance_counts`` of its rest level.

    Parameters
    ----------
    raw : array_like, shape (n,)
        Raw counts.
    fs_hz : float
        Sampling rate, Hz.
    level : float
        Rest level (the bias of the long static period), counts.
    tolerance_counts : float
        Half-width of the rest band, counts (the static detector's ``dmax``).
    min_rest_s : float, default 0.3
        Shortest rest kept, seconds (before trimming); the rests between
        the turns of the calibration device last 0.5-1 s.
    edge_s : float, default 0.05
        Trimmed off both ends of each rest, seconds: the slow tails of the
        turn before and after (rate below the band).
    valid : array_like of bool, shape (n,), optional
        False for excluded (saturated) samples; a rest never spans one.

    Returns
    -------
    list of (int, int)
        ``(start, stop)`` of each trimmed rest, stop exclusive, in time order.

    Notes
    -----
    A gyroscope at rest reads its bias whatever its orientation, so every
    rest shares one level and a band about it finds them all; the
    anchored scan of :func:`~gaitwatch_lib.calibration.quasi_static.detect_quasi_static`
    (made for an accelerometer's distinct positions) can split a short rest
    that starts on a turn's tail into pieces too short to keep.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.gyro import gyro_rests
    >>> x = np.r_[np.zeros(200), np.full(100, 500.0), np.zeros(100)] + 11600
    >>> print(gyro_rests(x, 200.0, level=11600, tolerance_counts=30))
    [(10, 190), (310, 390)]
    """
    u = np.asarray(raw, dtype=float).reshape(-1)
    ok = np.abs(u - level) <= tolerance_counts
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool).reshape(-1)
    edge = int(round(edge_s * fs_hz))
    shortest = max(int(np.ceil(min_rest_s * fs_hz)), 2 * edge + 2)
    starts, stops = _runs(ok)
    return [(int(a) + edge, int(b) - edge) for a, b in zip(starts, stops) if b - a >= shortest]


def find_turns(rate_counts, *, threshold_counts: float):
    """Turns of a bias-corrected gyroscope signal, in both senses.

    Parameters
    ----------
    rate_counts : array_like, shape (n,)
        ``raw - bias`` in counts.
    threshold_counts : float
        A turn is a run of one sign that reaches beyond this, counts.

    Returns
    -------
    positive, negative : list of (int, int)
        Sample ranges ``[s, e)`` of the turns, from the zero crossing before
        to the zero crossing after (the samples at or across zero included,
        so the trapezoid covers the whole turn).

    Notes
    -----
    A turn is a maximal run of samples of one sign that contains at least
    one sample beyond ``threshold_counts``. Integrating from zero crossing
    to zero crossing is unbiased for noise about a correct bias.
    """
    x = np.asarray(rate_counts, dtype=float)
    n = x.size
    out = []
    for sign in (1.0, -1.0):
        y = sign * x
        starts, stops = _runs(y > 0)
        turns = []
        for a, b in zip(starts, stops):
            if np.max(y[a:b]) > threshold_counts:
                turns.append((max(int(a) - 1, 0), min(int(b) + 1, n)))
        out.append(turns)
    return out[0], out[1]


def turn_integral_counts_s(rate_counts, turn, fs_hz: float) -> float:
    """Trapezoid integral of ``raw - bias`` over one turn, counts * s (eq. 3.18)."""
    a, b = turn
    seg = np.asarray(rate_counts, dtype=float)[a:b]
    return float(np.trapezoid(seg, dx=1.0 / fs_hz))


def calibrate_gyro(raw, fs_hz: float, *, sense: int | None = None, channel: int | None = None,
                   profile: DeviceProfile | None = None, check_kind: bool = True, check_signal: bool = True,
                   turn_angle_deg: float = 180.0, tolerance_counts="auto",
                   min_static_s: float = 1.0, threshold_counts: float | None = None,
                   static_range: tuple[int, int] | None = None,
                   turn_ranges: Sequence[tuple[int, int]] | None = None,
                   max_turn_deviation: float = 0.05, max_static_spread_counts: float | None = None,
                   range_dps: float | None = None, bias_method: str = "rests", turn_bias: str = "local",
                   min_rest_s: float = 0.3, rest_edge_s: float = 0.05) -> GyroCalibration:
    """Bias and signed scale factor of one gyroscope axis from a turn-table recording.

    Parameters
    ----------
    raw : array_like, shape (n,)
        Raw counts of the channel (the unit at rest, then at least 5
        180-degree turns on the calibration device, figure 3.8).
    fs_hz : float
        Sampling rate, Hz.
    sense : {+1, -1}, optional
        Sense compensation (table 2.2). Default: the profile's for
        ``channel``, else +1.
    channel : int, optional
        1-based channel number, to look the sense and the kind up in ``profile``.
    profile : DeviceProfile, optional
        Channel map and ranges (default: the manual's profile when
        ``channel`` is given).
    check_kind : bool, default True
        Refuse a channel the profile maps to another sensor.
    check_signal : bool, default True
        Refuse a signal whose static periods sit at different levels (an
        accelerometer on a turning device), see Raises.
    turn_angle_deg : float, default 180
        Angle of each turn of the calibration device, degrees.
    tolerance_counts : float or "auto", default "auto"
        Static detector tolerance, counts; ``"auto"``: ``max(30, 8 sigma)``
        from the channel's noise (:func:`~gaitwatch_lib.calibration.common.resolve_tolerance`).
    min_static_s : float, default 1.0
        Shortest static period, seconds.
    threshold_counts : float, optional
        Turn detection threshold on ``|raw - bias|``, counts. Default
        ``max(10 * noise, 0.2 * P99.9(|raw - bias|))``.
    static_range : (int, int), optional
        Manual override: sample range (stop exclusive) of the static period.
    turn_ranges : sequence of (int, int), optional
        Manual override: sample ranges of the positive turns.
    max_turn_deviation : float, default 0.05
        Turns whose ``k`` differs from the median by more than this fraction
        are rejected (an incomplete turn); listed in the result.
    max_static_spread_counts : float, optional
        Largest spread of the static periods' modes accepted as one bias,
        counts. Default ``5 * tolerance``.
    range_dps : float, optional
        Measurement range, deg/s: samples beyond 99 % of it (with the
        profile's ``k``) count as saturated. Default: the profile's range.
    bias_method : {"rests", "mode"}, default "rests"
        ``"rests"``: :func:`~gaitwatch_lib.calibration.common.clipped_mean` of the samples of every rest
        (:func:`gyro_rests`: the static period and the rests between the
        turns). ``"mode"``: the lab's statistic, the mode of the static
        periods of at least ``min_static_s`` (whole counts; the short rests
        between turns are not used). See Notes.
    turn_bias : {"local", "global"}, default "local"
        Bias subtracted in each turn's integral: ``"local"`` interpolates
        linearly in time between the levels of the rests just before and
        just after the turn (the nearest one when only one side has a
        rest); ``"global"`` subtracts ``bias`` (the lab's way).
    min_rest_s : float, default 0.3
        Shortest rest used, seconds (before trimming).
    rest_edge_s : float, default 0.05
        Trimmed off both ends of each rest, seconds (the turns' tails).

    Returns
    -------
    GyroCalibration

    Raises
    ------
    CalibrationError
        No static period; no positive turn; the channel is not a gyroscope
        (profile map, or static levels spread over more than
        ``max_static_spread_counts``, as an accelerometer's would).

    Notes
    -----
    With ``u`` the raw counts and ``b`` the bias (eq. 3.13-3.20)

    .. math:: k_i = \\frac{\\int_{turn\\,i} (u - b)\\,dt}{s \\cdot 180^\\circ},
              \\qquad k = \\frac{1}{N}\\sum_i k_i

    where ``s`` is the sense compensation, so ``k`` carries the sign of
    table 3.2 and ``w = (u - b) / k`` is the rate in the body frame of
    :mod:`gaitwatch_lib.conventions`. A positive turn is one where the raw
    signal first increases and then decreases (the manual's figure 3.10).

    Why every rest, and a local bias per turn. A gyroscope's output at rest
    is its bias plus noise whose low-frequency (flicker, 1/f-like) part
    does not average out within one short static period: the mean of that
    noise over a 4-s period *is* the error of the bias, and at twice the
    simulated noise it reached 3 counts with the lab's mode of the static
    period alone. The rests between the turns (0.6-1 s each, ten of them
    on the calibration device) double the samples and spread them over the
    whole recording, which averages the faster flicker components; the
    clipped mean (not the mode) is not limited to whole counts and drops
    the turns' tails at a rest's edges. What remains is the mean of the
    slowest noise over the recording (about 0.9 counts RMS at twice the
    simulated noise on a leg unit): no statistic of one recording can
    separate it from the bias. The bias drifts (random walk, flicker)
    during the recording, so the integral of turn ``i`` subtracts
    ``b_i``, the bias interpolated between the rests around that turn,
    rather than one recording-wide value: a drift of 0.5 counts/s moves a
    global-bias ``k`` by 0.6 % and a local-bias ``k`` by 0.07 %.
    ``bias_method="mode", turn_bias="global"`` is the lab's procedure.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.gyro import calibrate_gyro
    >>> fs = 200.0
    >>> t = np.arange(int(1.5 * fs)) / fs
    >>> turn = 90.0 * (1 - np.cos(2 * np.pi * t / 1.5)) * 2 / 1.5  # 180 deg in 1.5 s, deg/s
    >>> rest = np.zeros(int(2 * fs))
    >>> w = np.concatenate([rest] + [np.r_[turn, rest, -turn, rest]] * 5)
    >>> raw = np.round(-6.0 * w + 11600 + np.random.default_rng(0).normal(0, 2, w.size))
    >>> cal = calibrate_gyro(raw, fs, sense=-1)
    >>> print(round(cal.scale, 2), round(cal.bias), cal.n_turns)
    -6.0 11600 5
    """
    u = np.asarray(raw, dtype=float).reshape(-1)
    n = u.size
    if n < 3:
        raise CalibrationError(f"raw: {n} samples; a gyroscope calibration needs a static period and turns")
    _checks.sampling_rate("fs_hz", fs_hz)
    if profile is None and channel is not None:
        profile = default_profile()
    spec = check_channel_kind(profile, channel, "gyro", "calibrate_gyro") if check_kind else None
    if sense is None:
        sense = spec.sense if spec is not None else (
            profile.spec(channel).sense if profile is not None and channel is not None else 1)
    if sense not in (1, -1):
        raise ValueError(f"sense={sense!r}: must be +1 or -1")
    where = f"channel {channel}" if channel is not None else "raw"
    flags = []

    sat = saturated_counts(u)
    base_cal = None
    if spec is not None and profile is not None:
        base_cal = profile.gyro.get(spec.unit, {}).get(spec.axis)
        if range_dps is None:
            range_dps = profile.range_of(spec.unit, "gyro")
    if range_dps is not None and math.isfinite(range_dps) and base_cal is not None:
        sat |= np.abs((u - base_cal.b) / base_cal.k) >= 0.99 * range_dps
    n_sat = int(sat.sum())
    if n_sat:
        flags.append(f"{n_sat} saturated samples excluded")
    valid = ~sat

    # -- static periods: the long one(s) before the turns (needed), and every rest between turns
    rests: list[tuple[int, int]] = []
    if static_range is not None:
        st = positions_from_ranges(u, [static_range], valid=valid, name="static_range (--static)")
        static_iv = st.intervals
    else:
        cap = AUTO_CAP_DPS * abs(base_cal.k) if base_cal is not None else None
        tol = float(resolve_tolerance(tolerance_counts, u[valid], fs_hz, cap=cap)[0])
        st = find_static_samples(u, fs_hz, tolerance_counts=tol, min_duration_s=min_static_s,
                                 valid=valid)
        if st.n_positions == 0:
            raise CalibrationError(
                f"{where}: no static period found: no stretch of {min_static_s:g} s "
                f"({int(np.ceil(min_static_s * fs_hz))} samples) stays within {tol:.0f} counts; "
                "record the unit at rest before turning it, or pass static_range=(start, stop) "
                "(--static START:STOP)")
        # the static periods must share one level; an accelerometer rests at several
        longest = int(np.argmax(st.lengths))
        level = st.modes[longest, 0]
        spread_lim = 5 * tol if max_static_spread_counts is None else max_static_spread_counts
        far = np.abs(st.modes[:, 0] - level) > spread_lim
        if np.any(far):
            if check_signal:
                levels = ", ".join(f"{v:.0f}" for v in st.modes[:, 0])
                raise CalibrationError(
                    f"{where}: does not look like a gyroscope: its {st.n_positions} static periods rest at "
                    f"levels {levels} counts, spread over {np.ptp(st.modes[:, 0]):.0f} counts (> "
                    f"{spread_lim:.0f}); a gyroscope returns to its bias after every turn, an accelerometer "
                    "does not (pass check_signal=False, or --no-check-signal, to calibrate anyway)")
            flags.append(f"{int(far.sum())} static periods far from the longest one's level left out")
        static_iv = tuple(iv for iv, f in zip(st.intervals, far) if not f)
        # every rest (shorter ones too): runs within the tolerance of the static level, edges trimmed off
        at_level = positions_from_ranges(u, static_iv).mask(n) & valid
        rests = gyro_rests(u, fs_hz, level=clipped_mean(u[at_level]), tolerance_counts=tol,
                           min_rest_s=min_rest_s, edge_s=rest_edge_s, valid=valid)
    if bias_method == "rests":
        if rests:
            static_iv = tuple(rests)
    elif bias_method != "mode":
        raise ValueError(f"bias_method={bias_method!r}: must be 'rests' or 'mode'")
    if turn_bias not in ("local", "global"):
        raise ValueError(f"turn_bias={turn_bias!r}: must be 'local' or 'global'")
    smask = np.zeros(n, dtype=bool)
    for a, b in static_iv:
        smask[a:b] = True
    smask &= valid
    bias = mode_1d(u[smask]) if bias_method == "mode" else clipped_mean(u[smask])
    noise = float(max(np.std(u[smask]), 0.3))
    x = u - bias
    # each rest's own level, for the bias local to a turn
    rest_t = np.array([0.5 * (a + b - 1) for a, b in rests])
    rest_b = np.array([clipped_mean(u[a:b][valid[a:b]]) for a, b in rests])

    def local_bias(turn):
        """Bias during ``turn``: interpolated between the rests just before and after it (counts)."""
        if turn_bias == "global" or rest_t.size == 0:
            return bias
        c = 0.5 * (turn[0] + turn[1] - 1)
        before = np.flatnonzero(rest_t < turn[0])
        after = np.flatnonzero(rest_t > turn[1] - 1)
        if before.size and after.size:
            i, j = before[-1], after[0]
            w = (c - rest_t[i]) / (rest_t[j] - rest_t[i])
            return float((1 - w) * rest_b[i] + w * rest_b[j])
        if before.size:
            return float(rest_b[before[-1]])
        if after.size:
            return float(rest_b[after[0]])
        return bias

    # -- turns
    if turn_ranges is not None:
        pos = []
        for r in turn_ranges:
            a, b = (int(v) for v in r)
            if not 0 <= a < b <= n:
                raise ValueError(f"turn_ranges (--turns): ({a}, {b}) is not within 0 <= start < stop <= {n}")
            pos.append((a, b))
        neg = []
    else:
        if threshold_counts is None:
            xv = np.abs(x[valid])
            threshold_counts = max(10.0 * noise, 0.2 * float(np.percentile(xv, 99.9)) if xv.size else 0.0)
        pos, neg = find_turns(x, threshold_counts=threshold_counts)
    if not pos:
        hint = f" (found {len(neg)} turns of the other sense)" if neg else ""
        raise CalibrationError(
            f"{where}: no positive turn found{hint}: no run of raw - bias > 0 reaching "
            f"{threshold_counts if threshold_counts is not None else 0:.0f} counts; the scale needs "
            f"{MIN_RECOMMENDED_TURNS} or more {turn_angle_deg:g}-degree turns in which the signal first "
            "increases, or pass turn_ranges (--turns A:B,...)")
    rejected = []
    kept, scales = [], []
    for t in pos:
        if np.any(sat[t[0]:t[1]]):
            rejected.append(t)
            continue
        kept.append(t)
        scales.append(turn_integral_counts_s(u - local_bias(t), t, fs_hz) / (sense * turn_angle_deg))
    if not kept:
        raise CalibrationError(f"{where}: all {len(pos)} positive turns hold saturated samples; "
                               "turn more slowly or use a gyroscope with a larger range")
    scales = np.array(scales)
    if len(rejected):
        flags.append(f"{len(rejected)} turns with saturated samples rejected")
    med = np.median(scales)
    off = np.abs(scales / med - 1.0) > max_turn_deviation
    if np.any(off) and np.sum(~off) >= 1:
        flags.append(f"{int(off.sum())} turns off the median scale by more than "
                     f"{100 * max_turn_deviation:g} % rejected (incomplete turns?)")
        rejected += [t for t, o in zip(kept, off) if o]
        kept = [t for t, o in zip(kept, off) if not o]
        scales = scales[~off]
    k = float(np.mean(scales))
    spread = float(100 * np.std(scales) / abs(k)) if scales.size > 1 else float("nan")
    if len(kept) < MIN_RECOMMENDED_TURNS:
        flags.append(f"only {len(kept)} positive turns used; the manual asks for at least {MIN_RECOMMENDED_TURNS}")
    if base_cal is not None and abs(k / base_cal.k - 1.0) > MAX_SCALE_CHANGE:
        flags.append(f"scale {k:.3f} counts per deg/s is {100 * (k / base_cal.k - 1):+.0f} % from the base "
                     f"profile's {base_cal.k:.3f}: is this the calibration-device recording of this axis, "
                     f"with {turn_angle_deg:g}-degree turns?")
    return GyroCalibration(bias=float(bias), scale=k, sense=int(sense), static_intervals=tuple(static_iv),
                           turns=tuple(kept), turn_scales=scales, rejected_turns=tuple(sorted(rejected)),
                           n_negative_turns=len(neg), noise_counts=noise, n_saturated=n_sat,
                           scale_spread_pct=spread, turn_angle_deg=float(turn_angle_deg), fs_hz=float(fs_hz),
                           channel=channel, flags=tuple(flags))


def calibrate_gyro_recording(rec: GaitWatchRecording, unit: str, axis: str,
                             profile: DeviceProfile | None = None, **kwargs) -> GyroCalibration:
    """:func:`calibrate_gyro` on the channel the profile maps to ``unit``'s gyro ``axis``."""
    p = profile or default_profile()
    ch = p.channel_of(unit, "gyro", axis)
    return calibrate_gyro(rec.channel(ch), rec.fs_hz, channel=ch, profile=p, **kwargs)
