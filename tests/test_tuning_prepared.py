"""Prepared inputs of the tunable leg methods: bit-identical pitch, and the tuning unchanged by them."""

from dataclasses import replace

import numpy as np
import pytest
import scipy.signal

from gaitwatch_lib.conventions import leg_pitch_from_acc_deg, wrap_deg
from gaitwatch_lib.orientation import leg_estimators
from gaitwatch_lib.orientation.leg_pitch import (FROZEN_PARAMS, PREPARED_METHODS, PreparedInputs, leg_pitch,
    leg_pitch_prepared, prepare_inputs)
from gaitwatch_lib.orientation.methods import LEG, method as registered
from gaitwatch_lib.orientation.params import flatten, rebuild
from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
from gaitwatch_lib.orientation.pitch.kalman import (acc_norm_obs_noise_deg, gated_kalman_pitch, kalman_pitch,
    smooth_pitch)
from gaitwatch_lib.paths import default_study_manifest
from gaitwatch_lib.study_manifest import load_study
from gaitwatch_lib.tuning import legs
from gaitwatch_lib.tuning.legs import TUNABLE, bounds_centre, leave_one_out, optimise_each, tune
from gaitwatch_lib.validation.trial import validate_trial

#: Trials of the default study that validate quickly (freezing takes long), one with saturated samples.
TRIALS = ("S01_jumping_1", "S01_normal_gait_1", "S01_leg_swing_1")


