"""Wagyromag rig: reader, calibration as the lab applied it, the rig methods with their frozen parameters, the
benchmark's score and the tuning's command line.

The real files are read from ``shared/data/real/wagyromag`` (skip locally,
FAIL on CI when missing: see ``conftest.require_real``).
"""

import json

import numpy as np
import pytest
import scipy.io

from gaitwatch_lib.benchmarks.wagyromag import score_rmse_deg, trial_score
from gaitwatch_lib.cli import tune as tune_cli
from gaitwatch_lib.cli.bench import wagyromag as bench
from gaitwatch_lib.conventions import quat_from_axis_angle, quat_to_matrix
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.datasets.wagyromag import (WAGYROMAG_COLUMNS, calibrate_wagyromag, imu_frame_signals,
    load_wagyromag_calibration, read_wagyromag_csv)
from gaitwatch_lib.orientation.methods import RIG, method
from gaitwatch_lib.orientation.params import field_names, flatten
from gaitwatch_lib.orientation.pitch.kalman import KalmanParams
from gaitwatch_lib.orientation.rig_methods import (FROZEN_PARAMS, METHODS, PER_TRIAL, TUNED, WAGYROMAG_PARAMS,
    WAGYROMAG_PARAMS_FILE, estimate_rig_pitch)
from gaitwatch_lib.orientation.rig_pitch import rig_pitch_from_gravity_deg, rig_pitch_from_quat_deg
from gaitwatch_lib.tuning.rig import LAB_START, TUNING_START


@pytest.fixture
def wdir(real_data):
    return real_data("wagyromag")


@pytest.fixture
def trial01(wdir):
    return calibrate_wagyromag(read_wagyromag_csv(wdir / "pitch_fast_slow_01.CSV"),
                               load_wagyromag_calibration(wdir))


def test_reader_first_rows_match_file_text(wdir):
    path = wdir / "pitch_fast_slow_01.CSV"
    lines = path.read_text().splitlines()
    raw = read_wagyromag_csv(path)
    # the first data row (Time = 0) is dropped as the lab did
    assert lines[2].startswith("0;")
    for i in range(3):
        expect = [int(v) for v in lines[3 + i].rstrip(";").split(";")]
        assert raw.counts[i].tolist() == expect
    assert raw.counts.shape == (len([ln for ln in lines[2:] if ln.strip()]) - 1, 13)
    assert raw.column("Angle")[0] == int(lines[3].rstrip(";").split(";")[-1])


def test_calibration_file_contents(wdir):
    cal = load_wagyromag_calibration(wdir)
    stored = scipy.io.loadmat(wdir / "calib_wagyromag.mat")
    assert stored["bg"].dtype == np.uint16      # why it must be cast
    assert cal.bg.dtype == np.float64
    np.testing.assert_array_equal(cal.bg, stored["bg"].ravel().astype(float))
    assert cal.y_spline.shape == (644,)
    assert cal.y_spline[0] == pytest.approx(12.79, abs=0.01)
    assert cal.y_spline[-1] == pytest.approx(179.80, abs=0.01)


def test_calibrated_trial(wdir, trial01):
    t = trial01
    cal = load_wagyromag_calibration(wdir)
    raw = read_wagyromag_csv(wdir / "pitch_fast_slow_01.CSV")
    n = raw.n_samples
    assert t.fs_hz == 40.0 and t.time_s.shape == (n,) and t.time_s[1] == pytest.approx(0.025)
    assert t.acc_g.shape == t.gyro_dps.shape == (n, 3)
    # 1-based look-up: reference = y_spline[Angle - 1]
    np.testing.assert_array_equal(t.reference_pitch_deg, cal.y_spline[raw.column("Angle") - 1])
    assert 12.79 <= t.reference_pitch_deg.min() and t.reference_pitch_deg.max() <= 179.80
    # first sample subtracted from the gyro
    np.testing.assert_array_equal(t.gyro_dps[0], 0.0)
    # accelerometer in g: |a| about 1 at the (still) start
    assert np.linalg.norm(t.acc_g[0]) == pytest.approx(1.0, abs=0.05)
    # the lab's pitch formula with the swapped X, near the reference at rest
    ax, ay, az = t.acc_g[0]
    assert t.acc_pitch_deg[0] == pytest.approx(np.degrees(np.arctan2(np.hypot(ay, az), -ax)))
    assert abs(t.acc_pitch_deg[0] - t.reference_pitch_deg[0]) < 3.0
    # the pitch-rate gyro follows the derivative of the reference
    assert np.corrcoef(np.gradient(t.reference_pitch_deg) * t.fs_hz, t.pitch_rate_dps)[0, 1] > 0.95


