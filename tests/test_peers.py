"""vqf wrappers: the conversion to the project's convention (gravity-positive g, z down)."""

import numpy as np
import pytest

from gaitwatch_lib import conventions as cv
from gaitwatch_lib.orientation import peers
from gaitwatch_lib.orientation.params import VqfParams

FS = 100.0


def static_reading(yaw_deg, pitch_deg, roll_deg, n=600):
    q = cv.euler_zyx_to_quat(yaw_deg, pitch_deg, roll_deg)
    a = cv.quat_rotate(cv.quat_conjugate(q), [0, 0, 1.0])
    return np.zeros((n, 3)), np.tile(a, (n, 1))


def test_conversion_quaternion_is_half_turn_about_x():
    assert np.allclose(peers.vqf_to_project_quat([1.0, 0, 0, 0]), [0, 1, 0, 0])
    r = cv.quat_to_matrix(peers.Q_ZUP_TO_ZDOWN)
    assert np.allclose(r, np.diag([1.0, -1.0, -1.0]))


def test_conversion_preserves_pitch_elevation():
    # elevation of body x above the horizontal: asin(R_v[2,0]) in z up == asin(-R[2,0]) in z down
    q_v = cv.euler_zyx_to_quat(30.0, -20.0, 10.0)  # any vqf quaternion
    r_v = cv.quat_to_matrix(q_v)
    assert np.isclose(cv.quat_pitch_deg(peers.vqf_to_project_quat(q_v)),
                      np.degrees(np.arcsin(r_v[2, 0])))


@pytest.mark.parametrize("offline", [True, False])
@pytest.mark.parametrize("pitch_deg, roll_deg", [(30, 0), (-30, 0), (0, 30), (0, -30)])
def test_vqf_static_tilt_in_project_convention(offline, pitch_deg, roll_deg):
    gyro, acc = static_reading(0.0, pitch_deg, roll_deg)
    q = peers.vqf_orientation(gyro, acc, FS, offline=offline)
    _, pitch, roll = cv.quat_to_euler_zyx(q[-1])
    assert abs(pitch - pitch_deg) < 0.1 and abs(roll - roll_deg) < 0.1
    # the navigation frame is z down: R a_b = [0, 0, +1]
    assert np.allclose(cv.quat_rotate(q[-1], acc[-1]), [0, 0, 1.0], atol=2e-3)


def test_vqf_batch_is_the_online_filter():
    gyro, acc = static_reading(0.0, 30.0, 0.0)
    assert np.array_equal(peers.vqf_batch(gyro, acc, FS), peers.vqf_orientation(gyro, acc, FS, offline=False))


@pytest.mark.parametrize("offline", [True, False])
def test_vqf_params_are_passed(offline):
    gyro, acc = static_reading(0.0, 30.0, 0.0, n=50)
    acc = acc.copy()
    acc[25:] = static_reading(0.0, 0.0, 0.0, n=25)[1]  # sudden change of tilt
    slow = peers.vqf_orientation(gyro, acc, FS, offline=offline, params=VqfParams(tau_acc_s=10.0))
    fast = peers.vqf_orientation(gyro, acc, FS, offline=offline, params=VqfParams(tau_acc_s=0.1))
    assert cv.quat_pitch_deg(slow[-1]) > cv.quat_pitch_deg(fast[-1]) + 1.0
    np.testing.assert_array_equal(peers.vqf_batch(gyro, acc, FS, params=VqfParams(0.1)),
                                  peers.vqf_orientation(gyro, acc, FS, offline=False, params=VqfParams(0.1)))
    # vqf's own default tauAcc is 3 s: None and VqfParams(3.0) are the same filter
    np.testing.assert_array_equal(peers.vqf_orientation(gyro, acc, FS, offline=offline),
                                  peers.vqf_orientation(gyro, acc, FS, offline=offline, params=VqfParams(3.0)))


