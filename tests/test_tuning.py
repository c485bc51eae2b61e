"""Parameter tuning on a set of trials and the lab's per-trial optimisation."""

import numpy as np
import pytest

from gaitwatch_lib.orientation.pitch.kalman import KalmanParams, kalman_pitch
from gaitwatch_lib.tuning.search import optimise_per_trial, tune_parameters


def make_trials(n_trials=3, n=1500):
    trials = []
    for seed in range(n_trials):
        rng = np.random.default_rng(seed)
        t = np.arange(n) / 100.0
        truth = 20 * np.sin(t * (1 + 0.2 * seed))
        rate = np.gradient(truth) * 100.0
        trials.append((truth, rate + 1.0 + rng.normal(0, 1, n), truth + rng.normal(0, 4, n)))
    return trials


def objective(trial, p):
    truth, gyro, acc = trial
    est = kalman_pitch(gyro, acc, 100.0, KalmanParams(1.0, p["bias_walk"], p["acc_noise"])).pitch_deg
    return float(np.sqrt(np.mean((est[200:] - truth[200:]) ** 2)))


def test_tuning_improves_and_is_deterministic():
    trials = make_trials()
    init = {"acc_noise": 50.0, "bias_walk": 1.0}
    a = tune_parameters(objective, trials, init, max_evaluations=200)
    b = tune_parameters(objective, trials, init, max_evaluations=200)
    assert a.params == b.params and a.per_trial == b.per_trial
    start = np.mean([objective(t, init) for t in trials])
    assert a.mean < 0.8 * start
    assert len(a.per_trial) == 3 and a.mean == pytest.approx(np.mean(a.per_trial))
    assert all(v > 0 for v in a.params.values())


def test_linear_parameters_and_bounds():
    res = tune_parameters(lambda t, p: (p["x"] - t) ** 2, [-2.0, -4.0], {"x": 1.0},
                          log_params=[], bounds={"x": (-10.0, 10.0)})
    assert res.params["x"] == pytest.approx(-3.0, abs=1e-2)
    res = tune_parameters(lambda t, p: (p["x"] - t) ** 2, [-2.0, -4.0], {"x": 1.0},
                          log_params=[], bounds={"x": (0.0, 10.0)})
    assert res.params["x"] == pytest.approx(0.0, abs=1e-2)


def test_per_trial_is_lab_way_and_beats_shared():
    trials = make_trials()
    init = {"acc_noise": 10.0, "bias_walk": 0.1}
    shared = tune_parameters(objective, trials, init, max_evaluations=200)
    own = [optimise_per_trial(objective, t, init, max_evaluations=300) for t in trials]
    for o, s in zip(own, shared.per_trial):
        assert o.mean <= s + 1e-3
        assert len(o.per_trial) == 1


def test_bad_arguments():
    with pytest.raises(ValueError, match="at least one"):
        tune_parameters(objective, [], {"acc_noise": 1.0})
    with pytest.raises(ValueError, match="start positive"):
        tune_parameters(objective, make_trials(1), {"acc_noise": -1.0, "bias_walk": 1.0})
    with pytest.raises(ValueError, match="log_params"):
        tune_parameters(objective, make_trials(1), {"acc_noise": 1.0}, log_params=["nope"])
    with pytest.raises(ValueError, match="no finite score"):
        tune_parameters(lambda t, p: float("nan"), [1], {"a": 1.0})
    with pytest.raises(ValueError, match="bounds"):
        tune_parameters(lambda t, p: 0.0, [1], {"a": 1.0}, bounds={"a": (2.0, 3.0)})
