"""The device profile: the manual's tables, TOML round trip, applying it."""

import datetime as dt

import numpy as np
import pytest

from gaitwatch_lib.device.profile import (EllipsoidCal, LinearCal, apply_ellipsoid, calibrate_recording,
    channel_table, counts_from_acc, counts_from_ellipsoid, counts_from_gyro, default_profile,
    linear_calibration_table, load_profile, write_profile)
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.recording import GaitWatchRecording, make_header, multiplex_magnetometer


@pytest.fixture(scope="module")
def profile():
    return default_profile()


def test_manual_tables(profile):
    # Table 2.1 / 2.2 / 2.3, spot checks
    assert profile.channel_of("trunk", "acc", "z") == 20
    assert profile.channel_of("trunk", "acc", "x") == 22
    assert profile.channel_of("left_shank", "gyro", "y") == 7
    assert profile.spec(14).sense == -1 and profile.spec(13).sense == 1
    assert profile.channel_of("trunk", "mag", "x") == 23
    # Table 3.1 and 3.2
    assert profile.acc["left_shank"]["x"] == LinearCal(4.45e-4, -5.59)
    assert profile.gyro["left_shank"]["y"] == LinearCal(-5.84, 11591.0)
    assert profile.gyro["trunk"]["x"].k == -16.15
    # eq. 3.7 / 3.12
    assert profile.trunk_acc.S_array[0, 0] == pytest.approx(256.68, abs=0.01)
    assert profile.trunk_mag.b == (14.86, 102.43, -45.04)
    assert profile.calibration_date == "2013-12-10"
    assert len(channel_table(profile)) == 23
    assert len(linear_calibration_table(profile, "gyro")) == 11
    assert len(linear_calibration_table(profile, "acc")) == 8


def test_plus_one_g_raw_value(profile):
    # docs/calibration-constants.md, "Applying the constants (eq. 3.22-3.25)": +1 g of the left shank X is raw = (1 - b) / k
    cal = profile.acc["left_shank"]["x"]
    assert counts_from_acc(1.0, cal) == pytest.approx((1 + 5.59) / 4.45e-4)


def test_toml_round_trip(profile, tmp_path):
    p2 = profile.with_linear("gyro", "left_shank", "y", LinearCal(-5.9, 11600.0))
    p2 = p2.with_ellipsoid("trunk_mag", EllipsoidCal(((1800.0, 1.0, 0.0), (1.0, 1900.0, 0.0), (0.0, 0.0, 1850.0)),
                                                     (1.0, 2.0, 3.0)))
    path = write_profile(p2, tmp_path / "new.toml", comment="written by a test")
    back = load_profile(path)
    assert back == p2
    assert back.gyro["left_shank"]["y"] == LinearCal(-5.9, 11600.0)
    assert back.gyro["left_thigh"]["y"] == profile.gyro["left_thigh"]["y"]
    with pytest.raises(FileExistsError):
        write_profile(p2, path)


