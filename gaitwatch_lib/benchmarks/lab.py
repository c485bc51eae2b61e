"""Does the validation protocol hold on trials shaped like real lab recordings? (a study the methods were not tuned on)

Real trials have turns, subjects facing any direction, two-marker segments,
short captures that are mostly standing, clipped heel strikes and clocks that
start seconds apart. The simulator's ``realism="lab"`` study has all of them
(:func:`gaitwatch_lib.simulate.study.simulate_study`), with truth. On such a
study, of a seed nobody tuned on, :func:`lab_benchmark` measures what the
protocol must deliver:

- **marker pitch** against the marker-defined axis's true pitch, through the
  turns: RMSE per trial and segment, in the segment's own sagittal plane (the
  default) beside the manual's fixed-plane projection;
- **synchronisation**: offset error in GaitWatch samples on every trial;
  drift error on trials whose drift was estimated (at least 20 s of motion),
  and which trials had it fixed at zero as unconstrained;
- **methods**: RMSE against Qualisys per trial, segment and method; per
  experiment and segment the best frozen method against vqf; and the
  robustness rule: no robust method (every method but the teaching baselines
  ``acc`` and ``gyro`` and the lab's own ``lab-kf``) more than
  :data:`ROBUST_MARGIN_DEG` worse than the plain ``kf`` on any trial and segment.

Command (:mod:`gaitwatch_lib.cli.bench.lab`)::

    gaitwatch bench lab --seed 7 --trials-per-experiment 2

simulates the study into a temporary folder (or takes ``--study``), and
prints the tables and whether each requirement holds.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.io.qualisys import read_markers
from gaitwatch_lib.io.truth import load_truth
from gaitwatch_lib.orientation.leg_pitch import METHODS
from gaitwatch_lib.study_manifest import load_study
from gaitwatch_lib.validation.marker_pitch import segment_pitch
from gaitwatch_lib.validation.metrics import agreement
from gaitwatch_lib.validation.trial import SEGMENTS, sync_truth_errors, validate_trial_flagged

#: Methods outside the robustness rule: the teaching baselines and the lab's own filter.
NOT_ROBUST = ("acc", "gyro", "lab-kf")
#: Methods the rule applies to.
ROBUST_METHODS = tuple(m for m in METHODS if m not in NOT_ROBUST)
#: Largest RMSE excess over the plain KF allowed to a robust method (deg).
ROBUST_MARGIN_DEG = 2.0
#: Requirements: marker pitch RMSE (deg), offset error (GaitWatch samples), drift error (ppm).
MARKER_RMSE_MAX_DEG, OFFSET_MAX_SAMPLES, DRIFT_MAX_PPM = 1.0, 1.0, 20.0


def marker_rows(trial, markers, sync, truth, quiet_gw_s=None) -> list[dict]:
    """Marker pitch (segment plane and lab plane) against the marker-axis truth, per segment of one trial.

    ``<plane>_rmse_deg`` raw, and ``<plane>_aligned_rmse_deg`` with the mean error over the quiet
    standing ``quiet_gw_s`` (GaitWatch clock, s) removed first, as the protocol aligns every
    estimate there (a constant offset of the marker triangle does not enter any result).
    """
    rows = []
    t_true = np.asarray(truth["arrays"]["time_s"], float)
    for seg in SEGMENTS:
        row = {"trial": trial.id, "experiment": trial.experiment, "segment": seg}
        for plane in ("segment", "lab"):
            try:
                mp = segment_pitch(markers, seg, plane=plane, marker_set=trial.markers)
            except (KeyError, ValueError) as exc:
                row[f"{plane}_rmse_deg"] = float("nan")
                row["note"] = str(exc)
                continue
            t_gw = sync.to_gaitwatch_time(mp.time_s)
            ref = np.interp(t_gw, t_true, np.asarray(truth["arrays"][f"marker_axis_pitch_deg/{seg}"], float),
                            left=np.nan, right=np.nan)
            row[f"{plane}_rmse_deg"] = agreement(mp.pitch_deg, ref).rmse_deg
            err = mp.pitch_deg - ref
            q = np.isfinite(err) & (t_gw >= quiet_gw_s[0]) & (t_gw <= quiet_gw_s[1]) if quiet_gw_s else None
            off = float(np.mean(err[q])) if q is not None and q.any() else float("nan")
            row[f"{plane}_aligned_rmse_deg"] = agreement(mp.pitch_deg - off, ref).rmse_deg
            if plane == "segment":
                row["ml_source"] = ", ".join(f"{k} {v:.0%}" for k, v in mp.ml_source.items() if v > 0)
        rows.append(row)
    return rows


def lab_benchmark(study, methods=METHODS) -> dict:
    """Validate every trial of a simulated study; tables of marker pitch, synchronisation and methods.

    Parameters
    ----------
    study : Study or path
        A simulated study (its trials have truth).
    methods : sequence of str, default every leg method

    Returns
    -------
    dict
        ``marker``, ``sync`` and ``methods``: lists of row dicts (see the
        module docstring); ``problems``: trial id -> list of flagged problems.
    """
    if not hasattr(study, "trials"):
        study = load_study(study)
    prof = study.profile()
    out = {"marker": [], "sync": [], "methods": [], "problems": {}}
    for trial in study.trials:
        if trial.truth is None:
            raise ValueError(f"trial {trial.id!r} of {study.path}: no truth; this benchmark needs a simulated study")
        tv = validate_trial_flagged(trial, prof, methods)
        out["problems"][trial.id] = list(tv.problems)
        truth = load_truth(trial.truth)
        s = tv.sync
        row = {"trial": trial.id, "experiment": trial.experiment, "validated": tv.validated,
               "true_drift_ppm": truth["qualisys_clock"]["drift_ppm"]}
        if s is not None:
            row.update(sync_truth_errors(tv), drift_ppm=s.drift_ppm,
                       drift_constrained=bool(getattr(s, "drift_constrained", True)),
                       motion_s=float(getattr(s, "motion_s", np.nan)))
            quiet_s = (float(tv.time_s[tv.quiet.start]), float(tv.time_s[tv.quiet.stop - 1]))
            out["marker"] += marker_rows(trial, read_markers(trial.qualisys), s, truth, quiet_s)
        else:
            row["reason"] = tv.status()
        out["sync"].append(row)
        for seg, sv in tv.segments.items():
            for m, est in sv.estimates_deg.items():
                out["methods"].append({"trial": trial.id, "experiment": trial.experiment, "segment": seg,
                                       "method": m, "rmse_deg": agreement(est, sv.reference_deg).rmse_deg,
                                       "truth_rmse_deg": agreement(est, sv.truth_deg).rmse_deg
                                       if sv.truth_deg is not None else float("nan")})
    return out


def robustness_violations(method_rows, margin_deg: float = ROBUST_MARGIN_DEG, robust=ROBUST_METHODS) -> list[dict]:
    """Rows where a robust method's RMSE exceeds the plain KF's by more than ``margin_deg`` on a trial and segment."""
    kf = {(r["trial"], r["segment"]): r["rmse_deg"] for r in method_rows if r["method"] == "kf"}
    bad = []
    for r in method_rows:
        if r["method"] in robust and r["method"] != "kf":
            base = kf.get((r["trial"], r["segment"]))
            if base is not None and not r["rmse_deg"] <= base + margin_deg:
                bad.append({**r, "kf_rmse_deg": base, "excess_deg": r["rmse_deg"] - base})
    return bad


def best_against_vqf(method_rows, candidates=ROBUST_METHODS) -> list[dict]:
    """Per experiment and segment: the mean RMSE of each candidate, the best one (not vqf), and vqf's."""
    import pandas as pd

    d = pd.DataFrame(method_rows)
    d = d[d["method"].isin(candidates)]
    mean = d.pivot_table(index=["experiment", "segment"], columns="method", values="rmse_deg", aggfunc="mean")
    rows = []
    for (exp, seg), r in mean.iterrows():
        others = r.drop("vqf", errors="ignore")
        best = str(others.idxmin())
        rows.append({"experiment": exp, "segment": seg, "best": best, "best_rmse_deg": float(others.min()),
                     "vqf_rmse_deg": float(r.get("vqf", np.nan)), "kf_rmse_deg": float(r.get("kf", np.nan))})
    return rows


