"""Sensor calibration (manual chapter 3) on small synthetic signals with known constants.

The signals are made through the device profile's inverses
(``counts_from_gyro``, ``counts_from_acc``, ``counts_from_ellipsoid``) with
noise and int16 quantisation; the simulated study is checked in
``tests/test_calibration_benchmark.py``.
"""

import datetime as dt

import numpy as np
import pytest

from matplotlib.figure import Figure

from gaitwatch_lib.calibration import plots as cp
from gaitwatch_lib.calibration.common import clipped_mean
from gaitwatch_lib.calibration.ellipsoid_fit import (algebraic_ellipsoid, fit_ellipsoid, rigid_body_matrices,
    skew_matrices)
from gaitwatch_lib.calibration.gyro import calibrate_gyro, find_turns
from gaitwatch_lib.calibration.profile_update import profile_with_calibrations, recording_date, write_dated_profile
from gaitwatch_lib.calibration.trunk import calibrate_magnetometer, calibrate_trunk_accelerometer
from gaitwatch_lib.calibration.two_position import (calibrate_biaxial_unit, calibrate_two_position,
    two_position_constants)
from gaitwatch_lib.device.profile import (EllipsoidCal, LinearCal, counts_from_acc, counts_from_ellipsoid,
    counts_from_gyro, default_profile, load_profile)
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import GaitWatchRecording, demultiplex_magnetometer, make_header, multiplex_magnetometer
from gaitwatch_lib.simulate.body import smooth_noise, smoothstep

FS = 200.0
TRUE_GYRO = LinearCal(k=-5.91, b=11603.0)
TRUE_ACC_X = LinearCal(k=4.47e-4, b=-5.61)
TRUE_ACC_Z = LinearCal(k=4.52e-4, b=-5.40)
TRUE_TRUNK = EllipsoidCal(((258.0, 1.5, -0.8), (1.5, 261.0, 0.6), (-0.8, 0.6, 264.0)), (-21.0, -8.0, 25.0))
TRUE_MAG = EllipsoidCal(((1760.0, 12.0, -5.0), (12.0, 1955.0, 8.0), (-5.0, 8.0, 1840.0)), (18.0, 98.0, -41.0))
FIELD_G = 0.482352


def _q(x):
    return np.clip(np.round(x), -32768, 32767)


def gyro_turns_signal(cal=TRUE_GYRO, n_turns=6, sense=-1, noise=2.0, seed=0, rest_s=2.0, turn_s=1.2,
                      first_rest_s=3.0, peak_clip=None):
    """Rest, then turns of +180 and -180 deg (physical, body frame) alternating; raw counts."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(turn_s * FS)) / FS
    prof = (1 - np.cos(2 * np.pi * t / turn_s)) / turn_s * 180.0  # integrates to 180 deg
    rest = np.zeros(int(rest_s * FS))
    parts = [np.zeros(int(first_rest_s * FS))]
    for i in range(n_turns):
        parts += [prof * (1 if i % 2 == 0 else -1), rest]
    w = np.concatenate(parts)
    raw = counts_from_gyro(w, cal) + rng.normal(0, noise, w.size)
    if peak_clip is not None:
        raw = np.minimum(raw, peak_clip)
    return _q(raw), w


def acc2_positions_signal(cal=TRUE_ACC_X, levels_g=(1.0, -1.0, 0.0, 0.0), hold_s=3.0, noise=3.0, seed=1):
    rng = np.random.default_rng(seed)
    parts = []
    for i, lv in enumerate(levels_g):
        parts.append(np.full(int(hold_s * FS), lv))
        if i + 1 < len(levels_g):
            parts.append(np.linspace(lv, levels_g[i + 1], int(0.5 * FS)) + 0.3 * np.sin(np.linspace(0, np.pi, int(0.5 * FS))))
    a = np.concatenate(parts)
    return _q(counts_from_acc(a, cal) + rng.normal(0, noise, a.size))


def sphere_directions(n, seed):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def held_directions(dirs, hold_s, phase, transition):
    """Gravity directions held ``hold_s`` each, joined by ``transition(phase, d, d_next)`` (n, 3) in g."""
    parts = []
    for i, d in enumerate(dirs):
        parts.append(np.repeat(d[None], int(hold_s * FS), axis=0))
        if i + 1 < len(dirs):
            parts.append(transition(phase, d, dirs[i + 1]))
    return np.concatenate(parts)


def _chord(u, d, d_next):
    tr = (1 - u) * d + u * d_next
    return tr / np.linalg.norm(tr, axis=1, keepdims=True)


def trunk_positions_signal(cal=TRUE_TRUNK, n_positions=24, hold_s=1.5, noise=2.0, seed=2):
    """Quasi-static positions with shaky transitions (linear acceleration) between them, raw (n, 3)."""
    rng = np.random.default_rng(seed)
    dirs = sphere_directions(n_positions, seed)
    # linear acceleration while moving
    a = held_directions(dirs, hold_s, np.linspace(0, 1, int(0.6 * FS))[:, None],
                        lambda s, d, e: _chord(s, d, e) + 0.4 * np.sin(np.pi * s) * rng.normal(size=3))
    return _q(counts_from_ellipsoid(a, cal) + rng.normal(0, noise, a.shape)), dirs


def mag_random_motion(cal=TRUE_MAG, n=6000, noise=3.0, seed=3, multiplexed=True):
    """A smooth random rotation of a constant field, de-multiplexed counts (n, 3) and channel 23.

    ``multiplexed=False``: the counts before multiplexing, and None.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    ang = np.cumsum(rng.normal(0, 1, (n, 2)), axis=0)
    ang = np.stack([np.convolve(a, np.ones(200) / 200, mode="same") for a in ang.T], axis=1) * 0.3
    th, ph = ang[:, 0] + 0.5 * t, ang[:, 1] + 1.3 * t
    h = FIELD_G * np.stack([np.cos(th) * np.cos(ph), np.cos(th) * np.sin(ph), np.sin(th)], axis=1)
    raw = counts_from_ellipsoid(h, cal) + rng.normal(0, noise, h.shape)
    if not multiplexed:
        return raw, None
    ch23 = multiplex_magnetometer(raw)
    return demultiplex_magnetometer(ch23), ch23


