"""The study run's engine: each trial validated once, tuning folds and reports as jobs on workers.

``gaitwatch study run`` (and ``gaitwatch reports``) used to run every report
in a fresh kernel that imported everything and validated its trial again, and
then validated every trial once more for ``summary.csv``, in one process. Now
the work is split into jobs that any worker runs (:mod:`.executors`: local
processes, or a Dask cluster):

1. **validate** (one job per trial): :func:`validate_trial` with every method,
   stored under ``<out>/.results/`` (:mod:`.trial_results`); skipped when the
   stored result has the same key;
2. **tune** (one job per leave-one-out fold and method, one per trial for the
   lab's per-trial optimisation) and **series** (one per trial): the parts of
   ``summary.csv`` and ``series/`` (:func:`.summary.loo_rows`,
   :func:`.summary.per_trial_rows`), started once every trial is validated;
3. **report** (one job per notebook): executed in a report worker's warm
   kernel (:mod:`.kernels`); a trial's report loads its trial's stored result
   instead of computing it. On local workers the reports start once no compute
   job (1, 2 or the summary) is queued, so that each lane of
   :class:`.executors.LocalExecutor` turns from compute to report worker once;
   on a Dask cluster a trial's report starts as soon as its trial is validated.

This process schedules the jobs (validations first, then tuning, then reports,
never more at once than the workers can run, so that the order holds), joins
the summary's parts in the order one process would write them (the same
bytes: :func:`.summary.summary_frame` is the reference, and the tests compare
the two) and writes the index. Jobs receive paths and ids, not data: a worker
reads the study and the stored results itself, and keeps what it read for its
next job.
"""

from __future__ import annotations

import collections
import contextlib
import concurrent.futures as cf
import dataclasses
import heapq
import itertools
import time
import traceback
from pathlib import Path
from types import SimpleNamespace

from gaitwatch_lib.paths import notebooks_dir
from gaitwatch_lib.reports.executors import COMPUTE, REPORT, lane_of

# This module imports no numerics at its top: a report worker imports it to run :func:`job_report` and
# needs only papermill (the compute jobs import the library when they run; see .executors).

#: Notebooks that take a ``results`` parameter (the folder of stored validations).
RESULTS_NOTEBOOKS = ("experiment.ipynb", "orientation.ipynb", "qualisys.ipynb")
#: Evaluations per tuning search in ``summary.csv`` (as :func:`.summary.summary_frame`).
MAX_EVALUATIONS = 100

# --------------------------------------------------------------------------
# Worker side: jobs (module-level functions: a worker process imports them)
# --------------------------------------------------------------------------

_STUDY: dict = {}
_VALIDATIONS: collections.OrderedDict = collections.OrderedDict()
_KEEP_VALIDATIONS = 64


def _study(manifest: str):
    from gaitwatch_lib.study_manifest import load_study

    p = Path(manifest)
    st = p.stat()
    key = (str(p), st.st_mtime_ns, st.st_size)
    if _STUDY.get("key") != key:
        study = load_study(p)
        _STUDY.clear()
        _STUDY.update(key=key, study=study, profile=study.profile(), trials={t.id: t for t in study.trials})
        _VALIDATIONS.clear()
    return _STUDY


def _slim(tv):
    """A validation without the methods' estimates (what tuning and its rows need)."""
    segs = {s: dataclasses.replace(sv, estimates_deg={}, static_offsets_deg={}) for s, sv in tv.segments.items()}
    return dataclasses.replace(tv, segments=segs)


def _validations(manifest: str, results_dir: str, trial_ids, slim: bool = True) -> list:
    """The stored validations of ``trial_ids`` (computed here if absent), kept for the next job."""
    from gaitwatch_lib.reports.trial_results import trial_validation

    s = _study(manifest)
    out = []
    for tid in trial_ids:
        key = (tid, slim)
        tv = _VALIDATIONS.get(key)
        if tv is None:
            tv = trial_validation(s["trials"][tid], s["profile"], results=results_dir)
            tv = _slim(tv) if slim else tv
            _VALIDATIONS[key] = tv
            while len(_VALIDATIONS) > _KEEP_VALIDATIONS:
                _VALIDATIONS.popitem(last=False)
        else:
            _VALIDATIONS.move_to_end(key)
        out.append(tv)
    return out


