"""``gaitwatch calibrate`` on small synthetic recordings written to disk."""

import json

import numpy as np
import pytest

from gaitwatch_lib.cli.calibrate import main
from gaitwatch_lib.cli import main as gaitwatch_main
from gaitwatch_lib.device.profile import (LinearCal, counts_from_ellipsoid, counts_from_gyro, default_profile,
    load_profile)
from gaitwatch_lib.io.recording import write_gaitwatch_mat
from gaitwatch_lib.paths import default_study_manifest

from test_calibration import (FIELD_G, TRUE_ACC_X, TRUE_GYRO, TRUE_MAG, TRUE_TRUNK, _q, acc2_positions_signal,
                              gyro_turns_signal, hand_held_rotation, mag_random_motion, recording_with,
                              trunk_positions_signal)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    gyro, _ = gyro_turns_signal(n_turns=10)
    acc = acc2_positions_signal()
    trunk, _ = trunk_positions_signal()
    _, ch23 = mag_random_motion()
    out = {}
    out["gyro"] = write_gaitwatch_mat(recording_with({7: gyro, 9: acc2_positions_signal()}), d / "gyro.mat")
    out["acc2"] = write_gaitwatch_mat(recording_with({9: acc}), d / "acc2.mat")
    out["trunk"] = write_gaitwatch_mat(recording_with({22: trunk[:, 0], 21: trunk[:, 1], 20: trunk[:, 2]}),
                                       d / "trunk.mat")
    out["mag"] = write_gaitwatch_mat(recording_with({23: ch23}), d / "mag.mat")
    return out


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_gyro_json(files, capsys):
    out = _json(capsys, ["gyro", str(files["gyro"]), "--channel", "7", "--json"])
    assert abs(out["bias"] - TRUE_GYRO.b) <= 1
    assert out["scale"] == pytest.approx(TRUE_GYRO.k, rel=0.003) and out["scale"] < 0
    assert len(out["turns"]) == 5 and all(len(t) == 2 for t in out["turns"])


def test_gyro_lab_procedure_option(files, capsys):
    ours = _json(capsys, ["gyro", str(files["gyro"]), "--channel", "7", "--json"])
    lab = _json(capsys, ["gyro", str(files["gyro"]), "--channel", "7", "--json", "--lab"])
    # the lab's mode of the static periods: whole counts, fewer intervals than every rest
    assert lab["bias"] == round(lab["bias"]) and abs(lab["bias"] - TRUE_GYRO.b) <= 1
    assert len(lab["static_intervals"]) < len(ours["static_intervals"])
    assert lab["scale"] == pytest.approx(TRUE_GYRO.k, rel=0.003)


def test_gyro_text_and_dispatch_through_gaitwatch(files, capsys):
    assert gaitwatch_main(["calibrate", "gyro", str(files["gyro"]), "--channel", "7"]) == 0
    text = capsys.readouterr().out
    assert "counts per deg/s" in text and "positive turns" in text


def test_acc2_json(files, capsys):
    out = _json(capsys, ["acc2", str(files["acc2"]), "--channel", "9", "--json"])
    assert out["k"] == pytest.approx(TRUE_ACC_X.k, rel=0.002)
    assert out["b"] == pytest.approx(TRUE_ACC_X.b, rel=0.002)
    assert len(out["positions"]) == 3


def test_ellipsoid_json_trunk_accelerometer(files, capsys):
    out = _json(capsys, ["ellipsoid", str(files["trunk"]), "--channels", "22,21,20", "--radius", "1", "--json"])
    np.testing.assert_allclose(out["b"], TRUE_TRUNK.b_array, atol=1.0)
    assert np.array(out["S"]).shape == (3, 3)
    assert len(out["positions"]) == 24
    assert out["residual_after"] < out["residual_before"]