def recording_with(channels: dict, n=None, fs=FS, start=dt.datetime(2024, 5, 17, 10, 30)):
    """A GaitWatchRecording with the given 1-based channels set (others at 0)."""
    n = n or max(len(v) for v in channels.values())
    counts = np.zeros((n, 23), dtype=np.int16)
    for ch, v in channels.items():
        counts[:len(v), ch - 1] = np.asarray(v).astype(np.int16)
    return GaitWatchRecording(make_header(n, int(fs), start=start), counts)


# --------------------------------------------------------------------------
# Gyroscope
# --------------------------------------------------------------------------

def test_gyro_bias_and_signed_scale():
    raw, _ = gyro_turns_signal()
    cal = calibrate_gyro(raw, FS, sense=-1)
    assert abs(cal.bias - TRUE_GYRO.b) <= 1
    assert cal.scale == pytest.approx(TRUE_GYRO.k, rel=0.003)
    assert cal.scale < 0  # sense -1: negative k as in table 3.2
    assert cal.n_turns == 3 and cal.n_negative_turns == 3
    assert cal.scale_spread_pct < 0.5
    assert any("at least 5" in f for f in cal.flags)  # only 3 positive turns
    w = (raw - cal.bias) / cal.scale
    assert np.max(w) > 0 and np.isfinite(w).all()


def test_gyro_sense_from_profile_channel_map():
    raw, _ = gyro_turns_signal(n_turns=10)
    cal = calibrate_gyro(raw, FS, channel=7)  # left shank Y: sense -1 in table 2.2
    assert cal.sense == -1 and cal.scale < 0
    assert cal.n_turns == 5 and not any("at least" in f for f in cal.flags)
    pos = calibrate_gyro(-raw + 2 * 11600, FS, channel=13)  # left arm Y: sense +1
    assert pos.sense == 1 and pos.scale > 0


def test_gyro_manual_overrides():
    raw, w = gyro_turns_signal(n_turns=6)
    turns, _ = find_turns(-(w), threshold_counts=50)  # physical -180 turns = raw positive (k < 0)
    cal = calibrate_gyro(raw, FS, sense=-1, static_range=(0, 500), turn_ranges=turns)
    assert cal.static_intervals == ((0, 500),)
    assert cal.scale == pytest.approx(TRUE_GYRO.k, rel=0.003)


def test_gyro_no_static_period():
    rng = np.random.default_rng(5)
    t = np.arange(3000) / FS
    w = 100 * np.sin(2 * np.pi * 0.5 * t) + 30 * np.sin(2 * np.pi * 0.17 * t)  # always turning, deg/s
    raw = _q(counts_from_gyro(w, TRUE_GYRO) + rng.normal(0, 2, t.size))
    with pytest.raises(CalibrationError, match="no static period"):
        calibrate_gyro(raw, FS, channel=7)  # the profile's scale caps the automatic tolerance
    with pytest.raises(CalibrationError, match="no static period"):
        calibrate_gyro(raw, FS, sense=-1, tolerance_counts=30)


def test_gyro_no_turns():
    rng = np.random.default_rng(6)
    raw = _q(11600 + rng.normal(0, 2, 2000))
    with pytest.raises(CalibrationError, match="no positive turn"):
        calibrate_gyro(raw, FS, sense=-1)


