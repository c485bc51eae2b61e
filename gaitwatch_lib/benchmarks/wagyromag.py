"""The lab's Wagyromag pitch rig: RMSE of every rig method, vqf and the lab's filters against the rig's angle.

Run as ``gaitwatch bench wagyromag DIR [--tune [--write]] [--train 01,...]``
(:mod:`gaitwatch_lib.cli.bench.wagyromag`). Every ``pitch_fast_slow_*.CSV`` of
``DIR`` is loaded (calibration files from the same folder, see
:mod:`gaitwatch_lib.datasets.wagyromag`) and :func:`run` prints one JSON line
per trial and method::

    {"trial": "01", "method": "kf", "rmse_deg": 2.9}

then one line per method with ``"trial": "mean"``, its ``sd_deg`` (sample
SD over trials) and ``n_trials``. RMSE from sample 300 on, against the
absolute reference, no offset removed, as the lab scored.

Methods and their parameters:

- every rig method of the registry (:mod:`gaitwatch_lib.orientation.methods`,
  ``needs="rig"``: our estimators and vqf offline, ``vqf-...``) with the
  parameters FROZEN in ``gaitwatch_lib/params/wagyromag.toml``
  (:data:`gaitwatch_lib.datasets.wagyromag.FROZEN_PARAMS`, tuned on trials
  01-08 only);
- the lab's filters (``lab-...-optimised-per-trial``) with their
  ``(alpha, beta)`` optimised on each scored trial itself
  (:func:`gaitwatch_lib.tuning.search.optimise_method_per_trial`), as the lab's
  paper did: an optimistic figure, not a validation.

:func:`tune_all` re-runs :func:`gaitwatch_lib.tuning.search.tune_method` for
every method with frozen parameters on the training trials (default 01-08),
from :data:`gaitwatch_lib.datasets.wagyromag.TUNING_START`: that is what
produced ``wagyromag.toml`` (:func:`params_file` writes it).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from gaitwatch_lib.benchmarks import emit
from gaitwatch_lib.datasets.wagyromag import (LAB_START, METHODS, PER_TRIAL, TUNED, TUNING_START,
    estimate_pitch, score_rmse_deg)
from gaitwatch_lib.orientation.methods import RIG, method as registered
from gaitwatch_lib.tuning.search import optimise_method_per_trial, tune_method, tuned_params_text

#: The trials the frozen parameters are tuned on.
TRAIN_DEFAULT = ("01", "02", "03", "04", "05", "06", "07", "08")
#: Suffix of the lines of the lab's filters, optimised on the scored trial.
PER_TRIAL_SUFFIX = "-optimised-per-trial"


def labels() -> dict[str, str]:
    """Printed name -> registry name of every method the benchmark runs, in print order."""
    return {(f"{n}{PER_TRIAL_SUFFIX}" if n in PER_TRIAL else n): n
            for n in (*[m for m in METHODS if m not in PER_TRIAL], *PER_TRIAL)}


def select(methods=None, lab: bool = True) -> dict[str, str]:
    """:func:`labels` restricted to the printed names ``methods`` (default all), without the lab's if not ``lab``.

    Raises
    ------
    ValueError
        A name that is not printed by the benchmark (listing the known ones).
    """
    known = labels()
    if methods:
        unknown = set(methods) - set(known)
        if unknown:
            raise ValueError(f"--methods: unknown {sorted(unknown)}; known: {sorted(known)}")
    return {lab_: n for lab_, n in known.items() if (not methods or lab_ in methods) and (lab or n not in PER_TRIAL)}


def _score(trial, name, params):
    return score_rmse_deg(estimate_pitch(trial, name, params), trial)


def run(trials, methods=None, lab: bool = True, out=None) -> dict[str, list[float]]:
    """Score every selected method on every trial and print the JSON lines (see the module docstring).

    Parameters
    ----------
    trials : list of WagyromagTrial
    methods : collection of str, optional
        Printed names to run (:func:`select`); default all.
    lab : bool, default True
        Also run the lab's per-trial optimised filters.
    out : file, optional
        Where the lines go (default stdout).

    Returns
    -------
    dict
        Printed name -> per-trial RMSE (deg).
    """
    scores: dict[str, list[float]] = {}
    for label, name in select(methods, lab).items():
        for t in trials:
            if name in PER_TRIAL:
                _p, res = optimise_method_per_trial(registered(name, RIG), LAB_START[name], lambda tr, p, n=name:
                                                    _score(tr, n, p), t)
                r = res.mean
            else:
                r = _score(t, name, None)
            scores.setdefault(label, []).append(r)
            emit({"trial": t.name, "method": label, "rmse_deg": r}, out)
    for label, s in scores.items():
        a = np.asarray(s)
        emit({"trial": "mean", "method": label, "rmse_deg": float(a.mean()),
              "sd_deg": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n_trials": int(a.size)}, out)
    return scores


def tune_all(trials, methods=None):
    """Tune every method with frozen parameters on ``trials``; yield ``(name, params, TuningResult)``.

    Each from :data:`~gaitwatch_lib.datasets.wagyromag.TUNING_START`, the
    registry's ``tuned`` fields (``linear`` ones linearly), scored by
    :func:`~gaitwatch_lib.datasets.wagyromag.score_rmse_deg`.
    """
    for name in TUNED:
        if methods and name not in methods:
            continue
        params, res = tune_method(registered(name, RIG), TUNING_START[name], lambda t, p, n=name: _score(t, n, p),
                                  trials)
        yield name, params, res


def params_file(tuned, train_names, command: str, date: str | None = None) -> str:
    """The text of ``wagyromag.toml`` from :func:`tune_all`'s results (every method of ``TUNED``).

    ``tuned``: ``(name, params, TuningResult)`` tuples; ``train_names``: the
    training trials; the rest as :func:`~gaitwatch_lib.tuning.search.tuned_params_text`.
    """
    tuned = list(tuned)
    training = (f"trials {', '.join(train_names)} of the lab's Wagyromag pitch rig (pitch_fast_slow_NN.CSV); "
                f"the other trials were not used")
    comment = ("Frozen parameters of the Wagyromag rig's methods (gaitwatch_lib.datasets.wagyromag.FROZEN_PARAMS),\n"
               "read when the library is imported. Tuned by gaitwatch_lib.tuning.search.tune_method on the training\n"
               "trials of [source] only; training_mean_rmse_deg: each method's mean RMSE on them (deg).\n"
               "Do not edit by hand: re-run the command (add --overwrite to replace this file).")
    return tuned_params_text("wagyromag", training, command, {n: p for n, p, _r in tuned},
                             {n: r.mean for n, _p, r in tuned}, TUNED, comment, date)


def tune_records(tuned, train_names, asked_names=None, out=None):
    """Print one JSON line per tuned method (``method``, tuned ``params``, scores); yield the tuples on.

    ``train_names``: the training trials in their order (the per-trial
    scores'); ``asked_names``: as the command line gave them (default the same).
    """
    for name, params, res in tuned:
        print(json.dumps({"method": name, "params": res.params, "mean_rmse_deg": res.mean,
                          "per_trial_rmse_deg": dict(zip(train_names, res.per_trial)),
                          "train_trials": list(asked_names or train_names), "n_evaluations": res.n_evaluations,
                          "converged": res.converged}), file=out or sys.stdout, flush=True)
        yield name, params, res
