"""Gait events (gaitwatch_lib.validation.gait_events): synthetic signals, the contract, the simulator's truth."""

import hashlib

import numpy as np
import pytest

from gaitwatch_lib.device.profile import calibrate_recording
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET
from gaitwatch_lib.io.truth import load_truth, truth_contacts
from gaitwatch_lib.simulate.device import true_device_profile
from gaitwatch_lib.simulate.study import write_trial_truth
from gaitwatch_lib.simulate.trials import simulate_trial
from gaitwatch_lib.validation.gait_events import (SideEvents, alternating, imu_gait_events, marker_gait_events,
                                                  match_events, strides)
from gaitwatch_lib.validation.trial import TrialValidation, capture_gait_events

FS = 200.0


def _walk(n_strides=10, stride_s=1.1, fs=FS):
    """A shank rate with one forward swing (positive half sine, 0.35 s) per stride and an impact after each."""
    t = np.arange(0, (n_strides + 2) * stride_s, 1 / fs)
    w = np.full(t.size, -60.0)
    acc = np.zeros((t.size, 2))
    acc[:, 1] = 1.0
    fc, ic = [], []
    for k in range(1, n_strides + 1):
        t0 = k * stride_s
        m = (t >= t0) & (t < t0 + 0.35)
        w[m] = -60.0 + 360.0 * np.sin(np.pi * (t[m] - t0) / 0.35)
        fc.append(t0 + 0.35 * np.arcsin(60 / 360) / np.pi)
        ic.append(t0 + 0.35 + 0.03)
        acc[int(round(ic[-1] * fs)):int(round(ic[-1] * fs)) + 3, 0] = [-2.0, 2.5, -1.0]
    return t, w, acc, np.array(ic), np.array(fc)


def test_synthetic_swings_give_their_events():
    t, w, acc, ic, fc = _walk()
    ev = imu_gait_events(w, FS, acc, lowpass_hz=40.0, ic_offset_s=0.0, fc_lag_strides=0.0)
    m_ic, m_fc = match_events(ev.ic_s, ic, 0.05), match_events(ev.fc_s, fc, 0.05)
    assert (m_ic.n_missed, m_ic.n_extra, m_fc.n_missed, m_fc.n_extra) == (0, 0, 0, 0)
    assert np.max(np.abs(m_ic.errors_s)) <= 1 / FS + 1e-9
    assert np.max(np.abs(m_fc.errors_s)) <= 1 / FS
    assert ev.mid_swing_s.size == 10 and ev.source == "imu"
    rows = strides(ev)
    assert len(rows) == 9 and all(abs(r["stride_s"] - 1.1) < 0.01 for r in rows)


def test_contract_zero_standing_trembling_order():
    rng = np.random.default_rng(0)
    assert imu_gait_events(np.zeros(4000), FS).ic_s.size == 0
    standing = imu_gait_events(2.0 * rng.standard_normal(4000), FS, 0.01 * rng.standard_normal((4000, 2)))
    assert standing.ic_s.size == standing.fc_s.size == 0 and strides(standing) == []
    t = np.arange(0, 20, 1 / FS)
    tremble = imu_gait_events(300 * np.sin(2 * np.pi * 6.0 * t), FS)  # 6 Hz trembling in place, 16 deg sweeps
    assert tremble.mid_swing_s.size == 0 and strides(tremble) == []
    _, w, acc, _, _ = _walk()
    ev = imu_gait_events(w + rng.normal(0, 5, w.size), FS, acc)
    for a in (ev.ic_s, ev.fc_s, ev.mid_swing_s):
        assert np.all(np.diff(a) > 0)
    # one leg swinging while the other stands is not walking; both legs in turn are
    other = imu_gait_events(np.roll(w, int(0.55 * FS)), FS, np.roll(acc, int(0.55 * FS), axis=0))
    assert alternating(ev, imu_gait_events(np.zeros(w.size), FS)).ic_s.size == 0
    assert alternating(ev, other).ic_s.size >= ev.ic_s.size - 1


