"""Per-trial time series ``series/<trial id>.csv`` (gaitwatch_lib/reports/series.py) and their hook in summary.py."""

import functools
import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from gaitwatch_lib.io.truth import load_truth
from gaitwatch_lib.reports import notebook, series, summary as study_summary
from gaitwatch_lib.validation.trial import validate_trial

METHODS = ["acc", "kf"]


@pytest.fixture(scope="module")
def study():
    return notebook.open_study()


@pytest.fixture(scope="module")
def tv(study):
    """A simulated normal-gait trial (quiet standing at the start, then walking)."""
    return validate_trial(study.trials_of("normal_gait")[0], study.profile(), METHODS)


def study_trial(tv):
    return notebook.open_study().trial(tv.trial_id)


def _failed(tv):
    """The trial as it is when synchronisation fails (validate_trial's and summary's failure result)."""
    return replace(tv, sync=None, quiet=slice(0, 0), segments={}, problems=["synchronisation failed: test"])


def _with_gap(tv, seg, stop_s):
    """``tv`` with the marker pitch of ``seg`` removed from the capture's start to ``stop_s``."""
    sv = tv.segments[seg]
    ref = sv.reference_deg.copy()
    cut = (tv.time_s >= tv.sync.offset_s) & (tv.time_s < stop_s)
    ref[cut] = np.nan
    return replace(tv, segments={**tv.segments, seg: replace(sv, reference_deg=ref)}), cut


def test_columns_and_length(tv):
    df = series.series_frame(tv)
    assert len(df) == tv.time_s.size
    want = ["time_s", "standing"]
    for seg, sv in tv.segments.items():
        want += [f"{seg}_qualisys_pitch_deg"] + [f"{seg}_{m}_pitch_deg" for m in sv.estimates_deg]
        want += [f"{seg}_gap", f"{seg}_saturated"]
    assert list(df.columns) == want
    assert len(tv.segments) == 4 and set(sv.estimates_deg) == set(METHODS)
    assert df["standing"].dtype == bool and df["left_thigh_gap"].dtype == bool
    np.testing.assert_array_equal(df["time_s"], tv.time_s)


def test_columns_are_the_validations_arrays(tv):
    df = series.series_frame(tv)
    for seg, sv in tv.segments.items():
        ref = df[f"{seg}_qualisys_pitch_deg"].to_numpy()
        np.testing.assert_array_equal(ref, sv.reference_deg)  # NaN exactly where the reference is NaN
        assert np.isnan(ref).any() and np.isfinite(ref).any()  # outside the capture, and inside
        for m, est in sv.estimates_deg.items():
            np.testing.assert_array_equal(df[f"{seg}_{m}_pitch_deg"], est)
        np.testing.assert_array_equal(df[f"{seg}_saturated"], sv.acc_saturated)


def test_gap_flag_marks_a_gap_inside_the_capture_only(tv):
    seg = "right_shank"
    gapped, cut = _with_gap(tv, seg, tv.sync.offset_s + 1.0)
    df = series.series_frame(gapped)
    assert cut.sum() > 150  # 1 s at 200 Hz
    gap = df[f"{seg}_gap"].to_numpy()
    assert gap[cut].all()
    before = tv.time_s < tv.sync.offset_s  # no capture yet: NaN but no gap
    assert before.any() and np.isnan(df[f"{seg}_qualisys_pitch_deg"][before]).all() and not gap[before].any()
    assert not df["left_thigh_gap"].any()  # the others untouched (the simulated trial has no long gap)
    np.testing.assert_array_equal(np.flatnonzero(gap), np.flatnonzero(cut))  # exactly the gap put in


def test_saturated_flag_is_the_units(tv):
    seg = "left_shank"
    sat = np.zeros(tv.time_s.size, bool)
    sat[1234:1240] = True
    sv = replace(tv.segments[seg], acc_saturated=sat)
    df = series.series_frame(replace(tv, segments={**tv.segments, seg: sv}))
    np.testing.assert_array_equal(np.flatnonzero(df[f"{seg}_saturated"]), np.arange(1234, 1240))


def test_standing_during_the_quiet_start_not_while_walking(tv):
    df = series.series_frame(tv)
    standing = df["standing"].to_numpy()
    q = tv.quiet
    inner = slice(q.start + 100, q.stop - 100)  # away from the quiet period's edges (0.5 s windows)
    assert standing[inner].all()
    # while the simulated pelvis moves faster than 0.5 m/s (overground: the walk stops and turns, so
    # "after the quiet start" is not all walking), the subject is flagged standing almost never
    truth = load_truth(study_trial(tv).truth)["arrays"]
    xy = np.asarray(truth["pelvis_lab_mm"], float)[:, :2] / 1e3
    t_path = np.asarray(truth["path_time_s"], float)
    speed = np.interp(tv.time_s, t_path[1:], np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(t_path))
    walking = speed > 0.5
    assert walking.sum() > 10 * tv.fs_hz
    assert standing[walking].mean() < 0.05, standing[walking].mean()


