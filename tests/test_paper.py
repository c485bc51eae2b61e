"""Stride-level results (validation/strides.py) and the paper outputs (reports/paper.py)."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from gaitwatch_lib.reports import notebook, paper, summary as study_summary
from gaitwatch_lib.validation import agreement as agr
from gaitwatch_lib.validation import strides
from gaitwatch_lib.validation.gait_events import SideEvents
from gaitwatch_lib.validation.trial import validate_trial

METHODS = ["acc", "lab-kf", "kf", "inertial", "vqf"]


@pytest.fixture(scope="module")
def study_vals():
    st = notebook.open_study()
    trials = [st.trials_of("normal_gait")[0], st.trials_of("leg_swing")[0]]
    return st, [validate_trial(t, st.profile(), METHODS) for t in trials]


def _synthetic_trial(fs_hz=100.0, n=1000, subject="S1", trial_id="T1"):
    """A walking trial of one segment: pitch A(t) sin(2 pi t), an estimate 1.1x it + 0.5 deg, strides of 1 s."""
    from gaitwatch_lib.validation.trial import SegmentValidation, TrialValidation

    t = np.arange(n) / fs_hz
    ref = (20 + 8 * np.sin(2 * np.pi * t / 7)) * np.sin(2 * np.pi * t)  # the range of motion varies
    est = 1.1 * ref + 0.5
    sv = SegmentValidation("left_shank", ref, {"m": est}, {"m": 0.0}, None, 0.0, 0.0, [])
    ic = np.arange(0.5, 9.6, 1.0)
    ev = SideEvents(ic, ic + 0.6, ic + 0.8, "imu")
    return TrialValidation(trial_id, "normal_gait", fs_hz, t, object(), slice(0, 0), {"left_shank": sv}, {},
                           subject=subject, events={"left": {"imu": ev}})


def test_strides_of_a_synthetic_walk_have_the_range_of_motion_of_the_sine():
    tv = _synthetic_trial()
    rows = strides.stride_rows(tv)
    assert len(rows) == 9  # ten contacts 1 s apart: nine strides
    r = rows[0]
    assert (r["start_s"], r["end_s"], r["fc_s"]) == (0.5, 1.5, pytest.approx(1.1))
    ref = tv.segments["left_shank"].reference_deg[50:150]
    assert r["rom_qualisys_deg"] == pytest.approx(ref.max() - ref.min())
    assert r["rom_error_deg"] == pytest.approx(0.1 * r["rom_qualisys_deg"])
    assert r["bias_deg"] == pytest.approx(0.5 + 0.1 * ref.mean())
    assert r["events"].startswith("IC to IC, imu")
    assert all(x["scored"] for x in rows)


def test_a_stride_without_qualisys_is_not_scored():
    tv = _synthetic_trial()
    sv = tv.segments["left_shank"]
    ref = sv.reference_deg.copy()
    ref[50:100] = np.nan  # half of the first stride (0.5-1.5 s)
    tv = dataclasses.replace(tv, segments={"left_shank": dataclasses.replace(sv, reference_deg=ref)})
    rows = strides.stride_rows(tv)
    assert not rows[0]["scored"] and np.isnan(rows[0]["rmse_deg"]) and rows[0]["coverage"] == 0.5
    assert rows[1]["scored"]


def test_normalised_cycles_run_from_one_contact_to_the_next():
    x = np.arange(20.0)
    c = strides.normalise_cycles(x, [0, 10], [10, 20], n_points=11)
    assert c.shape == (2, 11)
    np.testing.assert_allclose(c[0], np.arange(0.0, 11.0), atol=1e-12)
    assert c[1, -1] == 19.0  # the last cycle ends at the last sample
    with pytest.raises(ValueError, match="start, stop"):
        strides.normalise_cycles(x, [5], [5])
    with pytest.raises(ValueError, match="n_points"):
        strides.normalise_cycles(x, [0], [5], n_points=1)


def test_cycle_curves_and_cmc_of_a_scaled_copy():
    curves = strides.cycle_curves(_synthetic_trial(), "left_shank", "m")
    assert curves["gaitwatch"].shape == curves["qualisys"].shape == (9, 101)
    np.testing.assert_allclose(curves["gaitwatch"], 1.1 * curves["qualisys"] + 0.5, atol=1e-9)
    y = np.stack([curves["gaitwatch"], curves["qualisys"]], axis=1)
    assert 0.95 < agr.cmc(y) < 1.0


def test_segment_not_compared_is_an_error():
    with pytest.raises(ValueError, match="segment='right_thigh'"):
        strides.segment_cycles(_synthetic_trial(), "right_thigh")


def test_agreement_rows_use_repeated_measures_over_subjects():
    vals = [_synthetic_trial(subject=s, trial_id=f"T{s}") for s in ("S1", "S2", "S3")]
    sf = study_summary.stride_frame(r for tv in vals for r in strides.stride_rows(tv))
    (row,) = paper.agreement_rows(vals, sf, ["m"])
    assert row["individuals"] == "subject" and row["n_individuals"] == 3 and row["n_strides"] == 27
    assert row["loa_method"].startswith("repeated measures")
    d = 0.1 * vals[0].segments["left_shank"].reference_deg + 0.5
    ba = agr.repeated_measures_loa(np.tile(d, 3), np.zeros(3 * d.size), np.repeat(["S1", "S2", "S3"], d.size))
    assert row["bias_deg"] == pytest.approx(ba.bias) and row["loa_high_deg"] == pytest.approx(ba.loa_high)
    assert row["rom_error_mean_deg"] == pytest.approx(0.1 * sf["rom_qualisys_deg"].mean())
    assert 0.9 < row["icc_rom"] <= 1.0 and 0.95 < row["cmc"] < 1.0


def test_best_frozen_is_chosen_on_the_training_study_not_the_scored_one():
    from gaitwatch_lib.orientation.leg_pitch import LEGS_PARAMS

    scores = {m: s for m, s in LEGS_PARAMS.training_mean_rmse_deg.items() if m in paper.FROZEN_METHODS}
    best = min(scores, key=scores.get)
    assert paper.resolve_methods() == [best, "lab-kf", "vqf"]
    assert paper.resolve_methods(["vqf", "best-frozen", best]) == ["vqf", best]


def test_paper_outputs(study_vals, tmp_path):
    st, vals = study_vals
    s = study_summary.summary_frame(vals, loo=False, per_trial=False)
    sf = study_summary.stride_frame(r for tv in vals for r in strides.stride_rows(tv))
    files, rows = paper.write_paper(vals, s, sf, tmp_path, study_summary.sync_frame(vals))
    names = {p.name for p in files}
    assert {"fig_pitch_normal_gait.pdf", "fig_pitch_normal_gait.svg", "fig_cycles_normal_gait.pdf",
            "fig_bland_altman.pdf", "fig_rmse_by_experiment.pdf", "table_rmse.csv", "table_rmse.tex",
            "table_sync.tex", "table_agreement.csv", "table_agreement.tex"} <= names
    pdf = (tmp_path / "fig_rmse_by_experiment.pdf").read_bytes()
    assert b"/FontFile2" in pdf  # TrueType fonts embedded
    assert "<text" not in (tmp_path / "fig_rmse_by_experiment.svg").read_text()  # text as paths
    tex = (tmp_path / "table_agreement.tex").read_text()
    assert "\\toprule" in tex and "\\midrule" in tex and "\\bottomrule" in tex and "S[table-format" in tex
    assert "Inertial (frozen)" in tex and "ICC(A,1)" in tex and "Bland \\& Altman 2007" in tex
    assert tex.count("\\\\\n") == len(rows) + 1  # a header line, one line per row
    t = pd.read_csv(tmp_path / "table_rmse.csv", index_col=0)
    assert "normal gait" in t.index and "KF (frozen)" in t.columns and t.index.name == "Experiment"
    want = s[(s.trial == vals[0].trial_id) & (s.method == "kf")]["rmse_deg"].mean()
    assert np.isclose(t.loc["normal gait", "KF (frozen)"], want, rtol=1e-3)  # 4 significant digits
    sync = pd.read_csv(tmp_path / "table_sync.csv")
    assert {"Trial", "Offset (s)", "Drift (ppm)"} <= set(sync.columns)
    ag = pd.read_csv(tmp_path / "table_agreement.csv")
    assert {"Bias (deg)", "Bias 95% CI low (deg)", "ICC(A,1) of cycle ROM", "CMC"} <= set(ag.columns)
    assert set(ag["Method"]) <= {"Inertial (frozen)", "Lab's KF (fixed parameters)", "VQF (defaults)"}
    # each row's limits come from every sample of its trials (one trial: independent pairs, said so)
    r = next(r for r in rows if r["experiment"] == "normal_gait" and r["segment"] == "left_shank"
             and r["method"] == "inertial")
    sv = vals[0].segments["left_shank"]
    ba = agr.bland_altman(sv.estimates_deg["inertial"], sv.reference_deg)
    assert r["loa_method"] == "independent pairs" and r["loa_low_deg"] == pytest.approx(ba.loa_low)
    assert "far too narrow" in paper.agreement_caption(rows)


def test_paper_figures_and_tables_are_deterministic(study_vals, tmp_path):
    st, vals = study_vals
    s = study_summary.summary_frame(vals, loo=False, per_trial=False)
    sf = study_summary.stride_frame(r for tv in vals for r in strides.stride_rows(tv))
    a, _ = paper.write_paper(vals, s, sf, tmp_path / "a", study_summary.sync_frame(vals))
    b, _ = paper.write_paper(vals, s, sf, tmp_path / "b", study_summary.sync_frame(vals))
    for pa, pb in zip(a, b):
        assert pa.read_bytes() == pb.read_bytes(), pa.name


def test_summary_has_a_subject_column_and_the_strides_file_its_columns(study_vals):
    st, vals = study_vals
    s = study_summary.summary_frame(vals, loo=False, per_trial=False)
    assert list(s.columns[:3]) == ["experiment", "subject", "trial"] and set(s["subject"]) == {"S01"}
    sf = study_summary.stride_frame(r for tv in vals for r in strides.stride_rows(tv, study=st.name))
    assert tuple(sf.columns) == study_summary.STRIDE_COLUMNS
    walk = sf[sf["experiment"] == "normal_gait"]
    assert len(walk) and walk["events"].str.startswith("IC to IC").all() and walk["fc_s"].notna().all()
    assert (walk["fc_s"] > walk["start_s"]).all() and (walk["fc_s"] < walk["end_s"]).all()
    swing = sf[sf["experiment"] == "leg_swing"]
    assert len(swing) and swing["events"].str.startswith("between rate peaks").all()
    # every walking bout begins and ends with a stride flagged as its edge (initiation, termination)
    one = walk[walk["method"] == walk["method"].iloc[0]]
    for _, g in one.groupby(["trial", "segment"]):
        g = g.sort_values("start_s")
        joined = np.isclose(g["start_s"].to_numpy()[1:], g["end_s"].to_numpy()[:-1])
        assert g["bout_edge"].iloc[0] and g["bout_edge"].iloc[-1]
        assert (g["bout_edge"].to_numpy()[1:-1] == ~(joined[:-1] & joined[1:])).all()


def test_the_manifest_chooses_the_paper_methods_and_refuses_unknown_ones(tmp_path):
    from gaitwatch_lib.errors import FileFormatError
    from gaitwatch_lib.study_manifest import load_study, write_study

    st = notebook.open_study()
    small = dataclasses.replace(st, trials=st.trials[:1], recordings=(), paper_methods=("kf", "vqf"))
    p = write_study(small, tmp_path / "study.toml")
    assert load_study(p).paper_methods == ("kf", "vqf")
    p.write_text(p.read_text().replace('paper_methods = ["kf", "vqf"]', 'paper_methods = ["kf", "ukf"]'))
    from gaitwatch_lib.reports.jobs import run_study

    with pytest.raises(ValueError, match=r"study.toml: paper_methods: unknown method 'ukf'; allowed: \['best-frozen'"):
        run_study(p, tmp_path / "out")  # refused before any job starts
    assert not (tmp_path / "out").exists()
    p.write_text(p.read_text().replace('paper_methods = ["kf", "ukf"]', 'paper_methods = "kf"'))
    with pytest.raises(FileFormatError, match="paper_methods is 'kf'; expected a non-empty list"):
        load_study(p)
