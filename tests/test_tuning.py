"""Parameter tuning on a set of trials and the lab's per-trial optimisation."""

from types import SimpleNamespace

import numpy as np
import pytest

from gaitwatch_lib.cli import tune as tune_cli
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.orientation.leg_pitch import FROZEN_PARAMS, LEGS_FILE_METHODS
from gaitwatch_lib.orientation.methods import LEG, REGISTRY, RIG, method, tuned_methods
from gaitwatch_lib.orientation.params import (InertialParams, LeverSmootherParams, SmootherParams, field_names,
    flatten, params_file_text, read_params_file, rebuild, write_params_file)
from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams, KalmanParams, kalman_pitch
from gaitwatch_lib.orientation.rig_methods import TUNED as RIG_TUNED, WAGYROMAG_PARAMS, WAGYROMAG_PARAMS_FILE
from gaitwatch_lib.tuning import rig
from gaitwatch_lib.tuning.legs import TUNABLE, params_file
from gaitwatch_lib.tuning.search import optimise_per_trial, tune_method, tune_parameters
from test_cli import RST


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


# --- the registry's methods: one generic flatten / rebuild, files of tuned values ---------------------------

SOURCE = dict(study="test", training_data="three synthetic trials", command="pytest", date="2026-12-17")


@pytest.mark.parametrize("params", [
    KalmanParams(2.0, 0.623, 60.0), GatedKalmanParams(2.0, 1.0, 28.0, 25.8), InertialParams(5.1),
    SmootherParams(KalmanParams(2.0, 0.1 + 0.2, 60.0), 178.0, 0.47),
    LeverSmootherParams(KalmanParams(3.69, 0.3, 0.71), 0.0201, -0.304, 1.56, 6.0)])
def test_flatten_rebuild_and_the_file_round_trip_exactly(params, tmp_path):
    flat = flatten(params)
    assert tuple(flat) == field_names(type(params))
    assert rebuild(type(params), flat) == params
    path = write_params_file(tmp_path / "p.toml", params_file_text(SOURCE, {"m": params}, {"m": 0.1 + 0.7}))
    back = read_params_file(path, {"m": type(params)})
    assert back.params == {"m": params} and back.source == SOURCE and back.training_mean_rmse_deg == {"m": 0.1 + 0.7}
    with pytest.raises(FileExistsError):
        write_params_file(path, "x")


def test_rebuild_refuses_unknown_missing_and_bad_values():
    with pytest.raises(ValueError, match="no field 'tau'"):
        rebuild(InertialParams, {"tau": 1.0})
    with pytest.raises(ValueError, match="missing"):
        rebuild(GatedKalmanParams, {"gyro_noise_dps": 1.0})
    with pytest.raises(ValueError, match="InertialParams.tau_s"):
        rebuild(InertialParams, {"tau_s": -1.0})


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace('date = "2026-12-17"\n', ""), "source.date"),
    (lambda t: t.replace("tau_s = 5.1", "tau = 5.1"), "params.m.tau"),
    (lambda t: t.replace("tau_s = 5.1", 'tau_s = "5.1"'), "params.m.tau_s"),
    (lambda t: t.replace("tau_s = 5.1", "tau_s = -5.1"), "InertialParams.tau_s"),
    (lambda t: t.replace("[params.m]", "[params.other]"), "params.m"),
    (lambda t: t + "[extra]\n", "extra"),
    (lambda t: t.replace("[source]", "[source"), "not a TOML file"),
])
def test_a_malformed_file_names_the_file_and_the_key(tmp_path, edit, match):
    path = tmp_path / "bad.toml"
    path.write_text(edit(params_file_text(SOURCE, {"m": InertialParams(5.1)})))
    with pytest.raises(FileFormatError, match=match) as err:
        read_params_file(path, {"m": InertialParams})
    assert str(path) in str(err.value)
    with pytest.raises(FileNotFoundError, match="missing.toml"):
        read_params_file(tmp_path / "missing.toml", {"m": InertialParams})


