"""The study run's parts: stored trial results, warm kernels, the summary's parts joined in order."""

import dataclasses
import pickle
import shutil

import nbformat
import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.reports import summary as summ
from gaitwatch_lib.reports import trial_results as tr_results
from gaitwatch_lib.reports.kernels import WarmKernel
from gaitwatch_lib.study_manifest import load_study
from gaitwatch_lib.validation.trial import validate_trial_flagged


@pytest.fixture(scope="module")
def study():
    return load_study(default_study_manifest())


def _same(a, b):
    assert a.trial_id == b.trial_id and list(a.segments) == list(b.segments)
    assert a.sync.offset_s == b.sync.offset_s and a.sync.drift_ppm == b.sync.drift_ppm
    for seg in a.segments:
        sa, sb = a.segments[seg], b.segments[seg]
        assert list(sa.estimates_deg) == list(sb.estimates_deg)
        np.testing.assert_array_equal(sa.reference_deg, sb.reference_deg)
        for m in sa.estimates_deg:
            np.testing.assert_array_equal(sa.estimates_deg[m], sb.estimates_deg[m])


def test_a_stored_result_is_used_only_while_its_key_holds(study, tmp_path):
    prof = study.profile()
    trial = study.trials[0]
    store = tmp_path / "results"
    tv, computed = tr_results.compute_results(trial, prof, store)
    assert computed and tr_results.results_path(store, trial.id).exists()
    assert tr_results.compute_results(trial, prof, store) == (None, False), "a current result is not recomputed"
    # the stored result is what a fresh computation gives, for every method and for a subset
    _same(tr_results.trial_validation(trial, prof, results=store), validate_trial_flagged(trial, prof))
    _same(tr_results.trial_validation(trial, prof, ["inertial", "kf"], results=store),
          validate_trial_flagged(trial, prof, ["inertial", "kf"]))
    # another option is another key: computed, not taken from the store
    key = tr_results.results_key(trial, prof)
    assert tr_results.results_key(trial, prof, max_gap_s=0.1) == key, "the default given explicitly is the same"
    assert tr_results.results_key(trial, prof, max_gap_s=0.2) != key
    assert tr_results.results_key(trial, prof, ["kf"]) != key
    # a changed input file changes the key
    copy = tmp_path / trial.gaitwatch.name
    shutil.copy(trial.gaitwatch, copy)
    moved = dataclasses.replace(trial, gaitwatch=copy)
    assert tr_results.results_key(moved, prof) == key, "the same bytes elsewhere are the same input"
    with open(copy, "ab") as fh:
        fh.write(b"\0")
    assert tr_results.results_key(moved, prof) != key


def test_a_foreign_or_damaged_store_counts_as_absent(study, tmp_path):
    prof = study.profile()
    trial = study.trials[0]
    path = tr_results.results_path(tmp_path, trial.id)
    path.write_bytes(b"not a pickle")
    assert tr_results.load_results(path) is None and tr_results.stored_key(path) is None
    path.write_bytes(pickle.dumps({"format": 999, "key": "x"}))
    assert tr_results.load_results(path) is None
    tv, computed = tr_results.compute_results(trial, prof, tmp_path)
    assert computed
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # truncated (a crash cannot do this: writes are atomic)
    assert tr_results.load_results(path, tr_results.results_key(trial, prof)) is None


def test_the_summary_from_its_parts_equals_the_one_process_frame(study):
    vals = [validate_trial_flagged(t, study.profile()) for t in study.trials]
    ref = summ.summary_frame(vals)
    folds = summ.loo_folds(vals)
    assert [f for f, _, _ in folds] == sorted({v.subject for v in vals}), "several subjects: one fold each"
    by_id = {v.trial_id: v for v in vals}
    loo = {m: {} for m in summ.LOO_METHODS}
    for m in summ.LOO_METHODS:
        for _, train, test in folds:
            loo[m].update(summ.loo_rows(m, [by_id[i] for i in train], [by_id[i] for i in test]))
    per_trial = {v.trial_id: summ.per_trial_rows(v) for v in vals if v.segments}
    parts = summ.assemble_summary(vals, {v.trial_id: summ.base_rows(v) for v in vals}, loo, per_trial)
    assert parts.to_csv(index=False, float_format="%.6g") == ref.to_csv(index=False, float_format="%.6g")


def test_loo_folds_are_subjects_when_there_are_several():
    from types import SimpleNamespace as NS

    vals = [NS(trial_id=f"t{i}", subject=s, segments=ok) for i, (s, ok) in
            enumerate([("S1", True), ("S2", True), ("S1", True), ("S2", False), ("S3", True)])]
    assert summ.loo_folds(vals) == [("S1", ["t1", "t4"], ["t0", "t2"]), ("S2", ["t0", "t2", "t4"], ["t1"]),
                                    ("S3", ["t0", "t1", "t2"], ["t4"])]


def test_a_warm_kernel_runs_each_notebook_in_a_clean_namespace(tmp_path):
    meta = {"kernelspec": {"name": "gaitwatch", "display_name": "x", "language": "python"}}
    first = new_notebook(metadata=meta)
    first.cells = [new_code_cell("import os, sys\nleft_behind = 42\nprint(os.getpid())")]
    second = new_notebook(metadata=meta)
    second.cells = [new_code_cell("import os\nprint(os.getpid())\nprint('left_behind' in dir())\nprint(os.getcwd())")]
    broken = new_notebook(metadata=meta)
    broken.cells = [new_code_cell("raise RuntimeError('boom')")]
    for name, nb in (("first", first), ("second", second), ("broken", broken)):
        nbformat.write(nb, tmp_path / f"{name}.ipynb")
    k = WarmKernel(cwd=tmp_path)
    try:
        out1 = k.execute(tmp_path / "first.ipynb", {})
        pid = out1.cells[0].outputs[0]["text"].strip()
        out2 = k.execute(tmp_path / "second.ipynb", {})
        lines = out2.cells[0].outputs[0]["text"].split()
        assert lines[0] == pid, "the same kernel process ran both"
        assert lines[1] == "False", "no name of the first notebook is left in the second"
        assert lines[2] == str(tmp_path)
        assert out2.cells[0].execution_count == 1, "execution counts start at 1 in every notebook"
        with pytest.raises(Exception, match="boom"):
            k.execute(tmp_path / "broken.ipynb", {})
        out3 = k.execute(tmp_path / "second.ipynb", {})
        assert out3.cells[0].outputs[0]["text"].split()[0] != pid, "a failed notebook's kernel is replaced"
    finally:
        k.shutdown()