def test_ellipsoid_turned_by_hand_with_gyro_channels(tmp_path, capsys):
    base = default_profile()
    r = np.array([0.09, -0.01, 0.02])
    w, f_b, _ = hand_held_rotation(r)
    acc = _q(counts_from_ellipsoid(-f_b / 9.80665, TRUE_TRUNK))      # gravity-positive reading
    chans = {22: acc[:, 0], 21: acc[:, 1], 20: acc[:, 2]}
    for ch, ax in ((19, 0), (18, 1), (17, 2)):
        spec = base.spec(ch)
        chans[ch] = _q(counts_from_gyro(np.degrees(w[:, ax]), base.gyro[spec.unit][spec.axis]))
    path = write_gaitwatch_mat(recording_with(chans), tmp_path / "hand.mat")
    common = ["ellipsoid", str(path), "--channels", "22,21,20", "--tolerance", "30", "--min-duration", "0.05"]
    held = _json(capsys, common + ["--gyro-channels", "19,18,17", "--json"])
    plain = _json(capsys, common + ["--json"])
    np.testing.assert_allclose(held["lever_arm_m"], r, atol=0.01)
    # the same fit against 1 g given in m/s^2: S and b in other units, the lever arm still in metres
    ms2 = _json(capsys, common + ["--gyro-channels", "19,18,17", "--radius", "9.80665", "--json"])
    np.testing.assert_allclose(ms2["lever_arm_m"], held["lever_arm_m"], rtol=1e-6)
    assert np.max(np.abs(np.array(held["b"]) - TRUE_TRUNK.b_array)) < 1.0
    assert np.max(np.abs(np.array(plain["b"]) - TRUE_TRUNK.b_array)) > 1.0 and plain["lever_arm_m"] is None
    assert len(held["b_se"]) == 3
    assert main(common + ["--gyro-channels", "19,18,17"]) == 0
    assert "lever arm (m)" in capsys.readouterr().out
    # the wrong kind of channel, and the magnetometer, are refused with the option named
    assert main(common + ["--gyro-channels", "22,21,20"]) == 2
    assert "--gyro-channels" in capsys.readouterr().err
    assert main(["ellipsoid", str(path), "--channels", "23", "--gyro-channels", "19,18,17"]) == 2
    assert "only for an accelerometer" in capsys.readouterr().err


def test_errors_name_the_file_and_the_command_line_options(files, capsys):
    # an accelerometer's recording passed to the gyroscope calibration, its channel-kind check off
    assert main(["gyro", str(files["acc2"]), "--channel", "9", "--no-check-kind"]) == 2
    err = capsys.readouterr().err
    assert str(files["acc2"]) in err and "does not look like a gyroscope" in err and "--no-check-signal" in err
    assert main(["acc2", str(files["acc2"]), "--channel", "9", "--positions", "0:99999999"]) == 2
    err = capsys.readouterr().err
    assert str(files["acc2"]) in err and "position_ranges (--positions)" in err


def test_ellipsoid_refuses_channels_out_of_axis_order(files, capsys):
    # 20,21,22 is the trunk's z, y, x: the fit's S and b would be written into the profile axis-swapped
    assert main(["ellipsoid", str(files["trunk"]), "--channels", "20,21,22"]) == 2
    err = capsys.readouterr().err
    assert "give one unit's x, y, z channels in that order" in err and "20 = trunk acc z" in err
    assert "trunk: 22,21,20" in err
    # three leg accelerometer channels are no triaxial unit
    assert main(["ellipsoid", str(files["trunk"]), "--channels", "2,3,8"]) == 2
    assert "give one unit's x, y, z channels" in capsys.readouterr().err
    # the check can be switched off for an unusual wiring
    assert main(["ellipsoid", str(files["trunk"]), "--channels", "20,21,22", "--no-check-kind", "--json"]) == 0


def test_ellipsoid_json_magnetometer_channel_23(files, capsys):
    out = _json(capsys, ["ellipsoid", str(files["mag"]), "--channels", "23", "--radius", str(FIELD_G), "--json"])
    np.testing.assert_allclose(out["b"], TRUE_MAG.b_array, atol=1.0)
    assert out["sensor"] == "mag" and out["positions"] is None
    assert out["residual_after"] < 0.005 * FIELD_G


def test_profile_written_dated_and_never_overwritten(files, tmp_path, capsys):
    target = tmp_path / "new.toml"
    argv = ["gyro", str(files["gyro"]), "--channel", "7", "--profile", str(target), "--json"]
    out = _json(capsys, argv)
    p = load_profile(target)
    assert p.calibration_date == "2024-05-17"
    assert p.gyro["left_shank"]["y"] == LinearCal(out["scale"], out["bias"])
    assert p.gyro["left_thigh"]["y"] == default_profile().gyro["left_thigh"]["y"]
    assert main(argv) == 2
    assert "exists" in capsys.readouterr().err
    assert main(argv + ["--overwrite", "--date", "2025-01-02"]) == 0
    assert load_profile(target).calibration_date == "2025-01-02"
    capsys.readouterr()
    # chained: the ellipsoid result goes into the profile written above
    assert main(["ellipsoid", str(files["mag"]), "--channels", "23", "--base-profile", str(target),
                 "--profile", str(tmp_path / "both.toml")]) == 0
    both = load_profile(tmp_path / "both.toml")
    assert both.gyro["left_shank"]["y"] == p.gyro["left_shank"]["y"]
    np.testing.assert_allclose(both.trunk_mag.b_array, TRUE_MAG.b_array, atol=1.0)