def test_gyro_saturated_samples_excluded_and_counted():
    raw, _ = gyro_turns_signal(n_turns=12)
    raw = raw.copy()
    first = np.flatnonzero(raw > TRUE_GYRO.b + 500)[0]
    raw[first:first + 30] = 32767  # one turn hits the rail
    cal = calibrate_gyro(raw, FS, sense=-1)
    assert cal.n_saturated == 30
    assert len(cal.rejected_turns) == 1 and cal.n_turns == 5
    assert any("saturated" in f for f in cal.flags)
    assert cal.scale == pytest.approx(TRUE_GYRO.k, rel=0.003)


def test_gyro_refuses_an_accelerometer_channel():
    # by the profile's channel map
    raw, _ = gyro_turns_signal()
    with pytest.raises(CalibrationError, match="left_shank accelerometer x axis, not a gyroscope"):
        calibrate_gyro(raw, FS, channel=9)
    # by the signal's statistics: static levels at +1 g, -1 g, 0 g
    acc = acc2_positions_signal()
    with pytest.raises(CalibrationError, match="does not look like a gyroscope"):
        calibrate_gyro(acc, FS, sense=1)


def test_gyro_incomplete_turn_rejected():
    raw, _ = gyro_turns_signal(n_turns=12)
    raw = raw.astype(float)
    first = np.flatnonzero(raw > TRUE_GYRO.b + 300)[0]
    seg = slice(first - 10, first + 250)
    raw[seg] = TRUE_GYRO.b + (raw[seg] - TRUE_GYRO.b) * 0.5  # a half-hearted turn
    cal = calibrate_gyro(raw, FS, sense=-1)
    assert len(cal.rejected_turns) == 1
    assert cal.scale == pytest.approx(TRUE_GYRO.k, rel=0.003)


def test_clipped_mean_drops_the_tails_and_keeps_fractions():
    rng = np.random.default_rng(8)
    x = np.round(rng.normal(11600.4, 3.0, 4000))  # integer counts: the mode cannot give .4
    x[:40] = 11700  # the tail of a turn at the rest's edge
    assert clipped_mean(x) == pytest.approx(11600.4, abs=0.15)
    assert np.mean(x) > 11601
    assert np.isnan(clipped_mean([np.nan]))