def test_every_registered_method_states_its_inputs_class_and_tuned_fields():
    for needs, family in REGISTRY.items():
        for name, m in family.items():
            assert m.name == name and m.needs == needs
            assert callable(m.function)
            if m.tuned:
                assert set(m.tuned) <= set(field_names(m.params_class)), name
    # the same estimator has one name in every family: the smoother is "smoother" on the legs and on the rig
    assert "smoother" in REGISTRY[LEG] and "smoother" in REGISTRY[RIG] and "rts-smoother" not in REGISTRY[RIG]
    with pytest.raises(KeyError, match="unknown method"):
        method("rts-smoother", RIG)


def test_tune_method_searches_only_the_registered_fields():
    m = method("kf", LEG)
    trials = make_trials()

    def obj(trial, p):
        truth, gyro, acc = trial
        est = kalman_pitch(gyro, acc, 100.0, p).pitch_deg
        return float(np.sqrt(np.mean((est[200:] - truth[200:]) ** 2)))

    start = KalmanParams(1.0, 0.5, 20.0)
    params, res = tune_method(m, start, obj, trials, max_evaluations=150)
    assert set(res.params) == {"bias_walk_dps_per_s", "acc_noise_deg"}     # the gyro noise is held
    assert params.gyro_noise_dps == 1.0 and params.acc_noise_deg == res.params["acc_noise_deg"]
    # the same search as tune_parameters on the flat fields, within the method's bounds
    same = tune_parameters(lambda t, p: obj(t, KalmanParams(1.0, p["bias_walk_dps_per_s"], p["acc_noise_deg"])),
                           trials, {"bias_walk_dps_per_s": 0.5, "acc_noise_deg": 20.0},
                           bounds=dict(m.bounds), max_evaluations=150)
    assert same.params == res.params and same.per_trial == res.per_trial


def test_legs_file_written_from_tuning_results_reads_back_and_the_command_refuses_before_work(tmp_path):
    tuned = {m: FROZEN_PARAMS[m] for m in TUNABLE}
    text = params_file(tuned, {m: 1.0 for m in TUNABLE}, 1, 2, 10, "gaitwatch tune legs --seed 1 --write")
    path = write_params_file(tmp_path / "legs.toml", text)
    # the file holds every method the library reads from it (each of them tuned by the command)
    back = read_params_file(path, {m: method(m, LEG).params_class for m in LEGS_FILE_METHODS})
    assert back.params == tuned and "seed 1" in back.source["training_data"]
    assert set(LEGS_FILE_METHODS) <= set(TUNABLE)
    assert set(tuned_methods(LEG)) <= set(LEGS_FILE_METHODS)
    with pytest.raises(ValueError, match="missing"):
        params_file({"kf": tuned["kf"]}, {"kf": 1.0}, 1, 2, 10, "x")
    # refused before the (slow) simulation: an existing file without --overwrite, a partial file
    with pytest.raises(FileExistsError, match="overwrite"):
        tune_cli.main(["legs", "--write", str(path)])
    with pytest.raises(SystemExit):
        tune_cli.main(["legs", "--methods", "kf", "--write", str(tmp_path / "new.toml")])


def test_wagyromag_file_written_from_tuning_results_is_the_shipped_file(tmp_path):
    # the writer, given the shipped values, scores, training trials, command and date, writes the shipped file
    shipped = WAGYROMAG_PARAMS
    tuned = [(m, shipped.params[m], SimpleNamespace(mean=shipped.training_mean_rmse_deg[m])) for m in RIG_TUNED]
    text = rig.params_file(tuned, rig.TRAIN_DEFAULT, shipped.source["command"], shipped.source["date"])
    assert text == WAGYROMAG_PARAMS_FILE.read_text()
    with pytest.raises(ValueError, match="missing"):
        rig.params_file(tuned[:1], rig.TRAIN_DEFAULT, "x")


