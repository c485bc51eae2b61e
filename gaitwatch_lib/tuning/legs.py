"""Choosing the leg methods' parameters honestly: on training trials, scored on others.

Three ways, all on :class:`~gaitwatch_lib.validation.trial.TrialValidation` results
(their calibrated inputs and synchronised Qualisys reference):

- :func:`tune` - one parameter set for a set of training trials (the frozen
  defaults of :mod:`gaitwatch_lib.orientation.leg_pitch` come from this, run on a
  simulated *training* study of another seed: ``python -m
  gaitwatch_lib.tuning.legs`` prints them);
- :func:`leave_one_out` - for each trial, parameters tuned on the *other*
  subjects (or, in a one-subject study, the other trials), scored on it;
- :func:`optimise_each` - the lab's way (``param_optimization.m``): tuned on
  the very trial that is scored; optimistic, labelled as such.

The objective is the mean RMSE (degrees) over a trial's segments against
Qualisys after the static alignment, as the reports score it.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace

import numpy as np

from gaitwatch_lib.orientation.pitch.kalman import KalmanParams
from gaitwatch_lib.orientation.leg_pitch import (LEG_GATED_CALM, LEG_GATED_INTENSE, LEG_INERTIAL_TAU_S, LEG_KF,
    LEG_SMOOTHER, SmootherParams, leg_pitch)
from gaitwatch_lib.tuning.search import optimise_per_trial, tune_parameters

TUNABLE = ("kf", "gated-kf", "smoother", "inertial")

#: The filters' results depend only on the ratios of their noise parameters, so one
#: of them is held at its physical (data-sheet) value and the others are tuned.
FIXED = ("gyro_noise_dps",)

#: Physical bounds of the search: a filter that trusts the accelerometer less than this is a
#: gyro integrator in disguise, which only looks good on short trials.
BOUNDS = {
    "bias_walk_dps_per_s": (1e-4, 1.0),
    "acc_noise_deg": (0.5, 60.0),
    "calm_acc_noise_deg": (0.5, 60.0),
    "intense_acc_noise_deg": (0.5, 180.0),
    "norm_gain_deg_per_g": (0.0, 200.0),
    "rate_gain_deg_per_dps": (0.0, 1.0),
    "tau_s": (0.3, 30.0),
}


def initial_params(method: str) -> dict:
    """The frozen defaults of ``method`` as a flat dict of physical parameters."""
    if method == "kf":
        return dict(gyro_noise_dps=LEG_KF.gyro_noise_dps, bias_walk_dps_per_s=LEG_KF.bias_walk_dps_per_s,
                    acc_noise_deg=LEG_KF.acc_noise_deg)
    if method == "gated-kf":
        return dict(gyro_noise_dps=LEG_GATED_CALM.gyro_noise_dps, bias_walk_dps_per_s=LEG_GATED_CALM.bias_walk_dps_per_s,
                    calm_acc_noise_deg=LEG_GATED_CALM.acc_noise_deg, intense_acc_noise_deg=LEG_GATED_INTENSE.acc_noise_deg)
    if method == "smoother":
        k = LEG_SMOOTHER.kalman
        return dict(gyro_noise_dps=k.gyro_noise_dps, bias_walk_dps_per_s=k.bias_walk_dps_per_s,
                    acc_noise_deg=k.acc_noise_deg, norm_gain_deg_per_g=LEG_SMOOTHER.norm_gain_deg_per_g,
                    rate_gain_deg_per_dps=LEG_SMOOTHER.rate_gain_deg_per_dps)
    if method == "inertial":
        return dict(tau_s=LEG_INERTIAL_TAU_S)
    raise ValueError(f"method={method!r}: tunable methods are {TUNABLE}")


def method_kwargs(method: str, flat: dict) -> dict:
    """Flat physical parameters -> the keyword arguments of the :mod:`leg_pitch` function."""
    if method == "kf":
        return {"params": KalmanParams(**flat)}
    if method == "gated-kf":
        g, b = flat["gyro_noise_dps"], flat["bias_walk_dps_per_s"]
        return {"calm": KalmanParams(g, b, flat["calm_acc_noise_deg"]),
                "intense": KalmanParams(g, b, flat["intense_acc_noise_deg"])}
    if method == "smoother":
        return {"params": SmootherParams(KalmanParams(flat["gyro_noise_dps"], flat["bias_walk_dps_per_s"],
                                                      flat["acc_noise_deg"]),
                                         flat["norm_gain_deg_per_g"], flat["rate_gain_deg_per_dps"])}
    if method == "inertial":
        return {"tau_s": flat["tau_s"]}
    raise ValueError(f"method={method!r}: tunable methods are {TUNABLE}")


def trial_score(tv, method: str, flat: dict) -> float:
    """Mean over segments of the RMSE against Qualisys (deg) of ``method`` with ``flat`` parameters."""
    kwargs = method_kwargs(method, flat)
    scores = []
    for sv in tv.segments.values():
        est = leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, saturated=sv.acc_saturated, **kwargs)
        d = est - sv.reference_deg
        q = d[tv.quiet]
        q = q[np.isfinite(q)]
        d = d[np.isfinite(d)]
        if d.size:  # RMSE after the static alignment, as metrics.agreement / static_offset_deg compute it
            scores.append(float(np.sqrt(np.mean((d - (q.mean() if q.size else 0.0)) ** 2))))
    return float(np.mean(scores)) if scores else float("nan")


def _split(method, initial):
    full = dict(initial or initial_params(method))
    fixed = {k: v for k, v in full.items() if k in FIXED}
    free = {k: v for k, v in full.items() if k not in FIXED}
    return fixed, free


def tune(method: str, validations, initial: dict | None = None, max_evaluations: int = 400):
    """One parameter set for all ``validations`` (a :class:`~gaitwatch_lib.tuning.search.TuningResult`).

    The parameters in :data:`FIXED` keep their values (only ratios act);
    ``result.params`` holds all of them.
    """
    fixed, free = _split(method, initial)
    res = tune_parameters(lambda tv, p: trial_score(tv, method, {**fixed, **p}), list(validations), free,
                          bounds={k: v for k, v in BOUNDS.items() if k in free}, max_evaluations=max_evaluations)
    return replace(res, params={**fixed, **res.params})


def leave_one_out(method: str, validations, max_evaluations: int = 400) -> list[dict]:
    """For each trial: parameters tuned on trials it does not share a fold with, and its score.

    Folds are the subjects when the study has several (leave one subject out:
    no data of the scored subject in the training set), else the single trials
    (leave one trial out). Each fold is tuned once.
    """
    vals = list(validations)
    subjects = {tv.subject for tv in vals}
    key = (lambda tv: tv.subject) if len(subjects) > 1 else (lambda tv: tv.trial_id)
    folds = list(dict.fromkeys(key(tv) for tv in vals))
    if len(folds) < 2:
        raise ValueError(f"leave_one_out needs at least 2 trials or subjects; got {len(folds)}")
    params = {}
    for f in folds:
        train = [tv for tv in vals if key(tv) != f]
        params[f] = dict(tune(method, train, max_evaluations=max_evaluations).params)
    return [{"trial": tv.trial_id, "fold": key(tv), "params": params[key(tv)],
             "rmse_deg": trial_score(tv, method, params[key(tv)])} for tv in vals]


def optimise_each(method: str, validations, max_evaluations: int = 400) -> list[dict]:
    """The lab's way: parameters optimised on each trial itself (optimistic)."""
    out = []
    for tv in validations:
        fixed, free = _split(method, None)
        res = optimise_per_trial(lambda t, p: trial_score(t, method, {**fixed, **p}), tv, free,
                                 max_evaluations=max_evaluations)  # unbounded, as the lab's (in log space)
        params = {**fixed, **res.params}
        out.append({"trial": tv.trial_id, "params": params, "rmse_deg": trial_score(tv, method, params)})
    return out