def drifting_gyro_signal(drift_counts_per_s=0.8, noise=2.0, seed=4):
    """The calibration device (rest, then 5 x (+180, rest, -180, rest), 0.8-s rests) with a drifting bias."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(1.2 * FS)) / FS
    prof = (1 - np.cos(2 * np.pi * t / 1.2)) / 1.2 * 180.0
    rest = np.zeros(int(0.8 * FS))
    w = np.concatenate([np.zeros(int(4 * FS))] + [np.r_[prof, rest, -prof, rest]] * 5)
    drift = drift_counts_per_s * np.arange(w.size) / FS
    raw = _q(counts_from_gyro(w, TRUE_GYRO) + drift + rng.normal(0, noise, w.size))
    return raw, drift


def test_gyro_bias_uses_every_rest_and_the_lab_mode_is_an_option():
    raw, drift = drifting_gyro_signal()
    cal = calibrate_gyro(raw, FS, sense=-1)
    # the 4-s static period and the ten 0.8-s rests between turns (edges trimmed)
    assert len(cal.static_intervals) == 11
    used = np.zeros(raw.size, dtype=bool)
    for a, b in cal.static_intervals:
        used[a:b] = True
    # the bias is the one the sensor had while it was measured: the drift's mean over the used samples
    assert cal.bias == pytest.approx(TRUE_GYRO.b + drift[used].mean(), abs=0.3)
    lab = calibrate_gyro(raw, FS, sense=-1, bias_method="mode")
    assert lab.static_intervals[0][0] == 0 and len(lab.static_intervals) < len(cal.static_intervals)
    assert lab.bias == round(lab.bias)  # the mode of integer counts
    with pytest.raises(ValueError, match="bias_method='median'"):
        calibrate_gyro(raw, FS, sense=-1, bias_method="median")
    with pytest.raises(ValueError, match="turn_bias='none'"):
        calibrate_gyro(raw, FS, sense=-1, turn_bias="none")


def test_gyro_local_turn_bias_follows_a_drift():
    raw, _ = drifting_gyro_signal(drift_counts_per_s=0.5, noise=1.0)
    local = calibrate_gyro(raw, FS, sense=-1)
    glob = calibrate_gyro(raw, FS, sense=-1, turn_bias="global")
    err_local = abs(local.scale / TRUE_GYRO.k - 1)
    err_global = abs(glob.scale / TRUE_GYRO.k - 1)
    assert err_local < 0.002 and err_global > 0.004  # a 0.5 counts/s drift misleads one global bias
    assert local.scale_spread_pct < glob.scale_spread_pct


# --------------------------------------------------------------------------
# Two-position (biaxial) accelerometer
# --------------------------------------------------------------------------

def test_scales_far_from_the_base_profile_are_flagged():
    # a wrong turn angle (or the wrong recording) gives a plausible-looking scale: flagged, not silent
    raw, _ = gyro_turns_signal()
    ok = calibrate_gyro(raw, FS, channel=7)
    wrong = calibrate_gyro(raw, FS, channel=7, turn_angle_deg=90.0)
    assert not any("from the base profile" in f for f in ok.flags)
    assert any("+102 % from the base profile's" in f for f in wrong.flags)
    # the ellipsoid against the wrong reference radius
    trunk, _ = trunk_positions_signal()
    cal = calibrate_trunk_accelerometer(trunk, FS, radius=2.0, base=default_profile().trunk_acc)
    assert any("differ from the base profile's" in f for f in cal.flags)
    assert not any("differ from the base profile's" in f
                   for f in calibrate_trunk_accelerometer(trunk, FS, base=default_profile().trunk_acc).flags)


def test_two_position_constants_match_table_3_1():
    k, b = two_position_constants((1 + 5.59) / 4.45e-4, (-1 + 5.59) / 4.45e-4)
    assert k == pytest.approx(4.45e-4) and b == pytest.approx(-5.59)
    with pytest.raises(CalibrationError):
        two_position_constants(1.0, 2.0)


def test_two_position_recovers_k_and_b():
    raw = acc2_positions_signal()
    cal = calibrate_two_position(raw, FS, channel=9)  # left shank X
    assert cal.k == pytest.approx(TRUE_ACC_X.k, rel=0.002)
    assert cal.b == pytest.approx(TRUE_ACC_X.b, rel=0.002)
    assert cal.positions.n_positions == 3  # +1 g, -1 g, 0 g (twice, merged)
    assert cal.residual_after_g < 1e-12
    assert cal.residual_before_g > 0


def test_two_position_too_few_positions():
    raw = acc2_positions_signal(levels_g=(1.0,))
    with pytest.raises(CalibrationError, match="found 1 distinct static position.*needs 2"):
        calibrate_two_position(raw, FS)


def test_two_position_refuses_a_gyro_channel():
    raw = acc2_positions_signal()
    with pytest.raises(CalibrationError, match="left_shank gyroscope y axis, not an accelerometer"):
        calibrate_two_position(raw, FS, channel=7)
    # by the signal: a gyroscope rests at its bias only
    g, _ = gyro_turns_signal()
    with pytest.raises(CalibrationError, match="found 1 distinct static position"):
        calibrate_two_position(g, FS, channel=9)
    # positions that cannot be a +-1 g flip on this channel
    small = acc2_positions_signal(levels_g=(0.2, -0.2))
    with pytest.raises(CalibrationError, match="span only"):
        calibrate_two_position(small, FS, channel=9)


def test_two_position_refuses_an_axis_never_turned_over():
    # 0 g and +1 g (1 g apart) would give twice the true k without the check
    one_sided = acc2_positions_signal(levels_g=(1.0, 0.0, 1.0, 0.0))
    with pytest.raises(CalibrationError, match=r"reads its two static positions as \+0.99 g and -0.01 g.*turned over"):
        calibrate_two_position(one_sided, FS, channel=9, min_span_fraction=0.4)
    with pytest.raises(CalibrationError, match="span only"):
        calibrate_two_position(one_sided, FS, channel=9)
    c = calibrate_two_position(one_sided, FS, channel=9, check_kind=False)
    assert c.k == pytest.approx(2 * TRUE_ACC_X.k, rel=0.01)       # what the check prevents


def test_biaxial_unit_joint_norm_check():
    x = acc2_positions_signal(TRUE_ACC_X, levels_g=(0.0, 0.0, 1.0, -1.0), seed=4)
    z = acc2_positions_signal(TRUE_ACC_Z, levels_g=(1.0, -1.0, 0.0, 0.0), seed=5)
    p = default_profile()
    rec = recording_with({p.channel_of("left_shank", "acc", "x"): x, p.channel_of("left_shank", "acc", "z"): z})
    res = calibrate_biaxial_unit(rec, "left_shank", p)
    assert res.x.k == pytest.approx(TRUE_ACC_X.k, rel=0.002)
    assert res.z.b == pytest.approx(TRUE_ACC_Z.b, rel=0.002)
    assert res.positions.n_positions == 4
    assert res.norm_residual_after_g < 0.002 < res.norm_residual_before_g


# --------------------------------------------------------------------------
# Ellipsoid
# --------------------------------------------------------------------------

def test_fit_ellipsoid_exact_points():
    m = sphere_directions(30, 7)
    v = counts_from_ellipsoid(m, TRUE_TRUNK)
    fit = fit_ellipsoid(v, 1.0)
    np.testing.assert_allclose(fit.S, TRUE_TRUNK.S_array, atol=1e-6)
    np.testing.assert_allclose(fit.b, TRUE_TRUNK.b_array, atol=1e-6)
    np.testing.assert_allclose(fit.S, fit.S.T)
    assert fit.residual_rms < 1e-9
    M, c, _ = algebraic_ellipsoid(v)
    np.testing.assert_allclose(c, TRUE_TRUNK.b_array, atol=1e-6)


def test_fit_ellipsoid_radius_is_configurable():
    m = sphere_directions(30, 8) * FIELD_G
    v = counts_from_ellipsoid(m, TRUE_MAG)
    fit = fit_ellipsoid(v, FIELD_G)
    np.testing.assert_allclose(fit.S, TRUE_MAG.S_array, rtol=1e-7, atol=1e-5)
    # the same points against other reference magnitudes: S scales as 1 / radius (the initial guess too:
    # it was once radius * M^-1/2, which failed to converge for radii far from 1)
    for radius in (2.0, 9.81, 0.05):
        other = fit_ellipsoid(v, radius)
        np.testing.assert_allclose(other.S, TRUE_MAG.S_array * FIELD_G / radius, rtol=1e-6)
        np.testing.assert_allclose(other.b, TRUE_MAG.b_array, atol=1e-4)
    with pytest.raises(ValueError, match=r"radius must be a finite positive number, got 0\.0"):
        fit_ellipsoid(v, 0.0)


def test_fit_ellipsoid_too_few_points_says_how_many():
    v = counts_from_ellipsoid(sphere_directions(7, 9), TRUE_TRUNK)
    with pytest.raises(CalibrationError, match="found 7 points; the 9-parameter ellipsoid fit needs at least 9"):
        fit_ellipsoid(v, 1.0)


def test_fit_ellipsoid_degenerate_points():
    d = sphere_directions(40, 10)
    d[:, 2] = 0.0  # all in one plane
    with pytest.raises(CalibrationError):
        fit_ellipsoid(counts_from_ellipsoid(d, TRUE_TRUNK), 1.0)


def test_ellipsoid_standard_errors_with_correlated_noise():
    rng = np.random.default_rng(11)
    clean, _ = mag_random_motion(noise=0.0, multiplexed=False)
    white = clean + rng.normal(0, 3.0, clean.shape)
    # slow noise: a moving average over 200 samples (1 s), same per-sample size
    slow = np.stack([np.convolve(rng.normal(0, 3.0 * np.sqrt(200), clean.shape[0] + 199), np.ones(200) / 200,
                                 mode="valid") for _ in range(3)], axis=1)
    f_white = fit_ellipsoid(white, FIELD_G)
    f_white_hac = fit_ellipsoid(white, FIELD_G, se_lags=400)
    f_slow = fit_ellipsoid(clean + slow, FIELD_G)
    f_slow_hac = fit_ellipsoid(clean + slow, FIELD_G, se_lags=400)
    np.testing.assert_allclose(f_white_hac.b_se, f_white.b_se, rtol=0.5)   # white noise: about the same
    assert np.all(f_slow_hac.b_se > 4 * f_slow.b_se)                      # slow noise: far larger
    # and honest: the slow noise's centre error is within 3 of its standard errors, not of the naive ones
    err = np.abs(f_slow.b - TRUE_MAG.b_array)
    assert np.all(err < 3 * f_slow_hac.b_se) and np.any(err > 3 * f_slow.b_se)


def test_trunk_accelerometer_uses_detected_positions():
    raw, dirs = trunk_positions_signal()
    cal = calibrate_trunk_accelerometer(raw, FS, radius=1.0, base=default_profile().trunk_acc)
    assert cal.n_positions == len(dirs)
    np.testing.assert_allclose(cal.b, TRUE_TRUNK.b_array, atol=1.0)
    np.testing.assert_allclose(cal.S, TRUE_TRUNK.S_array, atol=1.5)
    assert cal.residual_after_pct < 0.2 < cal.residual_before_pct
    # the lab's defect: fitting every raw sample (transitions too) is worse
    lab = fit_ellipsoid(raw, 1.0)
    assert np.max(np.abs(lab.b - TRUE_TRUNK.b_array)) > np.max(np.abs(cal.b - TRUE_TRUNK.b_array))


def hand_held_rotation(r_m=(0.09, -0.01, 0.02), duration_s=90.0, fs_fine=2000.0, seed=4):
    """A unit turned by hand about a fixed centre a lever arm ``r_m`` away (physics by finite differences).

    Returns the body rate (rad/s), the specific force in the body frame
    (m/s^2, ``R^T (d2p/dt2 - g)`` with ``g = (0, 0, -9.80665)``), both
    decimated to ``FS``, and the gravity-only part ``-R^T g``.
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * fs_fine)) / fs_fine
    # smooth body rates, 0.3-2 rad/s, changing direction every second or so
    freq = rng.uniform(0.05, 0.4, (3, 4))
    amp = rng.uniform(0.2, 0.8, (3, 4))
    phase = rng.uniform(0, 2 * np.pi, (3, 4))
    w = np.stack([(amp[k] * np.sin(2 * np.pi * freq[k] * t[:, None] + phase[k])).sum(axis=1) for k in range(3)],
                 axis=1)
    steps = Rotation.from_rotvec(w[:-1] / fs_fine)
    rots = [Rotation.identity()]
    for s_ in steps:
        rots.append(rots[-1] * s_)
    R = Rotation.concatenate(rots)
    p = R.apply(np.asarray(r_m))                          # the sensor, centre of rotation at the origin
    p_dd = np.gradient(np.gradient(p, 1 / fs_fine, axis=0), 1 / fs_fine, axis=0)
    g = np.array([0.0, 0.0, -9.80665])
    f_b = R.inv().apply(p_dd - g)
    g_b = R.inv().apply(-g)
    step = int(fs_fine / FS)
    sl = slice(2, None, step)                             # skip the one-sided differences at the start
    return w[sl], f_b[sl], g_b[sl]


