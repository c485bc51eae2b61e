"""Sensor calibration (manual chapter 3), automatic, with diagnostics.

Four calibrations, each a plain function returning a frozen result with the
parameters **and** what was found on the way (positions, turns, residuals,
saturated samples, flags):

- :func:`calibrate_gyro`: bias = clipped mean of every detected rest (the
  static period before the turns and the rests between them; the lab's
  mode of the static period is an option); scale ``k`` (counts per deg/s,
  signed as the manual's table 3.2) = mean over the detected positive
  180-degree turns of ``trapz(raw - b_turn) / (sense * 180 deg)`` with
  ``b_turn`` the bias local to the turn, interpolated between the rests
  before and after it (eq. 3.13-3.20).
- :func:`calibrate_two_position`: biaxial leg accelerometer axis from its
  +1 g and -1 g static modes, ``k = 2 / (p - a)``, ``b = -(p + a) / (p - a)``
  (eq. 3.9-3.10), so that ``a[g] = k raw + b``.
- :func:`fit_ellipsoid`: the 9-parameter ellipsoid fit after Camps et al.
  (2009), eq. 3.2-3.6: ``v = S m + b`` with ``S`` symmetric, solved by
  Levenberg-Marquardt from an algebraic initial guess.
- :func:`calibrate_trunk_accelerometer` (ellipsoid on the detected
  quasi-static positions, each trimmed to its still core: the lab fed the
  whole raw signal to its fit, a defect not copied here; for a unit turned
  by hand the gyroscope lets the fit model the rigid-body acceleration,
  :func:`rigid_body_matrices`) and :func:`calibrate_magnetometer`
  (ellipsoid on every valid de-multiplexed sample of the random-motion
  recording). Every ellipsoid fit reports the standard errors of its
  offsets.

Every automatic step can be overridden by sample ranges (``static_range``,
``turn_ranges``, ``position_ranges``) for odd recordings. Results go into a
dated device profile with :func:`profile_with_calibrations` and
:func:`write_dated_profile`.

Units: raw ADC counts in, g / deg/s / Gauss out; body axes and signs as in
:mod:`gaitwatch_lib.conventions` (the channel map of the device profile
assigns the axes; the gyroscope's sense compensation is the sign of ``k``).

Run ``python -m gaitwatch_lib.calibration.sensors --study data/default_study/study.toml``
for recovered-vs-true constants on the simulated study (see
:func:`main`).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.optimize

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.device.profile import (DeviceProfile, EllipsoidCal, LinearCal, apply_ellipsoid,
    default_profile, write_profile)
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.calibration.quasi_static import (LAB_MIN_SEPARATION_COUNTS, LAB_TOLERANCE_COUNTS,
    QuasiStaticPositions, auto_tolerance, detect_quasi_static, mode_1d, noise_sigma, positions_from_ranges)
from gaitwatch_lib.io.recording import GaitWatchRecording, MAG_CHANNEL, demultiplex_magnetometer

INT16_MIN = -32768
INT16_MAX = 32767
#: Bounds of each de-offset magnetometer axis that channel 23 can carry
#: (table 2.3 ranges; a value at a bound is clipped: saturated).
MAG_AXIS_BOUNDS_COUNTS = ((-12768.0, 9999.0), (-10000.0, 9999.0), (-10000.0, 12763.0))
#: The manual asks for at least 5 turns per gyroscope axis.
MIN_RECOMMENDED_TURNS = 5
#: Parameters of the ellipsoid model: 3 scales, 3 non-orthogonality terms, 3 offsets.
ELLIPSOID_N_PARAMS = 9
#: Largest automatic detector tolerance of an accelerometer, g (tremor of a hand-held unit is ~0.03 g).
AUTO_CAP_G = 0.25
#: Still-core trimming of the accelerometer's positions, noise sigma (see
#: :func:`calibrate_trunk_accelerometer`).
CORE_N_SIGMA = 3.0
#: Moving average of the still-core trimming, seconds.
CORE_SMOOTH_S = 0.05
#: A recovered scale further than this from the base profile's is flagged (the wrong recording or
#: axis gives a plausible-looking wrong answer; real units differ from the manual's by a few percent).
MAX_SCALE_CHANGE = 0.15
#: Correlation length of the magnetometer's residuals for its standard errors, samples (2 s at 200 Hz).
MAG_SE_LAG_SAMPLES = 400
#: Largest automatic detector tolerance of a gyroscope, deg/s.
AUTO_CAP_DPS = 10.0
SENSOR_NAMES = {"acc": "accelerometer", "gyro": "gyroscope", "mag": "magnetometer"}
_A_SENSOR = {"acc": "an accelerometer", "gyro": "a gyroscope", "mag": "a magnetometer"}


# --------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------

def _runs(mask) -> tuple[np.ndarray, np.ndarray]:
    """Starts and (exclusive) stops of the True runs of a 1-D boolean mask."""
    m = np.asarray(mask, dtype=np.int8)
    d = np.diff(np.r_[0, m, 0])
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def clipped_mean(values, n_sigma: float = 3.5, n_iter: int = 3) -> float:
    """Mean of the samples within ``n_sigma`` robust standard deviations of the median.

    Parameters
    ----------
    values : array_like, shape (n,)
        Samples (e.g. raw counts of a rest); NaN are ignored.
    n_sigma : float, default 3.5
        Half-width of the kept band in robust standard deviations
        (``1.4826 * MAD``, floored at 0.5 to stay meaningful for integer
        counts with little noise).
    n_iter : int, default 3
        Passes: each recentres the band on the mean of the kept samples.

    Returns
    -------
    float
        NaN when no sample is finite.

    Notes
    -----
    A rest of a gyroscope is ``bias + noise``; a few samples at its edges
    may belong to the tail of the turn before or after it. The mean of the
    samples inside ``|u - c| <= n_sigma * sigma`` keeps the mean's
    precision (not limited to whole counts like the mode of quantised data,
    and using every sample rather than the fullest bin) and drops the
    tails; for Gaussian noise 3.5 sigma keeps 99.95 % of the rest.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.sensors import clipped_mean
    >>> x = np.r_[np.random.default_rng(0).normal(100.3, 2.0, 1000), np.full(20, 160.0)]
    >>> print(round(clipped_mean(x), 1), round(float(np.mean(x)), 1))
    100.2 101.4
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    c = float(np.median(v))
    sd = max(1.4826 * float(np.median(np.abs(v - c))), 0.5)
    for _ in range(int(n_iter)):
        kept = v[np.abs(v - c) <= n_sigma * sd]
        if kept.size == 0:
            break
        c = float(np.mean(kept))
    return c


def saturated_counts(raw, low: float = INT16_MIN, high: float = INT16_MAX) -> np.ndarray:
    """Samples at or beyond the ADC's rails.

    Parameters
    ----------
    raw : array_like, shape (n,) or (n, m)
        Raw counts.
    low, high : float, default -32768, 32767
        Rails in counts (int16 by default).

    Returns
    -------
    ndarray of bool, shape (n,)
        True where any axis is at a rail.
    """
    r = np.asarray(raw, dtype=float)
    s = (r <= low) | (r >= high)
    return s if s.ndim == 1 else np.any(s, axis=1)


def check_channel_kind(profile: DeviceProfile | None, channel: int | None, want: str, what: str):
    """Raise CalibrationError when the profile maps ``channel`` to another kind of sensor.

    Parameters
    ----------
    profile : DeviceProfile or None
        Channel map; None skips the check.
    channel : int or None
        1-based channel; None skips the check.
    want : {"acc", "gyro", "mag"}
    what : str
        The calling calibration, for the message.

    Returns
    -------
    ChannelSpec or None
        The profile's row for ``channel``.
    """
    if profile is None or channel is None:
        return None
    try:
        spec = profile.spec(int(channel))
    except KeyError:
        raise CalibrationError(f"channel {channel}: not in the channel map of profile {profile.name!r}; "
                               f"cannot check that it is a {want} (pass check_kind=False to skip)") from None
    if spec.sensor != want:
        raise CalibrationError(
            f"channel {channel}: profile {profile.name!r} maps it to the {spec.unit} {SENSOR_NAMES[spec.sensor]} "
            f"{spec.axis} axis, not {_A_SENSOR[want]}; {what} needs {_A_SENSOR[want]} channel "
            f"(pass check_kind=False, or --no-check-kind, if the channel map is wrong)")
    return spec


def resolve_tolerance(tolerance, signal, fs_hz: float, *, floor: float = LAB_TOLERANCE_COUNTS,
                      n_sigma: float = 8.0, cap=None) -> np.ndarray:
    """The detector tolerance per axis: as given, or ``"auto"`` from the signal's noise.

    Parameters
    ----------
    tolerance : float, array_like (m,) or "auto"
        Counts (or the signal's units). ``"auto"``: ``max(floor, n_sigma *
        sigma)`` per axis with ``sigma`` the noise of the quiet parts
        (:func:`~gaitwatch_lib.calibration.quasi_static.auto_tolerance`), so a hand-held
        unit's tremor does not break its static positions.
    signal : array_like, shape (n,) or (n, m)
    fs_hz : float
    floor : float, default 30
        The lab's ``dmax`` in counts: the smallest automatic tolerance.
    n_sigma : float, default 8
    cap : float or array_like (m,), optional
        The largest automatic tolerance, counts (default ``20 * floor``): a
        signal with no quiet part (always moving) must not get a tolerance
        so wide that motion counts as rest. The calibrations set it from
        the profile's scale (:data:`AUTO_CAP_G`, :data:`AUTO_CAP_DPS`).

    Returns
    -------
    ndarray, shape (m,)
    """
    x = np.asarray(signal, dtype=float)
    m = 1 if x.ndim == 1 else x.shape[1]
    if isinstance(tolerance, str):
        if tolerance != "auto":
            raise ValueError(f"tolerance={tolerance!r}: a number (counts) or 'auto'")
        hi = 20.0 * floor if cap is None else cap
        return np.minimum(auto_tolerance(x, fs_hz, n_sigma=n_sigma, floor=floor), np.maximum(hi, floor))
    return np.broadcast_to(np.asarray(tolerance, dtype=float), (m,)).copy()


def _recording_date(rec: GaitWatchRecording | None) -> str | None:
    if rec is None:
        return None
    start = rec.header.start
    return start.date().isoformat() if start is not None else None


# --------------------------------------------------------------------------
# Gyroscope (manual 3.0.6)
# --------------------------------------------------------------------------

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
        Detector tolerance ``dmax``, counts (see :func:`resolve_tolerance`).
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
    >>> from gaitwatch_lib.calibration.sensors import gyro_rests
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
        from the channel's noise (:func:`resolve_tolerance`).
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
        ``"rests"``: :func:`clipped_mean` of the samples of every rest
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
    >>> from gaitwatch_lib.calibration.sensors import calibrate_gyro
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
    if not fs_hz > 0:
        raise ValueError(f"fs_hz={fs_hz!r}: must be > 0")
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


