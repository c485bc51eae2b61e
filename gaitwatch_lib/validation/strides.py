"""Stride-level results: the cycles a trial is cut into, range of motion and RMSE per cycle, 0-100 % curves.

A validation paper reports more than one RMSE per trial: the range of motion
(ROM) of every stride by both systems and its error, and the pitch curves
normalised to 0-100 % of the gait cycle (mean +- SD of both systems and of
their difference). This module cuts a validated trial
(:class:`~gaitwatch_lib.validation.trial.TrialValidation`) into cycles:

- walking experiments (``fast_walking``, ``normal_gait``, ``freezing``): the
  strides of each leg from one initial contact to the next, the events
  detected from the GaitWatch shank gyroscope of that leg
  (:func:`gaitwatch_lib.validation.gait_events.imu_gait_events`; the thigh
  and shank of a leg share its strides). The system under test defines them,
  so the same strides exist without markers, and both systems are cut at the
  same instants;
- jumping and leg swing: the cycles between the segment's angular-rate peaks
  (:func:`gaitwatch_lib.validation.metrics.detect_cycles`: take-off, forward
  swing).

A cycle is scored only where the Qualisys pitch covers at least
``min_coverage`` of it (marker gaps, outside the capture). Angles in degrees
(:mod:`gaitwatch_lib.conventions`), times in seconds on the GaitWatch clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitwatch_lib.validation import gait_events

#: Experiments whose cycles are strides between initial contacts.
GAIT_EXPERIMENTS = ("fast_walking", "normal_gait", "freezing")
#: Points of a cycle normalised to 0-100 % (1 % steps).
CYCLE_POINTS = 101
#: Share of a cycle's samples the reference must have for the cycle to be scored.
MIN_COVERAGE = 0.95


@dataclass(frozen=True)
class SegmentCycles:
    """The cycles of one segment of one trial.

    Attributes
    ----------
    segment : str
    start, stop : ndarray of int, shape (k,)
        Sample indices on the GaitWatch time axis, ``stop`` exclusive (the next
        cycle's first sample).
    fc : ndarray of float, shape (k,)
        Final contact of each stride (s, GaitWatch clock); NaN for non-gait cycles.
    events : str
        What defined the cycles, e.g. ``"IC to IC, imu (left shank gyro)"``.
    bout_edge : ndarray of bool, shape (k,)
        The cycle is the first or the last of a run of consecutive cycles (a
        walking bout's initiation or termination, where the IMU's final
        contact is least accurate: ``docs/gait-events.md``).
    """

    segment: str
    start: np.ndarray
    stop: np.ndarray
    fc: np.ndarray
    events: str
    bout_edge: np.ndarray

    def __len__(self) -> int:
        return int(self.start.size)


def _side(segment: str) -> str:
    return segment.split("_", 1)[0]


def bout_edges(start, stop) -> np.ndarray:
    """Whether each cycle is the first or the last of a run of consecutive cycles.

    Parameters
    ----------
    start, stop : array_like of int, shape (k,)
        Sample indices of the cycles in time order, ``stop`` exclusive; a
        cycle follows the previous one when it starts where that one stops.

    Returns
    -------
    ndarray of bool, shape (k,)

    Examples
    --------
    >>> print(bout_edges([0, 10, 20, 50, 60], [10, 20, 30, 60, 70]).astype(int))
    [1 0 1 1 1]
    """
    a, b = np.asarray(start, dtype=int), np.asarray(stop, dtype=int)
    if a.size == 0:
        return np.zeros(0, dtype=bool)
    joined = a[1:] == b[:-1]
    return ~np.r_[False, joined] | ~np.r_[joined, False]


def segment_cycles(tv, segment: str) -> SegmentCycles:
    """The cycles of ``segment`` of a validated trial (see the module docstring).

    Parameters
    ----------
    tv : TrialValidation
        A validated trial; its ``events`` (walking experiments) or the
        segment's ``cycles`` (the others) are used.
    segment : str
        One of ``tv.segments``.

    Returns
    -------
    SegmentCycles
        Empty when the trial has no such events (e.g. a leg without strides).

    Raises
    ------
    ValueError
        ``segment`` not compared in this trial.
    """
    if segment not in tv.segments:
        raise ValueError(f"segment={segment!r}: not compared in trial {tv.trial_id!r} "
                         f"(compared: {', '.join(tv.segments) or 'none'})")
    n = tv.time_s.size
    t0 = float(tv.time_s[0]) if n else 0.0
    if tv.experiment in GAIT_EXPERIMENTS:
        side = _side(segment)
        ev = (getattr(tv, "events", None) or {}).get(side, {}).get("imu")
        if ev is None:
            return SegmentCycles(segment, np.zeros(0, int), np.zeros(0, int), np.zeros(0), "IC to IC: no events",
                                 np.zeros(0, bool))
        rows = gait_events.strides(ev)
        a = np.array([int(round((r["ic_s"] - t0) * tv.fs_hz)) for r in rows], dtype=int)
        b = np.array([int(round((r["next_ic_s"] - t0) * tv.fs_hz)) for r in rows], dtype=int)
        fc = np.array([r["fc_s"] for r in rows], dtype=float)
        ok = (a >= 0) & (b <= n) & (b > a)
        return SegmentCycles(segment, a[ok], b[ok], fc[ok], f"IC to IC, {ev.source} ({side} shank gyro)",
                             bout_edges(a[ok], b[ok]))
    cyc = tv.segments[segment].cycles or []
    a = np.array([c[0] for c in cyc], dtype=int)
    b = np.array([c[1] for c in cyc], dtype=int)
    return SegmentCycles(segment, a, b, np.full(a.size, np.nan), "between rate peaks (metrics.detect_cycles)",
                         bout_edges(a, b))


def _rom(x: np.ndarray) -> float:
    return float(np.nanmax(x) - np.nanmin(x)) if np.isfinite(x).any() else float("nan")


def stride_rows(tv, methods=None, study: str = "", min_coverage: float = MIN_COVERAGE) -> list[dict]:
    """One row per segment x cycle x method: ROM by both systems, its error, RMSE, timing, events.

    Parameters
    ----------
    tv : TrialValidation
    methods : sequence of str, optional
        Default: every method the trial was validated with.
    study : str, default ""
        Written to the ``study`` column.
    min_coverage : float, default 0.95
        Share of a cycle's samples with a Qualisys pitch for it to be scored;
        a cycle below is written with ``scored`` False and NaN metrics.

    Returns
    -------
    list of dict
        Columns ``study, subject, experiment, trial, segment, stride, start_s,
        end_s, duration_s, fc_s, events, bout_edge`` (the first or last stride
        of a bout: :func:`bout_edges`), ``method, rom_gaitwatch_deg,
        rom_qualisys_deg, rom_error_deg`` (GaitWatch - Qualisys), ``rmse_deg,
        bias_deg, coverage, scored``.

    Raises
    ------
    ValueError
        ``min_coverage`` outside (0, 1].

    Notes
    -----
    For a cycle of samples :math:`a \\le i < b` with the method's pitch
    :math:`\\theta_i` and the Qualisys pitch :math:`\\phi_i` (both after the
    static alignment of the validation), over the samples where both exist:

    .. math:: \\mathrm{ROM} = \\max\\theta - \\min\\theta, \\quad
              \\mathrm{RMSE} = \\sqrt{\\overline{(\\theta - \\phi)^2}}, \\quad
              \\mathrm{bias} = \\overline{\\theta - \\phi}
    """
    if not 0.0 < float(min_coverage) <= 1.0:
        raise ValueError(f"min_coverage={min_coverage!r}: must be in (0, 1]")
    rows = []
    for seg, sv in tv.segments.items():
        cyc = segment_cycles(tv, seg)
        ms = list(sv.estimates_deg) if methods is None else [m for m in methods if m in sv.estimates_deg]
        ref = np.asarray(sv.reference_deg, float)
        for k, (a, b, fc, edge) in enumerate(zip(cyc.start, cyc.stop, cyc.fc, cyc.bout_edge)):
            r = ref[a:b]
            cov = float(np.isfinite(r).mean()) if r.size else 0.0
            scored = cov >= min_coverage
            base = {"study": study, "subject": tv.subject, "experiment": tv.experiment, "trial": tv.trial_id,
                    "segment": seg, "stride": k, "start_s": float(tv.time_s[a]),
                    "end_s": float(tv.time_s[a]) + (b - a) / tv.fs_hz, "duration_s": (b - a) / tv.fs_hz,
                    "fc_s": float(fc), "events": cyc.events, "bout_edge": bool(edge)}
            rom_q = _rom(r) if scored else float("nan")
            for m in ms:
                e = np.asarray(sv.estimates_deg[m], float)[a:b]
                d = e - r
                d = d[np.isfinite(d)]
                if scored and d.size:
                    rom_e = _rom(e)
                    vals = dict(rom_gaitwatch_deg=rom_e, rom_qualisys_deg=rom_q, rom_error_deg=rom_e - rom_q,
                                rmse_deg=float(np.sqrt(np.mean(d ** 2))), bias_deg=float(d.mean()))
                else:
                    vals = dict.fromkeys(("rom_gaitwatch_deg", "rom_qualisys_deg", "rom_error_deg", "rmse_deg",
                                          "bias_deg"), float("nan"))
                rows.append({**base, "method": m, **vals, "coverage": cov, "scored": bool(scored and d.size)})
    return rows


def normalise_cycles(x, start, stop, n_points: int = CYCLE_POINTS) -> np.ndarray:
    """Each cycle of ``x`` resampled to ``n_points`` from 0 to 100 % of its duration.

    Parameters
    ----------
    x : array_like, shape (n,)
        A signal on the GaitWatch time axis (e.g. pitch, deg).
    start, stop : array_like of int, shape (k,)
        Cycles as sample indices, ``stop`` exclusive and the next cycle's
        first sample, so that 100 % is sample ``stop`` (the last sample when
        ``stop == n``).
    n_points : int, default 101
        Points per cycle (101: 0, 1, ..., 100 %).

    Returns
    -------
    ndarray, shape (k, n_points)
        Linear interpolation; a point next to a NaN sample is NaN.

    Raises
    ------
    ValueError
        ``n_points`` < 2, or a cycle outside ``x`` or with ``stop <= start``.

    Examples
    --------
    >>> c = normalise_cycles(np.arange(10.0), [0, 4], [4, 8], n_points=5)
    >>> print(c.tolist())
    [[0.0, 1.0, 2.0, 3.0, 4.0], [4.0, 5.0, 6.0, 7.0, 8.0]]
    """
    x = np.asarray(x, float)
    start, stop = np.asarray(start, int), np.asarray(stop, int)
    if int(n_points) < 2:
        raise ValueError(f"n_points={n_points!r}: must be at least 2")
    if start.shape != stop.shape or np.any(stop <= start) or np.any(start < 0) or np.any(stop > x.size):
        raise ValueError(f"start, stop: cycles must satisfy 0 <= start < stop <= {x.size} (len(x)), "
                         "with as many starts as stops")
    out = np.empty((start.size, int(n_points)))
    u = np.linspace(0.0, 1.0, int(n_points))
    for k, (a, b) in enumerate(zip(start, stop)):
        pos = a + u * (b - a)
        pos = np.minimum(pos, x.size - 1)
        i = np.minimum(np.floor(pos).astype(int), x.size - 2) if x.size > 1 else np.zeros_like(pos, int)
        w = pos - i
        out[k] = x[i] * (1 - w) + x[np.minimum(i + 1, x.size - 1)] * w
        out[k][w == 0] = x[i][w == 0]
    return out


def cycle_curves(tv, segment: str, method: str, min_coverage: float = MIN_COVERAGE,
                 n_points: int = CYCLE_POINTS) -> dict:
    """The scored cycles of one segment and method, normalised to 0-100 %, both systems.

    Returns
    -------
    dict
        ``gaitwatch`` and ``qualisys``: arrays (k, n_points) in degrees,
        ``subject`` and ``trial``: their labels (k,), ``events``: what defined
        the cycles. Only cycles with a Qualisys coverage of at least
        ``min_coverage`` and no NaN after normalisation.
    """
    sv = tv.segments[segment]
    cyc = segment_cycles(tv, segment)
    empty = np.zeros((0, int(n_points)))
    if not len(cyc):
        return {"gaitwatch": empty, "qualisys": empty, "subject": np.array([], dtype=object),
                "trial": np.array([], dtype=object), "events": cyc.events}
    ref = np.asarray(sv.reference_deg, float)
    cov = np.array([np.isfinite(ref[a:b]).mean() for a, b in zip(cyc.start, cyc.stop)])
    keep = cov >= min_coverage
    q = normalise_cycles(ref, cyc.start[keep], cyc.stop[keep], n_points)
    g = normalise_cycles(sv.estimates_deg[method], cyc.start[keep], cyc.stop[keep], n_points)
    ok = np.isfinite(q).all(axis=1) & np.isfinite(g).all(axis=1)
    k = int(ok.sum())
    return {"gaitwatch": g[ok], "qualisys": q[ok], "subject": np.array([tv.subject] * k, dtype=object),
            "trial": np.array([tv.trial_id] * k, dtype=object), "events": cyc.events}


def _within(x, span):
    x = np.asarray(x, float) if x is not None else np.zeros(0)
    return x if span is None else x[(x >= span[0]) & (x <= span[1])]


def event_rows(tv, tolerance_s: float = 0.1) -> list[dict]:
    """Per leg and event (IC, FC): how many each source found and how the sources agree.

    Parameters
    ----------
    tv : TrialValidation
        With its ``events`` (:func:`gaitwatch_lib.validation.trial.trial_events`).
    tolerance_s : float, default 0.1
        Largest |difference| of two events taken for the same contact
        (:func:`~gaitwatch_lib.validation.gait_events.match_events`).

    Returns
    -------
    list of dict
        ``side, event, detected`` (what is scored), ``against`` (the
        reference), ``n_detected, n_reference, n_matched, n_missed, n_extra``,
        ``median_error_ms`` (signed), ``median_abs_error_ms``,
        ``p95_abs_error_ms``. Marker events and every comparison with them are
        restricted to the capture; the truth exists only for simulated trials.
    """
    rows = []
    for side, ev in (getattr(tv, "events", None) or {}).items():
        span = ev.get("capture_s")
        sources = {"imu": ev.get("imu"), "markers": ev.get("markers")}
        truth = {"IC": ev.get("truth_ic_s"), "FC": ev.get("truth_fc_s")}
        for event, attr in (("IC", "ic_s"), ("FC", "fc_s")):
            pairs = [("imu", "markers"), ("imu", "truth"), ("markers", "truth")]
            for det, ref in pairs:
                d = sources.get(det)
                r = truth[event] if ref == "truth" else (getattr(sources[ref], attr) if sources.get(ref) else None)
                if d is None or r is None:
                    continue
                ds = _within(getattr(d, attr), span if "markers" in (det, ref) else None)
                rs = _within(r, span if "markers" in (det, ref) else None)
                m = gait_events.match_events(ds, rs, tolerance_s)
                e = np.abs(m.errors_s) * 1000.0
                rows.append({"side": side, "event": event, "detected": det, "against": ref,
                             "n_detected": int(ds.size), "n_reference": int(rs.size), "n_matched": int(e.size),
                             "n_missed": m.n_missed, "n_extra": m.n_extra,
                             "median_error_ms": float(np.median(m.errors_s) * 1000.0) if e.size else float("nan"),
                             "median_abs_error_ms": float(np.median(e)) if e.size else float("nan"),
                             "p95_abs_error_ms": float(np.percentile(e, 95)) if e.size else float("nan")})
    return rows