def job_validate(manifest: str, trial_id: str, results_dir: str, force: bool = False) -> dict:
    """Validate one trial and store it (skipped when stored with the same key); a small record back."""
    from gaitwatch_lib.reports.trial_results import compute_results

    t0 = time.perf_counter()
    s = _study(manifest)
    tv, computed = compute_results(s["trials"][trial_id], s["profile"], results_dir, force=force)
    if tv is None:
        tv = _validations(manifest, results_dir, [trial_id])[0]
    return {"trial_id": trial_id, "subject": tv.subject, "segments": bool(tv.segments), "computed": computed,
            "seconds": time.perf_counter() - t0}


def job_loo(manifest: str, results_dir: str, method: str, train_ids, test_ids,
            max_evaluations: int = MAX_EVALUATIONS) -> dict:
    """One leave-one-out fold: rows of ``<method>-loo`` for each test trial (by id)."""
    from gaitwatch_lib.reports.summary import loo_rows

    train = _validations(manifest, results_dir, train_ids)
    test = _validations(manifest, results_dir, test_ids)
    return loo_rows(method, train, test, max_evaluations)


def job_per_trial(manifest: str, results_dir: str, trial_id: str, max_evaluations: int = MAX_EVALUATIONS) -> list:
    """The rows ``kf-per-trial`` of one trial."""
    from gaitwatch_lib.reports.summary import per_trial_rows

    return per_trial_rows(_validations(manifest, results_dir, [trial_id])[0], max_evaluations)


def job_series(manifest: str, results_dir: str, trial_id: str, out_dir: str) -> str | None:
    """Write ``series/<trial id>.csv``; its path, or None for a trial without segments."""
    from gaitwatch_lib.reports.series import write_series
    from gaitwatch_lib.reports.trial_results import trial_validation

    s = _study(manifest)
    tv = trial_validation(s["trials"][trial_id], s["profile"], results=results_dir)  # not kept: used once
    p = write_series(tv, out_dir, overwrite=True)
    return str(p) if p is not None else None


def job_summary(manifest: str, results_dir: str, out_dir: str, loo: dict, per_trial: dict, series: list,
                paper_methods=None) -> str:
    """Join the summary's parts and write ``summary.csv``, ``paper/`` and ``summary.json``; the index HTML back."""
    from gaitwatch_lib.reports import summary as summ

    from gaitwatch_lib.reports.paper import PAPER_METHODS, resolve_methods
    from gaitwatch_lib.reports.trial_results import trial_validation
    from gaitwatch_lib.validation.strides import stride_rows

    s = _study(manifest)
    methods = tuple(paper_methods or s["study"].paper_methods or PAPER_METHODS)
    keep = set(resolve_methods(methods))
    base, vals, strides = {}, [], []
    for trial in s["study"].trials:  # one full validation at a time: its rows, then what the paper needs
        tv = trial_validation(trial, s["profile"], results=results_dir)
        base[tv.trial_id] = summ.base_rows(tv)
        strides += stride_rows(tv, study=s["study"].name)
        vals.append(_for_paper(tv, keep))
    loo = loo if len([v for v in vals if v.segments]) >= 2 else {}
    frame = summ.assemble_summary(vals, base, loo, per_trial)
    return summ.finish_study_outputs(s["study"], out_dir, vals, frame, series=[Path(p) for p in series],
                                     strides=strides, paper_methods=methods)


def job_report(job, out_dir: str, force: bool = False):
    """Build one report in this worker's warm kernel (a report worker's, on local lanes)."""
    from gaitwatch_lib.reports.kernels import warm_kernel
    from gaitwatch_lib.reports.runner import run_job

    if _VALIDATIONS:  # the tuning is done (its jobs go first): what it kept is freed for the kernel's use
        _VALIDATIONS.clear()
        _release_memory()
    return run_job(job, Path(out_dir), force, kernel=warm_kernel(notebooks_dir()))