def test_rigid_body_matrices_match_finite_difference_physics():
    r = np.array([0.09, -0.01, 0.02])
    w, f_b, g_b = hand_held_rotation(r, duration_s=20.0)
    intervals = [(i, i + 8) for i in range(10, len(w) - 10, 37)]
    K = rigid_body_matrices(w, FS, intervals, reading="specific-force", unit_ms2=1.0)
    motion = np.array([(f_b - g_b)[a:b].mean(axis=0) for a, b in intervals])
    assert np.max(np.abs(motion)) > 0.1                      # the effect is there (m/s^2)
    np.testing.assert_allclose(K @ r, motion, atol=2e-3)
    # gravity-positive reading in g: the opposite sign, divided by g
    K_gp = rigid_body_matrices(w, FS, intervals)
    np.testing.assert_allclose(K_gp, -K / 9.80665)
    with pytest.raises(ValueError, match="reading="):
        rigid_body_matrices(w, FS, intervals, reading="up")
    with pytest.raises(ValueError, match=r"intervals\[0\]"):
        rigid_body_matrices(w, FS, [(0, len(w) + 1)])


@pytest.mark.parametrize("reading", ["gravity-positive", "specific-force"])
def test_trunk_accelerometer_turned_by_hand_fits_the_lever_arm(reading):
    r = np.array([0.09, -0.01, 0.02])
    w, f_b, _ = hand_held_rotation(r)
    a_g = (-f_b if reading == "gravity-positive" else f_b) / 9.80665
    rng = np.random.default_rng(5)
    raw = _q(counts_from_ellipsoid(a_g, TRUE_TRUNK) + rng.normal(0, 1.0, a_g.shape))
    kw = dict(radius=1.0, tolerance=30.0, min_duration_s=0.05)
    plain = calibrate_trunk_accelerometer(raw, FS, **kw)
    held = calibrate_trunk_accelerometer(raw, FS, gyro_rps=w, reading=reading, **kw)
    assert held.n_positions >= 100
    np.testing.assert_allclose(held.fit.lever_arm_m, r, atol=0.005)
    err_held = np.max(np.abs(held.b - TRUE_TRUNK.b_array))
    err_plain = np.max(np.abs(plain.b - TRUE_TRUNK.b_array))
    assert err_held < 1.0 < err_plain                       # counts: the centripetal term biases the 9 parameters
    assert np.all(held.fit.b_se > 0) and np.all(held.fit.b_se < 1.0)
    assert held.residual_after < plain.residual_after
    d = held.to_dict()
    assert len(d["lever_arm_m"]) == 3 and len(d["b_se"]) == 3 and plain.to_dict()["lever_arm_m"] is None
    with pytest.raises(ValueError, match="gyro_rps: shape"):
        calibrate_trunk_accelerometer(raw, FS, gyro_rps=w[:-1], **kw)
    with pytest.raises(ValueError, match="statistic='mode' with gyro_rps"):
        calibrate_trunk_accelerometer(raw, FS, gyro_rps=w, reading=reading, statistic="mode", **kw)