# --------------------------------------------------------------------------
# Two-position calibration of a biaxial accelerometer axis (manual 3.0.4)
# --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class TwoPositionCalibration:
    """``a[g] = k raw + b`` for one axis, from its +1 g and -1 g positions.

    Attributes
    ----------
    k : float
        Scale, g per count.
    b : float
        Offset, g.
    plus_counts, minus_counts : float
        Values (mean, or the lab's mode) of the +1 g (largest) and -1 g
        (smallest) positions, counts.
    positions : QuasiStaticPositions
        Every distinct position found on the channel.
    plus_index, minus_index : int
        Which of ``positions`` gave ``plus_counts`` and ``minus_counts``.
    residual_before_g, residual_after_g : float
        RMS of ``|a(p)| - 1`` and ``|a(a)| - 1`` over the two positions with
        the base profile's constants and with the new ones (0 by construction
        after; see :func:`calibrate_biaxial_unit` for a check on both axes).
    n_saturated : int
    channel : int or None
    flags : tuple of str
    """

    k: float
    b: float
    plus_counts: float
    minus_counts: float
    positions: QuasiStaticPositions
    plus_index: int
    minus_index: int
    residual_before_g: float
    residual_after_g: float
    n_saturated: int
    channel: int | None = None
    flags: tuple[str, ...] = ()

    def as_linear(self) -> LinearCal:
        return LinearCal(k=float(self.k), b=float(self.b))

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``gaitwatch calibrate acc2 --json`` prints)."""
        return {"kind": "acc2", "channel": self.channel, "k": self.k, "b": self.b,
                "plus_counts": self.plus_counts, "minus_counts": self.minus_counts,
                "positions": [{"start": a, "stop": b, "mode": float(m), "mean": float(mu)}
                              for (a, b), m, mu in zip(self.positions.intervals, self.positions.modes[:, 0],
                                                       self.positions.means[:, 0])],
                "plus_index": self.plus_index, "minus_index": self.minus_index,
                "residual_before_g": self.residual_before_g, "residual_after_g": self.residual_after_g,
                "n_saturated": self.n_saturated, "flags": list(self.flags)}


def two_position_constants(plus_counts: float, minus_counts: float) -> tuple[float, float]:
    """``k, b`` from the raw +1 g and -1 g values (eq. 3.10).

    Parameters
    ----------
    plus_counts, minus_counts : float
        Raw values with the axis parallel (+1 g) and anti-parallel (-1 g) to
        gravity, counts.

    Returns
    -------
    k : float
        g per count, ``2 / (p - a)``.
    b : float
        g, ``-(p + a) / (p - a)``.

    Examples
    --------
    >>> from gaitwatch_lib.calibration.sensors import two_position_constants
    >>> k, b = two_position_constants(14809.0, 10315.0)
    >>> print(f"{k:.3e} {b:.2f}")
    4.450e-04 -5.59
    """
    p, a = float(plus_counts), float(minus_counts)
    if not p > a:
        raise CalibrationError(f"plus_counts={p} must exceed minus_counts={a}")
    return 2.0 / (p - a), -(p + a) / (p - a)


def calibrate_two_position(raw, fs_hz: float, *, channel: int | None = None,
                           profile: DeviceProfile | None = None, check_kind: bool = True,
                           tolerance_counts="auto", min_duration_s: float = 1.0,
                           min_separation_counts: float | None = None, statistic: str = "mean",
                           position_ranges: Sequence[tuple[int, int]] | None = None,
                           min_span_fraction: float = 0.75,
                           max_level_error_g: float = 0.3) -> TwoPositionCalibration:
    """Two-position calibration of one biaxial accelerometer axis.

    Parameters
    ----------
    raw : array_like, shape (n,)
        Raw counts of the axis while the unit is put with it parallel and
        anti-parallel to gravity (and the other axis, figure 3.4).
    fs_hz : float
        Sampling rate, Hz.
    channel : int, optional
        1-based channel, to check its kind and compare with the profile.
    profile : DeviceProfile, optional
        Base profile (default: the manual's when ``channel`` is given).
    check_kind : bool, default True
        Refuse a channel the profile maps to another sensor, positions that
        span less than ``min_span_fraction`` of the base profile's 2 g (as a
        gyroscope's rests would), and positions that the base profile does
        not read as +1 g and -1 g within ``max_level_error_g`` (an axis
        that was never turned over, e.g. 0 g and +1 g, would give twice the
        true ``k``).
    tolerance_counts : float or "auto", default "auto"
        Detector tolerance, counts; ``"auto"``: ``max(30, 8 sigma)`` from the
        channel's noise (:func:`resolve_tolerance`; a hand-held unit's tremor
        is far beyond the lab's 30 counts).
    min_duration_s : float, default 1.0
        Shortest position, seconds.
    min_separation_counts : float, optional
        Distinct positions differ by more than this, counts; default the
        tolerance.
    statistic : {"mean", "mode"}, default "mean"
        Value of a position: its mean, or the lab's mode (which, under
        tremor of tens of counts, is off by several counts and moves ``k``
        by tenths of a percent).
    position_ranges : sequence of (int, int), optional
        Manual override: sample ranges of the static positions.
    min_span_fraction : float, default 0.75
        See ``check_kind``.
    max_level_error_g : float, default 0.3
        See ``check_kind``, g.

    Returns
    -------
    TwoPositionCalibration

    Raises
    ------
    CalibrationError
        Fewer than 2 distinct positions (says how many were found), the
        channel is not an accelerometer, or (``check_kind``) its positions
        are not +1 g and -1 g by the base profile.

    Notes
    -----
    With ``p`` the largest and ``a`` the smallest position value
    (eq. 3.9-3.10): ``k = 2 / (p - a)``, ``b = -(p + a) / (p - a)``.
    The gravity-positive convention of :mod:`gaitwatch_lib.conventions`
    makes the larger reading the axis pointing down (+1 g).
    """
    u = np.asarray(raw, dtype=float).reshape(-1)
    if profile is None and channel is not None:
        profile = default_profile()
    spec = check_channel_kind(profile, channel, "acc", "calibrate_two_position") if check_kind else None
    where = f"channel {channel}" if channel is not None else "raw"
    flags = []
    sat = saturated_counts(u)
    base = profile.acc.get(spec.unit, {}).get(spec.axis) if spec is not None else None
    if base is not None and spec is not None:
        rng = profile.range_of(spec.unit, "acc")
        if math.isfinite(rng):
            sat |= np.abs(base.k * u + base.b) >= 0.99 * rng
    n_sat = int(sat.sum())
    if n_sat:
        flags.append(f"{n_sat} saturated samples excluded")
    cap = AUTO_CAP_G / abs(base.k) if base is not None else None
    tol = float(resolve_tolerance(tolerance_counts, u[~sat], fs_hz, cap=cap)[0])
    if position_ranges is not None:
        pos = positions_from_ranges(u, position_ranges, valid=~sat, name="position_ranges (--positions)")
    else:
        pos = detect_quasi_static(u, fs_hz, tolerance=tol, min_duration_s=min_duration_s,
                                  min_separation=min_separation_counts, valid=~sat)
    vals = pos.values(statistic)[:, 0] if pos.n_positions else np.zeros(0)
    if pos.n_positions < 2:
        raise CalibrationError(
            f"{where}: found {pos.n_positions} distinct static position(s); the two-position calibration "
            f"needs 2 (axis parallel and anti-parallel to gravity, each held {min_duration_s:g} s within "
            f"{tol:.0f} counts), or pass position_ranges (--positions A:B,...)")
    ip, ia = int(np.argmax(vals)), int(np.argmin(vals))
    p, a = vals[ip], vals[ia]
    if check_kind and base is not None:
        expect = 2.0 / abs(base.k)
        if (p - a) < min_span_fraction * expect:
            raise CalibrationError(
                f"{where}: its static positions span only {p - a:.0f} counts; a flip from +1 g to -1 g on "
                f"this {spec.unit} accelerometer {spec.axis} axis should span about {expect:.0f} counts "
                f"(base profile); is it a gyroscope, or were both positions recorded? "
                "(pass check_kind=False, or --no-check-kind, to calibrate anyway)")
        lv_p, lv_a = base.k * p + base.b, base.k * a + base.b
        if abs(lv_p - 1.0) > max_level_error_g or abs(lv_a + 1.0) > max_level_error_g:
            raise CalibrationError(
                f"{where}: the base profile reads its two static positions as {lv_p:+.2f} g and {lv_a:+.2f} g; "
                f"a two-position calibration needs the axis parallel (+1 g) and anti-parallel (-1 g) to "
                f"gravity (within {max_level_error_g:g} g): was the axis turned over? "
                "(pass check_kind=False, or --no-check-kind, to calibrate anyway)")
    k, b = two_position_constants(p, a)
    after = float(np.sqrt(np.mean([(k * p + b - 1.0) ** 2, (k * a + b + 1.0) ** 2])))
    before = float("nan")
    if base is not None:
        before = float(np.sqrt(np.mean([(base.k * p + base.b - 1.0) ** 2, (base.k * a + base.b + 1.0) ** 2])))
        if abs(k / base.k - 1.0) > MAX_SCALE_CHANGE:
            flags.append(f"k = {k:.4g} g per count is {100 * (k / base.k - 1):+.0f} % from the base profile's "
                         f"{base.k:.4g}")
    return TwoPositionCalibration(k=k, b=b, plus_counts=float(p), minus_counts=float(a), positions=pos,
                                  plus_index=ip, minus_index=ia, residual_before_g=before,
                                  residual_after_g=after, n_saturated=n_sat, channel=channel,
                                  flags=tuple(flags))


@dataclass(frozen=True, eq=False)
class BiaxialCalibration:
    """Both axes of a leg unit's biaxial accelerometer, with a joint check.

    Attributes
    ----------
    unit : str
    x, z : TwoPositionCalibration
    positions : QuasiStaticPositions
        Positions detected on both channels together (columns x, z).
    norm_residual_before_g, norm_residual_after_g : float
        RMS over those positions of ``hypot(a_x, a_z) - 1`` g with the base
        profile's constants and with the new ones: a check that is not zero
        by construction (in the positions where one axis is at +-1 g the
        other must read 0 g).
    """

    unit: str
    x: TwoPositionCalibration
    z: TwoPositionCalibration
    positions: QuasiStaticPositions
    norm_residual_before_g: float
    norm_residual_after_g: float


def calibrate_biaxial_unit(rec: GaitWatchRecording, unit: str, profile: DeviceProfile | None = None,
                           **kwargs) -> BiaxialCalibration:
    """Two-position calibration of a leg unit's X and Z accelerometer axes.

    Parameters
    ----------
    rec : GaitWatchRecording
        The four-position recording of the unit (figure 3.4).
    unit : str
        ``"left_shank"``, ``"left_thigh"``, ``"right_shank"`` or ``"right_thigh"``.
    profile : DeviceProfile, optional
        Channel map and base constants (default: the manual's).
    **kwargs
        Passed to :func:`calibrate_two_position`.

    Returns
    -------
    BiaxialCalibration
    """
    p = profile or default_profile()
    chx, chz = p.channel_of(unit, "acc", "x"), p.channel_of(unit, "acc", "z")
    cx = calibrate_two_position(rec.channel(chx), rec.fs_hz, channel=chx, profile=p, **kwargs)
    cz = calibrate_two_position(rec.channel(chz), rec.fs_hz, channel=chz, profile=p, **kwargs)
    both = np.stack([rec.channel(chx), rec.channel(chz)], axis=1).astype(float)
    valid = ~saturated_counts(both)
    tol = resolve_tolerance(kwargs.get("tolerance_counts", "auto"), both[valid], rec.fs_hz,
                            cap=[AUTO_CAP_G / abs(cx.k), AUTO_CAP_G / abs(cz.k)])
    pos = detect_quasi_static(both, rec.fs_hz, tolerance=tol, min_duration_s=kwargs.get("min_duration_s", 1.0),
                              min_separation=kwargs.get("min_separation_counts"), valid=valid)
    m = pos.values(kwargs.get("statistic", "mean"))

    def rms_norm(calx, calz):
        if m.shape[0] == 0:
            return float("nan")
        return float(np.sqrt(np.mean((np.hypot(calx.k * m[:, 0] + calx.b, calz.k * m[:, 1] + calz.b) - 1) ** 2)))

    bx, bz = p.acc.get(unit, {}).get("x"), p.acc.get(unit, {}).get("z")
    before = rms_norm(bx, bz) if bx is not None and bz is not None else float("nan")
    return BiaxialCalibration(unit=unit, x=cx, z=cz, positions=pos, norm_residual_before_g=before,
                              norm_residual_after_g=rms_norm(cx, cz))


# --------------------------------------------------------------------------
# Ellipsoid fit (Camps et al. 2009; manual eq. 3.2-3.6)
# --------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class EllipsoidFit:
    """Result of :func:`fit_ellipsoid`.

    Attributes
    ----------
    S : ndarray, shape (3, 3)
        Symmetric scale / non-orthogonality matrix, counts per reference
        unit (eq. 3.2).
    b : ndarray, shape (3,)
        Offset (centre of the ellipsoid), counts.
    radius : float
        Reference magnitude ``|m|`` (1 g, or the local field in Gauss).
    S0, b0 : ndarray
        The algebraic initial guess.
    residual_rms : float
        RMS of ``|S^-1 (v - b)| - radius`` over the points, reference units.
    residual_max : float
        Largest absolute value of the same.
    n_points : int
    nfev : int
    success : bool
    message : str
    b_se : ndarray, shape (3,)
        Standard error of ``b`` (counts) from the Jacobian at the solution
        (see :func:`fit_ellipsoid`, ``se_lags``): how well the points
        determine the centre (large when the orientations leave out a
        hemisphere, or when the noise is slow).
    lever_arm_m : ndarray, shape (3,), or None
        Fitted position of the sensor relative to the centre of rotation
        (metres, in the axes of ``S^-1 (v - b)``) when the fit modelled the
        rigid-body acceleration (``rigid_body``); None otherwise.
    lever_arm_se_m : ndarray, shape (3,), or None
        Its standard error, metres.
    """

    S: np.ndarray
    b: np.ndarray
    radius: float
    S0: np.ndarray
    b0: np.ndarray
    residual_rms: float
    residual_max: float
    n_points: int
    nfev: int
    success: bool
    message: str
    b_se: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    lever_arm_m: np.ndarray | None = None
    lever_arm_se_m: np.ndarray | None = None

    def as_cal(self) -> EllipsoidCal:
        """The profile's :class:`~gaitwatch_lib.device.profile.EllipsoidCal`."""
        return EllipsoidCal(tuple(tuple(float(v) for v in row) for row in self.S), tuple(float(v) for v in self.b))


def _sym(p6) -> np.ndarray:
    sxx, syy, szz, sxy, sxz, syz = p6
    return np.array([[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]])


def algebraic_ellipsoid(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear least-squares ellipsoid through 3-D points (the initial guess).

    Parameters
    ----------
    points : array_like, shape (n, 3), n >= 9

    Returns
    -------
    M : ndarray (3, 3)
        Symmetric positive definite shape matrix, ``(v - c)^T M (v - c) = 1``.
    c : ndarray (3,)
        Centre.
    singular_values : ndarray (9,)
        Of the (normalised) design matrix; a small last one means the points
        do not determine an ellipsoid (too few distinct orientations, or all
        in one plane).

    Raises
    ------
    CalibrationError
        If the quadric through the points is not an ellipsoid.

    Notes
    -----
    With the points centred on their mean and scaled by their spread, solve
    ``[x^2, y^2, z^2, 2xy, 2xz, 2yz, 2x, 2y, 2z] p = 1`` in the least-squares
    sense; then ``A = [[p0, p3, p4], [p3, p1, p5], [p4, p5, p2]]``,
    ``c = -A^-1 p[6:9]`` and ``M = A / (1 + c^T A c)``.
    """
    v = np.asarray(points, dtype=float)
    mu = v.mean(axis=0)
    sc = float(np.sqrt(np.mean(np.sum((v - mu) ** 2, axis=1)))) or 1.0
    w = (v - mu) / sc
    x, y, z = w.T
    D = np.stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z], axis=1)
    sv = np.linalg.svd(D, compute_uv=False)
    p, *_ = np.linalg.lstsq(D, np.ones(len(w)), rcond=None)
    A = _sym([p[0], p[1], p[2], p[3], p[4], p[5]])
    try:
        c = -np.linalg.solve(A, p[6:9])
    except np.linalg.LinAlgError:
        raise CalibrationError("the points do not determine an ellipsoid (singular quadric)") from None
    den = 1.0 + c @ A @ c
    M = A / den
    ev = np.linalg.eigvalsh(M)
    if not np.all(ev > 0):
        raise CalibrationError(
            f"the quadric through the points is not an ellipsoid (eigenvalues {np.round(ev, 4).tolist()}); "
            "the positions do not cover enough orientations")
    # back to the original units
    return M / sc ** 2, mu + sc * c, sv / sv[0]


def algebraic_sphere(points) -> tuple[np.ndarray, float]:
    """Linear least-squares sphere through 3-D points: centre (3,) and radius.

    Notes
    -----
    Solves ``|v|^2 = 2 c . v + (r^2 - |c|^2)`` for ``c`` and the constant.
    """
    v = np.asarray(points, dtype=float)
    mu = v.mean(axis=0)
    w = v - mu
    A = np.c_[2 * w, np.ones(len(w))]
    sol, *_ = np.linalg.lstsq(A, np.sum(w * w, axis=1), rcond=None)
    c = sol[:3]
    r2 = sol[3] + c @ c
    if not r2 > 0:
        raise CalibrationError("the points do not determine a sphere (too few distinct orientations)")
    return mu + c, float(np.sqrt(r2))


def _sqrt_spd(M) -> np.ndarray:
    ev, V = np.linalg.eigh(M)
    return (V * np.sqrt(ev)) @ V.T


def skew_matrices(w) -> np.ndarray:
    """Cross-product matrices: ``skew_matrices(w)[i] @ r == np.cross(w[i], r)``.

    Parameters
    ----------
    w : array_like, shape (n, 3)

    Returns
    -------
    ndarray, shape (n, 3, 3)
    """
    w = np.asarray(w, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3:
        raise ValueError(f"w: expected shape (n, 3); got {w.shape}")
    out = np.zeros((w.shape[0], 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return out


#: Sign of the rigid-body acceleration in an accelerometer's reading, by
#: convention: this project's gravity-positive reading is ``g - acc``, a
#: specific-force reading (most sensors' data sheets; BROAD) ``acc - g``.
READING_SIGNS = {"gravity-positive": -1.0, "specific-force": 1.0}


def rigid_body_matrices(gyro_rps, fs_hz: float, intervals, *, reading: str = "gravity-positive",
                        unit_ms2: float = STANDARD_GRAVITY_MS2) -> np.ndarray:
    """Per-position matrices of the rigid-body acceleration, for a hand-held calibration.

    A unit turned by hand rotates about a centre (the wrist) a lever arm
    ``r`` away from its accelerometer, which then reads the rigid-body
    acceleration ``dw/dt x r + w x (w x r)`` besides gravity. Never
    averaging out (the centripetal part always points at the centre), it
    shifts an ellipsoid fit's offset along ``r``. This function gives
    ``K_i`` with ``K_i @ r`` that acceleration, averaged over position
    ``i``, in the reading's sign and units; :func:`fit_ellipsoid` with
    ``rigid_body=K`` fits ``r`` beside ``S`` and ``b``.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Angular rate, rad/s, sample for sample with the accelerometer and in
        the **same right-handed axes** as its calibrated reading
        ``S^-1 (v - b)`` (e.g. the body axes of
        :mod:`gaitwatch_lib.conventions`). NaN samples are ignored.
    fs_hz : float
        Sampling rate, Hz (for ``dw/dt``, central differences).
    intervals : sequence of (int, int)
        The positions' sample ranges ``[start, stop)`` (e.g.
        ``QuasiStaticPositions.intervals``).
    reading : {"gravity-positive", "specific-force"}, default "gravity-positive"
        The accelerometer's sign convention: this project's gravity-positive
        reading ``g - acc`` (an axis pointing down reads +1 g), or the
        specific force ``acc - g`` (an axis pointing up reads +1 g).
    unit_ms2 : float, default 9.80665
        m/s^2 per unit of the reference magnitude of the fit (9.80665 when
        ``radius`` is in g; 1 when it is in m/s^2).

    Returns
    -------
    ndarray, shape (len(intervals), 3, 3)
        ``K_i``, reference units per metre of lever arm.

    Notes
    -----
    With :math:`[w]_\\times` the cross-product matrix,

    .. math:: K_i = \\frac{s}{u} \\operatorname{mean}_{t \\in i}
              \\left([w_t]_\\times^2 + [\\dot w_t]_\\times\\right)

    with ``s`` = -1 (gravity-positive) or +1 (specific force) and ``u`` =
    ``unit_ms2``. The centre's own acceleration is not modelled: a hand's
    translation is noise that averages over many positions.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.sensors import rigid_body_matrices
    >>> w = np.tile([0.0, 0.0, 2.0], (50, 1))        # 2 rad/s about z
    >>> K = rigid_body_matrices(w, 100.0, [(0, 50)], reading="specific-force", unit_ms2=1.0)
    >>> print(K[0] @ [0.1, 0.0, 0.0])                 # centripetal, towards the centre
    [-0.4  0.   0. ]
    """
    w = np.asarray(gyro_rps, dtype=float)
    if w.ndim != 2 or w.shape[1] != 3:
        raise ValueError(f"gyro_rps: expected shape (n, 3) in rad/s; got {w.shape}")
    if not fs_hz > 0:
        raise ValueError(f"fs_hz={fs_hz!r}: must be > 0")
    if reading not in READING_SIGNS:
        raise ValueError(f"reading={reading!r}: expected one of {sorted(READING_SIGNS)}")
    if not unit_ms2 > 0:
        raise ValueError(f"unit_ms2={unit_ms2!r}: must be > 0 (m/s^2 per unit of the reference magnitude)")
    if w.shape[0] >= 2:
        dw = np.gradient(w, 1.0 / fs_hz, axis=0)
    else:
        dw = np.zeros_like(w)
    W = skew_matrices(w)
    per_sample = W @ W + skew_matrices(dw)
    out = np.empty((len(intervals), 3, 3))
    for k, (a, b) in enumerate(intervals):
        if not 0 <= a < b <= w.shape[0]:
            raise ValueError(f"intervals[{k}] = {(a, b)}: outside the {w.shape[0]} gyro samples")
        seg = per_sample[a:b]
        ok = np.all(np.isfinite(seg), axis=(1, 2))
        if not ok.any():
            raise ValueError(f"intervals[{k}] = {(a, b)}: no finite gyro sample")
        out[k] = seg[ok].mean(axis=0)
    return out * (READING_SIGNS[reading] / unit_ms2)


def fit_ellipsoid(points, radius: float = 1.0, *, weights=None, initial=None,
                  min_points: int = ELLIPSOID_N_PARAMS, what: str = "points",
                  max_axis_ratio: float = 4.0, rigid_body=None, se_lags: int = 0) -> EllipsoidFit:
    """Nine-parameter ellipsoid fit after Camps et al. (manual eq. 3.2-3.6).

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Raw sensor vectors ``v`` of a field of constant magnitude: counts, or any
        unit (e.g. m/s^2 of an already calibrated sensor; ``S`` and ``b`` are
        then in that unit per reference unit and in that unit).
    radius : float, default 1.0
        Reference magnitude ``|m|``: 1 (g) for an accelerometer, the local
        field (e.g. 0.482352 Gauss in Munich) for a magnetometer.
    weights : array_like, shape (n,), optional
        Non-negative weight of each point's residual.
    initial : (S0, b0), optional
        Initial guess; default from :func:`algebraic_ellipsoid`.
    min_points : int, default 9
        Fewest points accepted (the model has 9 parameters).
    what : str, default "points"
        Name of the points in error messages (e.g. "distinct positions").
    max_axis_ratio : float, default 4
        Largest accepted ratio of the longest to the shortest semi-axis; a
        larger one means the points did not determine the ellipsoid.
    rigid_body : array_like, shape (n, 3, 3), optional
        Per-point matrices ``K_i`` of the rigid-body acceleration (reference
        units per metre, :func:`rigid_body_matrices`) of a unit turned by
        hand: the model becomes ``S^-1 (v - b) - K_i r = m`` and the lever
        arm ``r`` (3 more unknowns, metres) is fitted too
        (``EllipsoidFit.lever_arm_m``).
    se_lags : int, default 0
        Neighbouring points (in the given order) over which the residuals
        are correlated, for the standard errors (``b_se``): 0 for
        independent points (one per quasi-static position), more for a
        dense time series (Newey-West estimate, see Notes).

    Returns
    -------
    EllipsoidFit

    Raises
    ------
    CalibrationError
        Fewer than ``min_points`` points (the message says how many were
        found and how many are needed), points that do not span an
        ellipsoid, a fit that does not converge, a degenerate result
        (semi-axes differing by more than ``max_axis_ratio``) or a centre
        outside the points' range (they cover only a cap).

    Notes
    -----
    Model (eq. 3.2): ``v = S m + b`` with ``S`` symmetric (3 scales, 3
    non-orthogonality terms) and offset ``b``. Camps' residual
    ``e = |m|^2 - (v - b)^T S^{-2} (v - b)`` (eq. 3.5; the manual's eq. 3.6
    inverts ``S`` element-wise, and the lab's expansion of ``S^{-2}`` was not
    symmetric; neither is copied) is replaced by the equivalent, better
    conditioned

    .. math:: r = \\frac{\\lVert S^{-1}(v - b)\\rVert}{|m|} - 1

    (same zero set, ``e \\approx -2 |m|^2 r`` near the solution), minimised
    by Levenberg-Marquardt (:func:`scipy.optimize.least_squares`,
    ``method="lm"``). The initial ``S0 = M^{-1/2} / |m|`` and ``b0 = c`` come
    from the algebraic fit ``(v - c)^T M (v - c) = 1``. With ``rigid_body``
    the norm is taken of ``S^{-1}(v_i - b) - K_i r`` (starting from
    ``r = 0``).

    Standard errors come from the Jacobian ``J`` at the solution:
    ``sqrt(diag((J^T J)^-1) |r|^2 / (n - p))`` for independent points; with
    ``se_lags = L`` the Newey-West estimate ``(J^T J)^-1 B (J^T J)^-1``,
    ``B = sum_{|k| <= L} (1 - |k| / (L + 1)) sum_i g_i g_{i+k}^T``,
    ``g_i = J_i^T r_i``, which stays honest when slow noise correlates
    neighbouring samples.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.sensors import fit_ellipsoid
    >>> rng = np.random.default_rng(1)
    >>> m = rng.normal(size=(40, 3)); m /= np.linalg.norm(m, axis=1, keepdims=True)
    >>> S = np.array([[256.7, 1.0, 0.0], [1.0, 262.7, 0.5], [0.0, 0.5, 263.0]])
    >>> v = m @ S.T + [-23.7, -7.0, 22.9]
    >>> fit = fit_ellipsoid(v, radius=1.0)
    >>> print(np.round(fit.b, 2), round(fit.S[0, 0], 2))
    [-23.7  -7.   22.9] 256.7
    """
    v = np.asarray(points, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"points: expected shape (n, 3); got {v.shape}")
    finite = np.all(np.isfinite(v), axis=1)
    K = None
    if rigid_body is not None:
        K = np.asarray(rigid_body, dtype=float)
        if K.shape != (v.shape[0], 3, 3):
            raise ValueError(f"rigid_body: shape {K.shape}; expected ({v.shape[0]}, 3, 3), one matrix per point")
        finite &= np.all(np.isfinite(K), axis=(1, 2))
        K = K[finite]
    v = v[finite]
    if not radius > 0 or not math.isfinite(radius):
        raise ValueError(f"radius={radius!r}: must be a positive reference magnitude (1 g, or the local field)")
    n = v.shape[0]
    n_params = ELLIPSOID_N_PARAMS + (3 if K is not None else 0)
    min_points = max(int(min_points), n_params)
    if n < min_points:
        raise CalibrationError(
            f"found {n} {what}; the {n_params}-parameter ellipsoid fit needs at least {min_points} "
            "(put the unit in more, different orientations)")
    if initial is None:
        try:
            M, c, sv = algebraic_ellipsoid(v)
        except CalibrationError:
            # e.g. points on a cap with noise: start from the best sphere instead
            c, r0 = algebraic_sphere(v)
            S0, b0 = (r0 / radius) * np.eye(3), c
        else:
            if sv[-1] < 1e-6:
                raise CalibrationError(
                    f"the {n} {what} do not determine an ellipsoid (they lie on a lower-dimensional set: "
                    f"relative singular value {sv[-1]:.1e}); cover more orientations")
            S0 = _sqrt_spd(np.linalg.inv(M)) / radius  # (v - b)^T S^-2 (v - b) = |m|^2
            b0 = c
    else:
        S0, b0 = (np.asarray(a, dtype=float) for a in initial)
    w = None if weights is None else np.sqrt(np.asarray(weights, dtype=float).reshape(-1))
    if w is not None and w.shape[0] != np.asarray(points).shape[0]:
        raise ValueError(f"weights: {w.shape[0]} values for {np.asarray(points).shape[0]} points")
    if w is not None:
        w = w[finite]

    # scale the unknowns: S relative to S0's size, b in units of the mean scale,
    # the lever arm in metres relative to the reference magnitude
    s_ref = float(np.mean(np.diag(S0)))

    def unpack(q):
        return _sym(q[:6] * s_ref), q[6:9] * s_ref, (q[9:12] * radius if K is not None else None)

    def calibrated(S, b, r):
        m = np.linalg.solve(S, (v - b).T).T
        return m - np.einsum("nij,j->ni", K, r) if r is not None else m

    def resid(q):
        try:
            m = calibrated(*unpack(q))
        except np.linalg.LinAlgError:
            return np.full(n, 1e6)
        r = np.linalg.norm(m, axis=1) / radius - 1.0
        return r * w if w is not None else r

    q0 = np.r_[S0[0, 0], S0[1, 1], S0[2, 2], S0[0, 1], S0[0, 2], S0[1, 2], b0] / s_ref
    if K is not None:
        q0 = np.r_[q0, 0.0, 0.0, 0.0]
    sol = scipy.optimize.least_squares(resid, q0, method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    S, b, lever = unpack(sol.x)
    if not sol.success or not np.all(np.isfinite(sol.x)) or not np.all(np.linalg.eigvalsh(S) > 0):
        raise CalibrationError(f"the ellipsoid fit did not converge on the {n} {what}: {sol.message}")
    ev = np.linalg.eigvalsh(S)
    if ev[-1] / ev[0] > max_axis_ratio:
        raise CalibrationError(
            f"the ellipsoid fit on the {n} {what} is degenerate: its semi-axes differ by a factor "
            f"{ev[-1] / ev[0]:.3g} (> {max_axis_ratio:g}); the points do not cover enough orientations")
    lo, hi = v.min(axis=0), v.max(axis=0)
    if np.any(b < lo) or np.any(b > hi):
        raise CalibrationError(
            f"the ellipsoid fit on the {n} {what} puts the centre {np.round(b, 3).tolist()} outside the "
            f"points' range {np.round(lo, 3).tolist()} .. {np.round(hi, 3).tolist()}: the points cover "
            "only a cap of the sphere; turn the unit through more orientations")
    r = np.linalg.norm(calibrated(S, b, lever), axis=1) - radius
    se = _standard_errors(sol.jac, sol.fun, n_params, lags=int(se_lags))
    return EllipsoidFit(S=S, b=b, radius=float(radius), S0=S0, b0=b0,
                        residual_rms=float(np.sqrt(np.mean(r ** 2))), residual_max=float(np.max(np.abs(r))),
                        n_points=n, nfev=int(sol.nfev), success=bool(sol.success), message=str(sol.message),
                        b_se=se[6:9] * s_ref, lever_arm_m=lever,
                        lever_arm_se_m=se[9:12] * radius if K is not None else None)


def _standard_errors(jac, resid, n_params: int, lags: int = 0) -> np.ndarray:
    """Standard errors of least-squares unknowns.

    ``lags = 0``: independent residuals, ``sqrt(diag((J^T J)^+) s^2)`` with
    ``s^2 = |r|^2 / (n - p)``. ``lags > 0``: residuals correlated over that
    many neighbours (in the points' order), the Newey-West estimate
    ``(J^T J)^+ B (J^T J)^+`` with ``B = sum_k w_k (G_k + G_k^T)``,
    ``G_k = sum_i g_{i+k} g_i^T``, ``g_i = J_i r_i`` and Bartlett weights
    ``w_k = 1 - k / (lags + 1)`` (``w_0 = 1/2``), scaled by ``n / (n - p)``.
    A parameter in a direction the data do not constrain (a null
    eigenvector of ``J^T J``) gets ``inf``: undetermined, not exact.
    """
    n = resid.shape[0]
    if n <= n_params:
        return np.full(n_params, np.nan)
    JtJ = jac.T @ jac
    ev, V = np.linalg.eigh(JtJ)
    # directions the data do not constrain: their parameters are undetermined (infinite error), not exact
    null = ev <= 1e-12 * max(float(ev[-1]), np.finfo(float).tiny)
    undetermined = np.any(np.abs(V[:, null]) > 1e-6, axis=1) if null.any() else np.zeros(n_params, dtype=bool)
    A = np.linalg.pinv(JtJ)
    if lags <= 0:
        s2 = float(resid @ resid) / (n - n_params)
        se = np.sqrt(np.clip(np.diag(A), 0.0, None) * s2)
        se[undetermined] = np.inf
        return se
    g = jac * resid[:, None]
    B = g.T @ g
    for k in range(1, min(int(lags), n - 1) + 1):
        G = g[k:].T @ g[:-k]
        B += (1.0 - k / (lags + 1.0)) * (G + G.T)
    cov = A @ B @ A * (n / (n - n_params))
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se[undetermined] = np.inf
    return se


@dataclass(frozen=True, eq=False)
class EllipsoidCalibration:
    """A trunk accelerometer or magnetometer calibration with its diagnostics.

    Attributes
    ----------
    fit : EllipsoidFit
        ``S`` (counts per reference unit) and ``b`` (counts).
    sensor : str
        ``"acc"`` or ``"mag"``.
    radius : float
        Reference magnitude (g or Gauss; any unit the points are fitted against).
    positions : QuasiStaticPositions or None
        The detected quasi-static positions the fit used (accelerometer);
        None when every valid sample was used (magnetometer).
    points : ndarray, shape (n, 3)
        The raw vectors fitted, counts.
    residual_before, residual_after : float
        RMS of ``|v_cal| - radius`` over ``points`` with the base
        calibration and with the new one, reference units (g or Gauss).
    residual_before_pct, residual_after_pct : float
        The same, percent of ``radius``.
    max_residual_after_pct : float
    n_saturated : int
        Saturated samples excluded.
    channels : tuple of int
    flags : tuple of str
    """

    fit: EllipsoidFit
    sensor: str
    radius: float
    positions: QuasiStaticPositions | None
    points: np.ndarray
    residual_before: float
    residual_after: float
    n_saturated: int
    channels: tuple[int, ...] = ()
    flags: tuple[str, ...] = ()

    @property
    def S(self) -> np.ndarray:
        return self.fit.S

    @property
    def b(self) -> np.ndarray:
        return self.fit.b

    @property
    def residual_before_pct(self) -> float:
        return 100 * self.residual_before / self.radius

    @property
    def residual_after_pct(self) -> float:
        return 100 * self.residual_after / self.radius

    @property
    def max_residual_after_pct(self) -> float:
        return 100 * self.fit.residual_max / self.radius

    @property
    def n_positions(self) -> int:
        return self.positions.n_positions if self.positions is not None else 0

    def as_cal(self) -> EllipsoidCal:
        return self.fit.as_cal()

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``gaitwatch calibrate ellipsoid --json`` prints)."""
        d = {"kind": "ellipsoid", "sensor": self.sensor, "channels": list(self.channels),
             "S": self.S.tolist(), "b": self.b.tolist(), "radius": self.radius,
             "n_points": int(self.points.shape[0]),
             "positions": ([{"start": a, "stop": b, "mean": m.tolist()}
                            for (a, b), m in zip(self.positions.intervals, self.positions.means)]
                           if self.positions is not None else None),
             "residual_before": self.residual_before, "residual_after": self.residual_after,
             "residual_before_pct": self.residual_before_pct, "residual_after_pct": self.residual_after_pct,
             "max_residual_after_pct": self.max_residual_after_pct,
             "n_saturated": self.n_saturated, "nfev": self.fit.nfev, "flags": list(self.flags),
             "b_se": self.fit.b_se.tolist(),
             "lever_arm_m": None if self.fit.lever_arm_m is None else self.fit.lever_arm_m.tolist(),
             "lever_arm_se_m": None if self.fit.lever_arm_se_m is None else self.fit.lever_arm_se_m.tolist()}
        return d


def _scale_change_flags(S, base: EllipsoidCal | None) -> list[str]:
    if base is None:
        return []
    ratio = np.diag(S) / np.diag(base.S_array)
    off = np.abs(ratio - 1.0) > MAX_SCALE_CHANGE
    if not off.any():
        return []
    return [f"scales {np.round(np.diag(S), 2).tolist()} differ from the base profile's "
            f"{np.round(np.diag(base.S_array), 2).tolist()} by up to {100 * np.max(np.abs(ratio - 1)):.0f} %: "
            "the right channels and radius (1 g, or the local field in Gauss)?"]


def _norm_rms(points, cal: EllipsoidCal | None, radius: float) -> float:
    if cal is None:
        return float("nan")
    r = np.linalg.norm(apply_ellipsoid(points, cal), axis=1) - radius
    return float(np.sqrt(np.mean(r ** 2)))


def calibrate_trunk_accelerometer(counts, fs_hz: float, *, radius: float = 1.0,
                                  base: EllipsoidCal | None = None, tolerance="auto",
                                  min_duration_s: float = 1.0, min_separation: float | None = None,
                                  statistic: str = "mean", mode_resolution: float | None = None,
                                  position_ranges: Sequence[tuple[int, int]] | None = None,
                                  saturated=None, channels: tuple[int, ...] = (),
                                  min_positions: int = ELLIPSOID_N_PARAMS, gyro_rps=None,
                                  reading: str = "gravity-positive",
                                  unit_ms2: float | None = None,
                                  core_n_sigma: float | None = CORE_N_SIGMA) -> EllipsoidCalibration:
    """Ellipsoid calibration of a triaxial accelerometer on its quasi-static positions.

    Parameters
    ----------
    counts : array_like, shape (n, 3)
        Raw x, y, z (counts; any units work, e.g. m/s^2 for real data,
        given matching ``tolerance`` and ``min_separation``).
    fs_hz : float
        Sampling rate, Hz.
    radius : float, default 1.0
        Reference magnitude: 1 g (or 9.81 for data in m/s^2 fitted against
        m/s^2).
    base : EllipsoidCal, optional
        Calibration for ``residual_before`` (e.g. the profile's); None gives NaN.
    tolerance : float, array_like (3,) or "auto", default "auto"
        Detector tolerance ``dmax`` in the data's units (counts);
        ``"auto"``: ``max(30, 8 sigma)`` per axis from the noise of the quiet
        parts (:func:`resolve_tolerance`). Give a number for data in
        physical units (e.g. 1.0 for m/s^2).
    min_duration_s : float, default 1.0
        Shortest position, seconds.
    min_separation : float, optional
        ``dmin`` in the data's units; default ``tolerance``.
    statistic : {"mean", "mode"}, default "mean"
        Value of a position fed to the fit: its per-axis mean (more precise
        than the mode of quantised noise) or the lab's mode.
    mode_resolution : float, optional
        Bin width of the mode for float data (see :func:`~gaitwatch_lib.calibration.quasi_static.mode_1d`).
    position_ranges : sequence of (int, int), optional
        Manual override: sample ranges of the positions.
    saturated : array_like of bool, shape (n,), optional
        Samples to exclude; default: samples at the int16 rails.
    channels : tuple of int
        For the record.
    min_positions : int, default 9
        Fewest positions accepted (at least 12 with ``gyro_rps``).
    gyro_rps : array_like, shape (n, 3), optional
        Angular rate (rad/s) sample for sample, in the same right-handed
        axes as the calibrated reading: for a unit turned **by hand**, whose
        positions are never still. The fit then models the rigid-body
        acceleration about the hand's centre of rotation and fits its lever
        arm (:func:`rigid_body_matrices`; ``fit.lever_arm_m``). Leave it out
        for positions on a table.
    reading : {"gravity-positive", "specific-force"}, default "gravity-positive"
        Sign convention of the reading, with ``gyro_rps`` (see
        :func:`rigid_body_matrices`).
    unit_ms2 : float, optional
        m/s^2 per unit of the reference magnitude, with ``gyro_rps``;
        default ``9.80665 / radius`` (the reference is 1 g: ``radius`` 1
        fits in g, 9.80665 in m/s^2).
    core_n_sigma : float or None, default 3
        Trim every detected position to its still core: the samples whose
        0.05-s moving average stays within ``core_n_sigma`` noise sigma
        (:func:`~gaitwatch_lib.calibration.quasi_static.noise_sigma`, per axis, or as
        many robust sigma of the position's own samples when larger: a
        position held by hand keeps its tremor) of the position's median
        (:func:`~gaitwatch_lib.calibration.quasi_static.still_core`).
        The lab's 30-count tolerance takes in the start and end of the
        moves, where the hand lifts the unit; on the simulated study the
        trimming halves the calibrated ``|a|`` error. None keeps the lab's
        intervals whole (and a unit that never rests has no still core).

    Returns
    -------
    EllipsoidCalibration

    Raises
    ------
    CalibrationError
        Fewer distinct positions than ``min_positions`` (says how many were
        found), or positions that do not span an ellipsoid.

    Notes
    -----
    One point per detected position, so every orientation weighs the same
    and no transition sample (linear acceleration) reaches the fit: the
    lab's defect of fitting the whole raw signal is not copied.
    """
    v = np.asarray(counts, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"counts: expected shape (n, 3); got {v.shape}")
    sat = saturated_counts(v) if saturated is None else np.asarray(saturated, dtype=bool)
    n_sat = int(sat.sum())
    flags = [f"{n_sat} saturated samples excluded"] if n_sat else []
    if position_ranges is not None:
        pos = positions_from_ranges(v, position_ranges, valid=~sat, mode_resolution=mode_resolution,
                                    name="position_ranges (--positions)")
    else:
        cap = None if base is None else AUTO_CAP_G * np.abs(np.diag(base.S_array))
        tol = resolve_tolerance(tolerance, v[~sat], fs_hz, cap=cap)
        core = None
        if core_n_sigma is not None:
            if not (core_n_sigma > 0 and math.isfinite(core_n_sigma)):
                raise ValueError(f"core_n_sigma={core_n_sigma!r}: must be a positive number of noise sigma, "
                                 "or None")
            core = core_n_sigma * np.nan_to_num(noise_sigma(v[~sat], fs_hz))
        pos = detect_quasi_static(v, fs_hz, tolerance=tol, min_duration_s=min_duration_s,
                                  min_separation=min_separation, valid=~sat, mode_resolution=mode_resolution,
                                  core_tolerance=core, core_n_mad=core_n_sigma,
                                  smooth_samples=max(1, int(round(CORE_SMOOTH_S * fs_hz))))
    pts = pos.values(statistic)
    K = None
    if gyro_rps is not None:
        gyro = np.asarray(gyro_rps, dtype=float)
        if gyro.shape != v.shape:
            raise ValueError(f"gyro_rps: shape {gyro.shape}; expected {v.shape}, sample for sample with counts")
        if statistic != "mean":
            raise ValueError(f"statistic={statistic!r} with gyro_rps: the rigid-body terms are the positions' "
                             "means, so the positions' values must be means too (statistic='mean')")
        K = rigid_body_matrices(gyro, fs_hz, pos.intervals, reading=reading,
                                unit_ms2=STANDARD_GRAVITY_MS2 / radius if unit_ms2 is None else unit_ms2)
    fit = fit_ellipsoid(pts, radius, min_points=min_positions, rigid_body=K,
                        what=f"distinct quasi-static positions ({pos.n_candidates} intervals before the "
                             "distinctness filter)")
    n_params = ELLIPSOID_N_PARAMS + (3 if K is not None else 0)
    if pos.n_positions < n_params + 3:
        flags.append(f"only {pos.n_positions} positions for {n_params} parameters: little redundancy, see the "
                     "offsets' standard errors (b_se)")
    flags += _scale_change_flags(fit.S, base)
    return EllipsoidCalibration(fit=fit, sensor="acc", radius=float(radius), positions=pos, points=pts,
                                residual_before=_norm_rms(pts, base, radius),
                                residual_after=fit.residual_rms, n_saturated=n_sat,
                                channels=tuple(channels), flags=tuple(flags))


def magnetometer_saturation(mag_counts) -> np.ndarray:
    """Samples whose de-multiplexed value sits at a bound channel 23 can carry (clipped).

    Parameters
    ----------
    mag_counts : array_like, shape (n, 3)
        De-offset magnetometer counts (:func:`~gaitwatch_lib.io.recording.demultiplex_magnetometer`).

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    m = np.asarray(mag_counts, dtype=float)
    s = np.zeros(m.shape[0], dtype=bool)
    for k, (lo, hi) in enumerate(MAG_AXIS_BOUNDS_COUNTS):
        s |= (m[:, k] <= lo + 0.5) | (m[:, k] >= hi - 0.5)
    return s


def calibrate_magnetometer(mag_counts, *, radius: float = 0.482352, base: EllipsoidCal | None = None,
                           sample_ranges: Sequence[tuple[int, int]] | None = None, step: int = 1,
                           saturated=None, channels: tuple[int, ...] = (MAG_CHANNEL,),
                           se_lag_samples: int = MAG_SE_LAG_SAMPLES) -> EllipsoidCalibration:
    """Ellipsoid calibration of the trunk magnetometer on every valid sample.

    Parameters
    ----------
    mag_counts : array_like, shape (n, 3)
        De-multiplexed x, y, z counts of the random-motion recording
        (:meth:`GaitWatchRecording.magnetometer_counts`).
    radius : float, default 0.482352
        Local field magnitude, Gauss (Munich; the profile's ``local_field_gauss``).
    base : EllipsoidCal, optional
        Calibration for ``residual_before``.
    sample_ranges : sequence of (int, int), optional
        Manual override: use only these sample ranges.
    step : int, default 1
        Use every ``step``-th valid sample (the de-multiplexed series carry
        one new value per axis every 3 samples).
    saturated : array_like of bool, shape (n,), optional
        Default :func:`magnetometer_saturation`.
    channels : tuple of int
    se_lag_samples : int, default 400
        Correlation length of the residuals, samples, for the centre's
        standard errors (Newey-West, :func:`fit_ellipsoid`): the
        de-multiplexing and the sensor's slow (1/f) noise correlate
        neighbouring samples; 400 (2 s at 200 Hz) gives standard errors
        that match the spread of the centre about what the recording holds
        over simulated seeds (about 3 times the independent-sample value;
        ``python -m gaitwatch_lib.calibration.sensors --seeds 1-20``). Noise slower
        than the recording is an offset to any fit and no standard error
        can show it.

    Returns
    -------
    EllipsoidCalibration
        ``positions`` is None.

    Notes
    -----
    The magnetometer does not feel linear acceleration, so no quasi-static
    selection is needed (manual 3.0.5): the fit of :func:`fit_ellipsoid`
    runs on all valid samples.
    """
    m = np.asarray(mag_counts, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"mag_counts: expected shape (n, 3); got {m.shape}")
    if not int(step) >= 1:
        raise ValueError(f"step={step!r}: must be an integer >= 1")
    sat = magnetometer_saturation(m) if saturated is None else np.asarray(saturated, dtype=bool)
    keep = ~sat & np.all(np.isfinite(m), axis=1)
    if sample_ranges is not None:
        sel = np.zeros(m.shape[0], dtype=bool)
        for a, b in sample_ranges:
            if not 0 <= int(a) < int(b) <= m.shape[0]:
                raise ValueError(f"sample_ranges (--positions): ({a}, {b}) is not within 0 <= start < stop <= "
                                 f"{m.shape[0]}")
            sel[int(a):int(b)] = True
        keep &= sel
    n_sat = int(sat.sum())
    flags = [f"{n_sat} saturated samples excluded"] if n_sat else []
    pts = m[keep][::int(step)]
    fit = fit_ellipsoid(pts, radius, what="valid magnetometer samples",
                        se_lags=max(int(se_lag_samples) // int(step), 0))
    flags += _scale_change_flags(fit.S, base)
    return EllipsoidCalibration(fit=fit, sensor="mag", radius=float(radius), positions=None, points=pts,
                                residual_before=_norm_rms(pts, base, radius), residual_after=fit.residual_rms,
                                n_saturated=n_sat, channels=tuple(channels), flags=tuple(flags))


# --------------------------------------------------------------------------
# Writing a dated profile
# --------------------------------------------------------------------------

def profile_with_calibrations(base: DeviceProfile, *, gyro: dict | None = None, acc: dict | None = None,
                              trunk_acc: EllipsoidCalibration | EllipsoidCal | None = None,
                              trunk_mag: EllipsoidCalibration | EllipsoidCal | None = None,
                              calibration_date: str | None = None, name: str | None = None,
                              source: str | None = None) -> DeviceProfile:
    """A new profile: ``base`` with the given calibrations replaced.

    Parameters
    ----------
    base : DeviceProfile
    gyro : mapping (unit, axis) -> GyroCalibration or LinearCal, optional
    acc : mapping (unit, axis) -> TwoPositionCalibration or LinearCal, optional
    trunk_acc, trunk_mag : EllipsoidCalibration or EllipsoidCal, optional
    calibration_date : str, optional
        ISO date; default today.
    name, source : str, optional
        Default name: the base's (without an earlier "(recalibrated ...)"
        suffix) plus "(recalibrated DATE)"; default source: which
        constants were recalibrated, and that the others are the base's
        (the profile has one calibration date for all).

    Returns
    -------
    DeviceProfile
    """
    import re
    from dataclasses import replace

    p = base
    done = []
    for sensor, table in (("gyro", gyro or {}), ("acc", acc or {})):
        for (unit, axis), cal in table.items():
            lc = cal.as_linear() if hasattr(cal, "as_linear") else cal
            p = p.with_linear(sensor, unit, axis, lc)
            done.append(f"{unit} {sensor} {axis}")
    for which, cal in (("trunk_acc", trunk_acc), ("trunk_mag", trunk_mag)):
        if cal is not None:
            p = p.with_ellipsoid(which, cal.as_cal() if hasattr(cal, "as_cal") else cal)
            done.append(which.replace("_", " "))
    date = calibration_date or _dt.date.today().isoformat()
    _dt.date.fromisoformat(date)  # raises ValueError on a bad date
    stem = re.sub(r"( \(recalibrated [^)]*\))+$", "", base.name)
    if source is None:
        source = (f"gaitwatch_lib.calibration.sensors: recalibrated {', '.join(done) or 'nothing'} on {date}; every other "
                  f"constant as in {base.name!r} (calibrated {base.calibration_date})")
    return replace(p, calibration_date=date, name=name if name is not None else f"{stem} (recalibrated {date})",
                   source=source, path=None)


def write_dated_profile(profile: DeviceProfile, path, *, overwrite: bool = False, comment: str = ""):
    """Write ``profile`` with :func:`~gaitwatch_lib.device.profile.write_profile` (never overwrites unless asked)."""
    return write_profile(profile, path, comment=comment or f"Calibrated {profile.calibration_date} "
                                                           "by gaitwatch_lib.calibration.sensors", overwrite=overwrite)


def recording_date(rec: GaitWatchRecording | None) -> str:
    """ISO date of a recording's start, or today when the header has none."""
    return _recording_date(rec) or _dt.date.today().isoformat()


# --------------------------------------------------------------------------
# Convenience: calibrations from recordings and a profile's channel map
# --------------------------------------------------------------------------

def calibrate_gyro_recording(rec: GaitWatchRecording, unit: str, axis: str,
                             profile: DeviceProfile | None = None, **kwargs) -> GyroCalibration:
    """:func:`calibrate_gyro` on the channel the profile maps to ``unit``'s gyro ``axis``."""
    p = profile or default_profile()
    ch = p.channel_of(unit, "gyro", axis)
    return calibrate_gyro(rec.channel(ch), rec.fs_hz, channel=ch, profile=p, **kwargs)


def trunk_acc_counts(rec: GaitWatchRecording, profile: DeviceProfile | None = None) -> tuple[np.ndarray, tuple]:
    """Raw trunk accelerometer (n, 3) counts in x, y, z order, and its channels."""
    p = profile or default_profile()
    chans = tuple(p.channel_of("trunk", "acc", ax) for ax in "xyz")
    return np.stack([rec.channel(c) for c in chans], axis=1).astype(float), chans


def calibrate_trunk_acc_recording(rec: GaitWatchRecording, profile: DeviceProfile | None = None,
                                  **kwargs) -> EllipsoidCalibration:
    """:func:`calibrate_trunk_accelerometer` on the profile's trunk channels (radius 1 g)."""
    p = profile or default_profile()
    v, chans = trunk_acc_counts(rec, p)
    kwargs.setdefault("base", p.trunk_acc)
    return calibrate_trunk_accelerometer(v, rec.fs_hz, channels=chans, **kwargs)


def calibrate_magnetometer_recording(rec: GaitWatchRecording, profile: DeviceProfile | None = None,
                                     **kwargs) -> EllipsoidCalibration:
    """:func:`calibrate_magnetometer` on channel 23 (radius: the profile's local field)."""
    p = profile or default_profile()
    kwargs.setdefault("base", p.trunk_mag)
    kwargs.setdefault("radius", p.local_field_gauss)
    return calibrate_magnetometer(demultiplex_magnetometer(rec.channel(MAG_CHANNEL)), **kwargs)


# --------------------------------------------------------------------------
# Recovered vs true constants on the simulated study (the must-show figures)
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class RecoveryRow:
    """One recovered constant beside the simulated device's true one.

    ``error`` and ``tolerance`` share ``unit`` ("%" relative, or "counts",
    "m/s^2" absolute); ``ok`` is ``error <= tolerance``.
    """

    quantity: str
    recovered: float
    true: float
    error: float
    tolerance: float
    unit: str
    note: str = ""
    #: False for an informative row that does not count towards the verdict
    counted: bool = True
    #: the calibration's own standard error of ``recovered`` (same unit as ``error`` for absolute
    #: rows), NaN when it gives none
    standard_error: float = float("nan")
    #: for a bias or centre, the error against what the samples used can reveal at best (the true
    #: value plus the mean of the sensor's noise over them); NaN otherwise
    error_vs_recording: float = float("nan")

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.error) and abs(self.error) <= self.tolerance)


