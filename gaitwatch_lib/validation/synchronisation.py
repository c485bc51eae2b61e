"""Putting GaitWatch and Qualisys on one time axis, from the signals alone.

The protocol starts the GaitWatch first, then the Qualisys capture, and the
two systems have their own clocks. The lab clicked the first extremum of
each signal and then treated both streams as 200 Hz, sample for sample.
Here the relation between the clocks is estimated from the data:

.. math:: t_{GW} = t_0 + (1 + \\delta)\\, t_{QS}

with :math:`t_0` the offset (GaitWatch time of the capture's first frame, s)
and :math:`\\delta` the drift of the Qualisys clock (reported in ppm). The
evidence is the GaitWatch gyroscope rate of every leg segment against the
time derivative of the same segment's marker pitch (rate is what a gyroscope
measures directly, so no filter or accelerometer error enters):

1. coarse offset: peak of the cross-correlation, summed over the segments,
   of the two rate signals on the GaitWatch sample grid;
2. fine offset and drift: non-linear least squares, in the angle domain, of
   the integrated GaitWatch rate against the marker pitch resampled through
   the clock model, with one gain and a slow B-spline baseline (the
   integration's drift) per segment solved linearly at each step (variable
   projection), started at the coarse offset;
3. evidence: the correlation at the solution and the offsets found in
   separate windows along the trial; synchronisation is refused
   (:class:`~gaitwatch_lib.errors.SynchronisationError`) when the signals
   do not support one offset (weak correlation, disagreeing windows, an
   ambiguous peak, or no overlap).

Angles and rates follow :mod:`gaitwatch_lib.conventions`.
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


@dataclass(frozen=True)
class SyncResult:
    """The clock relation ``t_gw = offset_s + (1 + drift_ppm * 1e-6) * t_qs`` and its evidence.

    Attributes
    ----------
    offset_s : float
        GaitWatch time of the Qualisys capture's first frame (s).
    drift_ppm : float
        Qualisys clock drift relative to the GaitWatch clock (parts per million).
    correlation : float
        Correlation of GaitWatch rate and marker rate after alignment, pooled
        over the segments used.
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
        return {"offset_s": self.offset_s, "drift_ppm": self.drift_ppm, "correlation": self.correlation,
                "segments": list(self.segments)}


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


def _normalised_xcorr(g, q, lags, min_overlap: int = 2):
    """Normalised cross-correlation of ``g`` and ``q`` at integer ``lags`` (q's first sample at g[lag]).

    Each value is ``sum g[lag + i] q[i] / sqrt(sum g[lag + i]^2 sum q[i]^2)`` over the overlap,
    so it lies in [-1, 1] whatever the overlap; lags overlapping by fewer than
    ``min_overlap`` samples get 0 (a few samples correlate by chance).
    """
    full = scipy.signal.correlate(g, q, mode="full", method="fft")
    zero = q.size - 1
    out = np.zeros(lags.size)
    cg = np.concatenate([[0.0], np.cumsum(g * g)])
    cq = np.concatenate([[0.0], np.cumsum(q * q)])
    for j, lag in enumerate(lags):
        idx = zero + lag
        if idx < 0 or idx >= full.size:
            continue
        # overlap: q[i0:i1] against g[lag + i0 : lag + i1]
        i0, i1 = max(0, -lag), min(q.size, g.size - lag)
        if i1 - i0 < max(2, min_overlap):
            continue
        eg = cg[lag + i1] - cg[lag + i0]
        eq = cq[i1] - cq[i0]
        if eg > 0 and eq > 0:
            out[j] = full[idx] / np.sqrt(eg * eq)
    return out


