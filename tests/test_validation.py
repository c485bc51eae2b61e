"""The validation protocol on the default study: synchronisation against truth, one angle, bad input."""

from dataclasses import replace

import numpy as np
import pytest

from gaitwatch_lib.reports import notebook
from gaitwatch_lib.orientation import leg_estimators
from gaitwatch_lib.orientation.figures import plot_kf_internals
from gaitwatch_lib.orientation.leg_pitch import LEG_KF, METHODS
from gaitwatch_lib.io.markers import MarkerData
from gaitwatch_lib.io.qtm_mat import write_qtm_mat
from gaitwatch_lib.io.qualisys import read_markers
from gaitwatch_lib.validation.trial import SEGMENTS, load_truth_bias, load_truth_pitch, validate_trial


@pytest.fixture(scope="module")
def study():
    return notebook.open_study()


@pytest.fixture(scope="module")
def sync_only(study):
    return {t.id: validate_trial(t, study.profile(), ["acc"]) for t in study.trials}


def test_synchronisation_recovers_the_simulated_clock(study, sync_only):
    # issues 6 and 13: offset within one GaitWatch sample on every trial; drift within 20 ppm where it was
    # estimated (at least 20 s of motion and a standard error of at most 10 ppm); fixed at 0 and flagged on
    # the others
    for t in study.trials:
        tv = sync_only[t.id]
        assert tv.sync is not None, tv.problems
        err_samples = (tv.sync.offset_s - tv.truth_sync["offset_s"]) * tv.fs_hz
        assert abs(err_samples) < 1.0, (t.id, err_samples)
        if tv.sync.drift_constrained:
            assert abs(tv.sync.drift_ppm - tv.truth_sync["drift_ppm"]) < 20.0, t.id
        else:
            assert tv.sync.motion_s < 20.0 or tv.sync.drift_se_ppm > 10.0, t.id
            assert tv.sync.drift_ppm == 0.0, t.id
            assert any(p.startswith("drift fixed at 0") for p in tv.problems), tv.problems
        assert set(tv.segments) == set(SEGMENTS)
        assert not [p for p in tv.problems if not p.startswith("drift fixed at 0")], tv.problems


def test_every_method_and_qualisys_report_the_same_angle_at_rest(study):
    # The convention test on a recording (the static one, to 1 deg, is in test_leg_pitch.py):
    # before any alignment, at rest, every method agrees with
    # the accelerometer angle, and the markers with them up to the simulated marker-IMU
    # misalignment. Excluded: gyro integration (it drifts at rest too, figure 4.1) and the lab's
    # fixed KF (its bias starts at zero and converges slowly: one of the lab's defects), and the
    # MEKF, whose velocity aiding assumes a sensor velocity of zero mean (true in place, on a
    # treadmill or for BROAD's hand-held unit, not in overground walking: its smoother carries
    # that error back into the rest; its static angle is held to 1 deg in test_leg_pitch.py). Over
    # the first second of the quiet standing inside the capture; the offline methods that look ahead
    # are held to 2 deg: the overground walk that follows (its start is a forward acceleration that
    # does not average out within the inertial method's 5-s zero-phase low-pass; the smoother's
    # backward pass) pulls their angle at rest by up to 1.5 deg here. A sign or frame error is tens.
    tr = study.trials_of("normal_gait")[0]
    methods = [m for m in METHODS if m not in ("gyro", "lab-kf", "mekf")]
    tv = validate_trial(tr, study.profile(), methods)
    q = slice(tv.quiet.start, tv.quiet.start + int(tv.fs_hz))
    for seg, sv in tv.segments.items():
        raw = {m: float(np.nanmean(sv.estimates_deg[m][q] + sv.static_offsets_deg[m])) for m in methods}
        for m, v in raw.items():
            assert abs(v - raw["acc"]) < (2.0 if m in ("smoother", "inertial", "vqf") else 1.0), (seg, m, raw)
        ref = float(np.nanmean(sv.reference_deg[q]))
        assert abs(ref - raw["acc"]) < 5.0, (seg, ref, raw["acc"])  # misalignment (1-3 deg) + calibration


def test_best_method_beats_the_lab_filter(study):
    tr = study.trials_of("normal_gait")[0]
    m = validate_trial(tr, study.profile(), ["acc", "lab-kf", "smoother", "mekf"]).metrics()
    q = m[m["reference"] == "qualisys"].groupby("method")["rmse_deg"].mean()
    assert min(q["smoother"], q["mekf"]) < q["lab-kf"] < q["acc"]
    t = m[m["reference"] == "truth"].groupby("method")["rmse_deg"].mean()
    assert t["mekf"] < q["mekf"] + 0.5  # the reference's own error adds to the score


def _rewritten_capture(tmp_path, markers, name):
    path = tmp_path / f"{name}.mat"
    write_qtm_mat(markers, path)
    return path


def test_missing_segment_markers_are_skipped_and_flagged(study, tmp_path):
    tr = study.trials_of("normal_gait")[0]
    mk = read_markers(tr.qualisys)
    keep = [i for i, lab in enumerate(mk.labels) if "left" not in lab or "shank" not in lab]
    cut = MarkerData(labels=tuple(mk.labels[i] for i in keep), positions_mm=np.asarray(mk.positions_mm)[keep],
                     rate_hz=mk.rate_hz, first_frame=mk.first_frame, timestamp=mk.timestamp)
    trial = replace(tr, qualisys=_rewritten_capture(tmp_path, cut, "cut"), truth=None)
    tv = validate_trial(trial, study.profile(), ["acc"])
    assert "left_shank" in tv.skipped and "left_shank" not in tv.segments
    assert set(tv.segments) == set(SEGMENTS) - {"left_shank"}
    assert any("left_shank skipped" in p and "left_lo_shank" in p for p in tv.problems)


def test_capture_of_another_trial_is_refused(study):
    a, b = study.trials_of("normal_gait")[0], study.trials_of("jumping")[0]
    tv = validate_trial(replace(a, qualisys=b.qualisys, truth=None), study.profile(), ["acc"])
    assert tv.sync is None and not tv.segments
    assert any("synchronisation failed" in p for p in tv.problems)


def test_unexpected_frame_rate_is_flagged(study, tmp_path):
    tr = study.trials_of("normal_gait")[0]
    mk = read_markers(tr.qualisys)
    odd = MarkerData(labels=mk.labels, positions_mm=np.asarray(mk.positions_mm)[:, ::10], rate_hz=10.0)
    tv = validate_trial(replace(tr, qualisys=_rewritten_capture(tmp_path, odd, "odd"), truth=None),
                        study.profile(), ["acc"])
    assert any("frame rate 10.0 Hz is unexpected" in p for p in tv.problems)


def test_a_trial_without_truth_has_no_truth_bias_and_its_internals_still_draw(study):
    """A real study has no truth files: the orientation report's KF figure must still draw."""
    trial = replace(study.trials_of("normal_gait")[0], truth=None)
    assert load_truth_bias(trial, "left_shank", study.profile()) is None
    n = 400
    est = leg_estimators.kf_estimate(np.zeros(n), np.tile([0.0, 1.0], (n, 1)), 200.0, params=LEG_KF)
    fig = plot_kf_internals(np.arange(n) / 200.0, est, load_truth_bias(trial, "left_shank"))
    assert len(fig.axes) == 4