def test_standing_flag_threshold_and_nan():
    w = np.r_[np.zeros(200), np.full(100, 100.0)]
    assert series.standing_flag([w], 100.0).sum() == 176
    assert series.standing_flag([w], 100.0, threshold_dps=150.0).all()
    calm, burst = np.zeros(300), np.zeros(300)
    burst[150] = np.nan  # a window holding a NaN rate is not quiet
    got = series.standing_flag([calm, burst], 100.0)
    np.testing.assert_array_equal(np.flatnonzero(~got), np.arange(125, 176))
    with pytest.raises(ValueError, match="window_s=0"):
        series.standing_flag([w], 100.0, window_s=0)
    with pytest.raises(ValueError, match="rates_dps"):
        series.standing_flag([w, w[:10]], 100.0)


def test_same_bytes_on_a_second_run_and_readable(tv, tmp_path):
    a = series.write_series(tv, tmp_path / "a")
    b = series.write_series(tv, tmp_path / "b")
    assert a == tmp_path / "a" / "series" / f"{tv.trial_id}.csv"
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a" / "series" / "README.txt").read_text() == series.readme_text()
    back = pd.read_csv(a)
    df = series.series_frame(tv)
    assert list(back.columns) == list(df.columns) and back["standing"].dtype == bool
    ref = back["left_thigh_qualisys_pitch_deg"].to_numpy()
    np.testing.assert_array_equal(np.isnan(ref), np.isnan(tv.segments["left_thigh"].reference_deg))
    np.testing.assert_allclose(ref, tv.segments["left_thigh"].reference_deg, atol=5e-5)  # %.4f


def test_refuses_to_overwrite_unless_asked(tv, tmp_path):
    p = series.write_series(tv, tmp_path)
    p.write_text("old")
    with pytest.raises(FileExistsError, match=tv.trial_id):
        series.write_series(tv, tmp_path)
    assert p.read_text() == "old"
    series.write_series(tv, tmp_path, overwrite=True)
    assert p.read_text().startswith("time_s,standing,")


def test_no_file_for_a_failed_trial(tv, tmp_path):
    failed = _failed(tv)
    assert series.write_series(failed, tmp_path) is None
    assert not (tmp_path / "series").exists()
    with pytest.raises(ValueError, match="synchronisation failed"):
        series.series_frame(failed)


def test_a_stale_series_is_removed(tv, tmp_path):
    written, removed = series.write_study_series([tv], tmp_path)
    assert written == [tmp_path / "series" / f"{tv.trial_id}.csv"] and removed == []
    written, removed = series.write_study_series([_failed(tv)], tmp_path)
    assert written == [] and removed == [tmp_path / "series" / f"{tv.trial_id}.csv"]
    assert sorted(p.name for p in (tmp_path / "series").iterdir()) == ["README.txt"]


def test_bad_input_names_the_field(tv):
    sv = replace(tv.segments["left_thigh"], acc_saturated=None)
    with pytest.raises(ValueError, match=r"segments\['left_thigh'\].acc_saturated"):
        series.series_frame(replace(tv, segments={"left_thigh": sv}))
    with pytest.raises(ValueError, match="trial id '../x'"):
        series.series_path("out", "../x")


def test_the_readme_has_the_docstrings_table_and_parameters():
    text = series.readme_text()
    for name in ("time_s", "standing", "<segment>_qualisys_pitch_deg", "<segment>_<method>_pitch_deg",
                 "<segment>_gap", "<segment>_saturated", "the unit's accelerometer saturated"):
        assert name in text, name
    assert f"below {series.STANDING_THRESHOLD_DPS:g} deg/s over a centred {series.STANDING_WINDOW_S:g} s" in text


def test_study_outputs_write_and_prune_the_series(study, tv, tmp_path, monkeypatch):
    """The hook in write_study_outputs, with the validation and the tuning replaced by the fixture."""
    small = replace(study, trials=tuple(t for t in study.trials if t.id == tv.trial_id))
    results = {"vals": [tv]}
    monkeypatch.setattr(study_summary, "validate_study", lambda st, workers=1: results["vals"])
    monkeypatch.setattr(study_summary, "summary_frame",
                        functools.partial(study_summary.summary_frame, loo=False, per_trial=False))
    monkeypatch.setattr(study_summary.paper, "write_paper", lambda *a, **k: ([], []))
    out = tmp_path / "out"
    study_summary.write_study_outputs(small, out)
    path = out / "series" / f"{tv.trial_id}.csv"
    first = path.read_bytes()
    assert json.loads((out / "summary.json").read_text())["series"] == [path.name]
    path.unlink()  # a missing series is not a cache hit
    study_summary.write_study_outputs(small, out)
    assert path.read_bytes() == first
    results["vals"] = [_failed(tv)]  # the trial now fails: its old series goes
    study_summary.write_study_outputs(small, out, force=True)
    assert not path.exists() and (out / "summary.csv").exists()
