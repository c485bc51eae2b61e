"""2-state pitch Kalman filter (manual eq. 4.19-4.36): fast and reference, gated, smoothed; the lab's version.

The behaviour tests of the plain filter run over both implementations, the
numba one (:func:`kalman_pitch`) and the readable loop
(:func:`kalman_pitch_reference`), those of the smoother over
:func:`smooth_pitch` and :func:`smooth_pitch_reference`; the gated filter
exists only in the fast one (the reference's textbook RTS with a Q and an R
per sample, ``kalman_reference._smooth``, is its smoother's reference).
"""

import json

import numpy as np
import pytest

from gaitwatch_lib.cli.bench import speed
from gaitwatch_lib.benchmarks.speed import python_loop_kf
from gaitwatch_lib.datasets.wagyromag import intensity_mask, load_wagyromag_trials
from gaitwatch_lib.orientation.pitch import kalman as kp
from gaitwatch_lib.orientation.pitch import kalman_reference as kr
from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
from gaitwatch_lib.orientation.pitch.kalman import (DEFAULT_GATED, GatedKalmanParams, KalmanParams, PitchEstimate,
    acc_norm_obs_noise_deg, gated_kalman_pitch, kalman_pitch, smooth_pitch)
from gaitwatch_lib.orientation.pitch.kalman_reference import kalman_pitch_reference, smooth_pitch_reference
from gaitwatch_lib.orientation.pitch.lab import (LAB_GATED, LAB_GATED_CALM, LAB_GATED_INTENSE, LAB_LEG_KF,
    LabGatedKalmanParams, LabKalmanParams, lab_gated_kalman_pitch, lab_kalman_pitch)

FS = 100.0
TRUE_BIAS = 2.0
PARAMS = KalmanParams(gyro_noise_dps=1.0, bias_walk_dps_per_s=0.05, acc_noise_deg=3.0)
#: The plain filter's two implementations: every behaviour test of it runs over both.
FILTERS = pytest.mark.parametrize("kf", [kalman_pitch, kalman_pitch_reference], ids=["fast", "reference"])
#: The smoother's two implementations: its behaviour tests run over both.
SMOOTHERS = pytest.mark.parametrize("smoother", [smooth_pitch, smooth_pitch_reference],
                                    ids=["fast-smoother", "reference-smoother"])