job_report.lane = REPORT  # run by a report worker (.executors)


def _release_memory() -> None:
    """Collect garbage and give freed heap back to the system (glibc's malloc_trim; elsewhere gc only)."""
    import ctypes
    import gc
    import sys

    gc.collect()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)


# --------------------------------------------------------------------------
# This process: scheduling
# --------------------------------------------------------------------------

@dataclasses.dataclass
class _Job:
    priority: int
    name: str
    fn: object
    args: tuple
    done: object  # callable(result)
    failed: object  # callable(exception)

    @property
    def kind(self) -> str:
        return lane_of(self.fn)


class _Scheduler:
    """Runs jobs on an executor, at most ``slots`` at once, lowest priority number first.

    On local lanes (:class:`.executors.LocalExecutor`) a report waits while
    compute jobs are queued or running, so that each lane changes kind once:
    compute jobs may still follow from those running (the tuning follows the
    last validation, the summary the last tuning job) and would otherwise find
    the lanes turned into report workers. :meth:`no_more_compute` (the summary
    is the last compute job) lets the reports start beside the running ones.
    """

    def __init__(self, executor, slots: int):
        self.executor, self.slots = executor, max(1, int(slots))
        self.queue: list = []
        self.running: dict = {}
        self._seq = itertools.count()
        self.log: list = []  #: (kind, name, submitted, finished) in perf_counter seconds
        self.hold_reports = bool(getattr(executor, "separate_kinds", False))
        self._compute_final = False

    def add(self, job: _Job) -> None:
        heapq.heappush(self.queue, (job.priority, next(self._seq), job))

    def no_more_compute(self) -> None:
        """No compute job will be added after those queued: reports may start beside the running ones."""
        self._compute_final = True

    def _may_start(self, job: _Job) -> bool:
        if not self.hold_reports or job.kind != REPORT:
            return True
        if any(j.kind == COMPUTE for *_, j in self.queue):
            return False
        return self._compute_final or not any(j.kind == COMPUTE for j, _ in self.running.values())

    def run(self) -> None:
        while self.queue or self.running:
            while self.queue and len(self.running) < self.slots and self._may_start(self.queue[0][2]):
                _, _, job = heapq.heappop(self.queue)
                self.running[self.executor.submit(job.fn, *job.args)] = (job, time.perf_counter())
            finished, _ = cf.wait(list(self.running), timeout=0.2, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                job, t_submit = self.running.pop(fut)
                self.log.append((job.name.split(" ", 1)[0], job.name, t_submit, time.perf_counter()))
                try:
                    result = fut.result()
                except BaseException as exc:  # noqa: BLE001 - a job's failure is reported, the others go on
                    job.failed(exc)
                else:
                    job.done(result)

    def cancel(self) -> None:
        self.queue.clear()
        for fut in self.running:
            fut.cancel()


def _trial_of(job, study) -> str | None:
    """The trial whose stored validation a report loads, or None."""
    if job.notebook not in RESULTS_NOTEBOOKS or study is None:
        return None
    tid = job.parameters.get("trial") or ""
    return tid if tid in {t.id for t in study.trials} else None


@dataclasses.dataclass
class BuildOutcome:
    """What :func:`build` did: the reports' results (in the jobs' order), the summary's HTML and any error."""

    results: list
    summary_html: str = ""
    summary_error: str = ""
    seconds: dict = dataclasses.field(default_factory=dict)
    jobs: list = dataclasses.field(default_factory=list)  #: (kind, name, start_s, end_s) from the build's start

    def timing_line(self, slots: int) -> str:
        """One line: the jobs run per kind with their total seconds, and how busy the workers were."""
        if not self.jobs:
            return "jobs: none run (everything current)"
        kinds: dict = {}
        for kind, _, a, b in self.jobs:
            n, sec = kinds.get(kind, (0, 0.0))
            kinds[kind] = (n + 1, sec + (b - a))
        busy = sum(sec for _, sec in kinds.values())
        total = self.seconds.get("total_s") or max(b for *_, b in self.jobs)
        return ("jobs: " + ", ".join(f"{k} {n} ({sec:.1f} s)" for k, (n, sec) in kinds.items())
                + f"; {slots} worker(s) busy {100 * busy / (slots * total):.0f} % of {total:.1f} s")


def build(jobs, out_dir, executor, slots: int, force: bool = False, progress=None, study=None,
          manifest=None) -> BuildOutcome:
    """Build ``jobs`` (and, for a ``study``, its summary outputs) on ``executor``; see the module docstring.

    Parameters
    ----------
    jobs : sequence of ReportJob
    out_dir : path
    executor : concurrent.futures.Executor
        :func:`.executors.local_executor` or :func:`.executors.cluster_executor`.
    slots : int
        Jobs at once (the executor's workers).
    force : bool, default False
        Rebuild reports and recompute every stored result and the summary.
    progress : callable(ReportResult, done, total), optional
    study : Study, optional
        With its ``manifest``: validate its trials once and write ``summary.csv``,
        ``series/`` and ``paper/`` (unless they are current).

    Raises
    ------
    BuildInterrupted
        On Ctrl-C (its ``results``: the reports finished before).
    """
    from gaitwatch_lib.reports import summary_plan as summ  # not .summary: this process holds no numerics
    from gaitwatch_lib.reports.runner import BuildInterrupted, ReportResult, is_current
    from gaitwatch_lib.reports.trial_results import RESULTS_DIR

    out = Path(out_dir).resolve()
    results_dir = str(out / RESULTS_DIR)
    jobs = list(jobs)
    t0 = time.perf_counter()
    reports: dict = {}
    sched = _Scheduler(executor, slots)
    outcome = BuildOutcome([])
    manifest = str(Path(manifest).resolve()) if manifest else None

    def finished_report(r) -> None:
        reports[r.job.name] = r
        if progress:
            progress(r, len(reports), len(jobs))

    def add_report(job) -> None:
        def failed(exc):
            finished_report(ReportResult(job, out / f"{job.name}.html", "failed", error=_error_text(exc)))

        sched.add(_Job(2, f"report {job.name}", job_report, (job, str(out), force), finished_report, failed))

    # which reports must be built, and which wait for a trial's validation
    waiting: dict = {}
    for job in jobs:
        if job.notebook in RESULTS_NOTEBOOKS and study is not None:
            job = dataclasses.replace(job, parameters={**job.parameters, "results": results_dir})
        kept = None if force else is_current(job, out)
        if kept is not None:
            finished_report(kept)
            continue
        tid = _trial_of(job, study)
        if tid is None:
            add_report(job)
        else:
            waiting.setdefault(tid, []).append(job)

    summary_html = None
    if study is not None and not force:
        summary_html = summ.stored_outputs_html(study, out)
    want_summary = study is not None and summary_html is None
    records: dict = {}
    parts = {"loo": {}, "per_trial": {}, "series": {}}
    errors: list = []
    to_validate = [t.id for t in study.trials if want_summary or t.id in waiting] if study is not None else []

    def summary_jobs() -> None:
        recs = [SimpleNamespace(trial_id=tid, **{k: records[tid][k] for k in ("subject", "segments")})
                for tid in (t.id for t in study.trials)]
        valid = [r for r in recs if r.segments]
        pending = []
        if len(valid) >= 2:
            for method in summ.LOO_METHODS:
                parts["loo"][method] = {}
                for fold, train, test in summ.loo_folds(recs):
                    pending.append(("loo", method, fold))
                    sched.add(_Job(1, f"tune {method} fold {fold}", job_loo,
                                   (manifest, results_dir, method, train, test, MAX_EVALUATIONS),
                                   _store("loo", method, fold), _fail(f"tuning {method}, fold {fold}")))
        for r in valid:
            sched.add(_Job(1, f"tune kf per trial {r.trial_id}", job_per_trial, (manifest, results_dir, r.trial_id),
                           _store("per_trial", r.trial_id), _fail(f"per-trial tuning of {r.trial_id}")))
            sched.add(_Job(1, f"series {r.trial_id}", job_series, (manifest, results_dir, r.trial_id, str(out)),
                           _store("series", r.trial_id), _fail(f"series of {r.trial_id}")))
        expected["n"] = len(pending) + 2 * len(valid)
        if expected["n"] == 0:
            finish_summary()

    expected = {"n": 0, "got": 0}

    def _store(kind, a, b=None):
        def done(value):
            if kind == "loo":
                parts["loo"][a].update(value)
            else:
                parts[kind][a] = value
            expected["got"] += 1
            if expected["got"] == expected["n"]:
                finish_summary()
        return done

    def _fail(what):
        def failed(exc):
            errors.append(f"{what}: {_error_text(exc)}")
            expected["got"] += 1
            if expected["got"] == expected["n"]:
                finish_summary()
        return failed

    def finish_summary() -> None:
        if errors:
            outcome.summary_error = "summary.csv, series/ and paper/ not written: " + "; ".join(errors)
            return
        series = [parts["series"][tid] for tid in (t.id for t in study.trials) if parts["series"].get(tid)]

        def done(html_text):
            outcome.summary_html = html_text

        def failed(exc):
            outcome.summary_error = f"summary.csv, series/ and paper/ not written: {_error_text(exc)}"

        # on a worker, so that this process keeps the workers busy meanwhile
        sched.add(_Job(1, "summary of the study", job_summary, (manifest, results_dir, str(out), parts["loo"],
                                                   parts["per_trial"], series), done, failed))
        sched.no_more_compute()

    def validated(tid):
        def done(record):
            records[tid] = record
            release(tid)
        return done

    def validation_failed(tid):
        def failed(exc):
            errors.append(f"validation of {tid}: {_error_text(exc)}")
            records[tid] = {"trial_id": tid, "subject": "", "segments": False}
            release(tid)
        return failed

    def release(tid) -> None:
        for job in waiting.pop(tid, []):
            add_report(job)
        if want_summary and len(records) == len(to_validate):
            outcome.seconds["validated_s"] = time.perf_counter() - t0
            if errors:
                outcome.summary_error = "summary.csv, series/ and paper/ not written: " + "; ".join(errors)
            else:
                summary_jobs()

    for tid in to_validate:
        sched.add(_Job(0, f"validate {tid}", job_validate, (manifest, tid, results_dir, force),
                       validated(tid), validation_failed(tid)))
    try:
        sched.run()
    except KeyboardInterrupt:
        sched.cancel()
        raise BuildInterrupted([reports[j.name] for j in jobs if j.name in reports]) from None
    if study is not None and not want_summary:
        outcome.summary_html = summary_html
    outcome.results = [reports[j.name] for j in jobs]
    outcome.seconds["total_s"] = time.perf_counter() - t0
    outcome.jobs = [(kind, name, a - t0, b - t0) for kind, name, a, b in sched.log]
    if outcome.jobs:  # what each job cost, for `gaitwatch bench study` and for a user who wonders
        import json

        from gaitwatch_lib.atomic import write_text_atomic

        write_text_atomic(Path(results_dir) / "timings.json", json.dumps(
            {"slots": slots, "total_s": outcome.seconds["total_s"],
             "jobs": [{"kind": k, "name": n, "start_s": round(a, 3), "end_s": round(b, 3)}
                      for k, n, a, b in outcome.jobs]}, indent=1), overwrite=True)
    return outcome


def _for_paper(tv, keep):
    """What the paper figures and tables need of a validation: the estimates of the methods ``keep``."""
    segs = {s: dataclasses.replace(sv, estimates_deg={m: e for m, e in sv.estimates_deg.items() if m in keep},
                                   gyro_y_dps=None, acc_xz_g=None, acc_saturated=None, vertical_rate_dps=None)
            for s, sv in tv.segments.items()}
    return dataclasses.replace(tv, segments=segs)


def _error_text(exc) -> str:
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return text[-4000:]


def run_jobs(jobs, out_dir=None, workers: int = 2, force: bool = False, progress=None,
             scheduler: str | None = None) -> list[ReportResult]:
    """Build reports on worker processes (each with a warm kernel), or on a Dask cluster.

    Parameters
    ----------
    jobs : sequence of ReportJob
        Names must be unique.
    out_dir : path, optional
        Default ``reports/``.
    workers : int, default 2
        Local worker processes (ignored with ``scheduler``).
    force : bool, default False
        Rebuild reports that are current.
    progress : callable(ReportResult, done, total), optional
    scheduler : str, optional
        Address of a Dask scheduler (:func:`~gaitwatch_lib.reports.executors.cluster_executor`).

    Returns
    -------
    list of ReportResult
        In the order of ``jobs``. Failures do not stop the others; the caller
        decides the exit status.
    """
    from gaitwatch_lib.paths import reports_dir

    out_dir = Path(out_dir) if out_dir else reports_dir()
    jobs = list(jobs)
    names = [j.name for j in jobs]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"report names must be unique; repeated: {sorted(dup)}")
    with open_executor(workers, scheduler) as (executor, slots):
        return build(jobs, out_dir, executor, slots, force=force, progress=progress).results


