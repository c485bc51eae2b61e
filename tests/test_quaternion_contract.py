"""The contract of every quaternion filter: the fast kernels, their readable references, vqf.

Behaviour tests (rotations about each axis, zero input, static gravity, NaN
and saturated samples, bad input, output length) run over every entry of
``QUATERNION_FILTERS``, the same entries of ``QUATERNION_FILTER_REFERENCES``
(the readable references) and the vqf peers, as vqf's own tests run over
its C++ and Python implementations. Then the fast and reference
implementations are held together on a real recording (BROAD), and the
parameter dataclasses' checks.
"""

import dataclasses
import functools

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.benchmarks import broad
from gaitwatch_lib.orientation import quaternion as qf
from gaitwatch_lib.orientation.peers import vqf_orientation

FS = 100.0
#: our filters, "<name>" the numba kernel and "<name> (reference)" its readable reference
OUR_FILTERS = {**qf.QUATERNION_FILTERS,
               **{f"{name} (reference)": f for name, f in qf.QUATERNION_FILTER_REFERENCES.items()}}
#: the peers, vqf's offline and causal 6D filters in the project's convention
VQF_FILTERS = {"vqf-offline-6d": functools.partial(vqf_orientation, offline=True),
               "vqf-online-6d": functools.partial(vqf_orientation, offline=False)}
ALL_FILTERS = {**OUR_FILTERS, **VQF_FILTERS}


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


# --------------------------------------------------------------------------
# the registry
# --------------------------------------------------------------------------

def test_registry():
    names = {"gyro-integration", "madgwick", "quaternion-ekf", "mekf", "mekf-offline"}
    assert names <= set(qf.QUATERNION_FILTERS)
    assert set(qf.QUATERNION_FILTER_REFERENCES) == set(qf.QUATERNION_FILTERS)
    assert all(callable(f) for f in ALL_FILTERS.values())


def test_registry_records_each_filters_parameter_class():
    expected = {"gyro-integration": qf.GyroIntegrationParams, "madgwick": qf.MadgwickParams,
                "quaternion-ekf": qf.QuaternionEkfParams, "mekf": qf.MekfParams,
                "mekf-offline": qf.MekfParams}
    for registry in (qf.QUATERNION_FILTERS, qf.QUATERNION_FILTER_REFERENCES):
        assert {name: f.params_class for name, f in registry.items()} == expected
    gyro, acc, sat, _ = realistic_recording()
    f = qf.QUATERNION_FILTERS["madgwick"]
    params = qf.MadgwickParams(gyro_error_dps=5.0)
    np.testing.assert_array_equal(f(gyro, acc, FS, params=params),
                                  qf.madgwick_orientation(gyro, acc, FS, params=params))
    np.testing.assert_array_equal(qf.QUATERNION_FILTERS["mekf-offline"](gyro, acc, FS, saturated=sat),
                                  qf.mekf_orientation(gyro, acc, FS, offline=True, saturated=sat))
    with pytest.raises(ValueError, match="params must be a MadgwickParams, got MekfParams"):
        f(gyro, acc, FS, params=qf.MekfParams())


# --------------------------------------------------------------------------
# behaviour: every filter (kernel and reference) and the vqf wrappers
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# fast kernels and readable references: the same numbers
# --------------------------------------------------------------------------

#: Largest angle (deg) allowed between kernel and reference. They do the same arithmetic in
#: another form (NumPy matrices, divisions by the norm, cos/sin instead of the kernel's series
#: for small steps), so they differ by rounding only. Measured: on this test's BROAD slice
#: (20 s of trial 02) <= 3.7e-12 deg for the registered filters (quaternion EKF), 1.5e-11 deg
#: for the options (EKF with the Euler transition), 3.1e-13 deg for the acc-only observation
#: and 2.4e-10 deg for the observation with the magnetometer (10 descent steps per sample from
#: an almost exact minimum amplify rounding); on 60 s of both BROAD trials the same orders
#: (at most 8.6e-12 deg and 2.4e-10 deg); on the synthetic recording <= 6.6e-11 deg (EKF).
TOL_FILTER_DEG = 5e-10
TOL_OBSERVATION_DEG = 2e-9


def test_kernel_equals_reference_on_a_synthetic_recording():
    gyro, acc, sat, _ = realistic_recording()
    for name, fast in qf.QUATERNION_FILTERS.items():
        ref = qf.QUATERNION_FILTER_REFERENCES[name]
        q_fast, q_ref = fast(gyro, acc, FS, saturated=sat), ref(gyro, acc, FS, saturated=sat)
        assert np.max(angle_between_deg(q_fast, q_ref)) < TOL_FILTER_DEG, name


