"""Contract tests every leg pitch method passes (the gaitmap pattern): same inputs, same angle."""

import numpy as np
import pytest

from gaitwatch_lib.orientation import leg_estimators, leg_pitch as lp
from gaitwatch_lib.orientation.leg_pitch import FROZEN_PARAMS, LEG_KF, METHODS, leg_pitch
from gaitwatch_lib.orientation.methods import LEG, method as registered
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams

FS = 200.0


def _static(pitch_deg, n=2000):
    th = np.radians(pitch_deg)
    acc = np.tile([-np.sin(th), np.cos(th)], (n, 1))  # gravity-positive X, Z (conventions module)
    return np.zeros(n), acc


def _rotating(rate_dps=30.0, n=1000, start_deg=-20.0):
    t = np.arange(n) / FS
    th = np.radians(start_deg + rate_dps * t)
    # a segment turning slowly about a fixed axis through the sensor: only gravity is measured
    return np.full(n, rate_dps), np.column_stack([-np.sin(th), np.cos(th)]), start_deg + rate_dps * t


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("pitch_deg", [0.0, 30.0, -45.0])
def test_static_tilt_is_recovered(method, pitch_deg):
    w, a = _static(pitch_deg)
    if method == "lab-kf":  # the lab's Q and R scale with the signals' variances: zero on perfect data
        with pytest.raises(ValueError, match="must vary"):
            leg_pitch(method, w, a, FS)
        rng = np.random.default_rng(0)
        w, a = w + rng.normal(0, 0.5, w.size), a + rng.normal(0, 0.002, a.shape)
    p = leg_pitch(method, w, a, FS)
    assert p.shape == w.shape
    assert np.all(np.isfinite(p))
    assert np.abs(p[200:] - pitch_deg).max() < 1.0, (method, p[200:].min(), p[200:].max())


@pytest.mark.parametrize("method", METHODS)
def test_rotation_about_y_is_followed(method):
    w, a, truth = _rotating()
    if method == "lab-kf":
        w = w + np.random.default_rng(0).normal(0, 0.5, w.size)
    p = leg_pitch(method, w, a, FS)
    assert np.abs(p[300:] - truth[300:]).max() < 1.5, method


@pytest.mark.parametrize("method", METHODS)
def test_bad_input(method):
    w, a = _static(0.0, 100)
    with pytest.raises(ValueError, match="acc_xz_g"):
        leg_pitch(method, w, a[:, :1], FS)
    with pytest.raises(ValueError, match="fs_hz"):
        leg_pitch(method, w, a, 0.0)


def test_unknown_method():
    w, a = _static(0.0, 100)
    with pytest.raises(ValueError, match="must be one of"):
        leg_pitch("magic", w, a, FS)


@pytest.mark.parametrize("method", ["kf", "gated-kf", "smoother", "mekf", "vqf"])
def test_saturated_accelerometer_is_not_trusted(method):
    w, a = _static(10.0)
    a = a.copy()
    sat = np.zeros(len(w), bool)
    sat[800:1000] = True
    a[800:1000] = [3.0, 3.0]  # clipped readings: an impossible angle
    p = leg_pitch(method, w, a, FS, saturated=sat)
    assert np.abs(p[800:1000] - 10.0).max() < 1.0, method


def test_frozen_parameters_are_read_from_the_data_file():
    import tomllib

    assert lp.LEGS_PARAMS.path == lp.LEGS_PARAMS_FILE and lp.LEGS_PARAMS.source["study"] == "legs"
    assert "seed 1" in lp.LEGS_PARAMS.source["training_data"]
    # the values of the file, read here independently of the library's reader
    doc = tomllib.loads(lp.LEGS_PARAMS_FILE.read_text())["params"]
    assert (lp.LEG_KF.gyro_noise_dps, lp.LEG_KF.bias_walk_dps_per_s, lp.LEG_KF.acc_noise_deg) == (
        doc["kf"]["gyro_noise_dps"], doc["kf"]["bias_walk_dps_per_s"], doc["kf"]["acc_noise_deg"])
    assert (lp.LEG_GATED.calm_acc_noise_deg, lp.LEG_GATED.intense_acc_noise_deg) == (
        doc["gated-kf"]["calm_acc_noise_deg"], doc["gated-kf"]["intense_acc_noise_deg"])
    assert (lp.LEG_SMOOTHER.kalman.bias_walk_dps_per_s, lp.LEG_SMOOTHER.norm_gain_deg_per_g,
            lp.LEG_SMOOTHER.rate_gain_deg_per_dps) == (doc["smoother"]["bias_walk_dps_per_s"],
                                                      doc["smoother"]["norm_gain_deg_per_g"],
                                                      doc["smoother"]["rate_gain_deg_per_dps"])
    assert lp.LEG_INERTIAL.tau_s == doc["inertial"]["tau_s"]
    # mekf: MekfParams' defaults but for the clipped readings' noise (1 g), as pitch_mekf had it in code
    assert lp.LEG_MEKF == MekfParams(clipped_excess_g=1.0, acc_noise_g_rthz=doc["mekf"]["acc_noise_g_rthz"])
    assert lp.LEGS_FILE_METHODS == ("kf", "gated-kf", "smoother", "inertial", "mekf")
    assert set(lp.LEGS_PARAMS.params) == set(lp.LEGS_FILE_METHODS)
    for name, p in lp.FROZEN_PARAMS.items():
        assert isinstance(p, registered(name, LEG).params_class), name


@pytest.mark.parametrize("method", ["kf", "gated-kf", "smoother", "inertial", "lab-kf", "mekf"])
def test_params_is_one_object_of_the_methods_class(method):
    w, a, _truth = _rotating(n=400)
    default = leg_pitch(method, w + 0.01 * np.sin(np.arange(400)), a, FS)
    explicit = leg_pitch(method, w + 0.01 * np.sin(np.arange(400)), a, FS, params=FROZEN_PARAMS[method])
    np.testing.assert_array_equal(default, explicit)
    with pytest.raises(ValueError, match="params"):
        leg_pitch(method, w, a, FS, params={"acc_noise_deg": 1.0})


def test_methods_without_parameters_refuse_them():
    w, a = _static(0.0, 100)
    with pytest.raises(ValueError, match="no parameters"):
        leg_pitch("acc", w, a, FS, params=LEG_KF)


def test_kf_internals_are_the_kf_curves_filter():
    """The orientation report draws the KF's internals from the same filter as its 'KF' curve."""
    rng = np.random.default_rng(3)
    w, a, _ = _rotating()
    w, a = w + rng.normal(0, 1.0, w.size), a + rng.normal(0, 0.01, a.shape)
    sat = np.zeros(w.size, bool)
    sat[500:520] = True
    est = leg_estimators.kf_estimate(w, a, FS, sat, params=LEG_KF)
    assert np.array_equal(est.pitch_deg, leg_pitch("kf", w, a, FS, saturated=sat))
    assert est.bias_dps.shape == est.innovation_deg.shape == w.shape and est.gain.shape == (w.size, 2)


def test_intensity_detector_is_the_gated_kfs_gate():
    rng = np.random.default_rng(4)
    _, a = _static(10.0)
    a = a + rng.normal(0, 0.02, a.shape) * (np.arange(a.shape[0]) > 1000)[:, None]
    det = leg_estimators.intensity(a)
    assert np.array_equal(det.mask, leg_estimators.intensity_mask(a))
    assert det.mask[1200:].any() and not det.mask[:800].any()
    assert np.array_equal(leg_estimators.intensity_input_g(a), np.hypot(a[:, 0], a[:, 1]))
