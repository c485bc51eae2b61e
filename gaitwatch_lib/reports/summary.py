"""Study-wide results: ``summary.csv``, paper figures (PDF, SVG) and tables (CSV, LaTeX).

Everything here is computed from :func:`gaitwatch_lib.validation.trial.validate_trial`
on every trial of a study, with the same parameters the reports use, so the
paper's numbers are the reports' numbers. Written under ``<out>/``:

- ``summary.csv``: one row per experiment x trial x segment x method, with
  the agreement against Qualisys (``rmse_deg``, ``bias_deg``, ``corr``, ...)
  and, for simulated trials, against the truth (``truth_rmse_deg``, ...);
  methods include the honest leave-one-trial-out tuned variants
  (``kf-loo``, ``smoother-loo``) and the lab's per-trial optimisation
  (``kf-per-trial``, optimistic by construction);
- ``series/<trial id>.csv``: per trial with segments, one row per GaitWatch
  sample: the Qualisys pitch, every method's pitch, gap, saturation and
  standing flags (:mod:`gaitwatch_lib.reports.series`; ``series/README.txt``
  names the columns); a stale file of a trial that now fails is removed;
- ``strides.csv``: one row per segment x cycle (stride) x method: its
  start and end on the GaitWatch clock, the events that defined it, the
  range of motion by both systems and its error, RMSE and bias
  (:mod:`gaitwatch_lib.validation.strides`);
- ``paper/``: the agreement table, cycle-normalised curves, Bland-Altman
  with repeated-measures limits, pitch traces, RMSE and synchronisation
  tables (:mod:`gaitwatch_lib.reports.paper`).
"""

from __future__ import annotations

import concurrent.futures as cf
import html
import json
import sys
from pathlib import Path

import numpy as np

from gaitwatch_lib.atomic import atomic_path, write_text_atomic
from gaitwatch_lib.reports.series import remove_stale_series, write_study_series
from gaitwatch_lib.reports.summary_plan import LOO_METHODS, loo_folds, outputs_key as _outputs_key
from gaitwatch_lib.reports.summary_plan import stored_outputs_html  # noqa: F401  (part of this module's API)
from gaitwatch_lib.orientation.leg_pitch import METHODS, leg_pitch
from gaitwatch_lib.tuning.legs import leave_one_out, optimise_each, tune
from gaitwatch_lib.reports import paper
from gaitwatch_lib.validation.metrics import agreement, static_offset_deg
from gaitwatch_lib.validation.strides import stride_rows
from gaitwatch_lib.validation.trial import SEGMENTS, TrialValidation, validate_trial_flagged



def validate_study(study, methods=METHODS, workers: int = 1) -> list:
    """:func:`validate_trial` on every trial (threads); a trial that fails is flagged, the others go on."""
    prof = study.profile()
    if workers <= 1:
        return [validate_trial_flagged(t, prof, methods) for t in study.trials]
    with cf.ThreadPoolExecutor(workers) as pool:
        return list(pool.map(lambda t: validate_trial_flagged(t, prof, methods), study.trials))


def _rows_for(tv, method, est_by_seg, extra=None):
    rows = []
    for seg, sv in tv.segments.items():
        est = est_by_seg[seg]
        q = agreement(est, sv.reference_deg)
        row = {"experiment": tv.experiment, "subject": tv.subject, "trial": tv.trial_id, "segment": seg,
               "method": method,
               "rmse_deg": q.rmse_deg, "bias_deg": q.bias_deg, "sd_deg": q.sd_deg, "max_abs_deg": q.max_abs_deg,
               "corr": q.corr, "loa_low_deg": q.loa_low_deg, "loa_high_deg": q.loa_high_deg,
               "rom_estimate_deg": q.rom_estimate_deg, "rom_reference_deg": q.rom_reference_deg,
               "n_samples": q.n, "gap_fraction": sv.gap_fraction, "saturated_fraction": sv.saturated_fraction}
        if sv.truth_deg is not None:
            qt = agreement(est, sv.truth_deg)
            row.update(truth_rmse_deg=qt.rmse_deg, truth_bias_deg=qt.bias_deg, truth_corr=qt.corr)
            row["reference_rmse_deg"] = agreement(sv.reference_deg, sv.truth_deg).rmse_deg
        if tv.sync is not None:
            row.update(sync_offset_s=tv.sync.offset_s, sync_drift_ppm=tv.sync.drift_ppm)
        row.update(extra or {})
        rows.append(row)
    return rows


