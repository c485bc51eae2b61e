"""Which reports a study gets: one per manual chapter, one per validation trial.

:func:`study_jobs` turns a study manifest into :class:`~gaitwatch_lib.reports.runner.ReportJob`
records; ``gaitwatch reports`` and ``gaitwatch study run`` execute them.
"""

from __future__ import annotations

import html
import re
import sys
import time
from pathlib import Path

from gaitwatch_lib.strict_json import dumps_strict
from gaitwatch_lib.paths import REPO_ROOT, default_study_manifest, reports_dir, resolve
from gaitwatch_lib.reports.pipeline import build, open_executor
from gaitwatch_lib.reports.runner import BuildInterrupted, ReportJob, kept_result, write_index
from gaitwatch_lib.study_manifest import load_study, study_inputs

# The study run's main process imports this module: the paper and summary modules (the numerics) only where
# they are used, so that it schedules without holding them (see .summary_plan).


def _param_path(p: Path) -> str:
    """Paths passed to notebooks: relative to the repo root when inside it (stable cache keys)."""
    p = Path(p).resolve()
    try:
        return str(p.relative_to(REPO_ROOT))
    except ValueError:
        return str(p)


def _first_trial(st, experiment):
    return (st.trials_of(experiment) or st.trials)[0]


def study_jobs(study_path=None) -> list[ReportJob]:
    """The reports of a study, chapters first (see the module docstring)."""
    manifest = resolve(study_path) if study_path else default_study_manifest()
    st = load_study(manifest)
    study_param = "" if manifest == default_study_manifest() else _param_path(manifest)
    inputs = tuple(study_inputs(st))
    jobs = [
        ReportJob("device.ipynb", "device", {"study": study_param}, inputs,
                  "The device and the study (ch. 1)", "Chapters"),
    ]
    axes_inputs = tuple(r.gaitwatch for r in st.recordings if r.chapter == "axes")
    if axes_inputs:
        jobs.append(ReportJob("axes.ipynb", "axes", {"study": study_param}, axes_inputs,
                              "Identification of the sensors' axes (ch. 2)", "Chapters"))
    calib_inputs = tuple(r.gaitwatch for r in st.recordings if r.chapter == "calibration")
    if calib_inputs:
        jobs.append(ReportJob("calibration.ipynb", "calibration", {"study": study_param}, calib_inputs,
                              "Calibration of the sensors (ch. 3)", "Chapters"))
    if st.trials:
        first = _first_trial(st, "normal_gait")
        jobs.append(ReportJob("orientation.ipynb", "orientation", {"study": study_param, "trial": first.id},
                              tuple(p for p in (first.gaitwatch, first.qualisys, first.truth) if p),
                              "Computing the orientation (ch. 4)", "Chapters"))
        jobs.append(ReportJob("qualisys.ipynb", "qualisys", {"study": study_param, "trial": first.id},
                              tuple(p for p in (first.gaitwatch, first.qualisys, first.truth) if p),
                              "The Qualisys method: markers, gaps, synchronisation (ch. 5.1)", "Chapters"))
    for t in st.trials:
        trial_inputs = tuple(p for p in (t.gaitwatch, t.qualisys, t.truth) if p is not None)
        if st.device_profile != "default":
            trial_inputs += (Path(st.device_profile),)
        jobs.append(ReportJob("experiment.ipynb", f"trial_{t.id}",
                              {"study": study_param, "experiment": t.experiment, "trial": t.id},
                              trial_inputs, f"{t.experiment.replace('_', ' ')}: {t.id}", "Experiments (ch. 5)"))
    return jobs


def after_reports(results, out_dir, study_path=None, force: bool = False) -> str:
    """Study-wide outputs after the reports ran (``summary.csv``, ``paper/``); HTML for the index."""
    manifest = resolve(study_path) if study_path else default_study_manifest()
    from gaitwatch_lib.reports.summary import write_study_outputs

    return write_study_outputs(load_study(manifest), out_dir, force=force)


def default_out_dir(manifest: Path) -> Path:
    """``reports/`` for the default study, ``reports/<study folder name>/`` for any other."""
    if manifest.resolve() == default_study_manifest().resolve():
        return reports_dir()
    return reports_dir() / re.sub(r"[^A-Za-z0-9_.-]+", "_", manifest.resolve().parent.name)


class _Progress:
    """A one-line progress bar on stderr (tqdm where available)."""

    def __init__(self, total: int):
        self.t0 = time.perf_counter()
        self.bar = None
        if sys.stderr.isatty():  # a bar for a person; plain lines for logs and CI
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="report", file=sys.stderr, dynamic_ncols=True)
        self.failed = []

    def __call__(self, result, done: int, total: int) -> None:
        if result.status == "failed":
            self.failed.append(result)
            msg = f"failed: {result.job.name}: {result.error.strip().splitlines()[-1] if result.error else ''}"
            (self.bar.write if self.bar else print)(msg)
        if self.bar:
            self.bar.set_postfix_str(f"{result.job.name} {result.status}")
            self.bar.update(1)
        else:
            print(f"[{done}/{total}] {result.status:<7} {result.job.name} ({result.seconds:.1f} s)", file=sys.stderr,
                  flush=True)

    def close(self):
        if self.bar:
            self.bar.close()


