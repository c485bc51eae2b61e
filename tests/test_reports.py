"""The report machinery: MathML, self-contained HTML, skipping unchanged reports."""

import json
import signal
import subprocess
import sys
import time

import nbformat
import psutil
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

from gaitwatch_lib.paths import REPO_ROOT
from gaitwatch_lib.reports import pipeline, runner as reports
from gaitwatch_lib.reports.provenance import record, sha256_file


def test_latex_to_mathml():
    md = "Pitch $\\theta = \\operatorname{atan2}(-a_x, a_z)$ and\n\n$$\\omega = \\frac{u - b}{k}$$\n\ncode `$x$` stays"
    out = reports.latex_to_mathml(md)
    assert out.count("<math") == 2
    assert 'display="block"' in out and 'display="inline"' in out
    assert "`$x$`" in out  # code spans untouched
    assert "$" not in out.replace("`$x$`", "")


def test_dollar_amounts_in_prose_are_left_alone():
    assert reports.latex_to_mathml("costs 5 $ and 6 $") == "costs 5 $ and 6 $"


def test_exported_html_is_self_contained():
    nb = new_notebook(metadata={"kernelspec": {"name": "gaitwatch", "display_name": "x", "language": "python"}})
    nb.cells = [new_markdown_cell("# Title\n\n$$a = b$$"), new_code_cell("1 + 1")]
    nb.cells[1].outputs = [nbformat.v4.new_output("execute_result", {"text/plain": "2"}, execution_count=1)]
    html = reports.notebook_to_html(nb)
    assert reports.remote_references(html) == []
    assert "cdnjs" not in html and "<math" in html


def test_provenance_records_inputs(tmp_path):
    f = tmp_path / "a.bin"
    f.write_bytes(b"abc")
    prov = record([f], {"x": 1.5})
    (name, digest), = prov.inputs.items()
    assert digest == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    assert prov.parameters == {"x": 1.5}
    assert prov.library_version and prov.git_commit
    assert "sha256" in prov._repr_html_()
    with pytest.raises(FileNotFoundError):
        record([tmp_path / "missing"])
    assert sha256_file(f) == digest


def test_run_job_builds_then_skips(tmp_path, monkeypatch):
    nbdir = tmp_path / "nbs"
    nbdir.mkdir()
    nb = new_notebook(metadata={"kernelspec": {"name": "gaitwatch", "display_name": "x", "language": "python"}})
    params = new_code_cell("x = 1")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, new_code_cell("from gaitwatch_lib.reports.runner import publish_summary\n"
                                      "publish_summary(double=2 * x)\nprint(2 * x)")]
    nbformat.write(nb, nbdir / "t.ipynb")
    monkeypatch.setattr(reports, "notebooks_dir", lambda: nbdir)
    data = tmp_path / "input.txt"
    data.write_text("v1")
    job = reports.ReportJob("t.ipynb", "t", {"x": 21}, (data,), "T", "Tests")
    out = tmp_path / "out"
    r1 = reports.run_job(job, out)
    assert r1.status == "built", r1.error
    assert r1.summary == {"double": 42}
    html = (out / "t.html").read_text()
    assert "42" in html and reports.remote_references(html) == []
    meta = json.loads((out / "t.json").read_text())
    assert meta["provenance"]["parameters"] == {"x": 21}
    assert reports.run_job(job, out).status == "skipped"
    data.write_text("v2")  # an input changed: rebuilt
    assert reports.run_job(job, out).status == "built"
    assert reports.run_job(job, out).status == "skipped"
    monkeypatch.setattr(reports, "environment_fingerprint", lambda: "numpy==0.0.1")  # a pin changed: rebuilt
    assert reports.run_job(job, out).status == "built"
    idx = reports.write_index([r1], out)
    assert "t.html" in idx.read_text()


def test_failed_notebook_is_reported(tmp_path, monkeypatch):
    nbdir = tmp_path / "nbs"
    nbdir.mkdir()
    nb = new_notebook(metadata={"kernelspec": {"name": "gaitwatch", "display_name": "x", "language": "python"}})
    nb.cells = [new_code_cell("raise ValueError('bad input file x.mat')")]
    nbformat.write(nb, nbdir / "f.ipynb")
    # the job runs in a worker process: the notebook is named by its absolute path, not a patched folder
    ok = new_notebook(metadata=nb.metadata)
    ok.cells = [new_code_cell("print('fine')")]
    nbformat.write(ok, nbdir / "ok.ipynb")
    res, fine = pipeline.run_jobs([reports.ReportJob(str(nbdir / "f.ipynb"), "f"),
                                   reports.ReportJob(str(nbdir / "ok.ipynb"), "ok")], tmp_path / "out", workers=1)
    assert res.status == "failed" and "bad input file x.mat" in res.error
    assert fine.status == "built", "a failed notebook does not stop the next one (its kernel is replaced)"
    assert "fine" in (tmp_path / "out" / "ok.html").read_text()


def test_one_ctrl_c_stops_a_study_run_within_seconds(tmp_path):
    """SIGINT during `gaitwatch study run`: exit 130 in seconds, no traceback, no kernel left running,
    an index that says so."""
    out = tmp_path / "out"
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "gaitwatch_lib", "study", "run",
                                 str(REPO_ROOT / "data" / "default_study" / "study.toml"), "--out", str(out),
                                 "--force"], stdout=subprocess.DEVNULL, stderr=err_file,
                                # Ctrl-C as a terminal delivers it: ipykernel's init_signal leaves SIGINT
                                # ignored in a test process that started a kernel app, and a child inherits that
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        main = psutil.Process(proc.pid)
        deadline = time.time() + 60
        while time.time() < deadline and not main.children():
            time.sleep(0.1)  # wait until the build is under way: the first kernels are starting up
        time.sleep(1.0)      # (a kernel still starting kept a thread pool waiting for a minute before)
        kernels = {c.pid for c in main.children(recursive=True)}
        proc.send_signal(signal.SIGINT)
        t0 = time.time()
        proc.wait(timeout=60)
    assert time.time() - t0 < 10, "one Ctrl-C must stop the build within seconds"
    err = err_path.read_text()
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    assert "interrupted" in err
    time.sleep(0.5)
    alive = [pid for pid in kernels if psutil.pid_exists(pid)
             and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE]
    assert not alive, "a notebook kernel outlived the interrupted build"
    assert not (out / "summary.csv").exists(), "no summary claims a complete study"
    assert "INTERRUPTED" in (out / "index.html").read_text()
    assert not list(out.glob(".*.tmp")), "no half-written output left behind"