def requirements(res: dict) -> dict:
    """Whether each of issue 13's requirements holds on one :func:`lab_benchmark` result, with its figures.

    Returns
    -------
    dict
        ``marker_within`` / ``marker_segments`` (trial-segments within
        :data:`MARKER_RMSE_MAX_DEG`, aligned), ``marker_worst_deg``;
        ``offset_worst_samples``; ``drift_errors_ppm`` (trial -> error, where
        estimated) and ``drift_unestimated_20s`` (trials with at least 20 s of
        motion whose drift was fixed at 0); ``vqf_cells_won`` / ``vqf_cells``
        (experiment x segment cells where the best frozen method is no worse
        than vqf); ``robust_violations`` (rows of :func:`robustness_violations`);
        and per requirement a bool: ``marker``, ``offset``, ``drift``, ``vqf``, ``robust``.
    """
    own = np.array([r.get("segment_aligned_rmse_deg", np.nan) for r in res["marker"]], float)
    worst = float(np.nanmax(own)) if np.isfinite(own).any() else float("nan")
    off_ok, offsets, drift_err, unest = True, [], {}, []
    for r in res["sync"]:
        if not r["validated"] and "offset_error_gw_samples" not in r:
            off_ok = False
            continue
        offsets.append(abs(r["offset_error_gw_samples"]))
        if r.get("drift_constrained", True):
            drift_err[r["trial"]] = r["drift_error_ppm"]
        elif r.get("motion_s", 0.0) >= 20.0:
            unest.append(r["trial"])
    off_worst = float(max(offsets)) if offsets else float("nan")
    cells = best_against_vqf(res["methods"])
    won = sum(1 for r in cells if r["best_rmse_deg"] <= r["vqf_rmse_deg"])
    bad = robustness_violations(res["methods"])
    return {"marker_within": int(np.sum(own <= MARKER_RMSE_MAX_DEG)), "marker_segments": int(own.size),
            "marker_worst_deg": worst, "marker": bool(worst <= MARKER_RMSE_MAX_DEG),
            "offset_worst_samples": off_worst, "offset": bool(off_ok and off_worst <= OFFSET_MAX_SAMPLES),
            "drift_errors_ppm": drift_err, "drift_unestimated_20s": unest,
            "drift": bool(not unest and all(abs(e) <= DRIFT_MAX_PPM for e in drift_err.values())),
            "vqf_cells_won": won, "vqf_cells": len(cells), "vqf": won == len(cells),
            "robust_violations": bad, "robust": not bad}