def synthetic(n=6000, seed=7):
    """Seeded sinusoidal pitch, gyro with a constant bias and noise, noisy accelerometer angle."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    truth = 30.0 * np.sin(2 * np.pi * 0.2 * t) + 10.0
    rate = 30.0 * 2 * np.pi * 0.2 * np.cos(2 * np.pi * 0.2 * t)
    gyro = rate + TRUE_BIAS + rng.normal(0.0, 1.0, n)
    acc = truth + rng.normal(0.0, 3.0, n)
    return truth, gyro, acc


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_fast_equals_reference():
    truth, gyro, acc = synthetic(1500)
    acc[100:110] = np.nan
    gyro[200] = np.nan
    valid = np.ones(1500, bool)
    valid[300:320] = False
    a = kalman_pitch(gyro, acc, FS, PARAMS, obs_valid=valid)
    b = kalman_pitch_reference(gyro, acc, FS, PARAMS, obs_valid=valid)
    for f in ("pitch_deg", "bias_dps", "variance_deg2"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), atol=1e-6, rtol=0)
    np.testing.assert_allclose(a.gain, b.gain, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(a.innovation_deg), np.isnan(b.innovation_deg))


def test_fast_equals_reference_on_wagyromag_trial(real_data):
    (tr,) = load_wagyromag_trials(real_data("wagyromag"), "pitch_fast_slow_01.CSV")
    p = KalmanParams(3.7, 0.5, 8.0)
    a = kalman_pitch(tr.pitch_rate_dps, tr.acc_pitch_deg, tr.fs_hz, p).pitch_deg
    b = kalman_pitch_reference(tr.pitch_rate_dps, tr.acc_pitch_deg, tr.fs_hz, p).pitch_deg
    assert np.max(np.abs(a - b)) < 1e-6


#: Largest |fast - reference| over the 8 Wagyromag trials, 2 parameter sets, with and without the
#: FSD mask as obs_valid (measured: angle 1.6e-13 deg, innovation 1.6e-13 deg, bias 1.6e-14 deg/s,
#: angle variance 2.7e-14 deg^2, gain 2.4e-16): the tolerances leave a margin of about 60x for
#: other CPUs (fused multiply-add or not).
WAGYROMAG_TOLERANCE = {"pitch_deg": 1e-11, "innovation_deg": 1e-11, "bias_dps": 1e-12,
                       "variance_deg2": 1e-12, "gain": 1e-14}
#: The same for the smoother against smooth_pitch_reference (measured: angle 1.6e-13 deg, innovation
#: 1.6e-13 deg, bias 4.1e-14 deg/s, angle variance 7.1e-14 deg^2, gain 2.4e-16), a margin of 40-70x.
WAGYROMAG_SMOOTHER_TOLERANCE = {"pitch_deg": 1e-11, "innovation_deg": 1e-11, "bias_dps": 3e-12,
                                "variance_deg2": 5e-12, "gain": 1e-14}


@pytest.mark.parametrize("fast, reference, tolerance", [
    (kalman_pitch, kalman_pitch_reference, WAGYROMAG_TOLERANCE),
    (smooth_pitch, smooth_pitch_reference, WAGYROMAG_SMOOTHER_TOLERANCE)], ids=["filter", "smoother"])
@pytest.mark.parametrize("params", [KalmanParams(3.7, 0.5, 8.0), KalmanParams()], ids=["tuned", "default"])
@pytest.mark.parametrize("gated_obs", [False, True], ids=["all-obs", "calm-obs-only"])
def test_fast_equals_reference_on_every_wagyromag_trial(real_data, fast, reference, tolerance, params, gated_obs):
    for tr in load_wagyromag_trials(real_data("wagyromag")):
        valid = ~intensity_mask(tr) if gated_obs else None
        a = fast(tr.pitch_rate_dps, tr.acc_pitch_deg, tr.fs_hz, params, obs_valid=valid)
        b = reference(tr.pitch_rate_dps, tr.acc_pitch_deg, tr.fs_hz, params, obs_valid=valid)
        np.testing.assert_array_equal(np.isnan(a.innovation_deg), np.isnan(b.innovation_deg))
        for field, tol in tolerance.items():
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=tol,
                                       err_msg=f"trial {tr.name}, {field}")


@FILTERS
def test_beats_accelerometer_and_gyro_integration(kf):
    truth, gyro, acc = synthetic()
    est = kf(gyro, acc, FS, PARAMS)
    s = slice(1000, None)
    e_kf = rms(est.pitch_deg[s] - truth[s])
    e_acc = rms(acc[s] - truth[s])
    e_gyro = rms(integrate_trapezoid(gyro, FS, acc[0])[s] - truth[s])
    assert e_kf < 0.5 * e_acc
    assert e_kf < 0.1 * e_gyro


@FILTERS
def test_bias_is_estimated(kf):
    truth, gyro, acc = synthetic()
    est = kf(gyro, acc, FS, PARAMS)
    assert abs(np.mean(est.bias_dps[3000:]) - TRUE_BIAS) < 0.3
    assert abs(est.bias_dps[10]) < 1.0  # starts at initial_bias_dps = 0


@FILTERS
@SMOOTHERS
def test_smoother_better_than_filter(kf, smoother):
    truth, gyro, acc = synthetic()
    f = kf(gyro, acc, FS, PARAMS)
    s = smoother(gyro, acc, FS, PARAMS)
    assert rms(s.pitch_deg - truth) < 0.8 * rms(f.pitch_deg - truth)
    assert np.all(s.variance_deg2 <= f.variance_deg2 + 1e-12)
    # the last sample of the smoother is the filter's
    assert s.pitch_deg[-1] == pytest.approx(f.pitch_deg[-1])


@SMOOTHERS
def test_smoother_with_per_sample_noise_skips_infinite(smoother):
    truth, gyro, acc = synthetic(2000)
    sd = np.full(2000, 3.0)
    sd[500:600] = np.inf
    acc2 = acc.copy()
    acc2[500:600] += 50.0  # garbage that must be ignored
    s = smoother(gyro, acc2, FS, PARAMS, obs_noise_deg=sd)
    assert rms(s.pitch_deg[500:600] - truth[500:600]) < 3.0
    assert np.all(s.gain[500:600] == 0)


@FILTERS
def test_zero_input_zero_angle(kf):
    est = kf(np.zeros(500), np.zeros(500), FS, PARAMS)
    np.testing.assert_array_equal(est.pitch_deg, 0.0)
    np.testing.assert_array_equal(est.bias_dps, 0.0)


@FILTERS
def test_constant_rotation_is_ramp(kf):
    n = 1000
    ramp = 45.0 * np.arange(n) / FS
    est = kf(np.full(n, 45.0), ramp, FS, PARAMS)
    np.testing.assert_allclose(est.pitch_deg, ramp, atol=1e-9)


@SMOOTHERS
def test_smoother_constant_rotation_is_ramp(smoother):
    n = 1000
    ramp = 45.0 * np.arange(n) / FS
    sm = smoother(np.full(n, 45.0), ramp, FS, PARAMS)
    np.testing.assert_allclose(sm.pitch_deg, ramp, atol=1e-9)


def test_output_shapes():
    truth, gyro, acc = synthetic(321)
    for est in (kalman_pitch(gyro, acc, FS), kalman_pitch_reference(gyro, acc, FS), smooth_pitch(gyro, acc, FS),
                smooth_pitch_reference(gyro, acc, FS), gated_kalman_pitch(gyro, acc, FS, np.zeros(321, bool)),
                lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(1000, 0.001)),
                lab_gated_kalman_pitch(gyro, acc, FS, np.zeros(321, bool))):
        assert isinstance(est, PitchEstimate)
        assert est.pitch_deg.shape == est.bias_dps.shape == est.innovation_deg.shape == (321,)
        assert est.variance_deg2.shape == (321,) and est.gain.shape == (321, 2)


@FILTERS
def test_nan_dropouts_predict_only(kf):
    truth, gyro, acc = synthetic(3000)
    acc[1000:1100] = np.nan
    gyro[2000:2005] = np.nan
    est = kf(gyro, acc, FS, PARAMS)
    assert np.all(np.isfinite(est.pitch_deg))
    assert np.all(est.gain[1000:1100] == 0) and np.all(np.isnan(est.innovation_deg[1000:1100]))
    # variance grows while predicting only
    assert np.all(np.diff(est.variance_deg2[1000:1100]) > 0)
    assert rms(est.pitch_deg[1000:1100] - truth[1000:1100]) < 3.0


@FILTERS
def test_obs_valid_mask_ignores_saturated_samples(kf):
    truth, gyro, acc = synthetic(3000)
    acc[1500:1600] = 90.0  # saturated
    valid = np.ones(3000, bool)
    valid[1500:1600] = False
    est = kf(gyro, acc, FS, PARAMS, obs_valid=valid)
    assert rms(est.pitch_deg[1500:1600] - truth[1500:1600]) < 3.0


def test_gated_switches_parameters():
    truth, gyro, acc = synthetic(2000)
    hot = np.zeros(2000, bool)
    hot[800:1200] = True
    est = gated_kalman_pitch(gyro, acc, FS, hot, DEFAULT_GATED)
    calm_gain = est.gain[700:800, 0].mean()
    hot_gain = est.gain[900:1200, 0].mean()
    assert hot_gain < 0.2 * calm_gain
    # all calm == plain filter with the calm parameters
    a = gated_kalman_pitch(gyro, acc, FS, np.zeros(2000, bool), DEFAULT_GATED)
    b = kalman_pitch(gyro, acc, FS, DEFAULT_GATED.calm)
    np.testing.assert_allclose(a.pitch_deg, b.pitch_deg, atol=1e-12)
    # and all intense == plain filter with the intense parameters
    c = gated_kalman_pitch(gyro, acc, FS, np.ones(2000, bool), DEFAULT_GATED)
    d = kalman_pitch(gyro, acc, FS, DEFAULT_GATED.intense, initial_pitch_sd_deg=DEFAULT_GATED.calm_acc_noise_deg)
    np.testing.assert_allclose(c.pitch_deg, d.pitch_deg, atol=1e-12)


def test_gated_params_are_one_object_with_calm_and_intense_sets():
    p = GatedKalmanParams(1, 0.1, 2, 20)
    assert p == DEFAULT_GATED and all(type(v) is float for v in (p.gyro_noise_dps, p.intense_acc_noise_deg))
    assert p.calm == KalmanParams() and p.intense == KalmanParams(1.0, 0.1, 20.0)
    truth, gyro, acc = synthetic(300)
    hot = np.arange(300) >= 150
    with pytest.raises(ValueError, match=r"params must be a GatedKalmanParams, got KalmanParams"):
        gated_kalman_pitch(gyro, acc, FS, hot, KalmanParams())
    with pytest.raises(ValueError, match=r"GatedKalmanParams\.intense_acc_noise_deg must be a finite positive"):
        GatedKalmanParams(1.0, 0.1, 2.0, 0.0)


@FILTERS
def test_gated_rejects_disturbance(kf):
    truth, gyro, acc = synthetic(3000)
    acc[1000:1300] += 40.0 * np.sin(np.arange(300) / 3.0)
    hot = np.zeros(3000, bool)
    hot[1000:1300] = True
    e_plain = rms(kf(gyro, acc, FS, DEFAULT_GATED.calm).pitch_deg[1000:1300] - truth[1000:1300])
    e_gated = rms(gated_kalman_pitch(gyro, acc, FS, hot).pitch_deg[1000:1300] - truth[1000:1300])
    assert e_gated < 0.5 * e_plain


@FILTERS
def test_lab_filter_is_physical_filter_with_lab_q_r(kf):
    truth, gyro, acc = synthetic(2000)
    alpha, beta = 10.0, 1e-3
    lab = lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(alpha, beta))
    vg, va = np.var(gyro), np.var(acc)
    dt = 1.0 / FS
    p = KalmanParams(gyro_noise_dps=np.sqrt(beta * vg) / dt, bias_walk_dps_per_s=np.sqrt(beta * va) / dt,
                     acc_noise_deg=np.sqrt(alpha * va))
    ref = kf(gyro, acc, FS, p, initial_pitch_sd_deg=1.0, initial_bias_sd_dps=1.0)
    np.testing.assert_allclose(lab.pitch_deg, ref.pitch_deg, atol=1e-6)
    # every sample estimated (the lab's loop skipped the last one)
    assert np.isfinite(lab.pitch_deg[-1]) and lab.gain[-1, 0] > 0


def test_lab_filter_only_ratio_matters():
    truth, gyro, acc = synthetic(2000)
    a = lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(1.0, 0.01))
    b = lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(100.0, 1.0))
    c = lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(100.0, 0.01))
    # same ratio: the same steady-state gain, identical up to the P0 = I start transient
    np.testing.assert_allclose(a.gain[-1], b.gain[-1], rtol=1e-6)
    assert rms(a.pitch_deg[1000:] - b.pitch_deg[1000:]) < 1e-3
    assert rms(a.pitch_deg[1000:] - c.pitch_deg[1000:]) > 0.1


def test_lab_gated_defaults_run_and_switch():
    truth, gyro, acc = synthetic(2000)
    hot = np.zeros(2000, bool)
    hot[1000:] = True
    est = lab_gated_kalman_pitch(gyro, acc, FS, hot)
    assert est.gain[1500:, 0].mean() < est.gain[500:1000, 0].mean()
    # the defaults are the lab's gating sets, given explicitly the same filter
    same = lab_gated_kalman_pitch(gyro, acc, FS, hot, LabGatedKalmanParams(100.0, 0.001, 10000.0, 1e-5))
    np.testing.assert_array_equal(est.pitch_deg, same.pitch_deg)
    assert LAB_GATED.calm == LAB_GATED_CALM and LAB_GATED.intense == LAB_GATED_INTENSE
    with pytest.raises(ValueError, match=r"LabKalmanParams\.alpha must be a finite positive number, got -1\.0"):
        lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(-1.0, 0.001))
    with pytest.raises(ValueError, match=r"LabKalmanParams\.beta must be a finite positive number, got nan"):
        lab_kalman_pitch(gyro, acc, FS, LabKalmanParams(1.0, np.nan))


@pytest.mark.parametrize("field", ["alpha", "beta"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf, "x", None])
def test_lab_params_validation_names_parameter(field, value):
    good = {"alpha": 1000.0, "beta": 0.001}
    with pytest.raises(ValueError, match=rf"LabKalmanParams\.{field} must be a finite positive number"):
        LabKalmanParams(**{**good, field: value})


def test_lab_params_are_frozen_floats_and_the_lab_constants():
    p = LabKalmanParams(alpha=np.float32(1000), beta=1)
    assert type(p.alpha) is float and type(p.beta) is float  # as the lab's filters always used them
    assert p == LabKalmanParams(1000.0, 1.0)
    with pytest.raises(AttributeError):
        p.alpha = 1.0
    assert (LAB_LEG_KF.alpha, LAB_LEG_KF.beta) == (1000.0, 0.001)
    assert (LAB_GATED_CALM.alpha, LAB_GATED_CALM.beta) == (100.0, 0.001)
    assert (LAB_GATED_INTENSE.alpha, LAB_GATED_INTENSE.beta) == (10000.0, 1e-5)
    assert p.noise(4.0, 9.0) == (1.0 * 4.0, 1.0 * 9.0, 1000.0 * 9.0)


def test_lab_filters_refuse_loose_alpha_beta():
    truth, gyro, acc = synthetic(200)
    hot = np.zeros(200, bool)
    with pytest.raises(ValueError, match=r"params must be a LabKalmanParams, got float 1000\.0"):
        lab_kalman_pitch(gyro, acc, FS, 1000.0)
    with pytest.raises(ValueError, match=r"params must be a LabGatedKalmanParams, got tuple \(100\.0, 0\.001\)"):
        lab_gated_kalman_pitch(gyro, acc, FS, hot, (100.0, 0.001))
    with pytest.raises(ValueError, match=r"params must be a LabGatedKalmanParams, got LabKalmanParams"):
        lab_gated_kalman_pitch(gyro, acc, FS, hot, LAB_GATED_CALM)
    with pytest.raises(TypeError):  # the two sets are one object now
        lab_gated_kalman_pitch(gyro, acc, FS, hot, LAB_GATED_CALM, LAB_GATED_INTENSE)
    with pytest.raises(ValueError, match=r"LabGatedKalmanParams\.beta_intense must be a finite positive number"):
        LabGatedKalmanParams(100.0, 0.001, 10000.0, -1e-5)
    with pytest.raises(ValueError, match=r"must vary .* got variances"):
        lab_kalman_pitch(np.ones(200), acc, FS, LAB_LEG_KF)


@pytest.mark.parametrize("field", ["gyro_noise_dps", "bias_walk_dps_per_s", "acc_noise_deg"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf, "x"])
def test_params_validation_names_parameter(field, value):
    with pytest.raises(ValueError, match=field):
        KalmanParams(**{field: value})


@FILTERS
def test_bad_inputs_raise_clearly(kf):
    z = np.zeros(10)
    with pytest.raises(ValueError, match="lengths must match: gyro_dps has 9, acc_pitch_deg has 10 samples"):
        kf(np.zeros(9), z, FS)
    with pytest.raises(ValueError, match="fs_hz"):
        kf(z, z, 0.0)
    with pytest.raises(ValueError, match="at least 2"):
        kf(np.zeros(1), np.zeros(1), FS)
    with pytest.raises(ValueError, match="one-dimensional"):
        kf(np.zeros((10, 2)), z, FS)
    with pytest.raises(ValueError, match="obs_valid"):
        kf(z, z, FS, obs_valid=np.ones(10))
    with pytest.raises(ValueError, match="initial_pitch_deg"):
        kf(z, np.full(10, np.nan), FS)
    with pytest.raises(ValueError, match="params"):
        kf(z, z, FS, params=(1, 2, 3))


def test_bad_inputs_of_gated_filter_raise_clearly():
    z = np.zeros(10)
    with pytest.raises(ValueError, match="intense"):
        gated_kalman_pitch(z, z, FS, np.zeros(9, bool))


@SMOOTHERS
def test_bad_inputs_of_smoother_raise_clearly(smoother):
    z = np.zeros(10)
    with pytest.raises(ValueError, match="fs_hz"):
        smoother(z, z, -1.0)
    with pytest.raises(ValueError, match="obs_noise_deg"):
        smoother(z, z, FS, obs_noise_deg=np.ones(9))
    with pytest.raises(ValueError, match=r"obs_noise_deg must be positive where finite, got -1\.0 at index 3"):
        smoother(z, z, FS, obs_noise_deg=np.r_[np.ones(3), -1.0, np.full(6, np.inf)])
    with pytest.raises(ValueError, match="params"):
        smoother(z, z, FS, params=(1, 2, 3))


def test_acc_norm_noise():
    sd = acc_norm_obs_noise_deg(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]), 2.0, 10.0)
    np.testing.assert_allclose(sd, [2.0, np.hypot(2.0, 10.0)])


def _textbook_rts(gyro, acc, sets, hot, x0, pitch_sd0):
    """The reference's textbook RTS with the Q and R of ``sets[hot[k]]`` at sample k; bias from 0 (SD 1)."""
    qs = np.array([np.diag(sets[int(h)][:2]) for h in hot])
    rs = np.array([sets[int(h)][2] for h in hot])
    return kr._smooth(gyro, acc, np.zeros(0, bool), 1.0 / FS, qs, rs, x0, 0.0, pitch_sd0, 1.0)