def test_tune_wagyromag_refuses_before_reading_the_trials(tmp_path):
    # tmp_path holds no trial: each refusal comes before the data are read
    existing = tmp_path / "wagyromag.toml"
    existing.write_text("keep")
    with pytest.raises(FileExistsError, match="overwrite"):
        tune_cli.main(["wagyromag", str(tmp_path), "--write", str(existing)])
    with pytest.raises(SystemExit):
        tune_cli.main(["wagyromag", str(tmp_path), "--methods", "kf", "--write", str(tmp_path / "new.toml")])
    with pytest.raises(SystemExit):
        tune_cli.main(["wagyromag", str(tmp_path), "--methods", "acc-only"])   # nothing to tune
    with pytest.raises(FileNotFoundError, match="no Wagyromag trial"):
        tune_cli.main(["wagyromag", str(tmp_path)])
    assert existing.read_text() == "keep"


@pytest.mark.parametrize("what", ["legs", "wagyromag"])
def test_tune_help_is_plain_text(what, capsys):
    with pytest.raises(SystemExit) as exc:
        tune_cli.main([what, "--help"])
    text = capsys.readouterr().out
    assert exc.value.code == 0 and text.startswith(f"usage: gaitwatch tune {what}")
    assert "--write" in text and not RST.findall(text), text


def test_robust_score_penalises_only_the_excess_over_the_kf_beyond_the_margin():
    from gaitwatch_lib.reports import notebook
    from gaitwatch_lib.tuning.legs import (ROBUST_PENALTY_PER_DEG, ROBUST_TRAINING_MARGIN_DEG, bounds_centre,
                                           robust_trial_score, segment_scores, trial_score)
    from gaitwatch_lib.validation.trial import validate_trial

    st = notebook.open_study()
    tv = validate_trial(st.trials_of("leg_swing")[0], st.profile(), ["acc"])
    plain = segment_scores(tv, "inertial")
    assert trial_score(tv, "inertial") == pytest.approx(np.mean(list(plain.values())))
    # a KF far worse everywhere: no penalty, the robust score is the plain one
    assert robust_trial_score(tv, "inertial", None, {s: r + 10 for s, r in plain.items()}) == pytest.approx(
        trial_score(tv, "inertial"))
    # a KF better by 1.5 deg on one segment: the 0.5 deg beyond the margin costs w * 0.5 / n
    seg = next(iter(plain))
    kf = {s: r + 10 for s, r in plain.items()}
    kf[seg] = plain[seg] - ROBUST_TRAINING_MARGIN_DEG - 0.5
    extra = ROBUST_PENALTY_PER_DEG * 0.5 / len(plain)
    assert robust_trial_score(tv, "inertial", None, kf) == pytest.approx(trial_score(tv, "inertial") + extra)
    # the second start of the search: the centre of the bounds, in log space
    c = bounds_centre("kf")
    assert c.bias_walk_dps_per_s == pytest.approx(0.01) and c.acc_noise_deg == pytest.approx(np.sqrt(0.5 * 60.0))


@pytest.mark.parametrize("name", ["smoother", "mekf", "inertial"])
def test_spread_starts_cover_the_bounds_once_per_stratum_and_are_deterministic(name):
    from gaitwatch_lib.orientation.params import flatten
    from gaitwatch_lib.tuning.legs import SPREAD_STARTS, spread_starts

    m = method(name, LEG)
    starts = spread_starts(name, SPREAD_STARTS)
    assert len(starts) == SPREAD_STARTS
    assert [flatten(p) for p in starts] == [flatten(p) for p in spread_starts(name, SPREAD_STARTS)]
    frozen = flatten(FROZEN_PARAMS[name])
    for k in frozen:
        if k not in m.tuned:  # the held fields keep their frozen values
            assert all(flatten(p)[k] == frozen[k] for p in starts), k
    for k in m.tuned:
        lo, hi = m.bounds[k]
        v = np.array([flatten(p)[k] for p in starts])
        assert np.all((v > lo) & (v < hi)), (k, v)
        log = not (k in m.linear or lo <= 0)
        u = (np.log(v) - np.log(lo)) / (np.log(hi) - np.log(lo)) if log else (v - lo) / (hi - lo)
        assert sorted(np.floor(u * SPREAD_STARTS).astype(int)) == list(range(SPREAD_STARTS)), (k, u)