@contextlib.contextmanager
def open_executor(workers: int = 2, scheduler: str | None = None):
    """Yield ``(executor, slots)``: local worker processes, or the Dask cluster at ``scheduler``.

    On leaving normally the workers finish and stop (their kernels too). On
    Ctrl-C (or any error) nothing queued starts, and the local workers and
    their kernels are stopped at once: every output is written atomically
    when its job ends, so nothing half-written stays behind.
    """
    from gaitwatch_lib.reports.executors import cluster_executor, local_executor, slots

    if scheduler:
        executor = cluster_executor(scheduler)
        try:
            yield executor, slots(executor)
        finally:  # a cluster's workers (and their warm kernels) are not ours to stop
            executor.shutdown(wait=False)
        return
    with _one_thread_per_worker():
        executor = local_executor(max(1, int(workers)))
        yield from _run_local(executor, slots(executor))


#: One BLAS/OpenMP thread in each worker and its kernel: with a thread pool per worker the workers' numpy
#: threads outnumber the cores and spin waiting for each other (measured: a freezing trial's validation,
#: its least squares on LAPACK, 1.4 s alone and 8-15 s beside another worker). Dask's nanny does the same.
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: (Dask's nanny also sets MALLOC_TRIM_THRESHOLD_=65536; here it made the validations and tuning 1.6-1.8x slower.)
_WORKER_ENV = {k: "1" for k in _THREAD_VARS}


@contextlib.contextmanager
def _one_thread_per_worker():
    import os

    saved = {k: os.environ.get(k) for k in _WORKER_ENV}
    for k, v in _WORKER_ENV.items():
        os.environ.setdefault(k, v)  # a value the user set is kept
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _run_local(executor, n_slots: int):
    try:
        yield executor, n_slots
    except BaseException:
        _stop_workers(executor)  # the local workers and their kernels
        executor.shutdown(wait=False, cancel_futures=True)
        _stop_workers(executor)  # again: a worker being started at the first call
        raise
    workers_now = _worker_tree(executor)
    executor.shutdown(wait=True)
    _stop(workers_now)  # a kernel whose worker could not stop it


def _worker_tree(executor) -> list:
    """The executor's worker processes and all their descendants (their kernels), as psutil processes."""
    import psutil  # an ipykernel dependency

    procs = []
    pids = executor.pids() if hasattr(executor, "pids") else list((getattr(executor, "_processes", None) or {}))
    for pid in pids:
        try:
            p = psutil.Process(pid)
            procs += [p] + p.children(recursive=True)
        except psutil.Error:
            continue
    return procs


def _stop(procs) -> None:
    """Terminate processes, then kill what remains after 3 s."""
    import psutil

    for c in procs:
        with contextlib.suppress(psutil.Error):
            c.terminate()
    _, alive = psutil.wait_procs(procs, timeout=3)
    for c in alive:
        with contextlib.suppress(psutil.Error):
            c.kill()


def _stop_workers(executor) -> None:
    _stop(_worker_tree(executor))