def test_smoother_equals_textbook_rts_with_gaps_and_gating():
    truth, gyro, acc = synthetic(800)
    acc[100:130] = np.nan
    gyro[400] = np.nan
    hot = np.zeros(800, bool)
    hot[500:650] = True
    est = gated_kalman_pitch(gyro, acc, FS, hot, DEFAULT_GATED, smooth=True, initial_pitch_deg=acc[0])
    sets = [(*p.q_diag(FS), p.acc_noise_deg ** 2) for p in (DEFAULT_GATED.calm, DEFAULT_GATED.intense)]
    ref = _textbook_rts(gyro, acc, sets, hot, acc[0], DEFAULT_GATED.calm_acc_noise_deg)
    np.testing.assert_allclose(est.pitch_deg, ref.pitch_deg, atol=1e-6)
    np.testing.assert_allclose(est.bias_dps, ref.bias_dps, atol=1e-6)
    np.testing.assert_allclose(est.variance_deg2, ref.variance_deg2, rtol=1e-6)
    # and the per-sample observation noise path of smooth_pitch
    sd = np.where(hot, 7.0, 2.0)
    est2 = smooth_pitch(gyro, acc, FS, PARAMS, obs_noise_deg=sd, initial_pitch_deg=acc[0])
    ref2 = smooth_pitch_reference(gyro, acc, FS, PARAMS, obs_noise_deg=sd, initial_pitch_deg=acc[0])
    np.testing.assert_allclose(est2.pitch_deg, ref2.pitch_deg, atol=1e-6)