def _retuned(tv, method, params):
    out = {}
    for seg, sv in tv.segments.items():
        est = leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, saturated=sv.acc_saturated, params=params,
                        vertical_rate_dps=sv.vertical_rate_dps)
        try:
            est = est - static_offset_deg(est, sv.reference_deg, tv.quiet)
        except ValueError:
            pass
        out[seg] = est
    return out


def base_rows(tv) -> list[dict]:
    """The rows of one trial's methods as validated (the first block of ``summary.csv``)."""
    if not tv.segments:
        return []
    rows = []
    for method in next(iter(tv.segments.values())).estimates_deg:
        rows += _rows_for(tv, method, {s: sv.estimates_deg[method] for s, sv in tv.segments.items()})
    return rows


def loo_rows(method: str, train, test, max_evaluations: int = 100) -> dict:
    """One fold: ``method`` tuned on ``train``, rows ``<method>-loo`` of each trial of ``test`` (by trial id)."""
    params = tune(method, list(train), max_evaluations=max_evaluations)[0]
    return {tv.trial_id: _rows_for(tv, f"{method}-loo", _retuned(tv, method, params)) for tv in test}


def per_trial_rows(tv, max_evaluations: int = 100) -> list[dict]:
    """The lab's way for one trial: the KF optimised on the trial itself (rows ``kf-per-trial``)."""
    (res,) = optimise_each("kf", [tv], max_evaluations)
    return _rows_for(tv, "kf-per-trial", _retuned(tv, "kf", res["params"]))


def assemble_summary(validations, base: dict, loo: dict, per_trial: dict):
    """``summary.csv``'s frame from its parts, in :func:`summary_frame`'s order.

    Parameters
    ----------
    validations : sequence of TrialValidation
        The study's trials, in order.
    base : dict
        Trial id -> :func:`base_rows`.
    loo : dict
        Method -> (trial id -> rows of :func:`loo_rows`); empty when not computed.
    per_trial : dict
        Trial id -> :func:`per_trial_rows`; empty when not computed.
    """
    import pandas as pd

    ids = [v.trial_id for v in validations if v.segments]
    rows = [r for i in ids for r in base[i]]
    for method in LOO_METHODS:
        if method in loo:
            rows += [r for i in ids for r in loo[method][i]]
    if per_trial:
        rows += [r for i in ids for r in per_trial[i]]
    return pd.DataFrame(rows)


def summary_frame(validations, loo: bool = True, per_trial: bool = True, max_evaluations: int = 100):
    """The rows of ``summary.csv`` as a DataFrame (see the module docstring).

    Computed here in one process; ``gaitwatch study run`` computes the same
    parts (:func:`base_rows`, :func:`loo_rows` per fold of :func:`loo_folds`,
    :func:`per_trial_rows`) in its workers and joins them with
    :func:`assemble_summary`: the same rows, in the same order.
    """
    import pandas as pd

    vals = [v for v in validations if v.segments]
    rows = []
    for tv in vals:
        rows += base_rows(tv)
    if loo and len(vals) >= 2:
        for method in LOO_METHODS:
            for tv, res in zip(vals, leave_one_out(method, vals, max_evaluations)):
                rows += _rows_for(tv, f"{method}-loo", _retuned(tv, method, res["params"]))
    if per_trial:
        for tv, res in zip(vals, optimise_each("kf", vals, max_evaluations)):
            rows += _rows_for(tv, "kf-per-trial", _retuned(tv, "kf", res["params"]))
    return pd.DataFrame(rows)


def sync_frame(validations):
    """Per trial: the synchronisation found and, for simulated trials, the truth and the errors."""
    import pandas as pd

    rows = []
    for tv in validations:
        r = {"experiment": tv.experiment, "trial": tv.trial_id,
             "offset_s": tv.sync.offset_s if tv.sync else np.nan,
             "drift_ppm": tv.sync.drift_ppm if tv.sync else np.nan,
             "drift_se_ppm": getattr(tv.sync, "drift_se_ppm", np.nan) if tv.sync else np.nan,
             "drift_estimated": bool(getattr(tv.sync, "drift_constrained", True)) if tv.sync else False,
             "correlation": tv.sync.correlation if tv.sync else np.nan, "status": tv.status()}
        if tv.truth_sync and tv.sync:
            r.update(true_offset_s=tv.truth_sync["offset_s"], true_drift_ppm=tv.truth_sync["drift_ppm"],
                     offset_error_samples=(tv.sync.offset_s - tv.truth_sync["offset_s"]) * tv.fs_hz,
                     drift_error_ppm=tv.sync.drift_ppm - tv.truth_sync["drift_ppm"])
        r["problems"] = "; ".join(tv.problems)
        rows.append(r)
    return pd.DataFrame(rows)