def test_vqf_params_must_be_one_vqf_params_object():
    gyro, acc = static_reading(0.0, 30.0, 0.0, n=50)
    with pytest.raises(ValueError, match=r"params must be a VqfParams, got dict \{'tauAcc': 1\.0\}"):
        peers.vqf_orientation(gyro, acc, FS, params={"tauAcc": 1.0})
    with pytest.raises(TypeError, match="tauAcc"):
        peers.vqf_orientation(gyro, acc, FS, tauAcc=1.0)  # vqf's own keywords are gone
    with pytest.raises(ValueError, match="VqfParams.tau_acc_s must be a finite positive number"):
        VqfParams(tau_acc_s=0.0)


def test_vqf_9d_heading_follows_the_magnetometer():
    n = 2000
    gyro, acc = static_reading(0.0, 0.0, 0.0, n)
    b_nav = np.array([np.cos(np.radians(60)), 0.0, np.sin(np.radians(60))])  # NED field, dip 60 deg
    yaws = []
    for yaw in (0.0, 40.0):
        q_true = cv.euler_zyx_to_quat(yaw, 0.0, 0.0)
        mag = np.tile(cv.quat_rotate(cv.quat_conjugate(q_true), b_nav), (n, 1))
        q = peers.vqf_orientation(gyro, acc, FS, mag=mag, offline=True)
        yaws.append(cv.quat_to_euler_zyx(q[-1])[0])
    # a sensor turned right by 40 deg reads 40 deg more yaw (nav frame heading is arbitrary)
    assert abs(cv.wrap_deg(yaws[1] - yaws[0]) - 40.0) < 0.5


def test_vqf_nan_samples_are_skipped():
    gyro, acc = static_reading(0.0, 20.0, 0.0)
    gyro, acc = gyro.copy(), acc.copy()
    acc[100:110] = np.nan
    gyro[200:205] = np.nan
    q = peers.vqf_orientation(gyro, acc, FS)
    assert q.shape == (600, 4) and np.all(np.isfinite(q))
    assert abs(cv.quat_pitch_deg(q[-1]) - 20.0) < 0.1


@pytest.mark.parametrize("kwargs, match", [
    (dict(gyro_rps=np.zeros((10, 3)), acc_g=np.zeros((9, 3)), fs_hz=100.0), "acc_g"),
    (dict(gyro_rps=np.zeros((10, 3)), acc_g=np.ones((10, 3)), fs_hz=0.0), "fs_hz"),
    (dict(gyro_rps=np.zeros((10, 3)), acc_g=np.ones((10, 3)), fs_hz=-5.0), "fs_hz"),
    (dict(gyro_rps=np.zeros((10, 2)), acc_g=np.ones((10, 3)), fs_hz=100.0), "gyro_rps"),
    (dict(gyro_rps=np.zeros((1, 3)), acc_g=np.ones((1, 3)), fs_hz=100.0), "at least 2"),
    (dict(gyro_rps=np.zeros((10, 3)), acc_g=np.ones((10, 3)), fs_hz=100.0, mag=np.ones((9, 3))), "mag"),
])
def test_vqf_bad_inputs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        peers.vqf_orientation(**kwargs)


def test_vqf_enu_output_and_gravity_are_the_adapters_options():
    gyro, acc = static_reading(0.0, 30.0, 0.0, n=200)
    q_enu = peers.vqf_orientation(gyro, acc, FS, nav_frame="enu")
    # the project's quaternion is the half turn times vqf's own, exactly
    np.testing.assert_array_equal(peers.vqf_to_project_quat(q_enu), peers.vqf_orientation(gyro, acc, FS))
    # the specific force vqf gets is -gravity_ms2 * acc_g: vqf's output does not depend on its scale at rest
    q_g = peers.vqf_orientation(gyro, acc, FS, gravity_ms2=9.797024)
    assert abs(cv.quat_pitch_deg(q_g[-1]) - 30.0) < 0.1
    with pytest.raises(ValueError, match="nav_frame"):
        peers.vqf_orientation(gyro, acc, FS, nav_frame="nwu")
    with pytest.raises(ValueError, match="gravity_ms2"):
        peers.vqf_orientation(gyro, acc, FS, gravity_ms2=0.0)
