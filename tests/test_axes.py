"""Automatic axis identification (manual 2.1) against tables 2.1-2.3."""

import numpy as np
import pytest

from gaitwatch_lib.calibration.axes import (IdentificationTrial, gyro_first_turn, identify_accelerometer_axis,
    identify_axes, identify_gyro_axis, identify_magnetometer_axis)
from gaitwatch_lib.device.profile import LinearCal, counts_from_ellipsoid, counts_from_gyro, default_profile
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import multiplex_magnetometer

from test_calibration import FS, recording_with

PROF = default_profile()


def _hold_then(values_g, hold_s=2.5, move_s=1.0):
    """(n, 3) gravity-positive acc in g: each row of values_g held, with smooth moves between."""
    parts = []
    v = np.asarray(values_g, dtype=float)
    for i, row in enumerate(v):
        parts.append(np.tile(row, (int(hold_s * FS), 1)))
        if i + 1 < len(v):
            s = np.linspace(0, 1, int(move_s * FS))[:, None]
            parts.append((1 - s) * row + s * v[i + 1])
    return np.concatenate(parts)


def trunk_acc_trial(axis="z", channel_of=None, sign=1, seed=0):
    """Box level, then ``axis`` down, then up, then level; trunk channels (x, y, z) = 22, 21, 20."""
    e = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
    a = _hold_then([[0, 0, 1], e, -np.array(e), [0, 0, 1]])
    raw = counts_from_ellipsoid(a, PROF.trunk_acc) + np.random.default_rng(seed).normal(0, 2, a.shape)
    chans = channel_of or {"x": 22, "y": 21, "z": 20}
    raw = np.round(raw)
    return recording_with({chans["x"]: sign * raw[:, 0] if axis == "x" else raw[:, 0],
                           chans["y"]: raw[:, 1], chans["z"]: raw[:, 2]})


def gyro_trial(channel, k, b, first=+1, seed=1):
    """Turned right then left four times about the axis (first > 0: right first), raw counts on one channel."""
    t = np.arange(int(0.6 * FS)) / FS
    bump = 120 * np.sin(np.pi * t / 0.6)
    rest = np.zeros(int(0.5 * FS))
    w = np.concatenate([np.zeros(int(2 * FS))] + [np.r_[first * bump, -first * bump, -first * bump,
                                                        first * bump, rest]] * 4)
    raw = counts_from_gyro(w, LinearCal(k, b)) + np.random.default_rng(seed).normal(0, 2, w.size)
    others = {c.channel: np.full(w.size, 11600.0) + np.random.default_rng(c.channel).normal(0, 2, w.size)
              for c in PROF.channels if c.sensor == "gyro" and c.channel != channel}
    return recording_with({channel: np.round(raw), **{c: np.round(v) for c, v in others.items()}})


def mag_trial(axis="z", seed=2):
    """The axis vertical, the box turned through 400 degrees about the vertical."""
    n = int(12 * FS)
    ang = np.radians(400) * np.clip((np.arange(n) / FS - 2) / 8, 0, 1)
    h = np.zeros((n, 3))
    i = "xyz".index(axis)
    j, k = [a for a in range(3) if a != i]
    h[:, i] = 0.482352 * 0.8  # vertical component (inclination)
    h[:, j] = 0.482352 * 0.6 * np.cos(ang)
    h[:, k] = 0.482352 * 0.6 * np.sin(ang)
    raw = counts_from_ellipsoid(h, PROF.trunk_mag) + np.random.default_rng(seed).normal(0, 3, h.shape)
    return recording_with({23: multiplex_magnetometer(raw)})


ACC = sorted(c.channel for c in PROF.channels if c.sensor == "acc")
GYRO = sorted(c.channel for c in PROF.channels if c.sensor == "gyro")


def test_accelerometer_axis_channel_and_orientation():
    for axis, ch in (("z", 20), ("y", 21), ("x", 22)):
        [(found, sense, per, contrast)] = identify_accelerometer_axis(trunk_acc_trial(axis), ACC, axis)
        assert (found, sense) == (ch, 1), axis
        assert per[ch] > 400 and contrast > 3  # ~2 g = 2 * 260 counts
    # an axis mounted the other way round: the down position reads less
    [(found, sense, _, _)] = identify_accelerometer_axis(trunk_acc_trial("x", sign=-1), ACC, "x")
    assert (found, sense) == (22, -1)


def test_accelerometer_needs_two_positions():
    rec = recording_with({20: np.round(260 + np.random.default_rng(0).normal(0, 2, 1000))})
    with pytest.raises(CalibrationError, match="none of channels .* changes beyond its noise"):
        identify_accelerometer_axis(rec, ACC, "z")
    a = _hold_then([[0, 0, 1], [0, 0, -1]], hold_s=0.6)  # positions too short to count
    rec = recording_with({20: np.round(counts_from_ellipsoid(a, PROF.trunk_acc)[:, 2])})
    with pytest.raises(CalibrationError, match="found 0 distinct static position.*needs 2"):
        identify_accelerometer_axis(rec, ACC, "z", tolerance_counts=30)


