"""The notebooks: hygiene of the sources, execution into reports, nbval on the results.

The sources in ``notebooks/`` carry no outputs; the session fixture executes
every report of the default study (as ``gaitwatch reports`` does) into a
temporary folder, and nbval then re-executes those executed notebooks and
compares the outputs of the cells marked ``# NBVAL_CHECK_OUTPUT`` (key
numbers printed in a fixed format): a check that the reports are
reproducible, run after run. The same outputs, and the default study's
``summary.csv``, are compared with the reviewed reference in
``tests/reference/`` (``gaitwatch reference check|update``): a check that the
results did not change.
"""

import json
import subprocess
import sys

import nbformat
import pytest

from gaitwatch_lib.reports import reference as reference_outputs, runner as reports
from gaitwatch_lib.paths import REPO_ROOT, notebooks_dir
from gaitwatch_lib.reports.jobs import after_reports

NOTEBOOKS = sorted(notebooks_dir().glob("*.ipynb"))
MAX_CODE_LINES = 16  # notebooks narrate and call the library; algorithms live in gaitwatch_lib


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found"


def _as_committed(path):
    """The notebook as a commit would store it: through the checkout's clean filter, if it has one.

    ``bootstrap.py lab`` installs nbstripout as the filter, so a notebook a
    student ran in JupyterLab keeps its outputs in the working copy but not in
    a commit; the hygiene checks judge what would be committed.
    """
    attr = subprocess.run(["git", "-C", str(REPO_ROOT), "check-attr", "filter", "--", str(path)],
                          capture_output=True, text=True)
    filt = attr.stdout.rsplit(": ", 1)[-1].strip() if attr.returncode == 0 else ""
    if filt in ("", "unspecified", "unset"):
        return nbformat.read(path, as_version=4)
    clean = subprocess.run(["git", "-C", str(REPO_ROOT), "config", f"filter.{filt}.clean"],
                           capture_output=True, text=True).stdout.strip()
    if not clean:
        return nbformat.read(path, as_version=4)
    out = subprocess.run(clean, shell=True, input=path.read_bytes(), capture_output=True, check=True,
                         cwd=REPO_ROOT, timeout=120)
    return nbformat.reads(out.stdout.decode(), as_version=4)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_hygiene(path):
    nb = _as_committed(path)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "gaitwatch", "notebooks run on the project kernel"
    tagged = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(tagged) == 1, "exactly one cell tagged 'parameters'"
    assert nb.cells[0].cell_type == "markdown" and nb.cells[0].source.startswith("# "), "starts with a title"
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        assert not cell.outputs and cell.execution_count is None, f"cell {i} has stale outputs"
        lines = [ln for ln in cell.source.splitlines() if ln.strip() and not ln.strip().startswith("#")]
        assert len(lines) <= MAX_CODE_LINES, f"cell {i} has {len(lines)} lines: move the work into the library"
        assert not any(ln.lstrip().startswith(("def ", "class ", "lambda")) for ln in lines), \
            f"cell {i} defines a function: algorithms belong in gaitwatch_lib"


def test_every_report_builds(built_reports):
    out, results = built_reports
    failed = {r.job.name: r.error[-3000:] for r in results if r.status != "built"}
    assert not failed, failed
    for r in results:
        html = r.html_path.read_text()
        assert reports.remote_references(html) == [], r.job.name
        assert "Provenance" in html and "sha256" in html, f"{r.job.name} does not show its provenance"
        meta = json.loads((out / f"{r.job.name}.json").read_text())
        assert meta["provenance"]["inputs"], r.job.name


def nbval_sample(results) -> list:
    """The built reports nbval re-executes: every chapter report and the first trial of each experiment.

    The 30 trial reports of the default study are one notebook with different parameters; re-executing
    each costs about 4 minutes of CI for the same check, while every report's checked numbers are still
    compared with tests/reference/ (test_outputs_equal_the_reviewed_reference).
    """
    seen, keep = set(), []
    for r in results:
        if r.status != "built":
            continue
        kind = (r.job.notebook, r.job.parameters.get("experiment"))
        if kind not in seen:
            seen.add(kind)
            keep.append(r)
    return keep


def test_executed_reports_pass_nbval(built_reports):
    out, results = built_reports
    sample = nbval_sample(results)
    assert {r.job.notebook for r in sample} == {r.job.notebook for r in results}
    assert len({r.job.parameters.get("experiment") for r in sample}) - 1 == len(
        {r.job.parameters.get("experiment") for r in results if r.job.notebook == "experiment.ipynb"})
    executed = [str(out / f"{r.job.name}.ipynb") for r in sample]
    assert executed
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--nbval-lax", "-p", "no:cacheprovider",
         "--nbval-kernel-name", "gaitwatch", *executed],
        capture_output=True, text=True, cwd=out, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]
    checked = sum(c.source.startswith("# NBVAL_CHECK_OUTPUT")
                  for p in executed for c in nbformat.read(p, as_version=4).cells)
    assert checked >= len(executed), "every report checks at least one output"


def test_outputs_equal_the_reviewed_reference(built_reports):
    """Every report's checked numbers and summary.csv equal tests/reference/ (refresh: see README)."""
    out, _ = built_reports
    built = reference_outputs.built_outputs(out)
    reference = reference_outputs.reference_outputs()
    assert "summary.csv" in built and len(built) == len(reference)
    diffs = reference_outputs.diff_outputs(built, reference)
    assert not diffs, ("results differ from tests/reference/ (if intended: `gaitwatch reference update`):\n"
                       + "".join(diffs)[:8000])


def test_study_run_outputs_equal_the_one_process_computation(built_reports, tmp_path):
    """summary.csv and series/ from the workers' parts (pipeline) are byte-identical to one process computing
    everything (summary_frame: validate_study, leave_one_out, optimise_each)."""
    out, results = built_reports
    after_reports(results, tmp_path, force=True)
    assert (tmp_path / "summary.csv").read_bytes() == (out / "summary.csv").read_bytes()
    ours = sorted(p.name for p in (out / "series").glob("*.csv"))
    assert ours and ours == sorted(p.name for p in (tmp_path / "series").glob("*.csv"))
    for name in ours:
        assert (tmp_path / "series" / name).read_bytes() == (out / "series" / name).read_bytes(), name


def test_reference_diff_names_the_changed_number(tmp_path):
    """The comparison finds a changed digit and says where; update then makes it the reference."""
    ref = {"outputs/a.txt": "## check 1: x\nrmse_deg : 1.23\n", "summary.csv": "a,b\n1,2\n"}
    built = {"outputs/a.txt": "## check 1: x\nrmse_deg : 1.24\n", "summary.csv": "a,b\n1,2\n"}
    diffs = reference_outputs.diff_outputs(built, ref)
    assert len(diffs) == 1 and "-rmse_deg : 1.23" in diffs[0] and "+rmse_deg : 1.24" in diffs[0]
    assert reference_outputs.diff_outputs(ref, ref) == []
    reference_outputs.update_reference(built, tmp_path)
    assert reference_outputs.diff_outputs(built, reference_outputs.reference_outputs(tmp_path)) == []