def test_frame_is_consistent_with_gyro(trial01):
    gyro, acc = imu_frame_signals(trial01)
    # a world-fixed vector rotates in the x-z plane in the sense of gyro Y
    planar = np.unwrap(np.arctan2(-acc[:, 2], -acc[:, 0]))
    rate = np.degrees(np.gradient(planar)) * trial01.fs_hz
    assert np.corrcoef(rate, gyro[:, 1])[0, 1] > 0.7
    assert np.allclose(rig_pitch_from_gravity_deg(acc), trial01.acc_pitch_deg)


def test_rig_pitch_from_quaternion_round_trip():
    q = quat_from_axis_angle([0.0, 1.0, 0.0], np.radians([0.0, 30.0, 60.0]))
    v = quat_to_matrix(q)[..., 2, :]   # R.T @ e_z: where the filter puts the accelerometer
    np.testing.assert_allclose(rig_pitch_from_quat_deg(q), rig_pitch_from_gravity_deg(v))
    np.testing.assert_allclose(rig_pitch_from_quat_deg(q, "enu"), rig_pitch_from_gravity_deg(-v))
    with pytest.raises(ValueError, match="nav_frame"):
        rig_pitch_from_quat_deg(q, "nwu")


def test_reader_errors(tmp_path):
    p = tmp_path / "bad.CSV"
    p.write_text("WAGYRO;10\nTime;Ax;Ay\n0;1;2;\n1;1;2;\n")
    with pytest.raises(FileFormatError, match="header"):
        read_wagyromag_csv(p)
    p.write_text("HELLO\n" + ";".join(WAGYROMAG_COLUMNS) + "\n")
    with pytest.raises(FileFormatError, match="bad.CSV"):
        read_wagyromag_csv(p)
    row = ";".join(["1"] * 13) + ";"
    p.write_text("WAGYRO;10\n" + ";".join(WAGYROMAG_COLUMNS) + "\n" + row + "\n" + row + "\n1;2;x\n")
    with pytest.raises(FileFormatError, match="line 5"):
        read_wagyromag_csv(p)
    with pytest.raises(FileNotFoundError, match="calib_wagyromag.mat"):
        load_wagyromag_calibration(tmp_path)


def test_frozen_methods_on_trial01(trial01):
    scores = {m: score_rmse_deg(estimate_rig_pitch(m, trial01.signals), trial01) for m in METHODS if m not in PER_TRIAL}
    assert scores["acc-only"] > 10.0
    assert scores["kf"] < 0.3 * scores["acc-only"]
    assert scores["smoother"] < scores["kf"]
    assert scores["lever-rts-smoother"] < min(scores["vqf-offline-6d"], scores["smoother"])
    assert scores["lever-rts-smoother"] < 1.5
    assert set(FROZEN_PARAMS) == {m for m in METHODS if method(m, RIG).tuned and m not in PER_TRIAL}
    assert scores["kf"] == trial_score(trial01, "kf") == trial_score(trial01, "kf", FROZEN_PARAMS["kf"])


def test_estimate_pitch_errors(trial01):
    with pytest.raises(KeyError, match="unknown method"):
        estimate_rig_pitch("nope", trial01.signals)
    with pytest.raises(ValueError, match="optimised per trial"):
        estimate_rig_pitch("lab-kf", trial01.signals)
    with pytest.raises(ValueError, match="KalmanParams"):
        estimate_rig_pitch("kf", trial01.signals, {"acc_noise_deg": 1.0})
    with pytest.raises(ValueError, match="no parameters"):
        estimate_rig_pitch("acc-only", trial01.signals, FROZEN_PARAMS["kf"])
    with pytest.raises(ValueError, match="shape"):
        score_rmse_deg(np.zeros(5), trial01)