def test_bad_profiles(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('format = "something-else"\nformat_version = 1\n')
    with pytest.raises(FileFormatError, match="bad.toml.*format"):
        load_profile(bad)
    bad.write_text("format = [")
    with pytest.raises(FileFormatError, match="not valid TOML"):
        load_profile(bad)
    text = default_profile().path.read_text().replace("k = -5.84", "k = 0.0")
    bad.write_text(text)
    with pytest.raises(FileFormatError, match=r"calibration.gyro.left_shank.y.k is 0"):
        load_profile(bad)


def _standing_recording(profile, n=600, gyro_dps=0.0):
    counts = np.zeros((n, 23))
    for unit in ("left_shank", "left_thigh", "right_shank", "right_thigh"):
        counts[:, profile.channel_of(unit, "acc", "z") - 1] = counts_from_acc(1.0, profile.acc[unit]["z"])
        counts[:, profile.channel_of(unit, "acc", "x") - 1] = counts_from_acc(0.0, profile.acc[unit]["x"])
        counts[:, profile.channel_of(unit, "gyro", "y") - 1] = counts_from_gyro(gyro_dps, profile.gyro[unit]["y"])
    trunk = counts_from_ellipsoid(np.tile([0.0, 0.0, 1.0], (n, 1)), profile.trunk_acc)
    for k, ax in enumerate("xyz"):
        counts[:, profile.channel_of("trunk", "acc", ax) - 1] = trunk[:, k]
    h = np.tile([0.2, 0.05, 0.43], (n, 1))
    counts[:, 22] = multiplex_magnetometer(counts_from_ellipsoid(h, profile.trunk_mag))
    return GaitWatchRecording(make_header(n, 200, dt.datetime(2020, 1, 1)), np.rint(counts).astype(np.int16))


def test_calibrate_standing_subject(profile):
    rec = _standing_recording(profile, gyro_dps=20.0)
    sig = calibrate_recording(rec, profile)
    for unit in ("left_shank", "right_thigh"):
        assert np.nanmean(sig.acc_g[unit][:, 2]) == pytest.approx(1.0, abs=1e-3)
        assert np.nanmean(sig.acc_g[unit][:, 0]) == pytest.approx(0.0, abs=1e-3)
        assert np.all(np.isnan(sig.acc_g[unit][:, 1]))
        assert np.mean(sig.gyro_dps[unit][:, 1]) == pytest.approx(20.0, abs=0.1)
    assert np.mean(sig.acc_g["trunk"], axis=0) == pytest.approx([0, 0, 1], abs=0.01)
    assert np.mean(sig.mag_gauss[5:-5], axis=0) == pytest.approx([0.2, 0.05, 0.43], abs=0.002)
    assert not sig.saturated["left_shank/gyro"].any()


def test_saturation_is_flagged(profile):
    rec = _standing_recording(profile, gyro_dps=520.0)  # beyond +-500 deg/s: at the rail
    sig = calibrate_recording(rec, profile)
    assert sig.saturated["left_shank/gyro"].all()
    assert not sig.saturated["left_shank/acc"].any()


def test_ellipsoid_inverse(profile):
    v = np.random.default_rng(1).normal(size=(50, 3))
    assert apply_ellipsoid(counts_from_ellipsoid(v, profile.trunk_acc), profile.trunk_acc) == pytest.approx(v)


@pytest.mark.parametrize("old, new, words", [
    ("y = { k = -5.84, b = 11591.0 }\n", "", "calibration.gyro.left_shank.y is missing: channel 7"),
    ("k = -5.84", 'k = "-5.84"', "calibration.gyro.left_shank.y.k: '-5.84' is not a finite number"),
    ("k = -5.84", "k = true", "calibration.gyro.left_shank.y.k: True is not a finite number"),
    ("k = -5.84", "k = nan", "calibration.gyro.left_shank.y.k: nan is not a finite number"),
    ("k = -5.84, b = 11591.0", "k = -5.84", "calibration.gyro.left_shank.y: missing key 'b'"),
    ("b = [-23.69, -6.95, 22.85]", 'b = [-23.69, -6.95, "x"]', r"calibration.trunk_acc.b\[2\]: 'x'"),
    ("leg_gyro_dps = 500.0", "leg_gyro_dps = -500.0", "ranges.leg_gyro_dps is -500.0"),
    ('calibration_date = "2013-12-10"', 'calibration_date = "2013-13-10"', "calibration_date is '2013-13-10'"),
    ("channel = 2\n", "channel = 2.5\n", r"channels\[1\].channel must be an integer in 1 ... 23"),
    ('axis = "z"', 'axis = "Z"', r"channels\[1\]: axis 'Z' not one of"),
    ("sense = -1", "sense = 2", r"channels\[0\]: sense 2 must be \+1 or -1"),
])
def test_every_constant_is_checked_when_the_profile_loads(tmp_path, old, new, words):
    text = default_profile().path.read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(FileFormatError, match=f"bad.toml: {words}"):
        load_profile(bad)
