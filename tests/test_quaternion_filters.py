"""Quaternion orientation filters (manual 4.2) and the vqf peers: contract and unit tests."""

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.orientation.quaternion import filters as qf
from gaitwatch_lib.orientation.peers import VQF_FILTERS

FS = 100.0
ALL_FILTERS = {**qf.QUATERNION_FILTERS, **VQF_FILTERS}
OUR_FILTERS = qf.QUATERNION_FILTERS


def gravity_in_body(q):
    """Gravity-positive reading at rest, a_b = R^T [0, 0, 1] (conventions module)."""
    return cv.quat_rotate(cv.quat_conjugate(q), [0, 0, 1.0])


def angle_between_deg(q1, q2):
    d = cv.quat_multiply(cv.quat_conjugate(q1), q2)
    return np.degrees(2 * np.arcsin(np.clip(np.linalg.norm(d[..., 1:], axis=-1), 0, 1)))


def vector_angle_deg(u, v):
    c = np.sum(u * v, axis=-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def rotation_recording(axis, rate_dps=120.0, rest_s=1.0, move_s=2.0, fs=FS):
    """Rest, then a constant rate about a body axis; true quaternions from the analytic rotation."""
    n_rest, n_move = int(rest_s * fs), int(move_s * fs)
    gyro = np.zeros((n_rest + n_move, 3))
    gyro[n_rest:, axis] = np.radians(rate_dps)
    t_move = np.clip(np.arange(n_rest + n_move) - n_rest + 1, 0, None) / fs
    t_move[:n_rest] = 0.0
    e = np.eye(3)[axis]
    q_true = cv.quat_from_axis_angle(np.tile(e, (len(t_move), 1)), np.radians(rate_dps) * t_move)
    return gyro, gravity_in_body(q_true), q_true


def static_recording(pitch_deg, roll_deg, n=400):
    q = cv.euler_zyx_to_quat(0.0, pitch_deg, roll_deg)
    return np.zeros((n, 3)), np.tile(gravity_in_body(q), (n, 1))


# --------------------------------------------------------------------------
# contract: every filter of QUATERNION_FILTERS and the vqf wrappers
# --------------------------------------------------------------------------

def test_registry():
    assert {"gyro-integration", "madgwick", "quaternion-ekf", "mekf", "mekf-offline"} <= set(OUR_FILTERS)
    assert all(callable(f) for f in ALL_FILTERS.values())


@pytest.mark.parametrize("name", sorted(ALL_FILTERS))
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotation_about_each_body_axis(name, axis):
    gyro, acc, q_true = rotation_recording(axis)
    q = ALL_FILTERS[name](gyro, acc, FS)
    assert q.shape == q_true.shape
    # body-frame rotation since the start (the 6D heading is arbitrary) ...
    rel = cv.quat_multiply(cv.quat_conjugate(q[:1]), q)
    assert np.max(angle_between_deg(rel, q_true)) < 1.0
    # ... and the tilt (gravity direction in the body frame)
    assert np.max(vector_angle_deg(gravity_in_body(q), acc)) < 1.0


@pytest.mark.parametrize("name", sorted(ALL_FILTERS))
def test_zero_rate_at_rest_gives_constant_orientation_matching_the_accelerometer(name):
    gyro, acc = static_recording(20.0, -10.0)
    q = ALL_FILTERS[name](gyro, acc, FS)
    pitch_acc, roll_acc = cv.trunk_pitch_roll_from_acc_deg(acc[:1])
    _, pitch, roll = cv.quat_to_euler_zyx(q)
    assert np.max(np.abs(pitch - pitch_acc)) < 0.05
    assert np.max(np.abs(roll - roll_acc)) < 0.05
    assert np.max(angle_between_deg(q[:1], q)) < 0.05


@pytest.mark.parametrize("name", sorted(ALL_FILTERS))
@pytest.mark.parametrize("pitch_deg, roll_deg", [(30, 0), (-30, 0), (0, 30), (0, -30)])
def test_static_tilt_recovered_in_project_convention(name, pitch_deg, roll_deg):
    gyro, acc = static_recording(pitch_deg, roll_deg)
    q = ALL_FILTERS[name](gyro, acc, FS)
    assert q.shape == (len(gyro), 4)
    _, pitch, roll = cv.quat_to_euler_zyx(q[-1])
    assert abs(pitch - pitch_deg) < 1.0 and abs(roll - roll_deg) < 1.0
    assert abs(cv.quat_pitch_deg(q[-1]) - cv.trunk_pitch_roll_from_acc_deg(acc[-1:])[0][0]) < 1.0


@pytest.mark.parametrize("name", sorted(ALL_FILTERS))
def test_nan_samples(name):
    gyro, acc = static_recording(25.0, 5.0)
    gyro, acc = gyro.copy(), acc.copy()
    acc[50:60] = np.nan
    acc[120, 1] = np.nan
    gyro[200:203] = np.nan
    q = ALL_FILTERS[name](gyro, acc, FS)
    assert q.shape == (len(gyro), 4) and np.all(np.isfinite(q))
    assert abs(cv.quat_pitch_deg(q[-1]) - 25.0) < 1.0


@pytest.mark.parametrize("name", sorted(ALL_FILTERS))
def test_bad_inputs_raise(name):
    f = ALL_FILTERS[name]
    gyro, acc = static_recording(0.0, 0.0, n=50)
    with pytest.raises(ValueError, match="acc_g"):
        f(gyro, acc[:-1], FS)
    with pytest.raises(ValueError, match="fs_hz"):
        f(gyro, acc, 0.0)
    with pytest.raises(ValueError, match="fs_hz"):
        f(gyro, acc, -100.0)
    with pytest.raises(ValueError, match="gyro_rps"):
        f(gyro[:, :2], acc, FS)


@pytest.mark.parametrize("name", sorted(OUR_FILTERS))
def test_too_short_or_uninitialisable(name):
    f = OUR_FILTERS[name]
    with pytest.raises(ValueError, match="at least 2 samples"):
        f(np.zeros((1, 3)), np.array([[0, 0, 1.0]]), FS)
    acc = np.full((50, 3), np.nan)
    acc[20:] = [0, 0, 1.0]
    with pytest.raises(ValueError, match="first 10 samples"):
        f(np.zeros((50, 3)), acc, FS)


@pytest.mark.parametrize("name", sorted(OUR_FILTERS))
def test_saturated_mask_means_accelerometer_not_used(name):
    gyro, acc, _ = rotation_recording(1, rate_dps=60.0)
    garbage, nan = acc.copy(), acc.copy()
    garbage[150:170] = [3.0, -3.0, 3.0]
    nan[150:170] = np.nan
    sat = np.zeros(len(acc), dtype=bool)
    sat[150:170] = True
    q_sat = OUR_FILTERS[name](gyro, garbage, FS, saturated=sat)
    q_nan = OUR_FILTERS[name](gyro, nan, FS)
    assert np.max(angle_between_deg(q_sat, q_nan)) < 1e-9
    with pytest.raises(ValueError, match="saturated"):
        OUR_FILTERS[name](gyro, acc, FS, saturated=sat[:-1])


# --------------------------------------------------------------------------
# gyro integration (eq. 4.37-4.39)
# --------------------------------------------------------------------------

def test_integrate_gyro_exact_matches_analytic_rotation():
    axis = np.array([0.3, -0.5, 0.8])
    axis /= np.linalg.norm(axis)
    rate = np.radians(200.0)
    n = 500
    q0 = cv.euler_zyx_to_quat(10.0, 20.0, 30.0)
    q = qf.integrate_gyro_quat(np.tile(rate * axis, (n, 1)), FS, q0=q0)
    t = np.arange(n) / FS
    expected = cv.quat_multiply(q0, cv.quat_from_axis_angle(np.tile(axis, (n, 1)), rate * t))
    assert np.max(angle_between_deg(q, expected)) < 1e-9


def test_integrate_gyro_euler_is_first_order_approximation():
    gyro = np.tile([0.0, 0.0, np.radians(90.0)], (401, 1))
    exact = qf.integrate_gyro_quat(gyro, FS)
    err = [np.max(angle_between_deg(qf.integrate_gyro_quat(gyro[: int(4 * fs) + 1], fs, method="euler"),
                                    qf.integrate_gyro_quat(gyro[: int(4 * fs) + 1], fs)))
           for fs in (50.0, 100.0)]
    assert 0 < err[1] < err[0]  # the Taylor step loses angle, less at a higher rate
    # 4 s at 90 deg/s is one full turn: back to the start (as -q, the same rotation)
    assert np.allclose(exact[-1], [-1.0, 0, 0, 0], atol=1e-9)
    with pytest.raises(ValueError, match="method"):
        qf.integrate_gyro_quat(gyro, FS, method="rk4")


def test_integrate_gyro_nan_holds_orientation():
    gyro = np.tile([np.radians(10.0), 0, 0], (101, 1))
    gyro[50] = np.nan
    q = qf.integrate_gyro_quat(gyro, FS)
    assert np.all(np.isfinite(q))
    assert np.isclose(cv.quat_to_euler_zyx(q[-1])[2], 9.9)


# --------------------------------------------------------------------------
# gradient-descent observation (eq. 4.40-4.57)
# --------------------------------------------------------------------------

B_NED = np.array([np.cos(np.radians(64.0)), 0.0, np.sin(np.radians(64.0))])  # Munich-like dip


def test_gradient_descent_acc_only_recovers_tilt():
    q_true = cv.euler_zyx_to_quat(0.0, -35.0, 50.0)
    acc = gravity_in_body(q_true)[None, :] * 1.03  # magnitude does not matter
    q = qf.gradient_descent_observation(acc, q0=[1.0, 0, 0, 0])
    # gravity does not observe yaw: compare the tilt
    assert vector_angle_deg(gravity_in_body(q[0]), acc[0]) < 0.01
    _, pitch, roll = cv.quat_to_euler_zyx(qf.gradient_descent_observation(acc)[0])
    assert np.isclose(pitch, -35.0, atol=0.01) and np.isclose(roll, 50.0, atol=0.01)


def test_gradient_descent_with_magnetometer_recovers_full_orientation():
    q_true = cv.euler_zyx_to_quat(40.0, 20.0, -10.0)
    acc = gravity_in_body(q_true)[None, :]
    mag = cv.quat_rotate(cv.quat_conjugate(q_true), B_NED)[None, :] * 0.48
    q = qf.gradient_descent_observation(acc, mag=mag, q0=[1.0, 0, 0, 0], iterations=20)
    assert angle_between_deg(q[0], q_true) < 0.05


def test_gradient_descent_holds_on_invalid_samples():
    acc = np.array([[0, 0, 1.0], [np.nan, 0, 0], [0.0, 0.0, 0.0], [-0.5, 0, np.sqrt(0.75)]])
    q = qf.gradient_descent_observation(acc)
    assert np.allclose(q[1], q[0]) and np.allclose(q[2], q[0])
    assert np.isclose(cv.quat_pitch_deg(q[3]), 30.0, atol=0.01)
    with pytest.raises(ValueError, match="iterations"):
        qf.gradient_descent_observation(acc, iterations=0)
    with pytest.raises(ValueError, match="step"):
        qf.gradient_descent_observation(acc, step=-1.0)
    with pytest.raises(ValueError, match="mag"):
        qf.gradient_descent_observation(acc, mag=np.ones((3, 3)))


def test_gradient_is_zero_at_the_solution_and_matches_numeric_gradient():
    q_true = cv.euler_zyx_to_quat(15.0, 25.0, -5.0)
    a = gravity_in_body(q_true)
    h = cv.quat_rotate(cv.quat_conjugate(q_true), B_NED)
    g = qf._gd_gradient(*q_true, *a, *h, True)
    assert np.allclose(g, 0.0, atol=1e-12)

    # away from it J^T f is the gradient of |f|^2 / 2 (b_x, b_z held fixed)
    q = cv.quat_normalize(q_true + np.array([0.02, -0.03, 0.01, 0.04]))
    t = cv.quat_multiply(cv.quat_multiply(q, np.r_[0.0, h]), cv.quat_conjugate(q))
    bx, bz = np.hypot(t[1], t[2]), t[3]

    def half_f2(p):
        q1, q2, q3, q4 = p
        f = np.array([
            2 * (q2 * q4 - q1 * q3) - a[0], 2 * (q1 * q2 + q3 * q4) - a[1], 2 * (0.5 - q2 ** 2 - q3 ** 2) - a[2],
            2 * bx * (0.5 - q3 ** 2 - q4 ** 2) + 2 * bz * (q2 * q4 - q1 * q3) - h[0],
            2 * bx * (q2 * q3 - q1 * q4) + 2 * bz * (q1 * q2 + q3 * q4) - h[1],
            2 * bx * (q1 * q3 + q2 * q4) + 2 * bz * (0.5 - q2 ** 2 - q3 ** 2) - h[2]])
        return 0.5 * f @ f

    eps = 1e-7
    numeric = np.array([(half_f2(q + eps * e) - half_f2(q - eps * e)) / (2 * eps) for e in np.eye(4)])
    assert np.allclose(qf._gd_gradient(*q, *a, *h, True)[:4], numeric, atol=1e-6)


# --------------------------------------------------------------------------
# the manual's EKF (eq. 4.58-4.80)
# --------------------------------------------------------------------------

def test_quaternion_ekf_smooths_the_accelerometer():
    rng = np.random.default_rng(1)
    gyro, acc = static_recording(30.0, 0.0, n=1500)
    acc = acc + rng.normal(0, 0.02, acc.shape)
    gyro = gyro + rng.normal(0, np.radians(0.1), gyro.shape)
    q = qf.quaternion_ekf(gyro, acc, FS)
    p_acc = cv.trunk_pitch_roll_from_acc_deg(acc)[0]
    p = cv.quat_pitch_deg(q)
    assert np.std(p[500:]) < np.std(p_acc[500:]) / 5
    assert abs(np.mean(p[500:]) - 30.0) < 0.3


def test_quaternion_ekf_with_magnetometer_follows_heading():
    q_true = cv.euler_zyx_to_quat(40.0, 10.0, 0.0)
    n = 600
    acc = np.tile(gravity_in_body(q_true), (n, 1))
    mag = np.tile(cv.quat_rotate(cv.quat_conjugate(q_true), B_NED), (n, 1))
    q = qf.quaternion_ekf(np.zeros((n, 3)), acc, FS, mag=mag, iterations=10)
    assert angle_between_deg(q[-1], q_true) < 0.5


def test_quaternion_ekf_euler_method_close_to_exact():
    gyro, acc, _ = rotation_recording(0)
    q_exact = qf.quaternion_ekf(gyro, acc, FS)
    q_euler = qf.quaternion_ekf(gyro, acc, FS, method="euler")
    assert 0 < np.max(angle_between_deg(q_exact, q_euler)) < 0.5
    with pytest.raises(ValueError, match="obs_noise_deg"):
        qf.quaternion_ekf(gyro, acc, FS, obs_noise_deg=0.0)


# --------------------------------------------------------------------------
# the best filter
# --------------------------------------------------------------------------

def realistic_recording(seed=3, fs=FS):
    """Rest, then tilting with translation: bias, noise, NaN and saturated samples."""
    rng = np.random.default_rng(seed)
    n_rest, n_move = int(3 * fs), int(6 * fs)
    n = n_rest + n_move
    t = np.arange(n) / fs
    tm = np.clip(t - t[n_rest], 0, None)
    pitch = 20 * np.sin(2 * np.pi * 0.3 * tm)
    roll = 10 * np.sin(2 * np.pi * 0.2 * tm)
    yaw = 30 * np.sin(2 * np.pi * 0.1 * tm)
    q_true = cv.euler_zyx_to_quat(yaw, pitch, roll)
    dq = cv.quat_multiply(cv.quat_conjugate(q_true[:-1]), q_true[1:])
    omega = np.zeros((n, 3))
    omega[1:] = 2 * dq[:, 1:] * fs * np.sign(dq[:, :1])
    acc_nav = np.zeros((n, 3))
    # forward-back translation x = 0.2 m (1 - cos(2 pi 0.5 t)): up to 2 m/s^2, 0.6 m/s
    acc_nav[:, 0] = 0.2 * (2 * np.pi * 0.5) ** 2 * np.cos(2 * np.pi * 0.5 * tm) * (t >= t[n_rest])
    a = cv.quat_rotate(cv.quat_conjugate(q_true), np.array([0, 0, 1.0]) - acc_nav / cv.STANDARD_GRAVITY_MS2)
    gyro = omega + np.radians([0.4, -0.3, 0.5]) + rng.normal(0, np.radians(0.1), (n, 3))
    a = a + rng.normal(0, 0.003, (n, 3))
    gyro[400, :] = np.nan
    a[500:505] = np.nan
    sat = np.zeros(n, dtype=bool)
    sat[600:610] = True
    a[600:610] = 2.5
    return gyro, a, sat, q_true


@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_equals_reference_implementation(offline):
    gyro, acc, sat, _ = realistic_recording()
    q_fast = qf.mekf_orientation(gyro, acc, FS, offline=offline, saturated=sat)
    q_ref = qf.mekf_orientation_reference(gyro, acc, FS, offline=offline, saturated=sat)
    assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6
    assert np.max(np.abs(cv.quat_pitch_deg(q_fast) - cv.quat_pitch_deg(q_ref))) < 1e-6


def test_best_filter_beats_accelerometer_under_motion_acceleration():
    gyro, acc, sat, q_true = realistic_recording()
    ok = np.isfinite(acc).all(axis=1) & ~sat
    pitch_true = cv.quat_pitch_deg(q_true)
    err_acc = cv.trunk_pitch_roll_from_acc_deg(acc[ok])[0] - pitch_true[ok]
    for offline in (False, True):
        q = qf.mekf_orientation(gyro, acc, FS, offline=offline, saturated=sat)
        err = cv.quat_pitch_deg(q) - pitch_true
        assert np.sqrt(np.mean(err[300:] ** 2)) < 0.5
        assert np.sqrt(np.mean(err[300:] ** 2)) < np.sqrt(np.mean(err_acc ** 2)) / 10


def test_best_filter_estimates_gyro_bias_at_rest():
    bias = np.radians([0.5, -0.3, 0.8])
    n = int(8 * FS)
    gyro = np.tile(bias, (n, 1)) + np.random.default_rng(5).normal(0, np.radians(0.05), (n, 3))
    acc = np.tile([0.0, 0.0, 1.0], (n, 1))
    yaw_gyro = cv.quat_to_euler_zyx(qf.QUATERNION_FILTERS["gyro-integration"](gyro, acc, FS)[-1])[0]
    q = qf.mekf_orientation(gyro, acc, FS)
    yaw_drift = cv.quat_to_euler_zyx(q[-1])[0] - cv.quat_to_euler_zyx(q[int(2 * FS)])[0]
    assert abs(yaw_gyro) > 5.0  # 0.8 deg/s for 8 s
    assert abs(yaw_drift) < 0.3  # the vertical bias is learnt at rest


def test_best_filter_rejects_unknown_or_bad_parameters():
    gyro, acc = static_recording(0.0, 0.0, n=50)
    with pytest.raises(ValueError, match="unknown parameter"):
        qf.mekf_orientation(gyro, acc, FS, tau_acc=3.0)
    with pytest.raises(ValueError, match="velocity_noise_ms_rts"):
        qf.mekf_orientation(gyro, acc, FS, velocity_noise_ms_rts=0.0)


def overground_walk_recording(speed_ms=1.2, fs=FS, seed=11):
    """Stand 3 s, then walk forward at ``speed_ms`` (ramp of 2 s) with a 1 Hz pitch sway and
    +-0.5 m/s fore-aft velocity oscillation: the mean velocity is not zero."""
    rng = np.random.default_rng(seed)
    n_rest, n_walk = int(3 * fs), int(40 * fs)
    n = n_rest + n_walk
    t = np.arange(n) / fs
    tm = np.clip(t - t[n_rest], 0, None)
    ramp = np.clip(tm / 2.0, 0, 1)
    pitch = 10 * np.sin(2 * np.pi * 1.0 * tm) * ramp
    q_true = cv.euler_zyx_to_quat(np.zeros(n), pitch, np.zeros(n))
    dq = cv.quat_multiply(cv.quat_conjugate(q_true[:-1]), q_true[1:])
    omega = np.zeros((n, 3))
    omega[1:] = 2 * dq[:, 1:] * fs * np.sign(dq[:, :1])
    vel = speed_ms * ramp + 0.5 * np.sin(2 * np.pi * 1.0 * tm) * ramp
    acc_nav = np.zeros((n, 3))
    acc_nav[:, 0] = np.gradient(vel, 1 / fs)
    a = cv.quat_rotate(cv.quat_conjugate(q_true), np.array([0, 0, 1.0]) - acc_nav / cv.STANDARD_GRAVITY_MS2)
    gyro = omega + rng.normal(0, np.radians(0.05), (n, 3))
    a = a + rng.normal(0, 0.002, (n, 3))
    return gyro, a, cv.quat_pitch_deg(q_true)


@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_mean_velocity_state_removes_the_overground_walking_bias(offline):
    gyro, acc, pitch_true = overground_walk_recording()
    zero_mean_model = dict(mean_velocity_rw_ms_rts=0.0, init_mean_velocity_ms=1e-6)
    no_stance = dict(stance_gyro_dps=0.0)  # the mean velocity alone (a sway is not a stance)
    err_new = cv.quat_pitch_deg(qf.mekf_orientation(gyro, acc, FS, offline=offline,
                                                    **no_stance)) - pitch_true
    err_old = cv.quat_pitch_deg(qf.mekf_orientation(gyro, acc, FS, offline=offline, **no_stance,
                                                    **zero_mean_model)) - pitch_true
    walk = slice(int(8 * FS), None)
    rms_new = np.sqrt(np.mean(err_new[walk] ** 2))
    rms_old = np.sqrt(np.mean(err_old[walk] ** 2))
    assert rms_old > 0.15  # the zero-mean model reads the walk as a tilt (0.2-0.5 deg)
    assert rms_new < 0.7 * rms_old  # (0.29 vs 0.50 online, 0.11 vs 0.20 offline)


def foot_recording(fs=FS, strides=20, bias_dps=0.3, seed=12):
    """A foot: 2 s standing, then strides of 0.6 s flat on the ground (still) and 0.4 s of
    swing (pitch -30 deg at push-off, then +20 deg, forward velocity up to 3 m/s, 1.2 m per
    stride); an unknown gyro bias of ``bias_dps`` about Y."""
    rng = np.random.default_rng(seed)
    n0, ns, nw = int(2 * fs), int(0.6 * fs), int(0.4 * fs)
    pitch, vel = [np.zeros(n0)], [np.zeros(n0)]
    for _ in range(strides):
        pitch.append(np.zeros(ns))
        vel.append(np.zeros(ns))
        s = np.arange(1, nw + 1) / nw
        pitch.append(-30 * np.sin(np.pi * s) * (s < 0.5) + 20 * np.sin(np.pi * (s - 0.5) * 2) * (s >= 0.5))
        vel.append(2.4 * np.sin(np.pi * s) ** 2 / 0.8)  # integral 0.4 s * 3 m/s / 2 = 1.2 m (peak 3 m/s)
    pitch, vel = np.concatenate(pitch), np.concatenate(vel)
    n = pitch.size
    q_true = cv.euler_zyx_to_quat(np.zeros(n), pitch, np.zeros(n))
    dq = cv.quat_multiply(cv.quat_conjugate(q_true[:-1]), q_true[1:])
    omega = np.zeros((n, 3))
    omega[1:] = 2 * dq[:, 1:] * fs * np.sign(dq[:, :1])
    acc_nav = np.zeros((n, 3))
    acc_nav[:, 0] = np.gradient(vel, 1 / fs)
    a = cv.quat_rotate(cv.quat_conjugate(q_true), np.array([0, 0, 1.0]) - acc_nav / cv.STANDARD_GRAVITY_MS2)
    gyro = omega + rng.normal(0, np.radians(0.05), (n, 3))
    gyro[:, 1] += np.radians(bias_dps)
    return gyro, a + rng.normal(0, 0.002, (n, 3)), cv.quat_pitch_deg(q_true)


@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_zero_velocity_updates_in_stance_help_a_foot(offline):
    gyro, acc, pitch_true = foot_recording()
    ungated = dict(zupt_gate_sigma=1e6)  # every detected stance is used
    err_on = cv.quat_pitch_deg(qf.mekf_orientation(gyro, acc, FS, offline=offline,
                                                   **ungated)) - pitch_true
    err_off = cv.quat_pitch_deg(qf.mekf_orientation(gyro, acc, FS, offline=offline,
                                                    stance_gyro_dps=0.0)) - pitch_true
    walk = slice(int(4 * FS), None)
    rms_on = np.sqrt(np.mean(err_on[walk] ** 2))
    rms_off = np.sqrt(np.mean(err_off[walk] ** 2))
    assert rms_on < 0.7 * rms_off  # (0.27 vs 0.82 online, 0.10 vs 0.17 offline)


def test_best_filter_gate_rejects_a_false_stance_while_moving():
    # realistic_recording translates at up to 0.6 m/s while turning slower than the stance
    # threshold at the ends of each sway: without the gate those samples stop the sensor
    gyro, acc, sat, q_true = realistic_recording()
    pitch_true = cv.quat_pitch_deg(q_true)
    rms = {}
    for gate in (3.0, 1e6):
        err = cv.quat_pitch_deg(qf.mekf_orientation(gyro, acc, FS, saturated=sat,
                                                    zupt_gate_sigma=gate)) - pitch_true
        rms[gate] = np.sqrt(np.mean(err[300:] ** 2))
    assert rms[3.0] < 0.5
    assert rms[1e6] > 2 * rms[3.0]


def test_best_filter_reference_equal_with_mean_velocity_and_stance_updates():
    gyro, acc, _ = overground_walk_recording(fs=50.0)
    gyro, acc = gyro[:600], acc[:600]
    for offline in (False, True):
        q_fast = qf.mekf_orientation(gyro, acc, 50.0, offline=offline, stance_gyro_dps=80.0)
        q_ref = qf.mekf_orientation_reference(gyro, acc, 50.0, offline=offline, stance_gyro_dps=80.0)
        assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6


def test_best_filter_rejects_bad_new_parameters():
    gyro, acc = static_recording(0.0, 0.0, n=50)
    for name in ("zupt_velocity_ms", "zupt_gate_sigma", "init_mean_velocity_ms"):
        with pytest.raises(ValueError, match=name):
            qf.mekf_orientation(gyro, acc, FS, **{name: 0.0})
    with pytest.raises(ValueError, match="mean_velocity_rw_ms_rts"):
        qf.mekf_orientation(gyro, acc, FS, mean_velocity_rw_ms_rts=-1.0)


def quaternion_ekf_4x4(gyro, acc, mag, fs, gyro_noise_dps_rthz=0.05, obs_noise_deg=2.0, p0_deg=5.0):
    """The manual's EKF written with 4x4 NumPy matrices (eq. 4.73-4.77, exact transition,
    ``S = P + R + q q^T``, P projected onto the tangent space after each update)."""
    dt = 1.0 / fs
    var_g = np.radians(gyro_noise_dps_rthz) ** 2 * fs
    var_o = np.radians(obs_noise_deg) ** 2
    q = qf.tilt_quat_from_acc(acc[:int(round(0.1 * fs))].mean(axis=0))  # init_window_s=0.1
    P = 0.25 * np.radians(p0_deg) ** 2 * (np.eye(4) - np.outer(q, q))
    out = [q]
    for k in range(1, len(gyro)):
        w = gyro[k]
        nrm = np.linalg.norm(w)
        c, s = np.cos(0.5 * nrm * dt), np.sin(0.5 * nrm * dt) / nrm
        wx, wy, wz = w
        A = np.array([[c, -s * wx, -s * wy, -s * wz], [s * wx, c, s * wz, -s * wy],
                      [s * wy, -s * wz, c, s * wx], [s * wz, s * wy, -s * wx, c]])
        q = A @ q
        q /= np.linalg.norm(q)
        P = A @ P @ A.T + 0.25 * dt * dt * var_g * (np.eye(4) - np.outer(q, q))
        a_u, h_u = acc[k] / np.linalg.norm(acc[k]), mag[k] / np.linalg.norm(mag[k])
        z = np.array(qf._gd_solve(*q, *a_u, *h_u, True, 0.1, 1))  # one step from q^-
        z = z if z @ q >= 0 else -z
        R = 0.25 * var_o * (np.eye(4) - np.outer(q, q))
        K = P @ np.linalg.inv(P + R + np.outer(q, q))
        q = q + K @ (z - q)
        q /= np.linalg.norm(q)
        N = np.eye(4) - np.outer(q, q)
        P = N @ (P - K @ P) @ N
        out.append(q)
    return np.array(out)


def test_quaternion_ekf_tangent_kernel_matches_the_4x4_equations():
    gyro, acc, q_true = rotation_recording(1, rate_dps=60.0, rest_s=0.3, move_s=1.0)
    rng = np.random.default_rng(4)
    mag_n = np.array([0.4, 0.0, 0.3])
    mag = cv.quat_rotate(cv.quat_conjugate(q_true), mag_n) + rng.normal(0, 0.002, (len(gyro), 3))
    acc = acc + rng.normal(0, 0.005, acc.shape)
    gyro = gyro + np.radians([0.3, -0.2, 0.4])  # a bias the observation must correct
    q_fast = qf.quaternion_ekf(gyro, acc, FS, mag=mag)
    q_ref = quaternion_ekf_4x4(gyro, acc, mag, FS)
    assert np.max(angle_between_deg(q_fast[1:], q_ref[1:])) < 0.01


def test_best_filter_integrates_clipped_samples_only_when_asked():
    gyro, acc, _ = rotation_recording(1, rate_dps=60.0)
    clipped = acc.copy()
    clipped[150:155, 2] = 2.0  # an impact clipped at 2 g on Z
    sat = np.zeros(len(acc), dtype=bool)
    sat[150:155] = True
    q_off = qf.mekf_orientation(gyro, clipped, FS, saturated=sat)
    q_nan = qf.mekf_orientation(gyro, np.where(sat[:, None], np.nan, acc), FS)
    assert np.max(angle_between_deg(q_off, q_nan)) < 1e-9  # default: not used at all
    for offline in (False, True):
        q_on = qf.mekf_orientation(gyro, clipped, FS, offline=offline, saturated=sat,
                                   clipped_excess_g=1.0)
        q_ref = qf.mekf_orientation_reference(gyro, clipped, FS, offline=offline, saturated=sat,
                                              clipped_excess_g=1.0)
        assert np.max(angle_between_deg(q_on, q_ref)) < 1e-6
        assert np.max(angle_between_deg(q_on, q_off)) > 1e-6  # the clipped reading is used
    with pytest.raises(ValueError, match="clipped_excess_g"):
        qf.mekf_orientation(gyro, clipped, FS, saturated=sat, clipped_excess_g=-1.0)


@pytest.mark.parametrize("name", sorted(OUR_FILTERS))
@pytest.mark.parametrize("with_invalid", [False, True])
def test_filters_leave_their_inputs_unchanged(name, with_invalid):
    # valid inputs reach the kernels without a copy: the kernels must not write to them
    gyro, acc, _, _ = realistic_recording()
    if not with_invalid:
        gyro, acc = np.nan_to_num(gyro), np.where(np.isfinite(acc), acc, 1.0)
    gyro0, acc0 = gyro.copy(), acc.copy()
    q = OUR_FILTERS[name](gyro, acc, FS)
    assert np.all(np.isfinite(q))
    np.testing.assert_array_equal(gyro, gyro0)
    np.testing.assert_array_equal(acc, acc0)


@pytest.mark.parametrize("n", [801, 802, 809])
def test_best_filter_smoother_equals_reference_for_full_and_partial_last_blocks(n):
    # 10-sample blocks at 100 Hz: the last block is full (801) or holds 1 or 8 samples
    gyro, acc, sat, _ = realistic_recording()
    gyro, acc, sat = gyro[:n], acc[:n], sat[:n]
    q_fast = qf.mekf_orientation(gyro, acc, FS, offline=True, saturated=sat)
    q_ref = qf.mekf_orientation_reference(gyro, acc, FS, offline=True, saturated=sat)
    assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6
