"""Gait events of the IMU and of the markers against the simulator's true contacts (a study nobody tuned on).

:func:`events_benchmark` validates every trial of a simulated study
(:func:`~gaitwatch_lib.validation.trial.validate_trial`, which finds each
leg's events, :mod:`gaitwatch_lib.validation.gait_events`) and pairs, per
trial, leg and event (initial contact IC, final contact FC):

- ``imu-truth``: the shank IMU's events against the true contacts;
- ``markers-truth``: the marker events (on the GaitWatch clock through the
  trial's synchronisation) against the true contacts inside the capture;
- ``imu-markers``: the IMU's events inside the capture against the markers'.

:func:`summarise` pools them per experiment, event and source: matched,
missed and extra events, median and 95th percentile of the absolute error
and the median signed error (ms), and the 95th percentile without the first
and last event of each walking bout (:func:`bout_edges`: gait initiation
and termination, where a shank's swing is not that of steady walking); :func:`format_table` prints it with the
targets (IMU against truth, normal and fast walking: median <= 10 ms, 95th
percentile <= 30 ms). Command (:mod:`gaitwatch_lib.cli.bench.events`)::

    gaitwatch bench events --seed 29 --subjects 2 --trials-per-experiment 2

The detectors' constant lags were chosen on seed 11; the default seed is 29.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.study_manifest import load_study
from gaitwatch_lib.validation.gait_events import match_events
from gaitwatch_lib.validation.trial import validate_trial_flagged

#: Largest |error| of a matched pair (s).
TOLERANCE_S = 0.1
#: The targets: IMU against truth, these experiments, median and 95th percentile of |error| (ms).
TARGET_EXPERIMENTS, TARGET_MEDIAN_MS, TARGET_P95_MS = ("normal_gait", "fast_walking"), 10.0, 30.0
#: Margin (s) inside the capture's ends where marker events are scored.
EDGE_S = 0.2
#: Events of one kind further apart than this (s) belong to different walking bouts.
BOUT_GAP_S = 2.5


def bout_edges(times_s, gap_s: float = BOUT_GAP_S) -> np.ndarray:
    """Whether each event is the first or the last of its walking bout.

    Parameters
    ----------
    times_s : array_like, shape (n,)
        Sorted times of one leg's events of one kind (s).
    gap_s : float, default :data:`BOUT_GAP_S`
        Events further apart than this (s) are in different bouts.

    Returns
    -------
    ndarray of bool, shape (n,)

    Examples
    --------
    >>> print(bout_edges([1.0, 2.0, 3.0, 9.0, 10.0, 11.0]).astype(int))
    [1 0 1 1 0 1]
    """
    t = np.asarray(times_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    new = np.r_[True, np.diff(t) > gap_s]
    last = np.r_[new[1:], True]
    return new | last


def _inside(t, span):
    t = np.asarray(t, dtype=float)
    return t if span is None else t[(t >= span[0] + EDGE_S) & (t <= span[1] - EDGE_S)]


def trial_rows(tv, tolerance_s: float = TOLERANCE_S) -> list[dict]:
    """The matches of one validated trial: one row per leg x event x source, with the signed errors (s)."""
    rows = []
    for side, ev in tv.events.items():
        imu, mk, span = ev.get("imu"), ev.get("markers"), ev.get("capture_s")
        pairs = []
        for name, attr, truth in (("IC", "ic_s", ev.get("truth_ic_s")), ("FC", "fc_s", ev.get("truth_fc_s"))):
            if imu is not None and truth is not None:
                pairs.append((name, "imu-truth", getattr(imu, attr), truth, 0))
            if mk is not None and truth is not None:
                pairs.append((name, "markers-truth", getattr(mk, attr), _inside(truth, span),
                              mk.dropped_in_turns if name == "IC" else 0))
            if imu is not None and mk is not None:
                pairs.append((name, "imu-markers", _inside(getattr(imu, attr), span), getattr(mk, attr), 0))
        for name, source, det, ref, dropped in pairs:
            m = match_events(det, ref, tolerance_s)
            ref = np.sort(np.asarray(ref, dtype=float))
            edge = bout_edges(ref)[np.searchsorted(ref, m.reference_s)] if m.reference_s.size else np.zeros(0, bool)
            rows.append({"trial": tv.trial_id, "experiment": tv.experiment, "side": side, "event": name,
                         "source": source, "errors_s": m.errors_s, "bout_edge": edge, "missed": m.n_missed,
                         "extra": m.n_extra, "dropped_in_turns": dropped})
    return rows


def events_benchmark(study, tolerance_s: float = TOLERANCE_S) -> list[dict]:
    """Validate every trial of a simulated study and match its events (:func:`trial_rows` of each).

    Parameters
    ----------
    study : Study or path
        A simulated study (trials with truth).
    tolerance_s : float, default :data:`TOLERANCE_S`

    Returns
    -------
    list of dict
        The rows of every trial (trials that could not be validated give
        their IMU rows only).
    """
    if not hasattr(study, "trials"):
        study = load_study(study)
    prof = study.profile()
    rows = []
    for trial in study.trials:
        tv = validate_trial_flagged(trial, prof, methods=("gyro",))
        rows += trial_rows(tv, tolerance_s)
    return rows


def summarise(rows) -> list[dict]:
    """Per experiment x event x source: n matched, missed, extra, dropped in turns, |error| median and p95, median (ms).

    ``p95_steady_ms`` is the 95th percentile of |error| without the events
    that are the first or last of their walking bout (``bout_edge`` of the
    rows, :func:`bout_edges` of the reference events).
    """
    groups = {}
    for r in rows:
        groups.setdefault((r["experiment"], r["event"], r["source"]), []).append(r)
    out = []
    for (exp, event, source), rs in sorted(groups.items()):
        e = np.concatenate([np.asarray(r["errors_s"], float) for r in rs]) * 1e3
        edge = np.concatenate([np.asarray(r.get("bout_edge", np.zeros(len(r["errors_s"]), bool)), bool)
                               for r in rs])
        steady = e[~edge]
        nan = float("nan")
        out.append({"experiment": exp, "event": event, "source": source, "n": int(e.size),
                    "missed": sum(r["missed"] for r in rs), "extra": sum(r["extra"] for r in rs),
                    "dropped_in_turns": sum(r["dropped_in_turns"] for r in rs),
                    "median_abs_ms": float(np.median(np.abs(e))) if e.size else nan,
                    "p95_abs_ms": float(np.percentile(np.abs(e), 95)) if e.size else nan,
                    "p95_steady_ms": float(np.percentile(np.abs(steady), 95)) if steady.size else nan,
                    "median_ms": float(np.median(e)) if e.size else nan})
    return out


def format_table(summary) -> str:
    """The table ``gaitwatch bench events`` prints, and the targets' verdict."""
    f = lambda v: "-" if not np.isfinite(v) else f"{v:.1f}"  # noqa: E731
    lines = [f"{'experiment':13s} {'event':5s} {'source':13s} {'n':>5s} {'missed':>6s} {'extra':>5s} "
             f"{'turns':>5s} {'med|e| ms':>9s} {'p95|e| ms':>9s} {'med e ms':>8s} {'p95 steady':>10s}"]
    ok = True
    for r in summary:
        lines.append(f"{r['experiment']:13s} {r['event']:5s} {r['source']:13s} {r['n']:5d} {r['missed']:6d} "
                     f"{r['extra']:5d} {r['dropped_in_turns']:5d} {f(r['median_abs_ms']):>9s} "
                     f"{f(r['p95_abs_ms']):>9s} {f(r['median_ms']):>8s} {f(r['p95_steady_ms']):>10s}")
        if r["source"] == "imu-truth" and r["experiment"] in TARGET_EXPERIMENTS:
            ok &= r["n"] > 0 and r["median_abs_ms"] <= TARGET_MEDIAN_MS and r["p95_abs_ms"] <= TARGET_P95_MS
    lines.append("(turns: marker events, IC and FC together, dropped in turns, on the IC line; missed counts them "
                 "too; errors are detected minus reference; p95 steady: without the first and last event of each "
                 "walking bout, gait initiation and termination)")
    lines.append(f"target: IMU against truth in {', '.join(TARGET_EXPERIMENTS)}, median |error| <= "
                 f"{TARGET_MEDIAN_MS:g} ms and 95th percentile <= {TARGET_P95_MS:g} ms for IC and FC -> "
                 f"{'holds' if ok else 'FAILS'}")
    return "\n".join(lines) + "\n"
