"""Quaternion orientation filters (manual 4.2) one by one: known results, kernel and reference.

The contract every filter meets (and the agreement of each kernel with its
readable reference on a real recording) is in ``test_quaternion_contract.py``;
here the tests of each estimator's own behaviour, run over the numba kernel
and the readable reference alike where both exist.
"""

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.orientation import quaternion as qf
from gaitwatch_lib.orientation.quaternion.madgwick import gd_gradient, gd_solve
from gaitwatch_lib.orientation.quaternion.madgwick_reference import descend, objective
from test_quaternion_contract import (FS, angle_between_deg, gravity_in_body, realistic_recording,
                                      rotation_recording, static_recording, vector_angle_deg)

GYRO = [qf.integrate_gyro_quat, qf.integrate_gyro_quat_reference]
OBSERVATION = [qf.gradient_descent_observation, qf.gradient_descent_observation_reference]
QEKF = [qf.quaternion_ekf, qf.quaternion_ekf_reference]
MEKF = [qf.mekf_orientation, qf.mekf_orientation_reference]


def NAME(f):
    """Test id: the function's name."""
    return f.__name__


# --------------------------------------------------------------------------
# gyro integration (eq. 4.37-4.39)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("integrate", GYRO, ids=NAME)
def test_integrate_gyro_exact_matches_analytic_rotation(integrate):
    axis = np.array([0.3, -0.5, 0.8])
    axis /= np.linalg.norm(axis)
    rate = np.radians(200.0)
    n = 500
    q0 = cv.euler_zyx_to_quat(10.0, 20.0, 30.0)
    q = integrate(np.tile(rate * axis, (n, 1)), FS, q0=q0)
    t = np.arange(n) / FS
    expected = cv.quat_multiply(q0, cv.quat_from_axis_angle(np.tile(axis, (n, 1)), rate * t))
    assert np.max(angle_between_deg(q, expected)) < 1e-9


@pytest.mark.parametrize("integrate", GYRO, ids=NAME)
def test_integrate_gyro_euler_is_first_order_approximation(integrate):
    gyro = np.tile([0.0, 0.0, np.radians(90.0)], (401, 1))
    exact = integrate(gyro, FS)
    err = [np.max(angle_between_deg(integrate(gyro[: int(4 * fs) + 1], fs, method="euler"),
                                    integrate(gyro[: int(4 * fs) + 1], fs)))
           for fs in (50.0, 100.0)]
    assert 0 < err[1] < err[0]  # the Taylor step loses angle, less at a higher rate
    # 4 s at 90 deg/s is one full turn: back to the start (as -q, the same rotation)
    assert np.allclose(exact[-1], [-1.0, 0, 0, 0], atol=1e-9)
    with pytest.raises(ValueError, match="method"):
        integrate(gyro, FS, method="rk4")


@pytest.mark.parametrize("integrate", GYRO, ids=NAME)
def test_integrate_gyro_nan_holds_orientation(integrate):
    gyro = np.tile([np.radians(10.0), 0, 0], (101, 1))
    gyro[50] = np.nan
    q = integrate(gyro, FS)
    assert np.all(np.isfinite(q))
    assert np.isclose(cv.quat_to_euler_zyx(q[-1])[2], 9.9)


# --------------------------------------------------------------------------
# gradient-descent observation (eq. 4.40-4.57)
# --------------------------------------------------------------------------

B_NED = np.array([np.cos(np.radians(64.0)), 0.0, np.sin(np.radians(64.0))])  # Munich-like dip


@pytest.mark.parametrize("observe", OBSERVATION, ids=NAME)
def test_gradient_descent_acc_only_recovers_tilt(observe):
    q_true = cv.euler_zyx_to_quat(0.0, -35.0, 50.0)
    acc = gravity_in_body(q_true)[None, :] * 1.03  # magnitude does not matter
    q = observe(acc, q0=[1.0, 0, 0, 0])
    # gravity does not observe yaw: compare the tilt
    assert vector_angle_deg(gravity_in_body(q[0]), acc[0]) < 0.01
    _, pitch, roll = cv.quat_to_euler_zyx(observe(acc)[0])
    assert np.isclose(pitch, -35.0, atol=0.01) and np.isclose(roll, 50.0, atol=0.01)