def test_python_loop_peer_is_the_same_filter():
    truth, gyro, acc = synthetic(500)
    qa, qb = PARAMS.q_diag(FS)
    loop = python_loop_kf(gyro, acc, FS, qa, qb, PARAMS.acc_noise_deg ** 2)
    np.testing.assert_allclose(loop, kalman_pitch(gyro, acc, FS, PARAMS).pitch_deg, atol=1e-9)


def test_speed_benchmark_runs_and_reports_ratios(capsys):
    assert speed.main(["--samples", "3000", "--repeats", "1", "--only", "kf,smoother"]) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    names = {r["method"] for r in lines}
    assert names == {"kf", "smoother", "vqf-batch"}
    for r in lines:
        assert r["samples_per_s"] > 0 and r["bytes_per_sample"] >= 0 and r["n_samples"] == 3000
    assert next(r for r in lines if r["method"] == "vqf-batch")["x_vqf_batch"] == 1.0


def test_smoother_equals_textbook_rts_through_steady_stretches():
    # fast-converging parameter sets, so the forward filter reaches its steady
    # state (covariance held, no covariance row stored) in every long stretch,
    # interrupted by switches, observation gaps and a NaN rate: the smoother's
    # bookkeeping of the stored rows must still give the textbook RTS. The two
    # sets differ in Q as well as in R, which the kernels allow (the lab's gated
    # filter switches Q); gated_kalman_pitch's GatedKalmanParams switches R only,
    # so the kernels are driven through _run here.
    fast = KalmanParams(gyro_noise_dps=50.0, bias_walk_dps_per_s=2000.0, acc_noise_deg=1.0)
    fast_hot = KalmanParams(gyro_noise_dps=30.0, bias_walk_dps_per_s=1000.0, acc_noise_deg=4.0)
    truth, gyro, acc = synthetic(3000, seed=11)
    hot = np.zeros(3000, bool)
    hot[900:1500] = True
    hot[2200:2203] = True
    acc[400:405] = np.nan
    acc[1800] = np.nan
    gyro[2600] = np.nan
    sets = [(*p.q_diag(FS), p.acc_noise_deg ** 2) for p in (fast, fast_hot)]
    est = kp._run(gyro, acc, kp._NO_BOOL, FS, float(acc[0]), 0.0, 1.0, 1.0, sets, sel=hot, smooth=True)
    qa2, qb2, r2 = (np.array([s[i] for s in sets]) for i in range(3))
    n = gyro.size
    out = [np.empty(n) for _ in range(4)]
    c = kp.KalmanCoefficients(qa2, qb2, r2, 1.0 / FS, float(acc[0]), 0.0, 1.0, 1.0)
    rows = kp._kf_forward(gyro, acc, kp._NO_BOOL, hot, kp._NO_FLOAT, c, out[0], out[1], np.empty((n, 2)), out[2],
                          out[3], True, np.empty((n, 2)), np.empty(n, bool))
    assert rows < n // 2  # most samples held: the steady path is exercised
    ref = _textbook_rts(gyro, acc, sets, hot, float(acc[0]), 1.0)
    np.testing.assert_allclose(est.pitch_deg, ref.pitch_deg, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est.bias_dps, ref.bias_dps, rtol=0, atol=1e-9)
    np.testing.assert_allclose(est.variance_deg2, ref.variance_deg2, rtol=1e-9, atol=0)