@pytest.mark.parametrize("call, match", [
    (lambda: imu_gait_events(np.zeros(100), 0.0), "fs_hz=0.0"),
    (lambda: imu_gait_events(np.zeros((100, 2)), FS), "gyro_y_dps has shape"),
    (lambda: imu_gait_events(np.zeros(100), FS, np.zeros((99, 2))), "acc_xz_g has shape"),
    (lambda: imu_gait_events(np.zeros(100), FS, max_stride_s=-1), "max_stride_s=-1"),
    (lambda: match_events([1.0], [1.0], tolerance_s=0), "tolerance_s=0"),
    (lambda: strides(SideEvents(np.zeros(0), np.zeros(0), np.zeros(0), "x"), max_stride_s=0), "max_stride_s=0"),
    (lambda: alternating(SideEvents(np.zeros(0), np.zeros(0), np.zeros(0), "x"),
                         SideEvents(np.zeros(0), np.zeros(0), np.zeros(0), "x"), phase_range=(0.8, 0.2)),
     "phase_range"),
    (lambda: marker_gait_events(np.arange(10.0), np.zeros((10, 3)), np.zeros((9, 3)), np.zeros((10, 3)),
                                np.zeros((10, 3))), "fc_marker_mm has shape"),
])
def test_bad_arguments_are_named(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def _sha(a):
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()[:16]


@pytest.mark.parametrize("experiment, variant, duration_s, counts, markers", [
    ("normal_gait", None, 12.0, "21ebdb24464de1fb", "7532aa5858b70f94"),
    ("jumping", None, 10.0, "ea9016eea042809d", "4be3f028d842edf3"),
])
def test_simulated_recordings_unchanged_by_the_event_truth(experiment, variant, duration_s, counts, markers):
    """Checksums of the recordings the simulator wrote before it recorded toe-offs (seed 3)."""
    rec, mk, truth = simulate_trial(experiment, seed=3, duration_s=duration_s, variant=variant)
    assert (_sha(rec.counts), _sha(mk.positions_mm)) == (counts, markers)
    assert set(truth["toe_offs_s"]) == {"left", "right"}


def test_truth_round_trip_and_older_files(tmp_path):
    _, _, truth = simulate_trial("normal_gait", seed=4, duration_s=10.0)
    path = write_trial_truth(truth, tmp_path / "t")
    doc = load_truth(path)
    ic, fc = truth_contacts(doc, "left")
    np.testing.assert_allclose(fc, sorted(truth["toe_offs_s"]["left"]))
    np.testing.assert_allclose(ic, sorted(truth["heel_strikes_s"]["left"]))
    assert fc.size > 3
    old = write_trial_truth({k: v for k, v in truth.items() if k != "toe_offs_s"}, tmp_path / "old")
    assert "[toe_offs_s]" not in old.read_text()  # what the writer wrote before toe-offs were recorded
    doc = load_truth(old)
    assert doc["toe_offs_s"] is None and truth_contacts(doc, "right")[1] is None
    with pytest.raises(ValueError, match="side='middle'"):
        truth_contacts(doc, "middle")
    assert TrialValidation("x", "normal_gait", 200.0, np.zeros(0), None, slice(0, 0), {}, {}).events == {}


def test_imu_events_on_a_simulated_normal_gait_trial():
    rec, _, truth = simulate_trial("normal_gait", seed=21, duration_s=24.0)
    sig = calibrate_recording(rec, true_device_profile(21))
    for side in ("left", "right"):
        ev = imu_gait_events(sig.gyro_dps[f"{side}_shank"][:, 1], sig.fs_hz, sig.acc_g[f"{side}_shank"][:, [0, 2]])
        for det, ref in ((ev.ic_s, truth["heel_strikes_s"][side]), (ev.fc_s, truth["toe_offs_s"][side])):
            m = match_events(det, ref, 0.1)
            assert m.n_missed <= 1 and m.n_extra <= 1 and m.errors_s.size >= 10
            assert np.median(np.abs(m.errors_s)) <= 0.010 and np.max(np.abs(m.errors_s)) <= 0.040


def test_marker_events_through_a_180_degree_turn():
    _, mk, truth = simulate_trial("normal_gait", seed=8, variant="lab")
    heading = truth["pelvis_heading_lab_deg"]
    assert truth["walkway_m"] > 0 and np.ptp(heading) > 150  # the subject turns round
    offset, drift = truth["qualisys_offset_s"], truth["qualisys_drift_ppm"]
    t_end = offset + (mk.n_frames - 1) / mk.rate_hz
    for side in ("left", "right"):
        ev = capture_gait_events(mk, side, LAB_MARKER_SET)
        assert "ankle left_lo_shank" in ev.source or "ankle right_lo_shank" in ev.source
        assert ev.dropped_in_turns > 0
        ref = np.asarray(truth["heel_strikes_s"][side])
        ref = ref[(ref > offset + 0.2) & (ref < t_end - 0.2)]
        m = match_events(offset + (1 + drift * 1e-6) * ev.ic_s, ref, 0.1)
        assert m.n_extra <= 1 and m.errors_s.size >= 5
        assert np.median(np.abs(m.errors_s)) <= 0.025


def test_the_events_benchmark_summary_separates_bout_edges_and_judges_the_targets():
    from gaitwatch_lib.benchmarks import events as be

    # a bout of 10 events: the first and last are 40 ms off (initiation, termination), the others 2 ms
    errors = np.r_[0.040, np.full(8, 0.002), -0.040]
    rows = [{"experiment": exp, "event": ev, "source": "imu-truth", "errors_s": errors,
             "bout_edge": be.bout_edges(np.arange(10.0)), "missed": 0, "extra": 0, "dropped_in_turns": 0}
            for exp in be.TARGET_EXPERIMENTS for ev in ("IC", "FC")]
    summary = be.summarise(rows)
    assert len(summary) == 4
    for r in summary:
        assert r["median_abs_ms"] == pytest.approx(2.0)
        assert r["p95_abs_ms"] == pytest.approx(40.0)  # 95th percentile of 10 values: between the two largest
        assert r["p95_steady_ms"] == pytest.approx(2.0)
    assert "-> FAILS" in be.format_table(summary)  # the target is on every event, bout edges included
    for r in rows:
        r["errors_s"] = np.full(10, 0.002)
    assert "-> holds" in be.format_table(be.summarise(rows))