def main(argv=None) -> int:
    """Tune the leg methods on a simulated training study of another seed and print the parameters."""
    from gaitwatch_lib.device.profile import default_profile
    from gaitwatch_lib.simulate import simulate_study
    from gaitwatch_lib.validation.trial import validate_trial

    parser = argparse.ArgumentParser(prog="python -m gaitwatch_lib.tuning.legs", description=main.__doc__)
    parser.add_argument("--seed", type=int, default=1, help="training study seed (default 1; the default study is 20131210)")
    parser.add_argument("--trials-per-experiment", type=int, default=2)
    parser.add_argument("--max-evaluations", type=int, default=400)
    parser.add_argument("--methods", default=",".join(TUNABLE), help=f"comma-separated, of {TUNABLE}")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        st = simulate_study(tmp, seed=args.seed, trials_per_experiment=args.trials_per_experiment)
        prof = default_profile()
        vals = [validate_trial(t, prof, ["acc"], with_truth=False) for t in st.trials]
    vals = [v for v in vals if v.segments]
    for method in args.methods.split(","):
        before = float(np.mean([trial_score(v, method, initial_params(method)) for v in vals]))
        res = tune(method, vals, max_evaluations=args.max_evaluations)
        print(json.dumps({"method": method, "training_seed": args.seed, "trials": len(vals),
                          "rmse_frozen_deg": round(before, 3), "rmse_tuned_deg": round(float(res.mean), 3),
                          "params": {k: float(f"{v:.4g}") for k, v in res.params.items()}}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
