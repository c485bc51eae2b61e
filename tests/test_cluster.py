"""A study run on a Dask cluster (``--scheduler``) gives the outputs of a local run.

A local Dask cluster of two worker processes (one thread each) stands in for
a university's cluster: the same jobs (validations, tuning folds, series,
reports) run on its workers, which share this machine's file system as a
cluster's nodes share theirs.
"""

import time

import psutil
import pytest

from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.reports import pipeline, reference as reference_outputs
from gaitwatch_lib.reports.executors import cluster_executor
from gaitwatch_lib.reports.jobs import study_jobs
from gaitwatch_lib.study_manifest import load_study


def _kernels_below(proc) -> list:
    out = []
    for c in proc.children(recursive=True):
        try:
            if any("ipykernel" in part for part in c.cmdline()):
                out.append(c)
        except psutil.Error:
            pass
    return out


def test_a_two_worker_dask_cluster_gives_the_local_runs_outputs(built_reports, tmp_path):
    from distributed import LocalCluster

    local_out, local_results = built_reports
    manifest = default_study_manifest()
    out = tmp_path / "cluster"
    # every trial is validated, tuned and summarised on the cluster; of the reports, the first trial of each
    # experiment (the 30 trial reports are one notebook; the chapters' are tested locally)
    jobs, seen = [], set()
    for job in study_jobs():
        exp = job.parameters.get("experiment")
        if exp is not None and exp not in seen:
            seen.add(exp)
            jobs.append(job)
    assert len(jobs) == 5
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with pipeline.open_executor(scheduler=cluster.scheduler_address) as (executor, slots):
            assert slots == 2
            outcome = pipeline.build(jobs, out, executor, slots, force=True, study=load_study(manifest),
                                     manifest=manifest)
        assert not outcome.summary_error, outcome.summary_error
        failed = {r.job.name: r.error[-2000:] for r in outcome.results if r.status != "built"}
        assert not failed, failed
        assert [r.job.name for r in outcome.results] == [j.name for j in jobs]
        assert _kernels_below(psutil.Process()), "the cluster's workers keep warm kernels"
    # the same summary, series and checked report outputs, byte for byte
    assert (out / "summary.csv").read_bytes() == (local_out / "summary.csv").read_bytes()
    series = sorted(p.name for p in (local_out / "series").glob("*.csv"))
    assert series == sorted(p.name for p in (out / "series").glob("*.csv"))
    for name in series:
        assert (out / "series" / name).read_bytes() == (local_out / "series" / name).read_bytes(), name
    ours = reference_outputs.built_outputs(out)
    local = reference_outputs.built_outputs(local_out)
    assert "summary.csv" in ours and len(ours) == len(jobs) + 1
    diffs = reference_outputs.diff_outputs(ours, {k: v for k, v in local.items() if k in ours})
    assert not diffs, "".join(diffs)[:4000]
    # the cluster closed: its workers' kernels stop with them
    deadline = time.time() + 20
    while _kernels_below(psutil.Process()) and time.time() < deadline:
        time.sleep(0.5)
    assert not _kernels_below(psutil.Process()), "a kernel outlived the cluster"


def test_an_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(ConnectionError, match="tcp://127.0.0.1:1.*no Dask scheduler"):
        cluster_executor("tcp://127.0.0.1:1", timeout_s=2)
    with pytest.raises(ValueError, match="scheduler=''"):
        cluster_executor("")