@pytest.mark.parametrize("observe", OBSERVATION, ids=NAME)
def test_gradient_descent_with_magnetometer_recovers_full_orientation(observe):
    q_true = cv.euler_zyx_to_quat(40.0, 20.0, -10.0)
    acc = gravity_in_body(q_true)[None, :]
    mag = cv.quat_rotate(cv.quat_conjugate(q_true), B_NED)[None, :] * 0.48
    q = observe(acc, mag=mag, q0=[1.0, 0, 0, 0], params=qf.GradientDescentParams(iterations=20))
    assert angle_between_deg(q[0], q_true) < 0.05


@pytest.mark.parametrize("observe", OBSERVATION, ids=NAME)
def test_gradient_descent_holds_on_invalid_samples(observe):
    acc = np.array([[0, 0, 1.0], [np.nan, 0, 0], [0.0, 0.0, 0.0], [-0.5, 0, np.sqrt(0.75)]])
    q = observe(acc)
    assert np.allclose(q[1], q[0]) and np.allclose(q[2], q[0])
    assert np.isclose(cv.quat_pitch_deg(q[3]), 30.0, atol=0.01)
    with pytest.raises(ValueError, match="iterations"):
        qf.GradientDescentParams(iterations=0)
    with pytest.raises(ValueError, match="step"):
        qf.GradientDescentParams(step=-1.0)
    with pytest.raises(ValueError, match="mag"):
        observe(acc, mag=np.ones((3, 3)))


def _reference_gradient(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag):
    """``J^T f`` and ``|f|`` of the reference, with the kernel's signature."""
    f, J = objective(np.array([q1, q2, q3, q4]), np.array([ax, ay, az]),
                     np.array([hx, hy, hz]) if use_mag else None)
    return (*(J.T @ f), np.linalg.norm(f))


@pytest.mark.parametrize("gradient", [gd_gradient, _reference_gradient], ids=NAME)
def test_gradient_is_zero_at_the_solution_and_matches_numeric_gradient(gradient):
    q_true = cv.euler_zyx_to_quat(15.0, 25.0, -5.0)
    a = gravity_in_body(q_true)
    h = cv.quat_rotate(cv.quat_conjugate(q_true), B_NED)
    g = gradient(*q_true, *a, *h, True)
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
    assert np.allclose(gradient(*q, *a, *h, True)[:4], numeric, atol=1e-6)


# --------------------------------------------------------------------------
# the manual's EKF (eq. 4.58-4.80)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("ekf", QEKF, ids=NAME)
def test_quaternion_ekf_smooths_the_accelerometer(ekf):
    rng = np.random.default_rng(1)
    gyro, acc = static_recording(30.0, 0.0, n=1500)
    acc = acc + rng.normal(0, 0.02, acc.shape)
    gyro = gyro + rng.normal(0, np.radians(0.1), gyro.shape)
    q = ekf(gyro, acc, FS)
    p_acc = cv.trunk_pitch_roll_from_acc_deg(acc)[0]
    p = cv.quat_pitch_deg(q)
    assert np.std(p[500:]) < np.std(p_acc[500:]) / 5
    assert abs(np.mean(p[500:]) - 30.0) < 0.3


@pytest.mark.parametrize("ekf", QEKF, ids=NAME)
def test_quaternion_ekf_with_magnetometer_follows_heading(ekf):
    q_true = cv.euler_zyx_to_quat(40.0, 10.0, 0.0)
    n = 600
    acc = np.tile(gravity_in_body(q_true), (n, 1))
    mag = np.tile(cv.quat_rotate(cv.quat_conjugate(q_true), B_NED), (n, 1))
    q = ekf(np.zeros((n, 3)), acc, FS, mag=mag, params=qf.QuaternionEkfParams(iterations=10))
    assert angle_between_deg(q[-1], q_true) < 0.5