def format_seed_table(rows) -> str:
    """One line per seed of ``(seed, requirements(res))``: what ``gaitwatch bench lab --seeds`` prints."""
    L = [f"{'seed':>6s} {'marker <= 1 deg':>16s} {'worst':>6s} {'offset worst':>13s} {'drift err max':>14s} "
         f"{'>=20 s fixed':>13s} {'cells vs vqf':>13s} {'robustness':>11s}"]
    for seed, q in rows:
        errs = [abs(e) for e in q["drift_errors_ppm"].values()]
        L.append(f"{seed:>6d} {q['marker_within']:>9d} of {q['marker_segments']:<3d} {_fmt(q['marker_worst_deg']):>6s} "
                 f"{_fmt(q['offset_worst_samples'], '.2f'):>13s} {_fmt(max(errs) if errs else None, '.1f'):>14s} "
                 f"{len(q['drift_unestimated_20s']):>13d} {q['vqf_cells_won']:>6d} of {q['vqf_cells']:<3d} "
                 f"{len(q['robust_violations']):>4d} cases")
    for name, label in (("marker", "marker pitch"), ("offset", "offset"), ("drift", "drift"),
                        ("vqf", "best frozen method vs vqf"), ("robust", "robustness")):
        failing = [str(seed) for seed, q in rows if not q[name]]
        L.append(f"requirement: {label} -> " + (f"FAILS on seed(s) {', '.join(failing)}" if failing else "holds"))
    return "\n".join(L) + "\n"


