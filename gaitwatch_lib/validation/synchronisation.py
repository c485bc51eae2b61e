"""Putting GaitWatch and Qualisys on one time axis, from the signals alone.

The protocol starts the GaitWatch first, then the Qualisys capture, and the
two systems have their own clocks (the GaitWatch's real-time clock, the QTM
PC's clock). The lab clicked the first extremum of each signal and then
treated both streams as 200 Hz, sample for sample (``docs/qualisys.md``,
"Synchronisation"; ``docs/lab-code-defects.md``, D13 and D14). Here the
relation between the clocks is estimated from the data:

.. math:: t_{GW} = t_0 + (1 + \\delta)\\, t_{QS}

with :math:`t_0` the offset (GaitWatch time of the capture's first frame, s)
and :math:`\\delta` the drift of the Qualisys clock (reported in ppm). The
evidence is the GaitWatch gyroscope rate :math:`\\omega_s` of every leg
segment :math:`s` against the time derivative :math:`\\dot\\theta_s` of the
same segment's marker pitch (rate is what a gyroscope measures directly, so
no filter or accelerometer error enters). Angles and rates follow
:mod:`gaitwatch_lib.conventions`.

Motion. A sample is *moving* when some segment's pitch (the marker pitch;
for the GaitWatch, the integrated rate) has a standard deviation above
``min_motion_deg`` over the centred ``motion_window_s`` around it. Quiet
standing fits every offset equally, so only motion is evidence.

1. coarse offset: the peak of the normalised cross-correlation, averaged
   over the segments, of the two rates on the GaitWatch sample grid, each
   set to zero where its own recording is quiet (so that sensor noise during
   standing neither adds chance correlation nor dilutes the motion):

   .. math:: \\rho(\\ell) = \\frac{1}{S}\\sum_s \\frac{\\sum_i \\omega_s[\\ell+i]\\,\\dot\\theta_s[i]}
             {\\sqrt{\\sum_i \\omega_s[\\ell+i]^2 \\sum_i \\dot\\theta_s[i]^2}}

   over the lags whose overlap is at least ``min(capture, max(min_overlap_s,
   capture / 2))``. With ``header_offset_s`` (the capture's start minus the
   GaitWatch start by the two files' clocks) the peak is searched only within
   ``header_offset_s +- header_tolerance_s``: the two clocks are set by hand
   and may disagree by seconds, so the header bounds the search but is never
   the answer.
2. fine offset and drift: non-linear least squares, in the angle domain, of
   the integrated GaitWatch rate against the marker pitch resampled through
   the clock model,

   .. math:: \\min_{t_0, \\delta, \\tau_s} \\sum_s \\sum_k \\Big(\\int \\omega_s\\,dt\\,(t_k)
             - g_s\\,\\theta_s\\big(\\tfrac{t_k - t_0 - \\tau_s}{1 + \\delta}\\big) - B_s(t_k)\\Big)^2,

   with one gain :math:`g_s`, a slow cubic B-spline baseline :math:`B_s` (the
   integration's drift) and a nuisance lag :math:`\\tau_s` (mean zero) per
   segment; the linear parts are solved exactly at each step (variable
   projection), started at the coarse offset. The drift and its standard
   error are then taken from the offsets of short windows
   (:mod:`gaitwatch_lib.validation.clock_drift`): the overlap is cut into
   windows of about ``drift_window_s`` (3 s), and in each window with motion
   in both recordings over at least half of it, each moving segment's offset
   is fitted alone (drift and nuisance lags held at the fit); the weighted
   regression of these offsets on time, with one intercept per segment (a
   segment's constant lag cannot pose as drift when the segments move at
   different times), has the drift as its slope (plus the held drift), and
   its standard error from the offsets' scatter about the line. The angle
   fit's own Jacobian standard error is not used: its residuals are
   dominated by slowly varying model mismatch (soft tissue, cross-coupling
   of the gyroscope and the pitch in turns), which no correction for
   autocorrelation makes honest (it gave 30-600 ppm on lab trials whose drift
   it had within 15 ppm), while the windows see that mismatch as their
   disagreement. Calibration on simulated lab studies (seeds 2-4, 21 trials
   with at least four windows): the error over the standard error had an RMS
   of 0.77, all 21 within 2 (at 2-s windows 1.24 with 4 beyond 2; at 4-s
   windows 0.77, the standard errors larger); the angle fit's value over the
   same standard error, an RMS of 1.55 (4 beyond 2), so the windows' slope is
   the value too. The offset is then refitted with one common shift at the
   chosen drift.
3. the drift rule. Over a capture of length :math:`T`, a drift
   :math:`\\delta` moves the capture's end by :math:`\\delta T` (50 ppm over
   20 s: 1 ms, a fifth of a GaitWatch sample), so drift is measurable only
   over long stretches of motion. It is estimated only when the overlap has
   at least ``min_motion_for_drift_s`` of motion in both recordings (spread
   over the trial: the lever arm :math:`\\sqrt{12}\\,\\mathrm{SD}(t)` of the
   moving samples is at least their total duration) and the standard error
   is at most ``max_drift_se_ppm`` (10 ppm); otherwise the drift is FIXED at 0
   (``drift_constrained=False``, ``drift_note`` says why). An estimated
   :math:`|\\delta|` above ``max_drift_ppm`` is refused: quartz clocks drift
   by tens of ppm, so such a value means a wrong match or a wrong frame rate.
4. evidence: the correlation at the solution (over the moving samples) and
   the offsets found in windows (at least 2 s each) along the overlap.

Refusals (:class:`~gaitwatch_lib.errors.SynchronisationError`, with
``evidence`` holding the cross-correlation curve once it is computed): no
common segment; no motion in a recording; no lag in the search with enough
overlap; anti-correlated rates (a sign or frame error); a weak peak (saying
so when a strong one lies outside the header's bound); an ambiguous peak; an
overlap at the solution shorter than ``min(min_overlap_s, capture)``; an
implausible drift; one recording moving while the other stands still for
more than ``max_motion_mismatch_s``; a correlation below ``min_correlation``; no window along
the overlap with motion in both recordings; windows that disagree with one
offset and drift.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.integrate
import scipy.interpolate
import scipy.optimize
import scipy.signal

from gaitwatch_lib import _checks
from gaitwatch_lib.errors import SynchronisationError
from gaitwatch_lib.validation.clock_drift import drift_from_windows


@dataclass(frozen=True)
class SyncResult:
    """The clock relation ``t_gw = offset_s + (1 + drift_ppm * 1e-6) * t_qs`` and its evidence.

    Attributes
    ----------
    offset_s : float
        GaitWatch time of the Qualisys capture's first frame (s).
    drift_ppm : float
        Qualisys clock drift relative to the GaitWatch clock (parts per
        million); exactly 0 when ``drift_constrained`` is False.
    correlation : float
        Correlation of the integrated GaitWatch rate and the marker pitch
        after alignment, pooled over the segments, over the moving samples.
    segment_correlation : dict
        Per segment.
    coarse_offset_s : float
        The cross-correlation peak (step 1).
    window_offsets : list of (t_gw_s, offset_s, correlation)
        Offsets found in windows along the trial (evidence of the drift).
    segments : tuple of str
        The segments that contributed.
    peak_margin : float
        How much the cross-correlation peak exceeds the best other peak
        (relative): small values mean a nearly periodic, ambiguous match.
    drift_se_ppm : float
        Standard error of the freely fitted drift (ppm), from the scatter of
        window offsets about their line (inf with fewer than four windows);
        also when the drift is then fixed, where it says how little the trial
        constrains it.
    drift_constrained : bool
        True when ``drift_ppm`` is estimated, False when it is fixed at 0.
    motion_s : float
        Seconds of the overlap with motion in both recordings.
    drift_note : str
        How the drift was obtained (and why it was fixed, when it was).
    overlap_s : float
        Length of the overlap of the two recordings at the solution (s).
    search_s : tuple of float
        The offsets searched in step 1 (s): ``(low, high)``.
    search_note : str
        How the search interval was chosen (the header's bound or not).
    motion_mismatch_s : float
        Seconds of the overlap where one recording clearly moves and the
        other is clearly still (0 for recordings of the same motion).
    """

    offset_s: float
    drift_ppm: float
    correlation: float
    segment_correlation: dict = field(default_factory=dict)
    coarse_offset_s: float = float("nan")
    window_offsets: list = field(default_factory=list)
    segments: tuple = ()
    peak_margin: float = float("nan")
    segment_shift_s: dict = field(default_factory=dict)  #: per-segment lag (s, mean zero) fitted as a nuisance
    xcorr_lag_s: np.ndarray = field(default=None, repr=False)  #: lags of the coarse search (s)
    xcorr: np.ndarray = field(default=None, repr=False)  #: pooled normalised cross-correlation at those lags
    drift_se_ppm: float = float("nan")
    drift_constrained: bool = True
    motion_s: float = float("nan")
    drift_note: str = ""
    overlap_s: float = float("nan")
    search_s: tuple = ()
    search_note: str = ""
    motion_mismatch_s: float = float("nan")

    def to_gaitwatch_time(self, t_qs):
        return self.offset_s + (1.0 + self.drift_ppm * 1e-6) * np.asarray(t_qs, dtype=float)

    def to_qualisys_time(self, t_gw):
        return (np.asarray(t_gw, dtype=float) - self.offset_s) / (1.0 + self.drift_ppm * 1e-6)

    def resample(self, t_qs, values, t_gw, max_gap_s: float = 0.05):
        """Values sampled on the Qualisys clock, at GaitWatch times (linear; NaN outside and in gaps).

        A GaitWatch sample is NaN when either neighbouring Qualisys frame is
        NaN or when it falls outside the capture.
        """
        return resample_onto(self.to_gaitwatch_time(t_qs), values, t_gw)

    def summary(self) -> dict:
        return {"offset_s": self.offset_s, "drift_ppm": self.drift_ppm, "drift_se_ppm": self.drift_se_ppm,
                "drift_constrained": self.drift_constrained, "motion_s": self.motion_s,
                "correlation": self.correlation, "segments": list(self.segments)}


def resample_onto(t_src, values, t_dst):
    """Linear interpolation of ``values(t_src)`` at ``t_dst``; NaN outside ``t_src`` and next to NaN."""
    t_src = np.asarray(t_src, dtype=float)
    v = np.asarray(values, dtype=float)
    t_dst = np.asarray(t_dst, dtype=float)
    out = np.full(t_dst.shape, np.nan)
    if t_src.size < 2:
        return out
    i = np.searchsorted(t_src, t_dst, side="right") - 1
    ok = (i >= 0) & (i < t_src.size - 1)
    i = np.clip(i, 0, t_src.size - 2)
    w = (t_dst - t_src[i]) / (t_src[i + 1] - t_src[i])
    val = v[i] * (1 - w) + v[i + 1] * w  # NaN propagates from either neighbour
    out[ok] = val[ok]
    return out


def marker_rate_dps(pitch_deg, rate_hz: float, window_s: float = 0.05):
    """Time derivative of a marker pitch (deg/s) by a Savitzky-Golay filter; NaN kept NaN."""
    p = np.asarray(pitch_deg, dtype=float)
    good = np.isfinite(p)
    if good.sum() < 5:
        return np.full(p.shape, np.nan)
    idx = np.arange(p.size)
    filled = np.interp(idx, idx[good], p[good])
    win = max(5, int(round(window_s * rate_hz)) | 1)
    d = scipy.signal.savgol_filter(filled, win, 2, deriv=1, delta=1.0 / rate_hz)
    d[~good] = np.nan
    return d


def _lowpass(x, fs, cutoff_hz):
    if cutoff_hz is None or cutoff_hz >= 0.45 * fs:
        return x
    sos = scipy.signal.butter(4, cutoff_hz, fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


def _normalise(x):
    x = x - np.nanmean(x)
    s = np.nanstd(x)
    return x / s if s > 0 else x


def _moving_sd(x, n: int):
    """Standard deviation of ``x`` over a centred window of ``n`` samples (shorter at the ends)."""
    x = np.asarray(x, dtype=float)
    x = x - x.mean()
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    i = np.arange(x.size)
    lo, hi = np.clip(i - n // 2, 0, x.size), np.clip(i + n - n // 2, 0, x.size)
    m = (hi - lo).astype(float)
    mean = (c1[hi] - c1[lo]) / m
    return np.sqrt(np.maximum((c2[hi] - c2[lo]) / m - mean * mean, 0.0))


def _lag_overlap(n_g: int, n_q: int, lags):
    """Samples of overlap of ``q`` (first sample at ``g[lag]``) with ``g``, per lag."""
    return np.clip(np.minimum(n_q, n_g - lags) - np.maximum(0, -lags), 0, None)


def _normalised_xcorr(g, q, lags, min_overlap: int = 2):
    """Normalised cross-correlation of ``g`` and ``q`` at integer ``lags`` (q's first sample at g[lag]).

    Each value is ``sum g[lag + i] q[i] / sqrt(sum g[lag + i]^2 sum q[i]^2)`` over the overlap,
    so it lies in [-1, 1] whatever the overlap; lags overlapping by fewer than
    ``min_overlap`` samples, or where either signal is zero all along the
    overlap, get 0.
    """
    full = scipy.signal.correlate(g, q, mode="full", method="fft")
    cg = np.concatenate([[0.0], np.cumsum(g * g)])
    cq = np.concatenate([[0.0], np.cumsum(q * q)])
    i0 = np.maximum(0, -lags)
    i1 = np.minimum(q.size, g.size - lags)
    ok = i1 - i0 >= max(2, min_overlap)
    i0, i1 = np.where(ok, i0, 0), np.where(ok, i1, 0)
    eg = cg[np.clip(lags + i1, 0, g.size)] - cg[np.clip(lags + i0, 0, g.size)]
    eq = cq[i1] - cq[i0]
    ok &= (eg > 1e-12 * max(cg[-1], 1e-300)) & (eq > 1e-12 * max(cq[-1], 1e-300))
    out = np.zeros(lags.size)
    out[ok] = full[q.size - 1 + lags[ok]] / np.sqrt(eg[ok] * eq[ok])
    return np.clip(out, -1.0, 1.0)


def _window_edges(t_start, t_end, n_windows, min_window_s=2.0):
    """Edges of up to ``n_windows`` equal windows along [t_start, t_end], each at least ``min_window_s``."""
    n = int(max(1, min(n_windows, (t_end - t_start) // min_window_s)))
    return np.linspace(t_start, t_end, n + 1)


class _AngleModel:
    """The angle-domain model of step 2: integrated GaitWatch rate against marker pitch through the clock.

    The gain and a slow B-spline baseline per segment (the integration's drift,
    knots every ``baseline_knot_s``) enter linearly and are solved exactly at
    each evaluation (variable projection).
    """

    def __init__(self, segs, ga, q_ang, q_ok, t_gw, t_q, fs_qs_hz, baseline_knot_s):
        self.segs, self.ga, self.t_gw, self.fs_qs_hz = list(segs), ga, t_gw, fs_qs_hz
        self.dur_q = t_q[-1]
        self.q = {s: (scipy.interpolate.CubicSpline(t_q, q_ang[s]), q_ok[s]) for s in segs}
        knots = np.arange(0.0, t_gw[-1] + baseline_knot_s, baseline_knot_s)
        tk = np.concatenate([[knots[0]] * 3, knots, [knots[-1]] * 3])
        self.basis = scipy.interpolate.BSpline.design_matrix(np.clip(t_gw, knots[0], knots[-1]), tk, 3).toarray()

    def model_q(self, s, tq):
        sp, ok = self.q[s]
        v = sp(tq)
        kq = np.clip(np.rint(tq * self.fs_qs_hz).astype(int), 0, ok.size - 1)
        v[(tq < 0) | (tq > self.dur_q) | ~ok[kq]] = np.nan
        return v

    def fit(self, off, drift_ppm, sel=slice(None), shifts=None, only=None):
        """Per segment: (residual, marker model, valid mask, gain, number of linear parameters).

        ``shifts``: per-segment constant time shifts (s, mean zero) on top of the common offset;
        ``only``: the one segment to fit (default every segment).
        """
        out = {}
        B = self.basis[sel]
        for j, s in enumerate(self.segs):
            if only is not None and s != only:
                continue
            sh = 0.0 if shifts is None else shifts[j]
            m = self.model_q(s, (self.t_gw[sel] - off - sh) / (1 + drift_ppm * 1e-6))
            ok = np.isfinite(m)
            r = np.zeros(m.size)
            if ok.sum() > B.shape[1] + 10:
                cols = B[ok][:, B[ok].any(axis=0)]
                X = np.column_stack([m[ok], cols])
                XtX = X.T @ X  # normal equations: X is tall (samples x ~15) and well conditioned
                y = self.ga[s][sel][ok]
                coef = np.linalg.solve(XtX + 1e-9 * np.trace(XtX) / XtX.shape[0] * np.eye(XtX.shape[0]), X.T @ y)
                r[ok] = y - X @ coef
                out[s] = (r, m, ok, coef[0], X.shape[1])
            else:
                out[s] = (r, m, np.zeros(m.size, bool), np.nan, 0)
        return out

    def shifts(self, extra):
        """Per-segment shifts with mean zero (the common offset carries the mean); None for one segment."""
        if len(self.segs) < 2:
            return None
        e = np.concatenate([[0.0], extra])
        return e - e.mean()

    def residuals(self, theta, sel=slice(None), drift_fixed=None, shifts=None):
        d = theta[1] if drift_fixed is None else drift_fixed
        sh = self.shifts(theta[2:]) if drift_fixed is None and len(theta) > 2 else shifts
        return np.concatenate([v[0] for v in self.fit(theta[0], d, sel, sh).values()])


def _search_interval(header_offset_s, header_tolerance_s, max_offset_s):
    """(low, high, note) of the coarse search: the header's bound when given and plausible."""
    if header_offset_s is None:
        return -max_offset_s, max_offset_s, f"no header offset: searched +-max_offset_s={max_offset_s:g} s"
    h = _checks._as_float("header_offset_s", header_offset_s, "a number of seconds or None")
    if not np.isfinite(h) or abs(h) > max_offset_s:
        return (-max_offset_s, max_offset_s,
                f"header offset {h!r} s ignored (beyond max_offset_s={max_offset_s:g} s: a clock not set?); "
                f"searched +-{max_offset_s:g} s")
    return (h - header_tolerance_s, h + header_tolerance_s,
            f"searched the header offset {h:.3f} s +- header_tolerance_s={header_tolerance_s:g} s (the GaitWatch "
            "RTC and the QTM PC clock may disagree by seconds)")


def estimate_sync(gw_rate_dps: dict, fs_gw_hz: float, qs_pitch_deg: dict, fs_qs_hz: float, *,
                  max_offset_s: float = 30.0, min_correlation: float = 0.8, cutoff_hz: float = 8.0,
                  n_windows: int = 4, window_tolerance_s: float | None = None,
                  min_peak_margin: float = 0.01, baseline_knot_s: float = 3.0, min_motion_deg: float = 2.0,
                  window_search_s: float = 0.05, header_offset_s: float | None = None,
                  header_tolerance_s: float = 5.0, min_overlap_s: float = 5.0,
                  min_motion_for_drift_s: float = 20.0, max_drift_ppm: float = 200.0,
                  max_drift_se_ppm: float = 10.0, motion_window_s: float = 1.0,
                  max_motion_mismatch_s: float = 0.5, drift_window_s: float = 3.0) -> SyncResult:
    """Estimate the clock offset and drift from gyroscope rates and marker pitches.

    The steps, the drift rule and the refusals are those of the module's
    docstring (:mod:`gaitwatch_lib.validation.synchronisation`); rates and
    angles follow :mod:`gaitwatch_lib.conventions`.

    Parameters
    ----------
    gw_rate_dps : dict segment -> ndarray (n,)
        GaitWatch gyroscope Y rate (deg/s, calibrated) of each leg segment,
        sampled at ``fs_gw_hz`` from t = 0.
    fs_gw_hz : float
        GaitWatch sampling rate (Hz).
    qs_pitch_deg : dict segment -> ndarray (m,)
        Marker pitch (deg) of the same segments on the Qualisys frames
        (t_qs = k / fs_qs_hz), NaN in gaps.
    fs_qs_hz : float
        The capture's nominal frame rate (Hz).
    max_offset_s : float, default 30
        Largest |offset| searched without a header bound (s).
    min_correlation : float, default 0.8
        Below this pooled correlation after alignment the synchronisation is
        refused (and below half of it, the cross-correlation peak).
    cutoff_hz : float, default 8
        Both signals are low-pass filtered (zero phase) before comparison (Hz).
    n_windows : int, default 4
        Windows of evidence along the overlap (fewer when the overlap is
        shorter than 2 s per window).
    window_tolerance_s : float, optional
        Largest disagreement allowed between a window's offset and the
        model (s); default 2 GaitWatch samples.
    min_peak_margin : float, default 0.01
        The cross-correlation peak must exceed every other peak (more than
        0.25 s away) in the search by this fraction, else the offset is
        ambiguous (a strictly periodic motion fits at every period).
    baseline_knot_s : float, default 3.0
        Knot spacing of the per-segment B-spline baseline that absorbs the
        integrated gyroscope's drift in the angle-domain fit (s).
    min_motion_deg : float, default 2.0
        Motion criterion: a sample moves when some segment's pitch has an SD
        above this (deg) over ``motion_window_s`` around it.
    window_search_s : float, default 0.05
        Each window's offset is searched within this distance of the fit (s).
    header_offset_s : float or None, default None
        The capture's start minus the GaitWatch start by the two files' own
        clocks (s): ``MarkerData.timestamp`` (QTM PC) minus the recording
        header's ``start`` (GaitWatch RTC). When given and within
        ``max_offset_s``, the coarse search covers only
        ``header_offset_s +- header_tolerance_s``; otherwise it is ignored
        (``search_note`` says so).
    header_tolerance_s : float, default 5.0
        How far the two clocks may disagree (s): they are set by hand, so
        they differ by seconds, and the header only bounds the search.
    min_overlap_s : float, default 5.0
        Shortest overlap of the recordings at the solution (s), or the whole
        capture when it is shorter.
    min_motion_for_drift_s : float, default 20.0
        The drift is estimated only with at least this much motion in both
        recordings along the overlap (s); otherwise it is fixed at 0.
    max_drift_ppm : float, default 200.0
        Largest plausible |drift| (ppm; quartz clocks drift by tens of ppm).
        An estimated drift beyond it is refused.
    max_drift_se_ppm : float, default 10.0
        A drift whose standard error exceeds this (ppm) is not trusted: it is
        fixed at 0 and flagged. At 10 ppm an estimated drift's 95 % interval
        is within about +-20 ppm; at 20 ppm (the default until the default
        study had 30 trials) a trial with 22.7 s of motion and a standard
        error of 16.6 ppm kept a drift 25.9 ppm from the truth.
    motion_window_s : float, default 1.0
        Window of the motion criterion (s); a window of evidence needs this
        much motion in both recordings.
    max_motion_mismatch_s : float, default 0.5
        Longest part of the overlap (s) where one recording clearly moves
        (pitch SD above twice ``min_motion_deg``) while the other is clearly
        still (below half of it); more is refused (the recordings do not show
        the same motion at the offset found). Both are the largest SD over the
        segments that have a marker pitch at that time: a moving leg whose
        markers are lost for a moment is not taken for one standing still.
    drift_window_s : float, default 3.0
        Length of the windows whose offsets give the drift and its standard
        error (s; :func:`~gaitwatch_lib.validation.clock_drift.drift_from_windows`).

    Returns
    -------
    SyncResult

    Raises
    ------
    SynchronisationError
        See the module's list of refusals; ``evidence`` holds the
        cross-correlation curve (``lag_s``, ``xcorr``), its peak
        (``best_offset_s``, ``best_correlation``), ``reason`` and, where
        reached, the fitted numbers.
    ValueError
        A sampling rate or a parameter is not a finite positive number.

    Examples
    --------
    >>> import numpy as np
    >>> t_gw = np.arange(0, 40, 1 / 200)
    >>> f = lambda t: np.clip(t - 5, 0, 1) * 20 * np.sin(2 * np.pi * (0.9 * t + 0.01 * t ** 2))
    >>> t_qs = np.arange(0, 30, 1 / 100)
    >>> gw = {"left_shank": np.gradient(f(t_gw), t_gw)}
    >>> qs = {"left_shank": f(2.5 + t_qs)}
    >>> r = estimate_sync(gw, 200.0, qs, 100.0, header_offset_s=3.0)
    >>> print(f"{r.offset_s:.3f} s, drift constrained: {r.drift_constrained}")
    2.500 s, drift constrained: True
    """
    _checks.sampling_rate("fs_gw_hz", fs_gw_hz)
    _checks.sampling_rate("fs_qs_hz", fs_qs_hz)
    for name, v in (("max_offset_s", max_offset_s), ("header_tolerance_s", header_tolerance_s),
                    ("min_overlap_s", min_overlap_s), ("max_drift_ppm", max_drift_ppm),
                    ("max_drift_se_ppm", max_drift_se_ppm), ("motion_window_s", motion_window_s),
                    ("max_motion_mismatch_s", max_motion_mismatch_s)):
        _checks.positive(name, v)
    _checks.nonnegative("min_motion_for_drift_s", min_motion_for_drift_s)
    segs = [s for s in gw_rate_dps if s in qs_pitch_deg]
    if not segs:
        raise SynchronisationError(f"no segment has both GaitWatch rate ({sorted(gw_rate_dps)}) and marker "
                                   f"pitch ({sorted(qs_pitch_deg)})")
    tol = window_tolerance_s if window_tolerance_s is not None else 2.0 / fs_gw_hz
    n_gw = min(len(np.asarray(gw_rate_dps[s])) for s in segs)
    t_gw = np.arange(n_gw) / fs_gw_hz
    g, ga, q_rate, q_ang, q_ok = {}, {}, {}, {}, {}
    edge = int(round(0.25 * fs_qs_hz))
    for s in segs:
        gr = np.asarray(gw_rate_dps[s], dtype=float)[:n_gw]
        gr = np.where(np.isfinite(gr), gr, 0.0)
        g[s] = _lowpass(gr, fs_gw_hz, cutoff_hz)
        ga[s] = _lowpass(scipy.integrate.cumulative_trapezoid(gr, dx=1.0 / fs_gw_hz, initial=0.0),
                         fs_gw_hz, cutoff_hz)
        p = np.asarray(qs_pitch_deg[s], dtype=float)
        t_q = np.arange(p.size) / fs_qs_hz
        good = np.isfinite(p)
        if good.sum() < 10:
            continue
        r = marker_rate_dps(p, fs_qs_hz)
        rf = _lowpass(np.where(np.isfinite(r), r, 0.0), fs_qs_hz, cutoff_hz)
        rf[~np.isfinite(r)] = np.nan
        q_rate[s] = rf
        idx = np.arange(p.size)
        q_ang[s] = _lowpass(np.interp(idx, idx[good], p[good]), fs_qs_hz, cutoff_hz)
        bad = np.convolve((~good).astype(float), np.ones(2 * edge + 1), mode="same") > 0  # filter reach
        bad[:edge] = True
        bad[-edge:] = True
        q_ok[s] = ~bad
    segs = [s for s in segs if s in q_rate]
    if not segs:
        raise SynchronisationError("every segment's marker pitch is missing: nothing to synchronise on")
    n_q = q_rate[segs[0]].size
    dur_q = t_q[-1]
    # motion: the pitch's SD over motion_window_s (the marker pitch; the integrated gyroscope)
    sd_q_seg = np.stack([np.where(q_ok[s], _moving_sd(q_ang[s], max(3, int(round(motion_window_s * fs_qs_hz)))),
                                  np.nan) for s in segs])
    sd_q = np.where(np.isfinite(sd_q_seg).any(axis=0),
                    np.nanmax(np.where(np.isfinite(sd_q_seg), sd_q_seg, -1.0), axis=0), np.nan)
    move_q = sd_q > min_motion_deg
    sd_g_seg = np.stack([_moving_sd(ga[s], max(3, int(round(motion_window_s * fs_gw_hz)))) for s in segs])
    sd_g = np.max(sd_g_seg, axis=0)
    move_g = sd_g > min_motion_deg
    for name, moving in (("marker pitch", move_q), ("integrated GaitWatch rate", move_g)):
        if not moving.any():
            raise SynchronisationError(
                f"no motion to synchronise on: no segment's {name} varies by more than "
                f"min_motion_deg={min_motion_deg:g} deg (SD over motion_window_s={motion_window_s:g} s)")

    # 1. coarse: cross-correlation on the GaitWatch grid (nominal Qualisys clock), quiet samples zeroed
    lo_s, hi_s, search_note = _search_interval(header_offset_s, header_tolerance_s, max_offset_s)
    lags = np.arange(int(np.floor(min(lo_s, -max_offset_s) * fs_gw_hz)),
                     int(np.ceil(max(hi_s, max_offset_s) * fs_gw_hz)) + 1)
    lag_s = lags / fs_gw_hz
    grid_q = np.arange(0.0, dur_q, 1.0 / fs_gw_hz)
    mq_grid = move_q[np.clip(np.rint(grid_q * fs_qs_hz).astype(int), 0, n_q - 1)]
    need = min(grid_q.size, max(int(min_overlap_s * fs_gw_hz), grid_q.size // 2))
    total = np.zeros(lags.size)
    for s in segs:
        qv = np.interp(grid_q, t_q, np.nan_to_num(q_rate[s]))
        qv = (qv - qv.mean()) * mq_grid
        gv = (g[s] - g[s].mean()) * move_g
        total += _normalised_xcorr(gv, qv, lags, min_overlap=need)
    total /= len(segs)
    inside = (lag_s >= lo_s - 0.5 / fs_gw_hz) & (lag_s <= hi_s + 0.5 / fs_gw_hz)
    ev = {"lag_s": lag_s, "xcorr": total, "search_s": (lo_s, hi_s), "header_offset_s": header_offset_s,
          "best_offset_s": float("nan"), "best_correlation": float("nan")}

    hint = [""]  # a strong peak outside the header's bound, appended to every refusal once known

    def refuse(reason, message, **more):
        ev.update(more, reason=reason)
        raise SynchronisationError(message + hint[0], evidence=ev)

    searchable = inside & (_lag_overlap(n_gw, grid_q.size, lags) >= need)
    best_inside = float(total[searchable].max()) if searchable.any() else 0.0
    k_out = int(np.argmax(np.where(inside, -np.inf, total)))
    if not inside.all() and total[k_out] >= max(0.5 * min_correlation, best_inside + 0.05):
        hint[0] = (f"; outside the header's bound the correlation reaches {total[k_out]:.2f} at "
                   f"{lag_s[k_out]:.3f} s: the two files' clocks disagree by more than "
                   f"header_tolerance_s={header_tolerance_s:g} s, or the files are not of the same trial")
        ev.update(outside_offset_s=float(lag_s[k_out]), outside_correlation=float(total[k_out]))
    if not searchable.any():
        refuse("no_overlap", f"no overlap between the recordings: no offset in [{lo_s:.3f}, {hi_s:.3f}] s "
                             f"({search_note}) overlaps the {t_gw[-1]:.1f}-s GaitWatch recording with "
                             f"{need / fs_gw_hz:.1f} s of the {dur_q:.1f}-s capture")
    k = int(np.argmax(np.where(searchable, total, -np.inf)))
    kneg = int(np.argmin(np.where(searchable, total, np.inf)))
    ev.update(best_offset_s=float(lag_s[k]), best_correlation=float(total[k]))
    if -total[kneg] > max(total[k] + 0.1, min_correlation):
        refuse("anti_correlated",
               f"GaitWatch rate and marker rate are anti-correlated (r = {total[kneg]:.2f} at "
               f"{lag_s[kneg]:.3f} s): a sign or frame convention differs between the two "
               "(see gaitwatch_lib.conventions)")
    if total[k] < 0.5 * min_correlation:
        refuse("weak_peak",
               f"synchronisation too weak to trust: the best cross-correlation of GaitWatch and marker rates "
               f"is {total[k]:.2f} (at {lag_s[k]:.3f} s, searched {lo_s:.3f} to {hi_s:.3f} s); the recordings "
               "may not show the same motion")
    peak_margin = float("nan")
    away = searchable & (np.abs(lags - lags[k]) > int(0.25 * fs_gw_hz))
    if away.any():
        k2 = int(np.argmax(np.where(away, total, -np.inf)))
        peak_margin = float(1.0 - total[k2] / total[k]) if total[k] > 0 else 0.0
        if peak_margin < min_peak_margin:
            refuse("ambiguous",
                   f"ambiguous synchronisation: cross-correlation peaks at {lag_s[k]:.3f} s "
                   f"(r = {total[k]:.3f}) and {lag_s[k2]:.3f} s (r = {total[k2]:.3f}) are within "
                   f"{min_peak_margin:.0%}; the recordings need a non-periodic part (the quiet standing at the "
                   "start and its end) in common", peak_margin=peak_margin)
    frac = 0.0
    if 0 < k < lags.size - 1:
        y0, y1, y2 = total[k - 1], total[k], total[k + 1]
        den = y0 - 2 * y1 + y2
        frac = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5)) if den != 0 else 0.0
    coarse = (lags[k] + frac) / fs_gw_hz
    ev["best_offset_s"] = float(coarse)
    if coarse + dur_q <= 0 or coarse >= t_gw[-1]:
        refuse("no_overlap", f"no overlap between the recordings at the best offset {coarse:.3f} s")

    def on_gw(off, drift_ppm):
        """Capture frame of each GaitWatch sample (nearest) and whether it lies inside the capture."""
        tq = (t_gw - off) / (1 + drift_ppm * 1e-6)
        return np.clip(np.rint(tq * fs_qs_hz).astype(int), 0, n_q - 1), (tq >= 0) & (tq <= dur_q)

    def moving_both(off, drift_ppm):
        kq, inq = on_gw(off, drift_ppm)
        return move_g & inq & move_q[kq], move_g | (inq & move_q[kq])

    # 2. fine: offset, drift and per-segment nuisance lags (a segment's sensor filter, soft tissue,
    #    the marker triangle: segments that move at different times must not pose as drift)
    am = _AngleModel(segs, ga, q_ang, q_ok, t_gw, t_q, fs_qs_hz, baseline_knot_s)
    lm = dict(method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    x0 = np.concatenate([[coarse, 0.0], np.zeros(max(0, len(segs) - 1))])
    theta = scipy.optimize.least_squares(am.residuals, x0, x_scale=np.concatenate(
        [[1e-3, 10.0], np.full(len(x0) - 2, 1e-3)]), **lm).x
    drift_fit, shifts_found = float(theta[1]), am.shifts(theta[2:])
    motion_s = float(moving_both(theta[0], 0.0)[0].sum() / fs_gw_hz)
    dw = drift_from_windows(am, float(theta[0]), drift_fit, shifts_found, moving_both(theta[0], drift_fit)[0],
                            max(theta[0], 0.0), min(theta[0] + (1 + drift_fit * 1e-6) * dur_q, t_gw[-1]),
                            window_s=drift_window_s, search_s=window_search_s, min_motion_deg=min_motion_deg)
    drift_free, drift_se = (dw.drift_ppm, dw.drift_se_ppm) if np.isfinite(dw.drift_ppm) else (drift_fit, np.inf)
    ev.update(offset_s=float(theta[0]), drift_ppm=drift_free, drift_se_ppm=drift_se, motion_s=motion_s)
    # 3. the drift rule (module docstring)
    free = f"the free fit gives {drift_free:+.1f} +- {drift_se:.1f} ppm"
    if motion_s < min_motion_for_drift_s:
        constrained = False
        note = (f"{motion_s:.1f} s of the overlap show motion in both recordings, fewer than "
                f"min_motion_for_drift_s={min_motion_for_drift_s:g} s: the trial does not constrain the drift "
                f"({free}); fixed at 0 ppm (50 ppm would move the capture's end by {50e-3 * dur_q:.2f} ms)")
    elif not drift_se <= max_drift_se_ppm:
        constrained = False
        note = (f"{free} over {motion_s:.1f} s of motion, a standard error above max_drift_se_ppm="
                f"{max_drift_se_ppm:g} ppm: fixed at 0 ppm")
    elif abs(drift_free) > max_drift_ppm:
        refuse("implausible_drift",
               f"implausible clock drift: {free} over {motion_s:.1f} s of motion, while |drift| <= "
               f"max_drift_ppm={max_drift_ppm:g} ppm is plausible (quartz clocks drift by tens of ppm): the "
               "recordings are matched at a wrong offset, or a frame rate in a file's header is wrong")
    else:
        constrained = True
        note = f"estimated from {motion_s:.1f} s of motion: {drift_free:+.1f} +- {drift_se:.1f} ppm"
    drift_ppm = drift_free if constrained else 0.0
    # the offset: one common shift for every segment at that drift (the per-segment shifts are
    # reported as evidence; they do not move the clock)
    off = float(scipy.optimize.least_squares(lambda th: am.residuals([th[0]], drift_fixed=drift_ppm),
                                             [theta[0] if constrained else coarse], x_scale=[1e-3], **lm).x[0])
    ev.update(offset_s=off, drift_ppm=drift_ppm, drift_constrained=constrained, drift_note=note)
    t_start, t_end = max(off, 0.0), min(off + (1 + drift_ppm * 1e-6) * dur_q, t_gw[-1])
    overlap_s = float(max(t_end - t_start, 0.0))
    ev["overlap_s"] = overlap_s
    if overlap_s < min(min_overlap_s, dur_q) - 2.0 / fs_qs_hz:
        refuse("short_overlap",
               f"no overlap worth the name: at the offset {off:.3f} s the {dur_q:.1f}-s capture overlaps the "
               f"{t_gw[-1]:.1f}-s GaitWatch recording by {overlap_s:.2f} s, less than min_overlap_s="
               f"{min_overlap_s:g} s")
    # one recording clearly moving (SD > 2 min_motion_deg) while the other is clearly still (< half), over
    # the segments that have a marker pitch there (a moving leg whose markers are lost is not "still")
    kq, inq = on_gw(off, drift_ppm)
    have = np.isfinite(sd_q_seg[:, kq]) & inq[None, :]
    sdq_gw = np.where(have.any(axis=0), np.max(np.where(have, sd_q_seg[:, kq], -1.0), axis=0), np.nan)
    sdg_have = np.where(have.any(axis=0), np.max(np.where(have, sd_g_seg, -1.0), axis=0), np.nan)
    with np.errstate(invalid="ignore"):
        lone = (((sdg_have > 2 * min_motion_deg) & (sdq_gw < 0.5 * min_motion_deg))
                | ((sdq_gw > 2 * min_motion_deg) & (sdg_have < 0.5 * min_motion_deg)))
    mismatch_s = float(lone.sum() / fs_gw_hz)
    ev["motion_mismatch_s"] = mismatch_s
    if mismatch_s > max_motion_mismatch_s:
        g_only = float((lone & (sdg_have > sdq_gw)).sum() / fs_gw_hz)
        refuse("motion_mismatch",
               f"the recordings do not show the same motion: at the offset {off:.3f} s, for {mismatch_s:.1f} s "
               f"of the overlap one recording moves while the other stands still ({g_only:.1f} s GaitWatch only, "
               f"{mismatch_s - g_only:.1f} s markers only), more than max_motion_mismatch_s="
               f"{max_motion_mismatch_s:g} s: the files may be of different trials or not overlap")
    both, either = moving_both(off, drift_ppm)
    motion_s = float(both.sum() / fs_gw_hz)
    corrs, pooled_a, pooled_b = {}, [], []
    for s, (r, m, ok, gain, _) in am.fit(off, drift_ppm).items():
        use = ok & either if (ok & either).sum() > 10 else ok
        if use.sum() > 10 and np.isfinite(gain):
            baseline_free_g = ga[s][use] - (ga[s][use] - r[use] - gain * m[use])  # gain * marker + noise
            corrs[s] = float(np.corrcoef(baseline_free_g, m[use])[0, 1])
            pooled_a.append(_normalise(baseline_free_g))
            pooled_b.append(_normalise(m[use]))
    if not corrs:
        refuse("no_overlap", f"no overlap between the recordings at offset {off:.3f} s")
    pooled = float(np.corrcoef(np.concatenate(pooled_a), np.concatenate(pooled_b))[0, 1])
    ev["correlation"] = pooled
    if pooled < min_correlation:
        refuse("low_correlation",
               f"synchronisation too weak to trust: correlation {pooled:.2f} after alignment (per segment "
               f"{ {k: round(v, 2) for k, v in corrs.items()} }) is below min_correlation={min_correlation}")

    # 4. evidence: the offset fitted in windows along the overlap, drift held. Only windows with
    #    motion in both recordings count (a quiet window fits any offset), and each window's search
    #    is bounded to +-window_search_s around the fit: an offset at the bound means the window
    #    does not agree with the others.
    windows = []
    edges = _window_edges(t_start, t_end, n_windows)
    for a, b in zip(edges[:-1], edges[1:]):
        sel = np.flatnonzero((t_gw >= a) & (t_gw < b))
        if sel.size < 2 * fs_gw_hz - 2 or both[sel].sum() < motion_window_s * fs_gw_hz:
            continue
        sel = slice(sel[0], sel[-1] + 1)
        ws = scipy.optimize.least_squares(lambda th: am.residuals([th[0]], sel, drift_ppm), [off],
                                          x_scale=[1e-3], method="trf",
                                          bounds=([off - window_search_s], [off + window_search_s]))
        wc = [1.0 - np.var(r[ok]) / np.var(ga[s][sel][ok])
              for s, (r, m, ok, gain, _) in am.fit(ws.x[0], drift_ppm, sel).items()
              if ok.sum() > 10 and np.isfinite(gain) and np.std(m[ok]) > min_motion_deg]
        windows.append((float(0.5 * (a + b)), float(ws.x[0]),
                        float(np.sqrt(max(0.0, np.mean(wc)))) if wc else float("nan")))
    ev["windows"] = windows
    if not windows:
        refuse("no_motion_window",
               f"no window along the overlap shows motion in both recordings: at the offset {off:.3f} s the "
               f"overlap ({t_start:.1f} to {t_end:.1f} s GaitWatch time) has {motion_s:.1f} s of motion in "
               f"both, and no window of it has motion_window_s={motion_window_s:g} s; the match rests on no "
               "evidence (do the recordings overlap?)")
    strong = [w for w in windows if np.isfinite(w[2]) and w[2] >= min_correlation]
    bad = [w for w in strong if abs(w[1] - off) > tol]
    if bad:
        refuse("windows_disagree",
               "the signals do not support one offset and drift: window offsets "
               + ", ".join(f"{w[1]:.4f} s at t={w[0]:.1f} s" for w in bad)
               + f" differ from the fit {off:.4f} s by more than {tol * 1e3:.1f} ms")
    return SyncResult(offset_s=off, drift_ppm=drift_ppm, correlation=pooled, segment_correlation=corrs,
                      coarse_offset_s=float(coarse), window_offsets=windows, segments=tuple(segs),
                      peak_margin=peak_margin, xcorr_lag_s=lag_s, xcorr=total,
                      segment_shift_s=dict(zip(segs, shifts_found)) if shifts_found is not None else {},
                      drift_se_ppm=drift_se, drift_constrained=constrained, motion_s=motion_s,
                      drift_note=note, overlap_s=overlap_s, search_s=(float(lo_s), float(hi_s)),
                      search_note=search_note, motion_mismatch_s=mismatch_s)