def test_gyro_axis_channel_and_sense():
    ch, sense, per, contrast = identify_gyro_axis(gyro_trial(13, 5.75, 10937, first=+1), GYRO)
    assert (ch, sense) == (13, 1) and contrast > 10
    ch, sense, per, _ = identify_gyro_axis(gyro_trial(7, -5.84, 11591, first=+1), GYRO)
    assert (ch, sense) == (7, -1)  # k < 0: the first (right) turn makes the signal decrease
    assert per[7] < 0


def test_gyro_first_turn_on_a_synthetic_signal():
    fs = 100.0
    u = np.full(1000, 11000.0)
    u[300:400] -= 900 * np.sin(np.linspace(0, np.pi, 100))  # first turn negative
    u[600:700] += 1000 * np.sin(np.linspace(0, np.pi, 100))
    first = gyro_first_turn(u, fs)
    rest, thr, turn = first.rest, first.threshold, first.first_turn
    assert rest == pytest.approx(11000.0)
    assert thr == pytest.approx(0.3 * np.max(np.abs(u - rest)))
    a, b = turn
    assert 300 < a < 350 < b < 400
    assert np.all(u[a:b] < rest - thr)


def test_gyro_identification_is_gyro_first_turn_on_every_channel():
    """identify_gyro_axis's per-channel excursion and sense are gyro_first_turn's (what figure 2.8 draws)."""
    rec = gyro_trial(7, -5.84, 11591, first=+1)
    ch, sense, per, _ = identify_gyro_axis(rec, GYRO, threshold_fraction=0.4)
    for c in GYRO:
        turn = gyro_first_turn(rec.channel(c), rec.fs_hz, threshold_fraction=0.4)
        assert per[c] == turn.excursion * turn.sense
        assert turn.threshold == 0.4 * turn.excursion
    turn = gyro_first_turn(rec.channel(ch), rec.fs_hz, threshold_fraction=0.4)
    assert turn.sense == sense == -1
    a, b = turn.first_turn
    assert np.all(rec.channel(ch)[a:b] < turn.rest - turn.threshold)


def test_magnetometer_least_varying_series():
    for axis, off in (("x", -20000), ("y", 0), ("z", 20000)):
        found, per, contrast = identify_magnetometer_axis(mag_trial(axis))
        assert found == off and contrast > 10


def test_identify_axes_flags_every_difference():
    trials = [IdentificationTrial(trunk_acc_trial(a), "trunk", "acc", a, f"acc_{a}") for a in "zyx"]
    trials += [IdentificationTrial(gyro_trial(13, 5.75, 10937), "left_arm", "gyro", "y", "gyro_la_y")]
    trials += [IdentificationTrial(mag_trial(a), "trunk", "mag", a, f"mag_{a}") for a in "xyz"]
    res = identify_axes(trials, PROF)
    assert res.matches_reference and res.differences == ()
    assert res.mag_offsets_counts == (-20000, 0, 20000)
    assert res.profile.channel_of("trunk", "acc", "y") == 21
    assert any("no identification trial" in f for f in res.flags)
    assert len(res.table()) == 7 and all(r["match"] for r in res.table())
    # a unit wired differently: trunk Y on channel 22, X on 21, and a gyro mounted upside down
    swapped = {"x": 21, "y": 22, "z": 20}
    trials2 = [IdentificationTrial(trunk_acc_trial(a, channel_of=swapped), "trunk", "acc", a) for a in "zyx"]
    trials2 += [IdentificationTrial(gyro_trial(13, -5.75, 10937), "left_arm", "gyro", "y")]
    res2 = identify_axes(trials2, PROF)
    assert not res2.matches_reference
    diffs = " | ".join(res2.differences)
    assert "trunk acc y: channel 22, table says 21" in diffs
    assert "trunk acc x: channel 21, table says 22" in diffs
    assert "left_arm gyro y (channel 13): sense -1, table says +1" in diffs
    assert res2.profile.spec(22).axis == "y" and res2.profile.spec(13).sense == -1


simulate = pytest.importorskip("gaitwatch_lib.simulate.manoeuvres",
                               reason="the simulator's manoeuvres are not in this checkout yet")


def _sim_trials(seed, noise_scale=1.0):
    out = []
    for name, (chapter, unit, sensor, axis) in simulate.MANOEUVRE_INFO.items():
        if chapter != "axes":
            continue
        rec, _ = simulate.simulate_manoeuvre(name, seed, noise_scale)
        out.append(IdentificationTrial(rec, unit, sensor, "zx" if axis == "xz" else axis, name))
    return out


@pytest.mark.parametrize("seed,noise", [(20131210, 1.0), (7, 2.0)])  # the default study's seed; another, noisier
def test_simulated_identification_equals_tables_2_1_to_2_3(seed, noise):
    res = identify_axes(_sim_trials(seed, noise))
    assert res.differences == (), res.differences
    assert not any("weak evidence" in f for f in res.flags), res.flags
    ident = {(r["unit"], r["sensor"], r["axis"]): (r["channel"], r["sense"]) for r in res.table()}
    assert len(ident) == 25  # 11 accelerometer axes, 11 gyroscope axes, 3 magnetometer axes
    assert res.profile.channels == PROF.channels