def _fmt(v, spec=".2f") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def format_report(res: dict) -> str:
    """The tables and requirement lines printed by ``gaitwatch bench lab``."""
    L = ["Marker pitch against the marker axis's true pitch (RMSE deg), own sagittal plane | lab's fixed plane;",
         "raw, and aligned (mean error over the quiet standing removed, as the protocol aligns every estimate)",
         f"{'trial':28s} {'segment':12s} {'own raw':>8s} {'aligned':>8s} {'lab raw':>8s} {'aligned':>8s}  "
         "medio-lateral axis from"]
    for r in res["marker"]:
        L.append(f"{r['trial']:28s} {r['segment']:12s} {_fmt(r.get('segment_rmse_deg')):>8s} "
                 f"{_fmt(r.get('segment_aligned_rmse_deg')):>8s} {_fmt(r.get('lab_rmse_deg')):>8s} "
                 f"{_fmt(r.get('lab_aligned_rmse_deg')):>8s}  {r.get('ml_source', r.get('note', ''))}")
    own = np.array([r.get("segment_aligned_rmse_deg", np.nan) for r in res["marker"]], float)
    lab = np.array([r.get("lab_aligned_rmse_deg", np.nan) for r in res["marker"]], float)
    worst = float(np.nanmax(own)) if own.size else np.nan
    L.append(f"aligned RMSE over {own.size} trial-segments: own plane mean {np.nanmean(own):.2f}, worst {worst:.2f}, "
             f"within {MARKER_RMSE_MAX_DEG:g} deg {int(np.sum(own <= MARKER_RMSE_MAX_DEG))}; lab plane mean "
             f"{np.nanmean(lab):.2f}, worst {np.nanmax(lab):.2f}")
    q = requirements(res)
    L.append(f"requirement: marker pitch within {MARKER_RMSE_MAX_DEG} deg RMSE (aligned) on every segment -> "
             f"{'holds' if q['marker'] else 'FAILS'}")
    L += ["", "Synchronisation against the true clock",
          f"{'trial':28s} {'offset err (samples)':>21s} {'drift (ppm)':>11s} {'true':>7s} {'error':>7s} "
          f"{'motion s':>8s}  drift"]
    for r in res["sync"]:
        if not r["validated"] and "offset_error_gw_samples" not in r:
            L.append(f"{r['trial']:28s} refused: {r.get('reason', '')[:90]}")
            continue
        constrained = r.get("drift_constrained", True)
        L.append(f"{r['trial']:28s} {_fmt(r['offset_error_gw_samples'], '+.2f'):>21s} {_fmt(r['drift_ppm'], '+.1f'):>11s} "
                 f"{_fmt(r['true_drift_ppm'], '+.1f'):>7s} {_fmt(r['drift_error_ppm'], '+.1f') if constrained else '-':>7s} "
                 f"{_fmt(r.get('motion_s'), '.1f'):>8s}  {'estimated' if constrained else 'fixed at 0 (unconstrained)'}")
    L.append(f"requirement: offset within {OFFSET_MAX_SAMPLES:g} sample on every trial -> "
             f"{'holds' if q['offset'] else 'FAILS'}")
    L.append(f"requirement: drift within {DRIFT_MAX_PPM:g} ppm where estimated, every trial with >= 20 s of "
             f"motion estimated -> {'holds' if q['drift'] else 'FAILS'}")
    L += ["", "Best frozen method against vqf, mean RMSE against Qualisys per experiment and segment (deg)",
          f"{'experiment':14s} {'segment':12s} {'best':>10s} {'RMSE':>6s} {'vqf':>6s} {'kf':>6s}"]
    for r in best_against_vqf(res["methods"]):
        L.append(f"{r['experiment']:14s} {r['segment']:12s} {r['best']:>10s} {_fmt(r['best_rmse_deg']):>6s} "
                 f"{_fmt(r['vqf_rmse_deg']):>6s} {_fmt(r['kf_rmse_deg']):>6s}")
    L.append(f"requirement: the best frozen method no worse than vqf per experiment and segment -> "
             f"{'holds' if q['vqf'] else 'FAILS'}")
    bad = q["robust_violations"]
    L += ["", f"Robustness: methods {', '.join(ROBUST_METHODS)} against the plain kf, every trial and segment"]
    import pandas as pd

    d = pd.DataFrame(res["methods"])
    if len(d):
        kf = d[d["method"] == "kf"].set_index(["trial", "segment"])["rmse_deg"]
        d = d[d["method"].isin(ROBUST_METHODS)].copy()
        d["excess_deg"] = d["rmse_deg"].to_numpy() - kf.reindex(list(zip(d["trial"], d["segment"]))).to_numpy()
        worst = d.groupby("method")["excess_deg"].max().reindex(ROBUST_METHODS)
        L.append("worst excess over kf (deg): " + ", ".join(f"{m} {_fmt(v, '+.2f')}" for m, v in worst.items()))
    for r in bad:
        L.append(f"  {r['trial']} {r['segment']} {r['method']}: {r['rmse_deg']:.2f} vs kf {r['kf_rmse_deg']:.2f}")
    L.append(f"requirement: none more than {ROBUST_MARGIN_DEG:g} deg worse than kf -> "
             f"{'holds' if not bad else f'FAILS ({len(bad)} cases)'}")
    return "\n".join(L) + "\n"
