"""Study-wide outputs: summary.csv, paper figures and tables, and `gaitwatch study run` on a bad trial."""

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from gaitwatch_lib.reports import notebook, summary as study_summary
from gaitwatch_lib.benchmarks import gaitmap
from gaitwatch_lib.validation.trial import validate_trial
from gaitwatch_lib.reports.jobs import run_study as run_study_reports
from gaitwatch_lib.study_manifest import write_study as write_manifest


@pytest.fixture(scope="module")
def two_trials():
    st = notebook.open_study()
    trials = [st.trials_of("normal_gait")[0], st.trials_of("leg_swing")[0]]
    return [validate_trial(t, st.profile(), ["acc", "kf", "inertial"]) for t in trials]


def test_summary_has_the_columns_and_rows_asked_for(two_trials):
    s = study_summary.summary_frame(two_trials, max_evaluations=30)
    for col in ("experiment", "subject", "trial", "segment", "method", "rmse_deg", "bias_deg", "corr",
                "truth_rmse_deg"):
        assert col in s.columns
    assert set(s["experiment"]) == {"normal_gait", "leg_swing"}
    assert set(s["segment"]) == {"left_thigh", "left_shank", "right_thigh", "right_shank"}
    assert {"acc", "kf", "inertial", "kf-loo", "smoother-loo", "kf-per-trial"} <= set(s["method"])
    assert not s.duplicated(["experiment", "trial", "segment", "method"]).any()
    # the lab's per-trial optimisation is optimistic: never worse than the frozen KF on its own trial
    kf = s[s.method == "kf"].set_index(["trial", "segment"])["rmse_deg"]
    per = s[s.method == "kf-per-trial"].set_index(["trial", "segment"])["rmse_deg"]
    assert per.groupby("trial").mean().le(kf.groupby("trial").mean() + 1e-9).all()


# the paper's figures and tables: tests/test_paper.py


def test_study_run_goes_on_and_fails_at_the_end(tmp_path, capsys):
    from gaitwatch_lib.cli.study import run_study
    from gaitwatch_lib.study_manifest import load_study, write_study

    st = notebook.open_study()
    keep = [st.trials_of("leg_swing")[0], st.trials_of("jumping")[0]]
    broken = tmp_path / "broken.mat"
    broken.write_bytes(b"not a GaitWatch recording")
    trials = (keep[0], replace(keep[1], gaitwatch=broken, truth=None))
    small = replace(st, name="two trials", root=tmp_path, trials=trials, recordings=())
    manifest = write_study(small, tmp_path / "study.toml")
    code = run_study(manifest, tmp_path / "out", workers=2)
    err = capsys.readouterr().err
    assert code == 1
    assert "failures:" in err and "trial_S01_jumping_1" in err and "broken.mat" in err
    out = tmp_path / "out"
    assert (out / f"trial_{keep[0].id}.html").exists() and (out / "index.html").exists()
    assert (out / "summary.csv").exists()
    assert load_study(manifest).trials[1].gaitwatch == broken


def test_gaitmap_offsets_are_found(real_data):
    d = real_data("gaitmap_example")
    recs = gaitmap.run(d, out=open("/dev/null", "w"))
    offs = {r["trial"]: r["offset_s"] for r in recs if r["trial"] != "mean"}
    rmse = {(r["trial"], r["method"]): r["rmse_deg"] for r in recs}
    for foot in ("left", "right"):  # issue 6: our best method no worse than vqf on each foot
        ours = min(v for (t, m), v in rmse.items() if t == foot and not m.startswith("vqf"))
        assert ours <= rmse[(foot, "vqf-offline-6d")], (foot, rmse)
    for foot in ("left", "right"):  # real turns: the leak removed with the vertical rate, a real gain
        assert rmse[(foot, "inertial+turns")] < 0.6 * rmse[(foot, "inertial")], (foot, rmse)
    assert all(abs(v) < 0.005 for v in offs.values()), offs  # the streams start together
    shifted = gaitmap.run(d, shift_s=1.234, out=open("/dev/null", "w"))
    for r in shifted:
        if r["trial"] != "mean":
            assert abs(r["offset_s"] - r["expected_offset_s"]) < 0.005, r


def test_a_study_without_truth_or_manoeuvres_builds_every_report(tmp_path):
    """A lab's real study has neither: every report builds and the run exits 0 (the orientation report
    drew the truth's gyro bias and crashed on None before)."""
    st = notebook.open_study()
    trial = replace(st.trials_of("normal_gait")[0], truth=None)
    real_like = replace(st, name="no truth", root=tmp_path, trials=(trial,), recordings=(), simulation=None)
    manifest = write_manifest(real_like, tmp_path / "study.toml")
    out = tmp_path / "out"
    assert run_study_reports(manifest, out, workers=2) == 0
    built = {p.stem for p in out.glob("*.html")} - {"index"}
    assert built == {"device", "orientation", "qualisys", f"trial_{trial.id}"}
    assert "<span class='failed'>" not in (out / "index.html").read_text()
    assert "truth_rmse_deg" not in pd.read_csv(out / "summary.csv").columns
