"""Recovered against true constants (gaitwatch_lib.benchmarks.calibration): the simulated study and BROAD.

Every calibration of chapters 2 and 3 on the simulator's manoeuvres, each
constant beside the simulated device's true one; the accelerometer's sphere
on a real BROAD trial turned by hand (skipped without ``../shared``).
"""

import numpy as np
import pytest

from gaitwatch_lib.benchmarks.calibration import (RecoveryRow, broad_sensitivity, evaluate_real_broad,
    evaluate_simulated_calibration, format_seed_summary, format_sensitivity, parse_seeds)
from gaitwatch_lib.simulate import manoeuvres as sim

STUDY_SEED = 20131210
SUBSET = ("calib_trunk_acc", "calib_trunk_mag", "calib_left_shank_acc", "calib_right_thigh_acc",
          "calib_left_shank_gyro_y", "calib_left_arm_gyro_x", "calib_trunk_gyro_z")


def _failures(rows, mag_vs_recording=False):
    """Counted rows outside tolerance against the true value (bias without noise).

    ``mag_vs_recording``: judge the magnetometer's centre against what its
    recording can reveal (the true value plus its noise's mean over the
    samples), because over a 30-s recording the simulated sensor's slow
    (1/f) noise averages to about a count on some seeds, which no
    calibration can tell from its offset; the strict error must then be
    that noise's mean and no more than a count beyond it.
    """
    bad = []
    for r in rows:
        if not r.counted:
            continue
        err = r.error
        if mag_vs_recording and "magnetometer centre" in r.quantity:
            err = r.error_vs_recording
        if not abs(err) <= r.tolerance:
            bad.append(f"{r.quantity}: {err:+.3f} {r.unit} (tolerance {r.tolerance:g})")
    return bad


def test_simulated_study_recovers_true_constants():
    calib = [n for n, info in sim.MANOEUVRE_INFO.items() if info[0] == "calibration"]
    rows = evaluate_simulated_calibration(STUDY_SEED, names=calib)  # the axis map: tests/test_axes.py
    assert _failures(rows) == []
    # 11 gyroscope axes x (k, b), 8 biaxial axes x (k, b), 2 x (3 centres + |v|), 1 informative row
    assert len(rows) == 22 + 16 + 8 + 1


def test_simulated_other_seed():
    rows = evaluate_simulated_calibration(7, names=SUBSET)
    assert _failures(rows, mag_vs_recording=True) == []
    # seed 7's magnetometer misses by its noise: the strict error (about 1.2 counts on x) is the noise's mean
    bx = next(r for r in rows if r.quantity == "trunk magnetometer centre bx")
    assert abs(bx.error) > 1.0 and abs(bx.error_vs_recording) < 0.5


def test_simulated_twice_the_noise():
    rows = evaluate_simulated_calibration(STUDY_SEED, noise_scale=2.0, names=SUBSET)
    # every tolerance as at the study's noise (gyro bias 2 counts: every rest between the turns is used)
    assert _failures(rows) == []


def test_seed_ranges_and_summary():
    assert parse_seeds("1-3,7, 20131210") == [1, 2, 3, 7, 20131210]
    with pytest.raises(ValueError, match="'5-2' is not a seed"):
        parse_seeds("5-2")
    with pytest.raises(ValueError, match=r"'-3' is not a seed \(>= 0\)"):
        parse_seeds("-3")
    with pytest.raises(ValueError, match="'x' is not a seed"):
        parse_seeds("1,x")
    rows = {1: [RecoveryRow("gyro bias", 10.5, 10.0, 0.5, 2.0, "counts"),
                RecoveryRow("radius", 1.0, 1.0, 0.9, 0.5, "%", counted=False)],
            2: [RecoveryRow("gyro bias", 7.0, 10.0, -3.0, 2.0, "counts"),
                RecoveryRow("radius", 1.0, 1.0, 0.1, 0.5, "%", counted=False)]}
    text = format_seed_summary(rows)
    line = next(t for t in text.splitlines() if t.startswith("gyro bias"))
    assert "-3.000" in line and " 2 " in line and "1/2" in line
    assert "(informative)" in next(t for t in text.splitlines() if t.startswith("radius"))
    assert "every counted row within tolerance: 1 of 2" in text and "seed 2: gyro bias" in text


def test_evaluation_rejects_unknown_manoeuvres():
    with pytest.raises(ValueError, match="not manoeuvres"):
        evaluate_simulated_calibration(1, names=["calib_nose_gyro_q"])


def test_real_broad_accelerometer_sphere(real_data):
    path = real_data("broad/02_undisturbed_slow_rotation_B.hdf5")
    rows, cal = evaluate_real_broad(path)
    radius = rows[0]
    assert radius.ok, radius  # within 0.5 % of 9.81 m/s^2
    assert cal.n_positions >= 100
    assert np.max(np.abs(cal.b)) < 0.05, cal.b  # the unit is calibrated already: offsets 0
    # the hand turned the unit about a centre about 9 cm along its x axis
    la = cal.fit.lever_arm_m
    assert 0.06 < la[0] < 0.13 and np.all(np.abs(la[1:]) < 0.02), la
    # without the rigid-body term the centripetal acceleration pulls the centre towards -x
    _, plain = evaluate_real_broad(path, lever_arm=False)
    assert plain.b[0] < -0.05 and np.abs(plain.b[0]) > 2 * np.abs(cal.b[0])


def test_real_broad_sensitivity_grid(real_data):
    rows = broad_sensitivity(real_data("broad/02_undisturbed_slow_rotation_B.hdf5"), tolerances_ms2=(1.13, 9.0),
                             durations_s=(0.035,))
    assert [(r["tolerance_ms2"], r["lever_arm"]) for r in rows] == [(1.13, False), (1.13, True), (9.0, False),
                                                                    (9.0, True)]
    plain, lever = rows[0], rows[1]
    assert lever["max_abs_offset_ms2"] < 0.05 < plain["max_abs_offset_ms2"]
    text = format_sensitivity(rows)
    assert "with the lever arm" in text and text.count("\n") == len(rows) // 2 + 1