def _sphere_grid(n: int = 2000) -> np.ndarray:
    """Fibonacci-lattice unit vectors (n, 3): every orientation, evenly."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def magnitude_error_pct(S_rec, b_rec, S_true, b_true, radius: float = 1.0) -> float:
    """Largest error of the calibrated magnitude over every orientation, percent of ``radius``.

    A field ``m`` of magnitude ``radius`` in any direction reads ``v = S_true m + b_true``;
    the recovered constants give ``S_rec^-1 (v - b_rec)``; the result is
    ``max | |S_rec^-1 (v - b_rec)| - radius | / radius * 100`` (noise-free).
    """
    m = _sphere_grid() * radius
    v = m @ np.asarray(S_true, float).T + np.asarray(b_true, float)
    a = np.linalg.solve(np.asarray(S_rec, float), (v - np.asarray(b_rec, float)).T).T
    return float(100 * np.max(np.abs(np.linalg.norm(a, axis=1) - radius)) / radius)


def _simulate_with_biases(name: str, seed: int, noise_scale: float):
    """A simulated manoeuvre, the simulator's true per-sample sensor errors and cross-axis matrices.

    The truth dict carries gyroscope and accelerometer biases but neither
    the magnetometer's, nor the sensors' noise, nor their cross-axis
    sensitivity, so the simulator's sensor model is wrapped for the duration
    of the call to keep them (read-only use of the simulator; the counts are
    identical to the study's files).

    Returns
    -------
    rec, truth
        As :func:`~gaitwatch_lib.simulate.manoeuvres.simulate_manoeuvre`.
    biases : dict
        ``(unit, sensor) -> (n, 3)`` bias (turn-on + random walk), physical units.
    errors : dict
        ``(unit, sensor) -> (n, 3)`` total error: bias and noise (white and
        flicker), physical units, on the recording's time axis.
    cross : dict
        ``kind -> (3, 3)`` cross-axis matrix of a sensor kind ("trunk_acc", ...).
    """
    from gaitwatch_lib.simulate import imu, manoeuvres as sim

    captured, cross, by_id = {}, {}, {}
    orig_units, orig_measure = sim.simulate_units, imu.measure

    def keep(*args, **kwargs):
        counts, info = orig_units(*args, **kwargs)
        captured.update(info)
        return counts, info

    def keep_cross(ideal, kind, err, *args, **kwargs):
        y, b = orig_measure(ideal, kind, err, *args, **kwargs)
        cross[kind] = np.array(err.cross)
        # the sensor's total error (bias + noise) on its own time axis, physical units; found again
        # by the identity of the bias array the simulator files under (unit, sensor)
        by_id[id(b)] = y - (np.asarray(ideal) @ err.cross.T)[::imu.DECIMATE][:y.shape[0]]
        return y, b

    sim.simulate_units, imu.measure = keep, keep_cross
    try:
        rec, truth = sim.simulate_manoeuvre(name, seed, noise_scale=noise_scale)
    finally:
        sim.simulate_units, imu.measure = orig_units, orig_measure
    biases = captured.get("bias", {})
    errors = {key: by_id[id(b)] for key, b in biases.items() if id(b) in by_id}
    return rec, truth, biases, errors, cross


def _static_mean(bias_n3, intervals, axis: int | None = None):
    m = np.zeros(bias_n3.shape[0], dtype=bool)
    for a, b in intervals:
        m[a:b] = True
    if not m.any():
        m[:] = True
    v = bias_n3[m].mean(axis=0)
    return v if axis is None else float(v[axis])


def evaluate_simulated_calibration(seed: int, noise_scale: float = 1.0,
                                   profile: DeviceProfile | None = None,
                                   names: Sequence[str] | None = None,
                                   gyro_lab: bool = False) -> list[RecoveryRow]:
    """Run every chapter-2 and chapter-3 calibration on the simulated manoeuvres; compare with the truth.

    Parameters
    ----------
    seed : int
        The study's seed (the default study: 20131210).
    noise_scale : float, default 1
        Sensor noise and bias multiplier (2: twice the noise).
    profile : DeviceProfile, optional
        The base profile (channel map, ranges): the manual's by default.
    names : sequence of str, optional
        Only these manoeuvres (:data:`~gaitwatch_lib.simulate.manoeuvres.MANOEUVRES`);
        default all. The axis-map row needs every ``axes_*`` manoeuvre.
    gyro_lab : bool, default False
        Calibrate the gyroscopes by the lab's procedure (bias = mode of the
        static period, one bias for every turn) instead of the default
        (clipped mean of every rest, each turn against its own rests).

    Returns
    -------
    list of RecoveryRow
        Gyroscope scale (0.5 %) and bias (2 counts) of the 11 axes;
        biaxial ``k`` and ``b`` (0.5 %) of the 8 leg axes; trunk
        accelerometer and magnetometer centre (1 count per axis) and
        calibrated magnitude over every orientation (0.5 %); the identified
        axis map (0 differences from tables 2.1-2.3).

    Notes
    -----
    "True" is the simulated device's constant (:func:`~gaitwatch_lib.simulate.true_device_profile`)
    plus, for the biases and centres, the sensor's own simulated bias
    (turn-on bias and random walk) averaged over the samples the
    calibration used (``b + k * bias`` for a gyroscope, ``b - bias`` for a
    biaxial axis, ``b + S bias`` for the triaxial sensors): a calibration
    measures the bias the sensor has that day, which is what it should
    recover. Noise is not bias: the mean of the white and flicker noise
    over those samples, which no estimator can tell from bias, counts as
    error; the row's note gives it (and the bare constant).
    """
    from gaitwatch_lib.calibration.axes import IdentificationTrial, identify_axes
    from gaitwatch_lib.simulate import manoeuvres as sim
    from gaitwatch_lib.simulate.device import true_device_profile

    base = profile or default_profile()
    dev = true_device_profile(seed)
    rows: list[RecoveryRow] = []
    trials = []
    if names is not None:
        unknown = sorted(set(names) - set(sim.MANOEUVRE_INFO))
        if unknown:
            raise ValueError(f"names: {unknown} are not manoeuvres; choose from {list(sim.MANOEUVRES)}")
    for name, (chapter, unit, sensor, axis) in sim.MANOEUVRE_INFO.items():
        if names is not None and name not in names:
            continue
        rec, truth, biases, errors, cross = _simulate_with_biases(name, seed, noise_scale)
        if chapter == "axes":
            trials.append(IdentificationTrial(rec, unit, sensor, "zx" if axis == "xz" else axis, name))
            continue
        if sensor == "gyro":
            c = calibrate_gyro_recording(rec, unit, axis, base,
                                         **(dict(bias_method="mode", turn_bias="global") if gyro_lab else {}))
            t = dev.gyro[unit][axis]
            ai = "xyz".index(axis)
            # the day's bias: the constant plus the sensor's turn-on bias and random walk over the rests
            b_on = t.b + t.k * _static_mean(truth["gyro_bias_dps"][unit], c.static_intervals, ai)
            # what the rests can reveal at best: that plus the mean of the noise over them (flicker noise
            # slower than the rests is indistinguishable from bias), for the note
            b_rec = t.b + t.k * _static_mean(errors[(unit, "gyro")], c.static_intervals, ai)
            rows.append(RecoveryRow(f"{unit} gyro {axis} scale k", c.scale, t.k, 100 * (c.scale / t.k - 1), 0.5,
                                    "%", f"{c.n_turns} turns, spread {c.scale_spread_pct:.2f} %"))
            rows.append(RecoveryRow(f"{unit} gyro {axis} bias b", c.bias, b_on, c.bias - b_on, 2.0, "counts",
                                    f"constant {t.b:.1f}; the noise's mean over the rests {b_rec - b_on:+.2f}",
                                    error_vs_recording=float(c.bias - b_rec)))
        elif sensor == "acc" and unit != "trunk":
            r = calibrate_biaxial_unit(rec, unit, base)
            for ax in "xz":
                c, t = getattr(r, ax), dev.acc[unit][ax]
                # a = k raw + b reads a + bias with the constant b: the day's offset is b - bias
                used = [c.positions.intervals[c.plus_index], c.positions.intervals[c.minus_index]]
                b_eff = t.b - _static_mean(truth["acc_bias_g"][unit], used, "xyz".index(ax))
                rows.append(RecoveryRow(f"{unit} acc {ax} k", c.k, t.k, 100 * (c.k / t.k - 1), 0.5, "%",
                                        f"{c.positions.n_positions} positions"))
                rows.append(RecoveryRow(f"{unit} acc {ax} b", c.b, b_eff, 100 * (c.b / b_eff - 1), 0.5, "%",
                                        f"constant {t.b:.4f}; |a| residual {r.norm_residual_after_g * 100:.2f} % "
                                        f"at {r.positions.n_positions} positions"))
        elif sensor in ("acc", "mag"):
            if sensor == "acc":
                c = calibrate_trunk_acc_recording(rec, base)
                true = dev.trunk_acc
                radius = 1.0
            else:
                c = calibrate_magnetometer_recording(rec, base)
                true = dev.trunk_mag
                radius = base.local_field_gauss
            used = c.positions.intervals if c.positions else []
            # the day's offset: the constant plus the sensor's turn-on bias over the samples the fit used
            b_on = true.b_array + true.S_array @ _static_mean(biases[("trunk", sensor)], used)
            # and what those samples can reveal at best: plus the mean of the noise over them, for the note
            b_rec = true.b_array + true.S_array @ _static_mean(errors[("trunk", sensor)], used)
            what = "accelerometer" if sensor == "acc" else "magnetometer"
            for i, ax in enumerate("xyz"):
                rows.append(RecoveryRow(f"trunk {what} centre b{ax}", c.b[i], b_on[i], c.b[i] - b_on[i], 1.0,
                                        "counts", f"constant {true.b_array[i]:.2f}; the noise's mean "
                                                  f"{b_rec[i] - b_on[i]:+.2f}; fit's standard error "
                                                  f"{c.fit.b_se[i]:.2f}",
                                        standard_error=float(c.fit.b_se[i]),
                                        error_vs_recording=float(c.b[i] - b_rec[i])))
            # the sensor's own cross-axis sensitivity C is part of what the ellipsoid calibrates: v = S C m + b
            S_eff = true.S_array @ cross.get(f"trunk_{sensor}", np.eye(3))
            err = magnitude_error_pct(c.S, c.b, S_eff, b_on, radius)
            if sensor == "acc":
                # the manual's figure 3.3: the calibrated positions on the unit sphere
                at = np.linalg.norm(np.linalg.solve(c.S, (c.points - c.b).T).T, axis=1) - 1.0
                worst = float(100 * np.max(np.abs(at)))
                rows.append(RecoveryRow("trunk accelerometer |a| at the positions, after", 100 + worst, 100.0, worst,
                                        0.5, "%", f"{c.n_positions} positions; RMS {c.residual_before_pct:.2f} % "
                                                  f"(manual's constants) -> {c.residual_after_pct:.3f} %"))
                rows.append(RecoveryRow("trunk accelerometer |a|, worst of all orientations", 100 + err, 100.0, err,
                                        0.5, "%", "noise-free, true sensor model; extrapolates beyond the "
                                                  f"{c.n_positions} positions", counted=False))
            else:
                rows.append(RecoveryRow("trunk magnetometer |h| vs local field, worst orientation", 100 + err, 100.0,
                                        err, 0.5, "%", f"noise-free, true sensor model; {c.points.shape[0]} samples, "
                                                       f"residual RMS {c.residual_before_pct:.2f} % -> "
                                                       f"{c.residual_after_pct:.2f} % (noise included)"))
    if not trials:
        return rows
    ident = identify_axes(trials, base)
    rows.append(RecoveryRow("axis map vs tables 2.1-2.3: differences", len(ident.differences), 0, len(ident.differences),
                            0, "count", "; ".join(ident.differences) or f"{len(ident.evidence)} axes identified"))
    return rows


#: Detector settings for BROAD's calibrated float data (m/s^2). The trial is
#: turned by hand continuously (median 72 deg/s while moving, no pauses), so
#: its positions are short: the lab's tolerance, 30 counts at the manual's
#: trunk scale (about 261 counts per g, eq. 3.7), is 0.115 g = 1.13 m/s^2,
#: and positions last at least 0.035 s (10 samples at 285.7 Hz).
#:
#: The hand turns the unit about a centre about 9 cm away along its x axis,
#: so every position carries the rigid-body acceleration
#: ``dw/dt x r + w x (w x r)``, whose centripetal part always points at the
#: centre and shifts the fitted offset along x (-0.13 m/s^2 at these
#: settings; -0.02 ... -0.72 over those of :func:`broad_sensitivity`). With
#: the file's gyroscope the fit models it and fits the lever arm ``r``
#: (:func:`rigid_body_matrices`): it finds 8-12 cm along x, nearly halves
#: the residual and, at these settings, brings the radius to within 0.1 %
#: of 9.81 and the offsets to a few cm/s^2 (over the grid: offsets under
#: 0.05 m/s^2 in 12 of 20 settings, radius within 0.5 % in 18). The x offset stays the least determined
#: (standard error about 0.04 m/s^2): the hand never turned the unit's -x
#: axis up, so the fit sees that side of the sphere only near its equator.
BROAD_TOLERANCE_MS2 = 1.13
BROAD_MIN_DURATION_S = 0.035


def _read_broad_imu(path) -> tuple[np.ndarray, np.ndarray, float]:
    """BROAD's specific force (m/s^2), rate (rad/s) and sampling rate, through the benchmark's loader."""
    from gaitwatch_lib.benchmarks.broad import load_broad_trial

    trial = load_broad_trial(path)
    # the loader's gravity-positive g, back to the file's specific force in m/s^2 (same IMU axes as the gyro)
    return -trial.acc_g * STANDARD_GRAVITY_MS2, trial.gyro_rps, trial.fs_hz


def broad_accelerometer_calibration(acc_ms2, gyro_rps, fs_hz: float, *,
                                    tolerance_ms2: float = BROAD_TOLERANCE_MS2,
                                    min_duration_s: float = BROAD_MIN_DURATION_S,
                                    lever_arm: bool = True) -> EllipsoidCalibration:
    """Quasi-static detector and ellipsoid fit on a hand-held unit's accelerometer in m/s^2.

    Parameters
    ----------
    acc_ms2 : array_like, shape (n, 3)
        Specific force, m/s^2 (BROAD's ``imu_acc``).
    gyro_rps : array_like, shape (n, 3)
        Angular rate, rad/s, same axes (BROAD's ``imu_gyr``).
    fs_hz : float
        Sampling rate, Hz.
    tolerance_ms2 : float, default 1.13
        Detector tolerance, m/s^2.
    min_duration_s : float, default 0.035
        Shortest position, seconds.
    lever_arm : bool, default True
        Model the rigid-body acceleration of the hand's rotation (fits the
        lever arm); False fits the 9 parameters alone.

    Returns
    -------
    EllipsoidCalibration
        Reference radius 1 (g): ``S`` in m/s^2 per g, so its cube-root
        determinant is the sphere's radius in m/s^2.
    """
    acc = np.asarray(acc_ms2, dtype=float)
    return calibrate_trunk_accelerometer(acc, fs_hz, radius=1.0, tolerance=tolerance_ms2,
                                         min_duration_s=min_duration_s,
                                         saturated=~np.all(np.isfinite(acc), axis=1),
                                         gyro_rps=gyro_rps if lever_arm else None, reading="specific-force",
                                         unit_ms2=STANDARD_GRAVITY_MS2, core_n_sigma=None)


def evaluate_real_broad(path, *, tolerance_ms2: float = BROAD_TOLERANCE_MS2,
                        min_duration_s: float = BROAD_MIN_DURATION_S, lever_arm: bool = True,
                        gravity_ms2: float = 9.81) -> tuple[list[RecoveryRow], EllipsoidCalibration]:
    """Quasi-static detector and ellipsoid fit on a real, already calibrated accelerometer (BROAD).

    Parameters
    ----------
    path : str or Path
        A BROAD trial (HDF5: ``imu_acc`` (N, 3) m/s^2, ``imu_gyr`` (N, 3)
        rad/s, attribute ``sampling_rate``).
    tolerance_ms2 : float, default 1.13
        Detector tolerance, m/s^2.
    min_duration_s : float, default 0.035
        Shortest position, seconds.
    lever_arm : bool, default True
        See :func:`broad_accelerometer_calibration`.
    gravity_ms2 : float, default 9.81
        Local gravity the fitted radius is compared with.

    Returns
    -------
    rows : list of RecoveryRow
        Radius (within 0.5 % of ``gravity_ms2``; the note gives the fitted
        lever arm) and offsets (under 0.05 m/s^2, the unit being calibrated
        already) with their standard errors.
    calibration : EllipsoidCalibration
    """
    acc, gyr, fs = _read_broad_imu(path)
    c = broad_accelerometer_calibration(acc, gyr, fs, tolerance_ms2=tolerance_ms2,
                                        min_duration_s=min_duration_s, lever_arm=lever_arm)
    r = float(np.cbrt(np.linalg.det(c.S)))
    ev = np.linalg.eigvalsh(c.S)
    note = f"{c.n_positions} positions; semi-axes {np.round(ev, 3).tolist()}"
    if c.fit.lever_arm_m is not None:
        note += (f"; lever arm {np.round(100 * c.fit.lever_arm_m, 1).tolist()} "
                 f"+- {np.round(100 * c.fit.lever_arm_se_m, 1).tolist()} cm")
    rows = [RecoveryRow("BROAD accelerometer sphere radius (m/s^2)", r, gravity_ms2, 100 * (r / gravity_ms2 - 1),
                        0.5, "%", note)]
    for i, ax in enumerate("xyz"):
        rows.append(RecoveryRow(f"BROAD accelerometer offset {ax} (m/s^2)", c.b[i], 0.0, c.b[i], 0.05, "m/s^2",
                                f"standard error {c.fit.b_se[i]:.3f}"))
    return rows, c


def broad_sensitivity(path, *, tolerances_ms2=(0.7, 1.0, 1.13, 1.5),
                      durations_s=(0.025, 0.035, 0.05, 0.07, 0.1)) -> list[dict]:
    """The BROAD offsets over a grid of detector settings, with and without the lever arm.

    Parameters
    ----------
    path : str or Path
        A BROAD trial.
    tolerances_ms2, durations_s : sequence of float
        Detector tolerances (m/s^2) and shortest positions (s).

    Returns
    -------
    list of dict
        One per setting and model: ``tolerance_ms2``, ``min_duration_s``,
        ``lever_arm`` (bool), ``n_positions``, ``radius_ms2``, ``b`` (3),
        ``b_se`` (3), ``max_abs_offset_ms2`` and ``error`` (the message when
        the fit failed, else None).
    """
    acc, gyr, fs = _read_broad_imu(path)
    out = []
    for tol in tolerances_ms2:
        for dur in durations_s:
            for lever in (False, True):
                row = {"tolerance_ms2": float(tol), "min_duration_s": float(dur), "lever_arm": lever,
                       "n_positions": 0, "radius_ms2": float("nan"), "b": [float("nan")] * 3,
                       "b_se": [float("nan")] * 3, "max_abs_offset_ms2": float("nan"), "error": None}
                try:
                    c = broad_accelerometer_calibration(acc, gyr, fs, tolerance_ms2=tol, min_duration_s=dur,
                                                        lever_arm=lever)
                except (CalibrationError, ValueError) as e:
                    row["error"] = str(e)
                else:
                    row.update(n_positions=c.n_positions, radius_ms2=float(np.cbrt(np.linalg.det(c.S))),
                               b=c.b.tolist(), b_se=c.fit.b_se.tolist(),
                               max_abs_offset_ms2=float(np.max(np.abs(c.b))))
                out.append(row)
    return out


def format_sensitivity(rows: Sequence[dict]) -> str:
    """:func:`broad_sensitivity` as a table, the 9-parameter fit beside the one with the lever arm."""
    lines = [f"{'tol m/s2':>8} {'min s':>6} | {'9 parameters: n':>15} {'radius':>7} {'b_x':>7} {'b_y':>7} "
             f"{'b_z':>7} {'max':>6} | {'+ lever arm: n':>14} {'radius':>7} {'b_x':>7} {'b_y':>7} {'b_z':>7} "
             f"{'max':>6} {'se_x':>5}"]
    counts = {False: [0, 0, 0], True: [0, 0, 0]}
    by = {}
    for r in rows:
        by.setdefault((r["tolerance_ms2"], r["min_duration_s"]), {})[r["lever_arm"]] = r
    for (tol, dur), pair in by.items():
        cells = []
        for lever in (False, True):
            r = pair.get(lever)
            if r is None or r["error"] is not None:
                cells.append(f"{'fit failed':>{53 if not lever else 52}}")
                continue
            counts[lever][1] += 1
            counts[lever][0] += r["max_abs_offset_ms2"] < 0.05
            counts[lever][2] += abs(r["radius_ms2"] / 9.81 - 1) <= 0.005
            b = r["b"]
            cell = (f"{r['n_positions']:>{15 if not lever else 14}d} {r['radius_ms2']:7.3f} {b[0]:+7.3f} "
                    f"{b[1]:+7.3f} {b[2]:+7.3f} {r['max_abs_offset_ms2']:6.3f}")
            if lever:
                cell += f" {r['b_se'][0]:5.3f}"
            cells.append(cell)
        lines.append(f"{tol:8.3g} {dur:6.3f} | " + " | ".join(cells))
    lines.append(f"largest offset under 0.05 m/s^2: 9 parameters {counts[False][0]} of {counts[False][1]} "
                 f"settings, with the lever arm {counts[True][0]} of {counts[True][1]}; radius within 0.5 % of "
                 f"9.81: {counts[False][2]} and {counts[True][2]}")
    return "\n".join(lines)


def format_rows(rows: Sequence[RecoveryRow]) -> str:
    """The rows as an aligned text table (recovered, true, error, tolerance, ok, note)."""
    lines = [f"{'quantity':<52} {'recovered':>13} {'true':>13} {'error':>9} {'tol':>6} {'unit':<6} ok   note"]
    for r in rows:
        verdict = ("yes" if r.ok else "NO ") if r.counted else ("(ok)" if r.ok else "(no)")
        lines.append(f"{r.quantity:<52} {r.recovered:>13.6g} {r.true:>13.6g} {r.error:>+9.3f} {r.tolerance:>6g} "
                     f"{r.unit:<6} {verdict:<4} {r.note}")
    counted = [r for r in rows if r.counted]
    lines.append(f"{sum(r.ok for r in counted)} of {len(counted)} within tolerance"
                 + (f" ({len(rows) - len(counted)} informative rows in parentheses)" if len(counted) < len(rows) else ""))
    return "\n".join(lines)


def parse_seeds(text: str) -> list[int]:
    """``"1-10"``, ``"3,7,9"`` or ``"1-5,20131210"`` as a list of seeds."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            a, _, b = part.partition("-")
            lo, hi = int(a), int(b if b else a)   # int() refuses "" and signs inside
            if (b == "" and "-" in part) or lo < 0 or hi < lo:
                raise ValueError
            seeds.extend(range(lo, hi + 1))
        except ValueError:
            raise ValueError(f"seeds={text!r}: {part!r} is not a seed (>= 0) or a range A-B with "
                             "0 <= A <= B") from None
    return seeds


def _evaluate_seed(args) -> list[RecoveryRow]:
    seed, noise, gyro_lab = args
    return evaluate_simulated_calibration(seed, noise, gyro_lab=gyro_lab)


def evaluate_seeds(seeds: Sequence[int], noise_scale: float = 1.0,
                   processes: int | None = None, gyro_lab: bool = False) -> dict[int, list[RecoveryRow]]:
    """:func:`evaluate_simulated_calibration` for several seeds (in parallel processes).

    Returns
    -------
    dict
        seed -> its rows, in the order of ``seeds``.
    """
    import os
    from concurrent.futures import ProcessPoolExecutor

    seeds = [int(s) for s in seeds]
    n = max(1, min(len(seeds), processes or os.cpu_count() or 1))
    if n == 1:
        return {s: _evaluate_seed((s, noise_scale, gyro_lab)) for s in seeds}
    with ProcessPoolExecutor(n) as ex:
        results = list(ex.map(_evaluate_seed, [(s, float(noise_scale), bool(gyro_lab)) for s in seeds]))
    return dict(zip(seeds, results))


def format_seed_summary(by_seed: dict[int, list[RecoveryRow]]) -> str:
    """One line per row of :func:`evaluate_simulated_calibration` over seeds.

    Per row: the worst error and its seed, the RMS error over the seeds,
    the mean of the calibration's own standard error where it gives one
    (an honest standard error is close to the RMS error), and how many
    seeds are within tolerance; for biases and centres also the worst error
    against what the samples used can reveal at best (true value plus the
    mean of the sensor's noise over them), which separates the estimator's
    error from the noise's.
    """
    seeds = list(by_seed)
    names = [r.quantity for r in by_seed[seeds[0]]]
    lines = [f"{'quantity':<52} {'tol':>6} {'unit':<6} {'worst error':>11} {'(seed)':>10} {'RMS error':>9} "
             f"{'mean s.e.':>9} {'within':>8} | vs recording: {'RMS':>6} {'worst':>7} {'within':>6}"]
    for i, name in enumerate(names):
        rows = [by_seed[s][i] for s in seeds]
        worst = max(range(len(rows)), key=lambda k: abs(rows[k].error))
        n_ok = sum(r.ok for r in rows)
        rms = float(np.sqrt(np.mean([r.error ** 2 for r in rows])))
        se = [r.standard_error for r in rows if np.isfinite(r.standard_error)]
        se_txt = f"{np.mean(se):9.3f}" if se else f"{'':9}"
        rec = [r.error_vs_recording for r in rows if np.isfinite(r.error_vs_recording)]
        rec_txt = ""
        if rec:
            w = max(rec, key=abs)
            rec_txt = (f" | {'':13} {np.sqrt(np.mean(np.square(rec))):6.3f} {w:>+7.3f} "
                       f"{sum(abs(e) <= rows[0].tolerance for e in rec):>3}/{len(rec):<3}")
        tag = "" if rows[0].counted else " (informative)"
        lines.append(f"{name:<52} {rows[0].tolerance:>6g} {rows[0].unit:<6} {rows[worst].error:>+11.3f} "
                     f"{seeds[worst]:>10} {rms:9.3f} {se_txt} {n_ok:>4}/{len(rows):<3}{rec_txt}{tag}")
    all_ok = [s for s in seeds if all(r.ok for r in by_seed[s] if r.counted)]
    failing = {s: [r.quantity for r in by_seed[s] if r.counted and not r.ok] for s in seeds if s not in all_ok}
    lines.append(f"seeds with every counted row within tolerance: {len(all_ok)} of {len(seeds)}"
                 + "".join(f"\n  seed {s}: {', '.join(q)}" for s, q in failing.items()))
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m gaitwatch_lib.calibration.sensors``: recovered vs true constants on the simulated study.

    Options: ``--study STUDY.toml`` (its seed; default the default study),
    ``--seed N`` (overrides), ``--noise-scale X`` (default the study's, 1),
    ``--seeds 1-10`` (several seeds in parallel processes: per row the worst
    error and how many seeds are within tolerance; no BROAD lines),
    ``--no-real`` (skip the BROAD real-data lines, which need ``../shared``),
    ``--broad-sensitivity`` (only the BROAD offsets over a grid of detector
    settings, with and without the lever arm: :func:`broad_sensitivity`).
    Exit status 0 when every counted row (simulated and BROAD with the lever
    arm) is within tolerance, 1 otherwise.
    """
    import argparse
    import sys

    from gaitwatch_lib.paths import default_study_manifest, shared_dir

    ap = argparse.ArgumentParser(prog="python -m gaitwatch_lib.calibration.sensors",
                                 description="Recovered vs true calibration constants on the simulated study")
    ap.add_argument("--study", default=None, help="study manifest (default: the default study)")
    ap.add_argument("--seed", type=int, help="simulation seed (default: the study's)")
    ap.add_argument("--noise-scale", type=float, help="sensor noise multiplier (default: the study's)")
    ap.add_argument("--seeds", help="several seeds, e.g. 1-10 or 3,7,20131210: a summary per row (worst error, "
                                    "how many seeds within tolerance) instead of the full table")
    ap.add_argument("--gyro-lab", action="store_true",
                    help="gyroscopes by the lab's procedure (bias = mode of the static period, one bias for every "
                         "turn), for comparison with the default")
    ap.add_argument("--no-real", action="store_true", help="skip the real-data (BROAD) line")
    ap.add_argument("--broad-sensitivity", action="store_true",
                    help="only the BROAD offsets over a grid of detector settings, the 9-parameter fit beside "
                         "the fit with the lever arm")
    args = ap.parse_args(argv)
    broad = shared_dir() / "data" / "real" / "broad" / "02_undisturbed_slow_rotation_B.hdf5"
    if args.broad_sensitivity:
        if not broad.exists():
            print(f"{broad}: not present", file=sys.stderr)
            return 2
        print(f"Real data: {broad.name} (already calibrated, m/s^2): offsets over detector settings")
        print(format_sensitivity(broad_sensitivity(broad)))
        return 0
    seed, noise = args.seed, args.noise_scale
    if seed is None or noise is None:
        from gaitwatch_lib.study_manifest import load_study

        st = load_study(args.study or default_study_manifest())
        seed = st.simulation.seed if seed is None else seed
        noise = st.simulation.noise_scale if noise is None else noise
    if args.seeds:
        by_seed = evaluate_seeds(parse_seeds(args.seeds), float(noise), gyro_lab=args.gyro_lab)
        print(f"Simulated study, seeds {args.seeds}, noise scale {noise:g}: recovered vs TRUE constants")
        print(format_seed_summary(by_seed))
        return 0 if all(r.ok for rows in by_seed.values() for r in rows if r.counted) else 1
    rows = evaluate_simulated_calibration(int(seed), float(noise), gyro_lab=args.gyro_lab)
    print(f"Simulated study, seed {seed}, noise scale {noise:g}: recovered vs TRUE constants")
    print(format_rows(rows))
    ok = all(r.ok for r in rows if r.counted)
    if not args.no_real:
        if broad.exists():
            real, _ = evaluate_real_broad(broad)
            print(f"\nReal data: {broad.name} (already calibrated, m/s^2), detector tolerance "
                  f"{BROAD_TOLERANCE_MS2:g} m/s^2, positions >= {BROAD_MIN_DURATION_S:g} s, rigid-body "
                  "acceleration of the hand's rotation modelled (lever arm fitted)")
            print(format_rows(real))
            ok = ok and all(r.ok for r in real if r.counted)
            plain, _ = evaluate_real_broad(broad, lever_arm=False)
            print("\nThe same without the rigid-body term (9 parameters only), for comparison:")
            print(format_rows(plain))
        else:
            print(f"\nReal data: {broad} not present; line skipped")
    return 0 if ok else 1


if __name__ == "__main__":
    import sys

    sys.exit(main())