def test_argument_checks_name_the_argument_and_the_value():
    w = np.zeros((10, 3))
    with pytest.raises(ValueError, match=r"w must have shape \(n, 3\), got shape \(10, 2\)"):
        skew_matrices(w[:, :2])
    with pytest.raises(ValueError, match=r"gyro_rps must have shape \(n, 3\), got shape \(10,\)"):
        rigid_body_matrices(w[:, 0], FS, [(0, 10)])
    with pytest.raises(ValueError, match=r"fs_hz must be a positive finite sampling rate in Hz, got 0\.0"):
        rigid_body_matrices(w, 0.0, [(0, 10)])
    with pytest.raises(ValueError, match=r"unit_ms2 must be a finite positive number, got -1\.0"):
        rigid_body_matrices(w, FS, [(0, 10)], unit_ms2=-1.0)
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\), got shape \(10, 2\)"):
        fit_ellipsoid(w[:, :2])
    with pytest.raises(ValueError, match=r"rigid_body must have shape \(10, 3, 3\), got shape \(9, 3, 3\)"):
        fit_ellipsoid(w, rigid_body=np.zeros((9, 3, 3)))
    with pytest.raises(ValueError, match=r"radius must be a finite positive number, got '1\.0'"):
        fit_ellipsoid(w, "1.0")
    with pytest.raises(ValueError, match=r"fs_hz must be a positive finite sampling rate in Hz, got -200\.0"):
        calibrate_gyro(np.zeros(100), -200.0)
    with pytest.raises(ValueError, match=r"counts must have shape \(n, 3\), got shape \(10, 2\)"):
        calibrate_trunk_accelerometer(w[:, :2], FS)
    with pytest.raises(ValueError, match=r"mag_counts must have shape \(n, 3\), got shape \(10,\)"):
        calibrate_magnetometer(w[:, 0])
    for step in (0, 1.5, True):
        with pytest.raises(ValueError, match=rf"step must be an integer >= 1, got {step!r}$"):
            calibrate_magnetometer(w, step=step)