@functools.lru_cache(maxsize=1)
def _broad_slice(path):
    trial = broad.load_broad_trial(path)
    s = slice(int(45 * trial.fs_hz), int(65 * trial.fs_hz))
    return trial.gyro_rps[s], trial.acc_g[s], trial.mag_ut[s], trial.fs_hz


@pytest.fixture
def broad_slice(real_data):
    """20 s (5714 samples, with movement) of BROAD trial 02, project convention (read once)."""
    return _broad_slice(real_data("broad/02_undisturbed_slow_rotation_B.hdf5"))


@pytest.mark.parametrize("name", sorted(qf.QUATERNION_FILTERS))
def test_kernel_equals_reference_on_a_real_recording(broad_slice, name):
    gyro, acc, _, fs = broad_slice
    q_fast = qf.QUATERNION_FILTERS[name](gyro, acc, fs)
    q_ref = qf.QUATERNION_FILTER_REFERENCES[name](gyro, acc, fs)
    assert np.max(angle_between_deg(q_fast, q_ref)) < TOL_FILTER_DEG
    assert np.max(np.abs(cv.quat_pitch_deg(q_fast) - cv.quat_pitch_deg(q_ref))) < TOL_FILTER_DEG


def test_kernel_equals_reference_on_a_real_recording_with_options(broad_slice):
    gyro, acc, mag, fs = broad_slice
    euler = qf.QuaternionEkfParams(method="euler", iterations=3)
    pairs = {
        "qekf 9D": (qf.quaternion_ekf(gyro, acc, fs, mag=mag), qf.quaternion_ekf_reference(gyro, acc, fs, mag=mag)),
        "qekf euler": (qf.quaternion_ekf(gyro, acc, fs, params=euler),
                       qf.quaternion_ekf_reference(gyro, acc, fs, params=euler)),
        "gyro euler": (qf.integrate_gyro_quat(gyro, fs, method="euler"),
                       qf.integrate_gyro_quat_reference(gyro, fs, method="euler")),
    }
    for what, (q_fast, q_ref) in pairs.items():
        assert np.max(angle_between_deg(q_fast, q_ref)) < TOL_FILTER_DEG, what
    for m in (None, mag):
        q_fast = qf.gradient_descent_observation(acc, m)
        q_ref = qf.gradient_descent_observation_reference(acc, m)
        assert np.max(angle_between_deg(q_fast, q_ref)) < TOL_OBSERVATION_DEG


# --------------------------------------------------------------------------
# the parameter dataclasses
# --------------------------------------------------------------------------

PARAMS = [qf.GyroIntegrationParams, qf.GradientDescentParams, qf.MadgwickParams,
          qf.QuaternionEkfParams, qf.MekfParams]


@pytest.mark.parametrize("cls", PARAMS)
def test_params_are_frozen_and_refuse_unknown_fields(cls):
    p = cls()
    name = dataclasses.fields(p)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(p, name, 1.0)
    with pytest.raises(TypeError, match="tau_acc"):
        cls(tau_acc=3.0)


@pytest.mark.parametrize("cls, field, value", [
    (qf.GyroIntegrationParams, "method", "rk4"), (qf.GyroIntegrationParams, "init_window_s", -0.1),
    (qf.GradientDescentParams, "step", 0.0), (qf.GradientDescentParams, "iterations", 1.5),
    (qf.MadgwickParams, "gyro_error_dps", -1.0), (qf.MadgwickParams, "init_window_s", np.nan),
    (qf.QuaternionEkfParams, "obs_noise_deg", 0.0), (qf.QuaternionEkfParams, "iterations", 0),
    (qf.QuaternionEkfParams, "method", "rk4"), (qf.MekfParams, "update_hz", np.inf),
    (qf.MekfParams, "clipped_excess_g", -1.0), (qf.MekfParams, "stance_min_s", "x"),
])
def test_params_refuse_values_out_of_range_naming_the_field(cls, field, value):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{field} must be .*got"):
        cls(**{field: value})


def test_params_store_floats_and_keep_the_defaults_numbers():
    p = qf.MekfParams(update_hz=10, stance_gyro_dps=0)
    assert isinstance(p.update_hz, float) and p.stance_gyro_dps == 0.0
    assert qf.MekfParams(update_hz=10).kernel_coefficients(285.714) == qf.MekfParams().kernel_coefficients(285.714)
    assert qf.GradientDescentParams(iterations=3.0).iterations == 3