@pytest.mark.parametrize("ekf", QEKF, ids=NAME)
def test_quaternion_ekf_euler_method_close_to_exact(ekf):
    gyro, acc, _ = rotation_recording(0)
    q_exact = ekf(gyro, acc, FS)
    q_euler = ekf(gyro, acc, FS, params=qf.QuaternionEkfParams(method="euler"))
    assert 0 < np.max(angle_between_deg(q_exact, q_euler)) < 0.5
    with pytest.raises(ValueError, match="obs_noise_deg"):
        qf.QuaternionEkfParams(obs_noise_deg=0.0)


def quaternion_ekf_4x4(gyro, acc, mag, fs, gyro_noise_dps_rthz=0.05, obs_noise_deg=2.0, p0_deg=5.0,
                       solve=gd_solve):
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
        z = np.array(solve(*q, *a_u, *h_u, True, 0.1, 1))  # one step from q^-
        z = z if z @ q >= 0 else -z
        R = 0.25 * var_o * (np.eye(4) - np.outer(q, q))
        K = P @ np.linalg.inv(P + R + np.outer(q, q))
        q = q + K @ (z - q)
        q /= np.linalg.norm(q)
        N = np.eye(4) - np.outer(q, q)
        P = N @ (P - K @ P) @ N
        out.append(q)
    return np.array(out)


def _reference_solve(q1, q2, q3, q4, ax, ay, az, hx, hy, hz, use_mag, step, iterations):
    """:func:`descend` of the reference, with the kernel's signature."""
    return descend(np.array([q1, q2, q3, q4]), np.array([ax, ay, az]),
                   np.array([hx, hy, hz]) if use_mag else None, step, iterations)


@pytest.mark.parametrize("ekf, solve", [(qf.quaternion_ekf, gd_solve),
                                        (qf.quaternion_ekf_reference, _reference_solve)],
                         ids=["kernel", "reference"])
def test_quaternion_ekf_tangent_kernel_matches_the_4x4_equations(ekf, solve):
    gyro, acc, q_true = rotation_recording(1, rate_dps=60.0, rest_s=0.3, move_s=1.0)
    rng = np.random.default_rng(4)
    mag_n = np.array([0.4, 0.0, 0.3])
    mag = cv.quat_rotate(cv.quat_conjugate(q_true), mag_n) + rng.normal(0, 0.002, (len(gyro), 3))
    acc = acc + rng.normal(0, 0.005, acc.shape)
    gyro = gyro + np.radians([0.3, -0.2, 0.4])  # a bias the observation must correct
    q_fast = ekf(gyro, acc, FS, mag=mag)
    q_ref = quaternion_ekf_4x4(gyro, acc, mag, FS, solve=solve)
    assert np.max(angle_between_deg(q_fast[1:], q_ref[1:])) < 0.01


# --------------------------------------------------------------------------
# the best filter
# --------------------------------------------------------------------------

@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_equals_reference_implementation(offline):
    gyro, acc, sat, _ = realistic_recording()
    q_fast = qf.mekf_orientation(gyro, acc, FS, offline=offline, saturated=sat)
    q_ref = qf.mekf_orientation_reference(gyro, acc, FS, offline=offline, saturated=sat)
    assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6
    assert np.max(np.abs(cv.quat_pitch_deg(q_fast) - cv.quat_pitch_deg(q_ref))) < 1e-6