def test_undetermined_lever_arm_has_infinite_standard_error():
    # no rotation at all: the lever arm is not determined by the data, and must not look exact
    m = sphere_directions(40, 12)
    v = counts_from_ellipsoid(m, TRUE_TRUNK) + np.random.default_rng(0).normal(0, 0.5, (40, 3))
    fit = fit_ellipsoid(v, 1.0, rigid_body=np.zeros((40, 3, 3)))
    assert np.all(np.isinf(fit.lever_arm_se_m))
    assert np.all(np.isfinite(fit.b_se)) and np.all(fit.b_se > 0)


def lifted_positions_signal(cal=TRUE_TRUNK, n_positions=18, hold_s=2.0, move_s=1.2, lift_g=0.035, seed=6):
    """Positions joined by smooth moves during which the hand lifts the unit.

    The lift's acceleration is largest at the start and end of each move
    (``lift_g cos(2 pi s)`` along gravity, ``s`` the move's phase), where the
    unit hardly turns yet: the lab's 30-count tolerance takes it in.
    """
    rng = np.random.default_rng(seed)
    a = held_directions(sphere_directions(n_positions, seed), hold_s,
                        np.arange(int(move_s * FS))[:, None] / (move_s * FS),
                        lambda s, d, e: _chord(smoothstep(s), d, e) * (1 + lift_g * np.cos(2 * np.pi * s)))
    return _q(counts_from_ellipsoid(a, cal) + rng.normal(0, 1.0, a.shape))


def test_trunk_accelerometer_positions_trimmed_to_their_still_core():
    raw = lifted_positions_signal()
    lab = calibrate_trunk_accelerometer(raw, FS, radius=1.0, core_n_sigma=None)
    core = calibrate_trunk_accelerometer(raw, FS, radius=1.0)
    assert core.n_positions == lab.n_positions == 18
    assert core.positions.n_trimmed_samples > 0 and lab.positions.core_tolerance is None
    err_lab = np.max(np.abs(lab.b - TRUE_TRUNK.b_array))
    err_core = np.max(np.abs(core.b - TRUE_TRUNK.b_array))
    scale_lab = np.max(np.abs(np.diag(lab.S) / np.diag(TRUE_TRUNK.S_array) - 1))
    scale_core = np.max(np.abs(np.diag(core.S) / np.diag(TRUE_TRUNK.S_array) - 1))
    assert err_core < 0.5 and scale_core < 0.001
    assert scale_core < scale_lab / 3 and err_core < err_lab
    with pytest.raises(ValueError, match=r"core_n_sigma must be a finite positive number, got 0\.0"):
        calibrate_trunk_accelerometer(raw, FS, core_n_sigma=0.0)


def test_still_core_keeps_positions_held_by_hand():
    # a quiet rest on the table, then positions held by hand with 0.03 g of tremor: the quiet part's noise
    # alone would cut the positions apart; their own robust spread widens the core's tolerance
    rng = np.random.default_rng(3)
    dirs = sphere_directions(18, 3)
    held = held_directions(dirs, 2.0, np.arange(int(1.0 * FS))[:, None] / FS,
                           lambda s, d, e: _chord(smoothstep(s), d, e))
    held += 0.03 * np.stack([smooth_noise(rng, len(held), FS, 0.02) for _ in range(3)], axis=1)
    a = np.vstack([np.repeat(dirs[:1], int(3 * FS), axis=0), held])
    raw = _q(counts_from_ellipsoid(a, TRUE_TRUNK) + rng.normal(0, 1.0, a.shape))
    whole = calibrate_trunk_accelerometer(raw, FS, radius=1.0, core_n_sigma=None)
    core = calibrate_trunk_accelerometer(raw, FS, radius=1.0)
    assert core.n_positions == whole.n_positions == 18
    ratio = core.positions.lengths / whole.positions.lengths
    assert ratio.sum() > 0.85 * ratio.size and ratio.min() > 0.5, ratio
    assert np.max(np.abs(core.b - TRUE_TRUNK.b_array)) <= np.max(np.abs(whole.b - TRUE_TRUNK.b_array)) + 0.1