STRIDE_COLUMNS = ("study", "subject", "experiment", "trial", "segment", "stride", "start_s", "end_s", "duration_s",
                  "fc_s", "events", "bout_edge", "method", "rom_gaitwatch_deg", "rom_qualisys_deg", "rom_error_deg", "rmse_deg",
                  "bias_deg", "coverage", "scored")


def stride_frame(rows):
    """``strides.csv``'s frame from :func:`~gaitwatch_lib.validation.strides.stride_rows` of every trial."""
    import pandas as pd

    return pd.DataFrame(list(rows), columns=list(STRIDE_COLUMNS))


def summary_html(summary, sync, agreement_rows=()) -> str:
    """The index page's summary: the agreement table, mean RMSE per experiment and method, synchronisation."""
    if not len(summary):
        return ""
    t = paper.readable_rmse(paper.rmse_by_experiment(summary)).round(2)
    parts = [paper.agreement_html(list(agreement_rows)),
             "<h2>Pitch RMSE against Qualisys (deg), mean over trials and segments</h2>",
             t.to_html(na_rep="-"),
             f"<p>{html.escape(paper.PARAMETER_NOTE)} "
             "Full table: <a href='summary.csv'>summary.csv</a>; per stride: <a href='strides.csv'>strides.csv</a>; "
             "paper figures and tables: <a href='paper/'>paper/</a>.</p>"]
    if "truth_rmse_deg" in summary:
        parts += ["<h3>Against the simulation's truth (deg)</h3>",
                  paper.readable_rmse(paper.rmse_by_experiment(summary, "truth_rmse_deg")).round(2).to_html(na_rep="-")]
    parts += ["<h3>Synchronisation</h3>", paper.readable_sync(sync).round(5).to_html(index=False, na_rep="-")]
    return "\n".join(parts)


def finish_study_outputs(study, out_dir, vals, summary, series=None, strides=None, paper_methods=None) -> str:
    """Write ``summary.csv``, ``strides.csv``, ``series/`` (unless given), ``paper/``; return the index HTML.

    ``vals`` are every trial's validations in the study's order, ``summary``
    the frame of :func:`summary_frame` (or :func:`assemble_summary`),
    ``strides`` the rows of :func:`~gaitwatch_lib.validation.strides.stride_rows`
    of every trial (computed from ``vals`` when not given), ``paper_methods``
    the methods of the agreement table (:func:`gaitwatch_lib.reports.paper.resolve_methods`; default:
    the study's ``paper_methods``, else :data:`~gaitwatch_lib.reports.paper.PAPER_METHODS`).
    """
    out = Path(out_dir)
    for tv in vals:  # what the reports flag, on the console too
        for p in tv.problems:
            print(f"flagged: {tv.trial_id}: {p}", file=sys.stderr)
    with atomic_path(out / "summary.csv", overwrite=True) as tmp:
        summary.to_csv(tmp, index=False, float_format="%.6g")
    if strides is None:
        strides = [r for tv in vals for r in stride_rows(tv, study=study.name)]
    sf = stride_frame(strides)
    with atomic_path(out / "strides.csv", overwrite=True) as tmp:
        sf.to_csv(tmp, index=False, float_format="%.6g")
    if series is None:
        series, stale = write_study_series(vals, out)
    else:
        stale = remove_stale_series(series, out)
    for p in stale:
        print(f"removed {p}: its trial has no series now (see the flagged lines)", file=sys.stderr)
    sync = sync_frame(vals)
    methods = tuple(paper_methods or getattr(study, "paper_methods", ()) or paper.PAPER_METHODS)
    _, rows = paper.write_paper(vals, summary, sf, out / "paper", sync, methods=methods)
    html_text = summary_html(summary, sync, rows)
    stored = {"cache_key": _outputs_key(study), "html": html_text, "series": [Path(p).name for p in series]}
    write_text_atomic(out / "summary.json", json.dumps(stored), overwrite=True)
    return html_text


def write_study_outputs(study, out_dir, workers: int = 2, force: bool = False) -> str:
    """Validate every trial, write ``summary.csv``, ``strides.csv``, ``series/`` and ``paper/``; the index HTML.

    Skipped (the stored HTML returned) when the study's files and the library
    are unchanged since the outputs were written, unless ``force``. This is
    the whole computation in one process; ``gaitwatch study run`` does the
    same in its workers (:mod:`gaitwatch_lib.reports.pipeline`).
    """
    if not force:
        html_text = stored_outputs_html(study, out_dir)
        if html_text is not None:
            return html_text
    vals = validate_study(study, workers=workers)
    return finish_study_outputs(study, out_dir, vals, summary_frame(vals))