def estimate_sync(gw_rate_dps: dict, fs_gw_hz: float, qs_pitch_deg: dict, fs_qs_hz: float, *,
                  max_offset_s: float = 30.0, min_correlation: float = 0.8, cutoff_hz: float = 8.0,
                  n_windows: int = 4, window_tolerance_s: float | None = None,
                  min_peak_margin: float = 0.01, baseline_knot_s: float = 3.0, min_motion_deg: float = 2.0,
                  window_search_s: float = 0.05) -> SyncResult:
    """Estimate the clock offset and drift from gyroscope rates and marker pitches.

    Parameters
    ----------
    gw_rate_dps : dict segment -> ndarray (n,)
        GaitWatch gyroscope Y rate (deg/s, calibrated) of each leg segment,
        sampled at ``fs_gw_hz`` from t = 0.
    fs_gw_hz : float
    qs_pitch_deg : dict segment -> ndarray (m,)
        Marker pitch (deg) of the same segments on the Qualisys frames
        (t_qs = k / fs_qs_hz), NaN in gaps.
    fs_qs_hz : float
        The capture's nominal frame rate.
    max_offset_s : float, default 30
        Largest |offset| searched (s).
    min_correlation : float, default 0.8
        Below this pooled correlation after alignment the synchronisation is refused.
    cutoff_hz : float, default 8
        Both rates are low-pass filtered (zero phase) before comparison.
    n_windows : int, default 4
        Windows for the evidence of drift (and the consistency check).
    window_tolerance_s : float, optional
        Largest disagreement allowed between a window's offset and the
        model; default 2 GaitWatch samples.
    min_motion_deg : float, default 2.0
        A window is evidence only if some segment's marker pitch varies by
        more than this (SD, degrees) in it.
    window_search_s : float, default 0.05
        Each window's offset is searched within this distance of the fit.
    baseline_knot_s : float, default 3.0
        Knot spacing of the per-segment B-spline baseline that absorbs the
        integrated gyroscope's drift in the angle-domain fit (s).
    min_peak_margin : float, default 0.01
        The cross-correlation peak must exceed every other peak (more than
        0.25 s away) by this fraction, else the offset is ambiguous (a
        strictly periodic motion fits at every period).

    Returns
    -------
    SyncResult

    Raises
    ------
    SynchronisationError
        No common segment, no overlap, correlation below ``min_correlation``,
        the rates anti-correlated (a sign or frame error), an ambiguous
        cross-correlation peak, or windows that disagree with one offset
        and drift.
    """
    _checks.sampling_rate("fs_gw_hz", fs_gw_hz)
    _checks.sampling_rate("fs_qs_hz", fs_qs_hz)
    segs = [s for s in gw_rate_dps if s in qs_pitch_deg]
    if not segs:
        raise SynchronisationError(f"no segment has both GaitWatch rate ({sorted(gw_rate_dps)}) and marker "
                                   f"pitch ({sorted(qs_pitch_deg)})")
    tol = window_tolerance_s if window_tolerance_s is not None else 2.0 / fs_gw_hz
    n_gw = min(len(np.asarray(gw_rate_dps[s])) for s in segs)
    t_gw = np.arange(n_gw) / fs_gw_hz
    g, g_raw, q_rate, t_q = {}, {}, {}, None
    for s in segs:
        gr = np.asarray(gw_rate_dps[s], dtype=float)[:n_gw]
        gr = np.where(np.isfinite(gr), gr, 0.0)
        g_raw[s] = gr
        g[s] = _lowpass(gr, fs_gw_hz, cutoff_hz)
        p = np.asarray(qs_pitch_deg[s], dtype=float)
        t_q = np.arange(p.size) / fs_qs_hz
        r = marker_rate_dps(p, fs_qs_hz)
        good = np.isfinite(r)
        if good.sum() < 10:
            continue
        rf = np.where(good, r, 0.0)
        rf = _lowpass(rf, fs_qs_hz, cutoff_hz)
        rf[~good] = np.nan
        q_rate[s] = rf
    segs = [s for s in segs if s in q_rate]
    if not segs:
        raise SynchronisationError("every segment's marker pitch is missing: nothing to synchronise on")
    dur_q = t_q[-1]
    # 1. coarse: cross-correlation on the GaitWatch grid (nominal Qualisys clock)
    lags = np.arange(int(-max_offset_s * fs_gw_hz), int(max_offset_s * fs_gw_hz) + 1)
    total = np.zeros(lags.size)
    grid_q = np.arange(0.0, dur_q, 1.0 / fs_gw_hz)
    for s in segs:
        qv = np.interp(grid_q, t_q, np.nan_to_num(q_rate[s]))
        qv = qv - qv.mean()
        gv = g[s] - g[s].mean()
        # at least half the capture (or all of it if shorter than 4 s) must overlap
        total += _normalised_xcorr(gv, qv, lags, min_overlap=min(qv.size, max(int(2 * fs_gw_hz), qv.size // 2)))
    total /= len(segs)
    k = int(np.argmax(total))
    kneg = int(np.argmin(total))
    if -total[kneg] > max(total[k] + 0.1, min_correlation):
        raise SynchronisationError(
            f"GaitWatch rate and marker rate are anti-correlated (r = {total[kneg]:.2f} at "
            f"{lags[kneg] / fs_gw_hz:.3f} s): a sign or frame convention differs between the two "
            "(see gaitwatch_lib.conventions)")
    if total[k] < 0.5 * min_correlation:
        raise SynchronisationError(
            f"synchronisation too weak to trust: the best cross-correlation of GaitWatch and marker rates "
            f"is {total[k]:.2f} (at {lags[k] / fs_gw_hz:.3f} s); the recordings may not show the same motion")
    peak_margin = float("nan")
    away = np.abs(lags - lags[k]) > int(0.25 * fs_gw_hz)
    if away.any():
        k2 = int(np.argmax(np.where(away, total, -np.inf)))
        peak_margin = float(1.0 - total[k2] / total[k]) if total[k] > 0 else 0.0
        if peak_margin < min_peak_margin:
            raise SynchronisationError(
                f"ambiguous synchronisation: cross-correlation peaks at {lags[k] / fs_gw_hz:.3f} s "
                f"(r = {total[k]:.3f}) and {lags[k2] / fs_gw_hz:.3f} s (r = {total[k2]:.3f}) are within "
                f"{min_peak_margin:.0%}; the recordings need a non-periodic part (the quiet standing at the "
                "start and its end) in common")
    if 0 < k < lags.size - 1:
        y0, y1, y2 = total[k - 1], total[k], total[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    else:
        frac = 0.0
    coarse = (lags[k] + frac) / fs_gw_hz
    if coarse + dur_q <= 0 or coarse >= t_gw[-1]:
        raise SynchronisationError(f"no overlap between the recordings at the best offset {coarse:.3f} s")

    # 2. fine: offset and drift by least squares in the angle domain: the integrated gyroscope
    #    (no differentiation noise) against the marker pitch through the clock model. The gain and
    #    a slow B-spline baseline per segment (the integration's drift, knots every baseline_knot_s)
    #    enter linearly and are solved exactly at each step (variable projection).
    ga, qa = {}, {}
    edge = int(round(0.25 * fs_qs_hz))
    for s in segs:
        ga[s] = _lowpass(scipy.integrate.cumulative_trapezoid(g_raw[s], dx=1.0 / fs_gw_hz, initial=0.0),
                         fs_gw_hz, cutoff_hz)
        p = np.asarray(qs_pitch_deg[s], dtype=float)
        good = np.isfinite(p)
        idx = np.arange(p.size)
        q = _lowpass(np.interp(idx, idx[good], p[good]), fs_qs_hz, cutoff_hz)
        bad = ~good
        bad = np.convolve(bad.astype(float), np.ones(2 * edge + 1), mode="same") > 0  # filter reach
        bad[:edge] = True
        bad[-edge:] = True
        qa[s] = (scipy.interpolate.CubicSpline(t_q, q), ~bad)
    knots = np.arange(0.0, t_gw[-1] + baseline_knot_s, baseline_knot_s)
    tk = np.concatenate([[knots[0]] * 3, knots, [knots[-1]] * 3])
    basis = scipy.interpolate.BSpline.design_matrix(np.clip(t_gw, knots[0], knots[-1]), tk, 3).toarray()

    def model_q(s, tq):
        sp, ok = qa[s]
        v = sp(tq)
        kq = np.clip(np.rint(tq * fs_qs_hz).astype(int), 0, ok.size - 1)
        v[(tq < 0) | (tq > dur_q) | ~ok[kq]] = np.nan
        return v

    def fit(off, drift_ppm, sel=slice(None), shifts=None):
        """Residuals, fitted model and valid mask per segment, linear parts solved.

        ``shifts``: per-segment constant time shifts (s, mean zero) on top of the common offset.
        """
        out = {}
        B = basis[sel]
        for j, s in enumerate(segs):
            sh = 0.0 if shifts is None else shifts[j]
            tq = (t_gw[sel] - off - sh) / (1 + drift_ppm * 1e-6)
            m = model_q(s, tq)
            ok = np.isfinite(m)
            r = np.zeros(m.size)
            if ok.sum() > B.shape[1] + 10:
                cols = B[ok][:, B[ok].any(axis=0)]
                X = np.column_stack([m[ok], cols])
                XtX = X.T @ X  # normal equations: X is tall (samples x ~15) and well conditioned
                coef = np.linalg.solve(XtX + 1e-9 * np.trace(XtX) / XtX.shape[0] * np.eye(XtX.shape[0]),
                                       X.T @ ga[s][sel][ok])
                r[ok] = ga[s][sel][ok] - X @ coef
                out[s] = (r, m, ok, coef[0])
            else:
                out[s] = (r, m, ok, np.nan)
        return out

    def _shifts(extra):
        # per-segment shifts with mean zero (the common offset carries the mean)
        if len(segs) < 2:
            return None
        e = np.concatenate([[0.0], extra])
        return e - e.mean()

    def residuals(theta, sel=slice(None), drift_fixed=None, shifts=None):
        d = theta[1] if drift_fixed is None else drift_fixed
        sh = _shifts(theta[2:]) if drift_fixed is None and len(theta) > 2 else shifts
        return np.concatenate([v[0] for v in fit(theta[0], d, sel, sh).values()])

    # Each segment may lag by its own constant (its sensor's filter, soft tissue, the marker
    # triangle): a nuisance shift per segment, mean zero, keeps a difference between segments
    # that move at different times (one leg, then the other) from posing as clock drift.
    x0 = np.concatenate([[coarse, 0.0], np.zeros(max(0, len(segs) - 1))])
    sol = scipy.optimize.least_squares(residuals, x0, x_scale=np.concatenate([[1e-3, 10.0], np.full(len(x0) - 2, 1e-3)]),
                                       method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    drift_ppm = float(sol.x[1])
    shifts_found = _shifts(sol.x[2:]) if len(segs) > 1 else None
    # The offset: one common shift for every segment at that drift (the per-segment shifts are
    # reported as evidence; they do not move the clock).
    sol = scipy.optimize.least_squares(lambda th: residuals([th[0]], drift_fixed=drift_ppm), [sol.x[0]],
                                       x_scale=[1e-3], method="lm", xtol=1e-12, ftol=1e-12, gtol=1e-12)
    off = float(sol.x[0])
    corrs, pooled_a, pooled_b = {}, [], []
    for s, (r, m, ok, gain) in fit(off, drift_ppm).items():
        if ok.sum() > 10 and np.isfinite(gain):
            explained = ga[s][ok] - r[ok]  # gain * marker + baseline
            baseline_free_g = ga[s][ok] - (explained - gain * m[ok])
            corrs[s] = float(np.corrcoef(baseline_free_g, m[ok])[0, 1])
            pooled_a.append(_normalise(baseline_free_g))
            pooled_b.append(_normalise(m[ok]))
    if not corrs:
        raise SynchronisationError(f"no overlap between the recordings at offset {off:.3f} s")
    pooled = float(np.corrcoef(np.concatenate(pooled_a), np.concatenate(pooled_b))[0, 1])
    if pooled < min_correlation:
        raise SynchronisationError(
            f"synchronisation too weak to trust: correlation {pooled:.2f} after alignment (per segment "
            f"{ {k: round(v, 2) for k, v in corrs.items()} }) is below min_correlation={min_correlation}")

    # 3. evidence: the offset fitted in windows along the overlap, drift held at the estimate.
    #    Only windows with motion count (a quiet window fits any offset), and each window's
    #    search is bounded to +-window_search_s around the fit: an offset at the bound means
    #    the window does not agree with the others.
    windows = []
    t_start, t_end = max(off, 0.0), min(off + dur_q, t_gw[-1])
    edges = np.linspace(t_start, t_end, n_windows + 1)
    for a, b in zip(edges[:-1], edges[1:]):
        sel = np.flatnonzero((t_gw >= a) & (t_gw < b))
        if sel.size < 2 * fs_gw_hz:  # less than two seconds
            continue
        sel = slice(sel[0], sel[-1] + 1)
        moving = [sv for sv in fit(off, drift_ppm, sel).values()
                  if sv[2].sum() > 10 and np.std(sv[1][sv[2]]) > min_motion_deg]
        if not moving:
            continue
        ws = scipy.optimize.least_squares(lambda th: residuals([th[0]], sel, drift_ppm), [off],
                                          x_scale=[1e-3], method="trf",
                                          bounds=([off - window_search_s], [off + window_search_s]))
        wc = []
        for s, (r, m, ok, gain) in fit(ws.x[0], drift_ppm, sel).items():
            if ok.sum() > 10 and np.isfinite(gain) and np.std(m[ok]) > min_motion_deg:
                wc.append(1.0 - np.var(r[ok]) / np.var(ga[s][sel][ok]))
        windows.append((float(0.5 * (a + b)), float(ws.x[0]),
                        float(np.sqrt(max(0.0, np.mean(wc)))) if wc else float("nan")))
    strong = [w for w in windows if np.isfinite(w[2]) and w[2] >= min_correlation]
    bad = [w for w in strong if abs(w[1] - off) > tol]
    if bad:
        raise SynchronisationError(
            "the signals do not support one offset and drift: window offsets "
            + ", ".join(f"{w[1]:.4f} s at t={w[0]:.1f} s" for w in bad)
            + f" differ from the fit {off:.4f} s by more than {tol * 1e3:.1f} ms")
    return SyncResult(offset_s=off, drift_ppm=drift_ppm, correlation=pooled, segment_correlation=corrs,
                      coarse_offset_s=float(coarse), window_offsets=windows, segments=tuple(segs),
                      peak_margin=peak_margin, xcorr_lag_s=lags / fs_gw_hz, xcorr=total,
                      segment_shift_s=dict(zip(segs, shifts_found)) if shifts_found is not None else {})