def _with_gaps(sv, seed):
    """A copy of a segment with NaN gaps in its rate and accelerometer and more saturated samples."""
    rng = np.random.default_rng(seed)
    n = sv.gyro_y_dps.size
    w = np.array(sv.gyro_y_dps, dtype=float)
    a = np.array(sv.acc_xz_g, dtype=float)
    sat = np.array(sv.acc_saturated, dtype=bool)
    for _ in range(3):
        i = int(rng.integers(n // 4, n - 200))  # not in the quiet standing: the start stays defined
        w[i:i + int(rng.integers(5, 60))] = np.nan
        j = int(rng.integers(n // 4, n - 200))
        a[j:j + int(rng.integers(5, 60))] = np.nan
        k = int(rng.integers(n // 4, n - 200))
        sat[k:k + int(rng.integers(5, 40))] = True
    a[int(rng.integers(n // 4, n)), 1] = np.nan  # a single axis missing
    return replace(sv, gyro_y_dps=w, acc_xz_g=a, acc_saturated=sat)


@pytest.fixture(scope="module")
def study_vals():
    st = load_study(default_study_manifest())
    prof = st.profile()
    trials = {t.id: t for t in st.trials}
    vals = [validate_trial(trials[i], prof, ["acc"], with_truth=False) for i in TRIALS]
    # the jumping trial with NaN gaps too (new frozen objects: the validated ones stay as they are)
    vals[0] = replace(vals[0], segments={s: _with_gaps(sv, i) for i, (s, sv) in enumerate(vals[0].segments.items())})
    return vals


def _params(method):
    """The frozen parameters, the centre of the search bounds, and a set at the bounds' edges."""
    m = registered(method, LEG)
    edge = {k: (lo if lo > 0 else hi) for k, (lo, hi) in m.bounds.items() if k in m.tuned}
    return [FROZEN_PARAMS[method], bounds_centre(method),
            rebuild(m.params_class, {**flatten(FROZEN_PARAMS[method]), **edge})]


def _same(x, y):
    """Bit for bit: the same shape, dtype and bytes (so NaN, -0.0 and every last bit)."""
    x, y = np.asarray(x), np.asarray(y)
    return x.shape == y.shape and x.dtype == y.dtype and x.tobytes() == y.tobytes()


def _head_pitch(method, w, a, fs, sat, p):
    """The tunable methods as the code before prepared inputs wrote them (one pass, nothing kept)."""
    w = np.ascontiguousarray(w, dtype=np.float64)
    a = np.ascontiguousarray(a, dtype=np.float64)
    z = leg_pitch_from_acc_deg(a[:, 0], a[:, 1])
    x0 = float(np.nanmedian(leg_pitch_from_acc_deg(a[:max(1, int(0.1 * fs)), 0], a[:max(1, int(0.1 * fs)), 1])))
    b0 = leg_estimators.initial_bias_dps(w, fs, a)
    ok = np.all(np.isfinite(a), axis=1)
    if sat is not None:
        ok &= ~np.asarray(sat, bool)
    if method == "kf":
        return kalman_pitch(w, z, fs, p, initial_pitch_deg=x0, initial_bias_dps=b0, obs_valid=ok).pitch_deg
    if method == "gated-kf":
        return gated_kalman_pitch(w, z, fs, leg_estimators.intensity_mask(a), p, initial_pitch_deg=x0,
                                  initial_bias_dps=b0, obs_valid=ok).pitch_deg
    if method == "smoother":
        sd = acc_norm_obs_noise_deg(a, p.kalman.acc_noise_deg, p.norm_gain_deg_per_g)
        sd = np.sqrt(sd ** 2 + (p.rate_gain_deg_per_dps * np.nan_to_num(w)) ** 2)
        return smooth_pitch(w, z, fs, p.kalman, obs_noise_deg=np.where(ok, sd, np.nan), initial_pitch_deg=x0,
                            initial_bias_dps=b0).pitch_deg
    theta = integrate_trapezoid(np.nan_to_num(w) - b0, fs, initial_deg=x0)
    sos = scipy.signal.butter(2, min(1.0 / (2 * np.pi * p.tau_s), 0.4 * fs), fs=fs, output="sos")
    idx = np.arange(w.size)
    for _ in range(leg_estimators.INERTIAL_ITERATIONS):
        c, s = np.cos(np.radians(theta)), np.sin(np.radians(theta))
        xn = scipy.signal.sosfiltfilt(sos, np.interp(idx, idx[ok], (c * a[:, 0] + s * a[:, 1])[ok]))
        zn = scipy.signal.sosfiltfilt(sos, np.interp(idx, idx[ok], (-s * a[:, 0] + c * a[:, 1])[ok]))
        theta = theta - np.degrees(np.arctan2(xn, zn))
    return wrap_deg(theta)


def test_the_prepared_methods_are_the_tunable_ones_and_the_registry_functions():
    # every tunable method but the MEKF (its one tuned field, the accelerometer noise, enters its whole
    # filter: nothing to keep between parameter sets) has a prepared form
    assert set(PREPARED_METHODS) == set(TUNABLE) - {"mekf"}
    for name in PREPARED_METHODS:
        fn = registered(name, LEG).function
        assert PREPARED_METHODS[name].__name__ == fn.__name__ + "_prepared"


@pytest.mark.parametrize("method", tuple(PREPARED_METHODS))
def test_prepared_pitch_is_bit_identical_to_the_plain_and_to_the_code_before(study_vals, method):
    tv = study_vals[0]
    assert any(sv.acc_saturated.any() for sv in tv.segments.values())
    assert any(np.isnan(sv.gyro_y_dps).any() and np.isnan(sv.acc_xz_g).any() for sv in tv.segments.values())
    for sv in tv.segments.values():
        prep = prepare_inputs(sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, sv.acc_saturated)
        # each parameter set twice, in turn, on the same prepared object: what it keeps does not change
        for p in _params(method) * 2:
            plain = leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, saturated=sv.acc_saturated, params=p)
            fast = leg_pitch_prepared(method, prep, params=p)
            assert np.array_equal(plain, fast, equal_nan=True) and _same(plain, fast)
            head = _head_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, sv.acc_saturated, p)
            assert _same(plain, head)
        assert _same(leg_pitch_prepared(method, prep), leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz,
                                                                  saturated=sv.acc_saturated))


def test_prepared_kf_estimate_and_the_other_methods_are_identical(study_vals):
    tv = study_vals[0]
    sv = next(iter(tv.segments.values()))
    prep = prepare_inputs(sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, sv.acc_saturated)
    a = leg_estimators.kf_estimate(sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, sv.acc_saturated, params=FROZEN_PARAMS["kf"])
    b = leg_estimators.kf_estimate_prepared(prep, params=FROZEN_PARAMS["kf"])
    for field in a.__dataclass_fields__:
        assert _same(getattr(a, field), getattr(b, field)), field
    for method in ("acc", "gyro", "lab-kf", "mekf"):  # not prepared: run as leg_pitch on the prepared inputs
        assert _same(leg_pitch_prepared(method, prep), leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz,
                                                                 saturated=sv.acc_saturated))


def test_prepared_inputs_without_a_saturated_mask_and_bad_arguments():
    rng = np.random.default_rng(3)
    n = 600
    w = rng.normal(0, 20, n)
    a = np.c_[-np.sin(np.radians(10 + rng.normal(0, 3, n))), np.cos(np.radians(10 + rng.normal(0, 3, n)))]
    a[300:320] = np.nan
    w[100:110] = np.nan
    prep = prepare_inputs(w, a, 100.0)
    for method in TUNABLE:
        assert _same(leg_pitch_prepared(method, prep), leg_pitch(method, w, a, 100.0))
    with pytest.raises(ValueError, match="prepared"):
        leg_pitch_prepared("kf", (w, a, 100.0))
    with pytest.raises(ValueError, match="params"):
        leg_pitch_prepared("kf", prep, params=FROZEN_PARAMS["smoother"])
    with pytest.raises(ValueError, match="method="):
        leg_pitch_prepared("no-such-method", prep)
    with pytest.raises(ValueError, match="fs_hz"):
        prepare_inputs(w, a, 0.0)
    with pytest.raises(ValueError, match="acc_xz_g"):
        prepare_inputs(w, a[:, :1], 100.0)
    with pytest.raises(ValueError, match="lengths"):
        prepare_inputs(w[:-1], a, 100.0)
    with pytest.raises(Exception):  # frozen
        prep.fs_hz = 50.0


def test_inertial_without_valid_samples_returns_a_new_array_each_time():
    w = np.zeros(400)
    a = np.tile([0.0, 1.0], (400, 1))
    prep = prepare_inputs(w, a, 100.0, np.ones(400, bool))
    first = leg_pitch_prepared("inertial", prep)
    assert _same(first, leg_pitch("inertial", w, a, 100.0, saturated=np.ones(400, bool)))
    first[:] = 99.0  # the caller's array: the prepared inputs keep their own
    assert _same(leg_pitch_prepared("inertial", prep), leg_pitch("inertial", w, a, 100.0,
                                                                 saturated=np.ones(400, bool)))
    assert isinstance(prep, PreparedInputs)


def _plain(monkeypatch):
    """The tuning without prepared inputs: every segment runs the plain ``leg_pitch``."""
    monkeypatch.setattr(legs, "_prepare_one", lambda sv, fs_hz: None)


def test_tune_is_identical_with_and_without_prepared_inputs(study_vals, monkeypatch):
    kf = FROZEN_PARAMS["kf"]
    runs = {
        "kf": lambda: tune("kf", study_vals, max_evaluations=12, from_bounds_centre=True),
        "smoother": lambda: tune("smoother", study_vals, max_evaluations=12, kf_params=kf),
        "gated-kf": lambda: tune("gated-kf", study_vals, max_evaluations=8, kf_params=kf),
        "inertial": lambda: tune("inertial", study_vals[:2], max_evaluations=4),
        "loo": lambda: [(d["trial"], d["fold"], repr(d["params"]), d["rmse_deg"])
                        for d in leave_one_out("smoother", study_vals, 10)],
        "each": lambda: [(d["trial"], repr(d["params"]), d["rmse_deg"]) for d in optimise_each("kf", study_vals, 10)],
    }
    fast = {k: run() for k, run in runs.items()}
    _plain(monkeypatch)
    assert legs._prepare_segments(study_vals)[id(study_vals[0])] == dict.fromkeys(study_vals[0].segments)
    for k, run in runs.items():
        plain = run()
        if k in ("loo", "each"):
            assert plain == fast[k], k
        else:
            assert repr(plain[0]) == repr(fast[k][0]) and plain[1] == fast[k][1], k


def test_the_public_scores_are_those_of_the_tuning(study_vals):
    tv = study_vals[0]
    prepared = legs._prepare_segments([tv])
    for method in ("kf", "smoother"):
        p = bounds_centre(method)
        assert legs.segment_scores(tv, method, p) == legs._segment_scores(tv, method, p, prepared)
        assert legs.trial_score(tv, method, p) == legs._trial_score(tv, method, p, prepared)