@pytest.mark.parametrize("mekf", MEKF, ids=NAME)
def test_best_filter_beats_accelerometer_under_motion_acceleration(mekf):
    gyro, acc, sat, q_true = realistic_recording()
    ok = np.isfinite(acc).all(axis=1) & ~sat
    pitch_true = cv.quat_pitch_deg(q_true)
    err_acc = cv.trunk_pitch_roll_from_acc_deg(acc[ok])[0] - pitch_true[ok]
    for offline in (False, True):
        q = mekf(gyro, acc, FS, offline=offline, saturated=sat)
        err = cv.quat_pitch_deg(q) - pitch_true
        assert np.sqrt(np.mean(err[300:] ** 2)) < 0.5
        assert np.sqrt(np.mean(err[300:] ** 2)) < np.sqrt(np.mean(err_acc ** 2)) / 10


@pytest.mark.parametrize("mekf", MEKF, ids=NAME)
def test_best_filter_estimates_gyro_bias_at_rest(mekf):
    bias = np.radians([0.5, -0.3, 0.8])
    n = int(8 * FS)
    gyro = np.tile(bias, (n, 1)) + np.random.default_rng(5).normal(0, np.radians(0.05), (n, 3))
    acc = np.tile([0.0, 0.0, 1.0], (n, 1))
    yaw_gyro = cv.quat_to_euler_zyx(qf.QUATERNION_FILTERS["gyro-integration"](gyro, acc, FS)[-1])[0]
    q = mekf(gyro, acc, FS)
    yaw_drift = cv.quat_to_euler_zyx(q[-1])[0] - cv.quat_to_euler_zyx(q[int(2 * FS)])[0]
    assert abs(yaw_gyro) > 5.0  # 0.8 deg/s for 8 s
    assert abs(yaw_drift) < 0.3  # the vertical bias is learnt at rest


def test_best_filter_rejects_unknown_or_bad_parameters():
    gyro, acc = static_recording(0.0, 0.0, n=50)
    with pytest.raises(TypeError, match="tau_acc"):
        qf.MekfParams(tau_acc=3.0)
    with pytest.raises(TypeError, match="tau_acc"):
        qf.mekf_orientation(gyro, acc, FS, tau_acc=3.0)
    with pytest.raises(ValueError, match="velocity_noise_ms_rts"):
        qf.MekfParams(velocity_noise_ms_rts=0.0)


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


@pytest.mark.parametrize("mekf", MEKF, ids=NAME)
@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_mean_velocity_state_removes_the_overground_walking_bias(offline, mekf):
    gyro, acc, pitch_true = overground_walk_recording()
    # no stance: the mean velocity alone (a sway is not a stance); and the zero-mean model
    no_stance = qf.MekfParams(stance_gyro_dps=0.0)
    zero_mean_model = qf.MekfParams(stance_gyro_dps=0.0, mean_velocity_rw_ms_rts=0.0,
                                    init_mean_velocity_ms=1e-6)
    err_new = cv.quat_pitch_deg(mekf(gyro, acc, FS, offline=offline, params=no_stance)) - pitch_true
    err_old = cv.quat_pitch_deg(mekf(gyro, acc, FS, offline=offline, params=zero_mean_model)) - pitch_true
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


@pytest.mark.parametrize("mekf", MEKF, ids=NAME)
@pytest.mark.parametrize("offline", [False, True])
def test_best_filter_zero_velocity_updates_in_stance_help_a_foot(offline, mekf):
    gyro, acc, pitch_true = foot_recording()
    ungated = qf.MekfParams(zupt_gate_sigma=1e6)  # every detected stance is used
    no_stance = qf.MekfParams(stance_gyro_dps=0.0)
    err_on = cv.quat_pitch_deg(mekf(gyro, acc, FS, offline=offline, params=ungated)) - pitch_true
    err_off = cv.quat_pitch_deg(mekf(gyro, acc, FS, offline=offline, params=no_stance)) - pitch_true
    walk = slice(int(4 * FS), None)
    rms_on = np.sqrt(np.mean(err_on[walk] ** 2))
    rms_off = np.sqrt(np.mean(err_off[walk] ** 2))
    assert rms_on < 0.7 * rms_off  # (0.27 vs 0.82 online, 0.10 vs 0.17 offline)