def test_trunk_accelerometer_too_few_positions():
    raw, _ = trunk_positions_signal(n_positions=6)
    with pytest.raises(CalibrationError, match=r"found 6 distinct quasi-static positions.*needs at least 9"):
        calibrate_trunk_accelerometer(raw, FS)


def test_trunk_accelerometer_saturated_samples_excluded():
    raw, dirs = trunk_positions_signal()
    raw = raw.copy()
    raw[100:140, 0] = 32767
    cal = calibrate_trunk_accelerometer(raw, FS)
    assert cal.n_saturated == 40 and any("saturated" in f for f in cal.flags)
    np.testing.assert_allclose(cal.b, TRUE_TRUNK.b_array, atol=1.0)


def test_magnetometer_on_all_valid_samples():
    mag, _ = mag_random_motion()
    cal = calibrate_magnetometer(mag, radius=FIELD_G, base=default_profile().trunk_mag)
    assert cal.positions is None and cal.points.shape[0] > 5000
    np.testing.assert_allclose(cal.b, TRUE_MAG.b_array, atol=1.0)
    assert cal.residual_after_pct < 0.5 < cal.residual_before_pct
    d = cal.to_dict()
    assert np.array(d["S"]).shape == (3, 3) and len(d["b"]) == 3


def test_magnetometer_saturation_counted():
    mag, _ = mag_random_motion()
    mag = mag.copy()
    mag[:50, 1] = 9999.0  # Y clipped at the top of its channel-23 range
    cal = calibrate_magnetometer(mag, radius=FIELD_G)
    assert cal.n_saturated >= 50


# --------------------------------------------------------------------------
# Writing a dated profile
# --------------------------------------------------------------------------

def test_dated_profile_round_trip(tmp_path):
    raw, _ = gyro_turns_signal(n_turns=10)
    rec = recording_with({7: raw})
    g = calibrate_gyro(rec.channel(7), rec.fs_hz, channel=7)
    base = default_profile()
    prof = profile_with_calibrations(base, gyro={("left_shank", "y"): g}, calibration_date=recording_date(rec))
    assert prof.calibration_date == "2024-05-17"
    path = write_dated_profile(prof, tmp_path / "p.toml")
    back = load_profile(path)
    assert back.gyro["left_shank"]["y"] == LinearCal(g.scale, g.bias)
    assert back.gyro["left_thigh"]["y"] == base.gyro["left_thigh"]["y"]
    with pytest.raises(FileExistsError):
        write_dated_profile(prof, path)
    write_dated_profile(prof, path, overwrite=True)
    with pytest.raises(ValueError):
        profile_with_calibrations(base, calibration_date="17.05.2024")
    # chained recalibrations keep one suffix, and the source says what was recalibrated
    again = profile_with_calibrations(back, gyro={("left_shank", "y"): g}, calibration_date="2024-06-01")
    assert again.name == f"{base.name} (recalibrated 2024-06-01)"
    assert "recalibrated left_shank gyro y on 2024-06-01" in again.source
    assert "(calibrated 2024-05-17)" in again.source


# --------------------------------------------------------------------------
# Figures (what the notebooks show: manual figures 2.4-2.9, 3.1-3.10)
# --------------------------------------------------------------------------

def test_calibration_figures_are_returned_not_shown():
    raw, _ = trunk_positions_signal(n_positions=12)
    acc = calibrate_trunk_accelerometer(raw, FS)
    fig = cp.plot_quasi_static_positions(raw, FS, acc.positions)
    assert isinstance(fig, Figure) and len(fig.axes[0].patches) == acc.n_positions
    fig = cp.plot_point_cloud(acc, raw)
    assert len(fig.axes) == 2 and fig.axes[0].name == "3d"
    mag, _ = mag_random_motion(n=1500)
    mcal = calibrate_magnetometer(mag, radius=FIELD_G)
    assert len(cp.plot_calibrated_vs_raw(mag, mcal, FS).axes) == 6
    g, _ = gyro_turns_signal(n_turns=10)
    gcal = calibrate_gyro(g, FS, sense=-1)
    fig = cp.plot_gyro_calibration(g, gcal)
    assert len(fig.axes[0].texts) == gcal.n_turns  # each used turn labelled with its k
    fig = cp.plot_turn_scales(gcal, reference_k=TRUE_GYRO.k)
    assert len(fig.axes[0].lines[0].get_xdata()) == gcal.n_turns