def test_bad_input_is_a_clear_error(files, capsys):
    # an accelerometer channel passed to the gyro calibration
    assert main(["gyro", str(files["gyro"]), "--channel", "9"]) == 2
    assert "not a gyroscope" in capsys.readouterr().err
    # and the other way round, overriding the map: the signal's statistics refuse it
    assert main(["gyro", str(files["gyro"]), "--channel", "9", "--no-check-kind", "--sense", "1"]) == 2
    err = capsys.readouterr().err
    assert "no positive turn" in err or "does not look like a gyroscope" in err
    # fewer positions than the fit needs
    assert main(["ellipsoid", str(files["acc2"]), "--channels", "22,21,20"]) == 2
    assert "needs at least 9" in capsys.readouterr().err
    # wrong channel list
    assert main(["ellipsoid", str(files["trunk"]), "--channels", "22,21"]) == 2
    assert "three channels" in capsys.readouterr().err
    assert main(["acc2", str(files["acc2"]), "--channel", "9", "--positions", "5"]) == 2
    assert "START:STOP" in capsys.readouterr().err
    assert main(["acc2", "/nonexistent/file.mat", "--channel", "9"]) == 2


def test_cli_on_the_default_study_files(capsys):
    """The committed simulated study: the command's numbers against the device's true constants."""
    root = default_study_manifest().parent
    truth = root / "truth" / "device_true.toml"
    if not truth.exists():
        pytest.skip(f"{truth} not in this checkout")
    true = load_profile(truth)
    out = _json(capsys, ["gyro", str(root / "manoeuvres" / "calib_left_shank_gyro_y.mat"), "--channel", "7", "--json"])
    assert out["scale"] == pytest.approx(true.gyro["left_shank"]["y"].k, rel=0.005)
    assert len(out["turns"]) >= 5
    out = _json(capsys, ["acc2", str(root / "manoeuvres" / "calib_left_shank_acc.mat"), "--channel", "9", "--json"])
    assert out["k"] == pytest.approx(true.acc["left_shank"]["x"].k, rel=0.005)
    out = _json(capsys, ["ellipsoid", str(root / "manoeuvres" / "calib_trunk_mag.mat"), "--channels", "23",
                         "--json"])
    assert out["residual_after"] < 0.005 * true.local_field_gauss < out["residual_before"]


def test_a_scale_far_from_the_base_profiles_is_refused(files, tmp_path, capsys):
    # the base profile says the gyroscope is twice as sensitive: the result is 50 % off, as from a wrong recording
    base = default_profile().path.read_text().replace("k = -5.84", "k = -11.68")
    (tmp_path / "base.toml").write_text(base)
    argv = ["gyro", str(files["gyro"]), "--channel", "7", "--base-profile", str(tmp_path / "base.toml"),
            "--profile", str(tmp_path / "out.toml")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert str(files["gyro"]) in err and "-49 % from the base profile's -11.68" in err
    assert "--accept-scale-change" in err and not (tmp_path / "out.toml").exists()
    assert main(argv + ["--accept-scale-change"]) == 0  # kept on request, and flagged
    assert "note: scale" in capsys.readouterr().out and (tmp_path / "out.toml").exists()


@pytest.mark.parametrize("option, value", [("--turn-angle", "0"), ("--turn-angle", "nan"), ("--min-static", "-1"),
                                           ("--channel", "99"), ("--tolerance", "inf"), ("--date", "2024-13-01")])
def test_options_out_of_range_are_refused_by_name(files, capsys, option, value):
    with pytest.raises(SystemExit) as exc:
        main(["gyro", str(files["gyro"]), "--channel", "7", option, value])
    assert exc.value.code == 2
    assert f"argument {option}: '{value}'" in capsys.readouterr().err


def test_a_directory_or_a_device_is_no_recording(tmp_path, capsys):
    assert main(["gyro", str(tmp_path), "--channel", "7"]) == 2
    assert "is a directory, not a regular file" in capsys.readouterr().err
    assert main(["gyro", "/dev/zero", "--channel", "7"]) == 2
    assert "/dev/zero: is a character device" in capsys.readouterr().err