@pytest.mark.parametrize("mekf", MEKF, ids=NAME)
def test_best_filter_gate_rejects_a_false_stance_while_moving(mekf):
    # realistic_recording translates at up to 0.6 m/s while turning slower than the stance
    # threshold at the ends of each sway: without the gate those samples stop the sensor
    gyro, acc, sat, q_true = realistic_recording()
    pitch_true = cv.quat_pitch_deg(q_true)
    rms = {}
    for gate in (3.0, 1e6):
        err = cv.quat_pitch_deg(mekf(gyro, acc, FS, saturated=sat,
                                     params=qf.MekfParams(zupt_gate_sigma=gate))) - pitch_true
        rms[gate] = np.sqrt(np.mean(err[300:] ** 2))
    assert rms[3.0] < 0.5
    assert rms[1e6] > 2 * rms[3.0]


def test_best_filter_reference_equal_with_mean_velocity_and_stance_updates():
    gyro, acc, _ = overground_walk_recording(fs=50.0)
    gyro, acc = gyro[:600], acc[:600]
    params = qf.MekfParams(stance_gyro_dps=80.0)
    for offline in (False, True):
        q_fast = qf.mekf_orientation(gyro, acc, 50.0, offline=offline, params=params)
        q_ref = qf.mekf_orientation_reference(gyro, acc, 50.0, offline=offline, params=params)
        assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6


def test_best_filter_rejects_bad_new_parameters():
    for name in ("zupt_velocity_ms", "zupt_gate_sigma", "init_mean_velocity_ms"):
        with pytest.raises(ValueError, match=name):
            qf.MekfParams(**{name: 0.0})
    with pytest.raises(ValueError, match="mean_velocity_rw_ms_rts"):
        qf.MekfParams(mean_velocity_rw_ms_rts=-1.0)


def test_best_filter_integrates_clipped_samples_only_when_asked():
    gyro, acc, _ = rotation_recording(1, rate_dps=60.0)
    clipped = acc.copy()
    clipped[150:155, 2] = 2.0  # an impact clipped at 2 g on Z
    sat = np.zeros(len(acc), dtype=bool)
    sat[150:155] = True
    q_off = qf.mekf_orientation(gyro, clipped, FS, saturated=sat)
    q_nan = qf.mekf_orientation(gyro, np.where(sat[:, None], np.nan, acc), FS)
    assert np.max(angle_between_deg(q_off, q_nan)) < 1e-9  # default: not used at all
    clip = qf.MekfParams(clipped_excess_g=1.0)
    for offline in (False, True):
        q_on = qf.mekf_orientation(gyro, clipped, FS, offline=offline, saturated=sat, params=clip)
        q_ref = qf.mekf_orientation_reference(gyro, clipped, FS, offline=offline, saturated=sat,
                                              params=clip)
        assert np.max(angle_between_deg(q_on, q_ref)) < 1e-6
        assert np.max(angle_between_deg(q_on, q_off)) > 1e-6  # the clipped reading is used
    with pytest.raises(ValueError, match="clipped_excess_g"):
        qf.MekfParams(clipped_excess_g=-1.0)


@pytest.mark.parametrize("n", [801, 802, 809])
def test_best_filter_smoother_equals_reference_for_full_and_partial_last_blocks(n):
    # 10-sample blocks at 100 Hz: the last block is full (801) or holds 1 or 8 samples
    gyro, acc, sat, _ = realistic_recording()
    gyro, acc, sat = gyro[:n], acc[:n], sat[:n]
    q_fast = qf.mekf_orientation(gyro, acc, FS, offline=True, saturated=sat)
    q_ref = qf.mekf_orientation_reference(gyro, acc, FS, offline=True, saturated=sat)
    assert np.max(angle_between_deg(q_fast, q_ref)) < 1e-6