def _json_report(study, out, results, seconds: float, status: str) -> dict:
    return {"study": study.name, "manifest": str(study.path), "out": str(out), "status": status,
            "seconds": round(seconds, 2), "index": str(out / "index.html"),
            "reports": [{"name": r.job.name, "status": r.status, "seconds": round(r.seconds, 2),
                         "html": str(r.html_path), "error": (r.error.strip().splitlines() or [""])[-1]}
                        for r in results]}


def run_study(manifest=None, out_dir=None, workers: int = 2, force: bool = False, only=None,
              as_json: bool = False, scheduler: str | None = None) -> int:
    """Build a study's reports (default: the default study into ``reports/``); return the exit status.

    The work runs on ``workers`` local processes, or on the Dask cluster whose
    scheduler is at ``scheduler`` (:mod:`gaitwatch_lib.reports.pipeline`).

    With ``as_json`` one JSON object on stdout lists every report's status
    (``built``, ``skipped``, ``failed``), the study's status (``complete``,
    ``failed``, ``interrupted``) and where the outputs are.
    """
    manifest = resolve(manifest) if manifest else default_study_manifest()
    study = load_study(manifest)
    if study.paper_methods:  # checked here, before any job runs (the paper module imports the numerics)
        from gaitwatch_lib.reports.paper import check_methods

        check_methods(study.paper_methods, f"{manifest}: paper_methods")
    out = Path(out_dir).resolve() if out_dir else default_out_dir(manifest)
    all_jobs = study_jobs(manifest)
    jobs = all_jobs
    if only:
        want = set(only)
        unknown = want - {j.name for j in jobs}
        if unknown:
            raise ValueError(f"--only: unknown report(s) {sorted(unknown)}; known: {[j.name for j in jobs]}")
        jobs = [j for j in jobs if j.name in want]
    t0 = time.perf_counter()
    progress = _Progress(len(jobs))
    try:
        with open_executor(workers, scheduler) as (executor, slots):
            outcome = build(jobs, out, executor, slots, force=force, progress=progress, study=study,
                            manifest=manifest)
    except BuildInterrupted as stop:
        progress.close()
        done = {r.job.name: r for r in stop.results if r.status != "failed"}
        listed = [done.get(j.name) for j in all_jobs]
        write_index([r for r in listed if r is not None], out,
                    title=f"{study.name}: INTERRUPTED build ({len(done)} of {len(jobs)} reports; no summary)",
                    extra_html="<p class='failed'>This build was interrupted: only the reports listed were "
                               "built by it; summary.csv and paper/ were not updated. Run it again to "
                               "complete it.</p>")
        print(f"{study.name}: interrupted after {len(done)} of {len(jobs)} reports; summary.csv and paper/ "
              f"not updated; {out / 'index.html'} says so", file=sys.stderr)
        if as_json:
            print(dumps_strict(_json_report(study, out, stop.results, time.perf_counter() - t0, "interrupted")))
        return 130
    finally:
        progress.close()
    results, extra = outcome.results, outcome.summary_html
    print(outcome.timing_line(slots), file=sys.stderr)
    if outcome.summary_error:
        extra = f"<p class='failed'>{html.escape(outcome.summary_error)}</p>"
        print(outcome.summary_error, file=sys.stderr)
    done = {r.job.name: r for r in results}
    listed = [done.get(j.name) or kept_result(j, out) for j in all_jobs]
    write_index([r for r in listed if r is not None], out, title=f"{study.name}: GaitWatch validation reports",
                extra_html=extra)
    wall = time.perf_counter() - t0
    failed = [r for r in results if r.status == "failed"]
    n_trials = len(study.trials)
    print(f"{study.name}: {len(results)} reports ({sum(r.status == 'skipped' for r in results)} unchanged, "
          f"{len(failed)} failed) for {n_trials} trials in {wall:.1f} s "
          f"({60.0 * n_trials / wall if wall > 0 else float('inf'):.1f} trials/min); {out / 'index.html'}",
          file=sys.stderr)
    if failed:
        print("failures:\n" + "\n".join(f"  {r.job.name}: {(r.error.strip().splitlines() or [''])[-1]}"
                                        for r in failed), file=sys.stderr)
    if as_json:
        print(dumps_strict(_json_report(study, out, results, wall,
                                        "failed" if failed or outcome.summary_error else "complete")))
    return 1 if failed or outcome.summary_error else 0
