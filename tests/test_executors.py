"""Local lanes of compute and report workers (gaitwatch_lib/reports/executors.py) and the order the study run's
scheduler keeps on them (gaitwatch_lib/reports/pipeline.py)."""

import concurrent.futures as cf
import functools
import os
import sys
import time
from pathlib import Path

import pytest

from gaitwatch_lib.reports import pipeline
from gaitwatch_lib.reports.executors import COMPUTE, REPORT, lane_of, local_executor


def _on(lane, fn, *args):
    job = functools.partial(fn, *args)
    job.lane = lane
    return job


def _maps(pid: int) -> str:
    return Path(f"/proc/{pid}/maps").read_text()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/<pid>/maps")
def test_a_lane_changes_kind_once_and_a_report_worker_holds_none_of_the_numerics():
    ex = local_executor(1)
    try:
        compute = ex.submit(os.getpid).result(timeout=120)  # no lane attribute: a compute job
        assert "numpy" in _maps(compute) and "numba" in _maps(compute)  # the library, imported at start
        report = ex.submit(_on(REPORT, os.getpid)).result(timeout=120)
        assert report != compute and ex.switches == 1
        assert "numpy" not in _maps(report) and "scipy" not in _maps(report)
        assert ex.submit(_on(REPORT, os.getpid)).result(timeout=60) == report and ex.switches == 1
        assert ex.pids() == [report]
    finally:
        ex.shutdown()


def test_a_lane_whose_worker_died_gets_a_new_one():
    import signal

    ex = local_executor(1)
    try:
        first = ex.submit(_on(REPORT, os.getpid)).result(timeout=60)
        died = ex.submit(_on(REPORT, os.kill, first, signal.SIGKILL))
        with pytest.raises(cf.process.BrokenProcessPool):
            died.result(timeout=60)
        again = ex.submit(_on(REPORT, os.getpid)).result(timeout=60)
        assert again != first and ex.switches == 0
    finally:
        ex.shutdown()


def test_job_functions_name_their_lane_and_a_wrong_one_is_refused():
    assert lane_of(pipeline.job_report) == REPORT
    assert {lane_of(f) for f in (pipeline.job_validate, pipeline.job_loo, pipeline.job_per_trial,
                                 pipeline.job_series, pipeline.job_summary)} == {COMPUTE}
    ex = local_executor(1)
    with pytest.raises(ValueError, match="lane='gpu'; expected one of"):
        ex.submit(_on("gpu", os.getpid))
    with pytest.raises(ValueError, match="workers=0"):
        local_executor(0)


def _job(priority, name, lane, seconds, done):
    def failed(exc):
        raise exc
    return pipeline._Job(priority, name, _on(lane, time.sleep, seconds), (), done, failed)


class _Threads(cf.ThreadPoolExecutor):
    separate_kinds = True  # as LocalExecutor: the scheduler holds reports while compute may follow


def _run(no_more_compute: bool):
    """A compute job whose end adds another (as the last validation adds the tuning), and a report."""
    ex = _Threads(max_workers=2)
    sched = pipeline._Scheduler(ex, 2)

    def added_later(_):
        sched.add(_job(1, "tune b", COMPUTE, 0.3, later_done))

    def later_done(_):
        if no_more_compute:
            sched.add(_job(1, "summary c", COMPUTE, 0.5, lambda _: None))
            sched.no_more_compute()

    sched.add(_job(0, "validate a", COMPUTE, 0.3, added_later))
    sched.add(_job(2, "report r", REPORT, 0.05, lambda _: None))
    sched.run()
    ex.shutdown()
    return {name.split()[1]: (start, end) for _, name, start, end in sched.log}


def test_reports_wait_for_compute_jobs_that_may_still_follow():
    log = _run(no_more_compute=False)
    # r was free to start beside a, but b follows a: r starts only when b, the last compute job, is done
    assert log["r"][0] >= log["b"][1] - 0.01
    log = _run(no_more_compute=True)
    # told that c is the last compute job, r starts beside it
    assert log["c"][0] - 0.01 <= log["r"][0] < log["c"][1]


def test_without_separate_kinds_a_report_starts_as_soon_as_a_worker_is_free():
    ex = cf.ThreadPoolExecutor(max_workers=2)  # a Dask cluster's executor has no lanes
    sched = pipeline._Scheduler(ex, 2)
    sched.add(_job(0, "validate a", COMPUTE, 0.3, lambda _: None))
    sched.add(_job(2, "report r", REPORT, 0.05, lambda _: None))
    sched.run()
    ex.shutdown()
    log = {name.split()[1]: (start, end) for _, name, start, end in sched.log}
    assert log["r"][1] < log["a"][1]


def test_the_study_runs_main_process_schedules_without_the_numerics():
    """It only schedules: scipy, numba, pandas and matplotlib would cost it about 100 MB for the whole run."""
    import subprocess

    code = ("import sys\n"
            "from gaitwatch_lib.cli import study\n"
            "from gaitwatch_lib.paths import default_study_manifest\n"
            "from gaitwatch_lib.reports import jobs, pipeline, summary_plan\n"
            "from gaitwatch_lib.study_manifest import load_study\n"
            "st = load_study(default_study_manifest())\n"
            "js = jobs.study_jobs(default_study_manifest())\n"
            "summary_plan.stored_outputs_html(st, '.')\n"
            "print(len(js), sorted(m for m in ('scipy', 'numba', 'pandas', 'matplotlib') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    n, heavy = out.stdout.split(" ", 1)
    assert int(n) > 30 and heavy.strip() == "[]", out.stdout