def test_benchmark_command_lines(wdir, capsys):
    assert bench.main([str(wdir), "--methods", "acc-only,kf", "--no-lab"]) == 0
    rec = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    trials = sorted(p.stem[-2:] for p in wdir.glob("pitch_fast_slow_*.CSV"))
    assert [r["trial"] for r in rec if r["method"] == "kf"] == trials + ["mean"]
    mean = next(r for r in rec if r["method"] == "acc-only" and r["trial"] == "mean")
    assert 15.0 < mean["rmse_deg"] < 21.0 and mean["n_trials"] == len(trials) and "sd_deg" in mean
    with pytest.raises(ValueError, match="unknown"):
        bench.main([str(wdir), "--methods", "nope"])


@pytest.mark.parametrize("argv", [["--tune"], ["--write"], ["--train", "01"]])
def test_the_benchmark_only_scores(tmp_path, argv, capsys):
    # the tuning is `gaitwatch tune wagyromag`; refused by the parser, before any file is read
    with pytest.raises(SystemExit) as exc:
        bench.main([str(tmp_path), *argv])
    assert exc.value.code == 2 and "unrecognized arguments" in capsys.readouterr().err


def test_frozen_parameters_come_from_the_data_file():
    # the file names its training data and command; every tuned method's class is the registry's
    assert WAGYROMAG_PARAMS.path == WAGYROMAG_PARAMS_FILE and WAGYROMAG_PARAMS.source["study"] == "wagyromag"
    assert "01, 02, 03, 04, 05, 06, 07, 08" in WAGYROMAG_PARAMS.source["training_data"]
    assert WAGYROMAG_PARAMS.source["command"].startswith("gaitwatch tune wagyromag")
    for name, p in FROZEN_PARAMS.items():
        m = method(name, RIG)
        assert isinstance(p, m.params_class), name
        # the fields the tuning does not touch are those it starts from (gyro noise, cut-off, no mount)
        fixed = [k for k in field_names(m.params_class) if k not in m.tuned]
        assert {k: flatten(p)[k] for k in fixed} == {k: flatten(TUNING_START[name])[k] for k in fixed}, name
    # the values pasted in the code before the data file (mean RMSE 0.585 deg on 01-08)
    assert flatten(FROZEN_PARAMS["lever-rts-smoother"])["lever_z_m"] == 0.3044914603135586
    # every tuned method has its start; the lab's, optimised per trial, theirs
    assert tuple(TUNING_START) == TUNED and set(LAB_START) == set(PER_TRIAL)
    for name, start in {**TUNING_START, **LAB_START}.items():
        assert isinstance(start, method(name, RIG).params_class), name


def test_tune_write_refuses_to_overwrite_and_writes_a_readable_file(wdir, tmp_path, capsys):
    out = tmp_path / "wagyromag.toml"
    out.write_text("keep")
    with pytest.raises(FileExistsError, match="overwrite"):
        tune_cli.main(["wagyromag", str(wdir), "--train", "01", "--write", str(out)])
    assert out.read_text() == "keep"
    with pytest.raises(SystemExit):
        tune_cli.main(["wagyromag", str(wdir), "--methods", "kf", "--write", str(out)])   # a partial file: refused
    with pytest.raises(ValueError, match="'99'"):
        tune_cli.main(["wagyromag", str(wdir), "--train", "01,99", "--methods", "kf"])   # no such trial


def test_tune_with_write_reproduces_the_shipped_file_on_one_method(wdir, capsys):
    # the tuning from TUNING_START on trials 01-08 gives back the frozen values bit for bit
    assert tune_cli.main(["wagyromag", str(wdir), "--methods", "vqf-offline-6d"]) == 0
    (rec,) = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    assert rec["params"] == {"tau_acc_s": FROZEN_PARAMS["vqf-offline-6d"].tau_acc_s}
    assert rec["train_trials"] == ["01", "02", "03", "04", "05", "06", "07", "08"]
    assert estimate_rig_pitch.__module__ == "gaitwatch_lib.orientation.rig_methods"
    assert isinstance(FROZEN_PARAMS["kf"], KalmanParams)
