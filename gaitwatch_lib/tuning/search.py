"""Parameter tuning of orientation estimators on a set of trials, and the lab's per-trial optimisation.

Two ways to choose a method's parameters, kept apart on purpose:

- :func:`tune_parameters`: parameters chosen on a SET of training trials
  (minimise the mean RMSE over them) and then frozen for any other trial.
  Every tuned default the library ships (``gaitwatch_lib/params/*.toml``:
  :data:`gaitwatch_lib.orientation.rig_methods.FROZEN_PARAMS`, tuned on trials
  01-08 of the Wagyromag rig by ``gaitwatch tune wagyromag DIR
  --write``; :data:`gaitwatch_lib.orientation.leg_pitch.FROZEN_PARAMS`, on a
  simulated training study by ``gaitwatch tune legs --write``) was produced
  by this function.
- :func:`optimise_per_trial`: the lab's way (``param_optimization.m``,
  docs/qualisys.md, "The lab's parameter optimisation"): parameters optimised on the very trial that
  is scored. Its RMSE is an optimistic bound, not a validation result, and
  benchmark lines produced with it are labelled ``...-optimised-per-trial``.

Both use the Nelder-Mead simplex (scipy), deterministic for a given start,
in log-parameter space for parameters that must stay positive (variances,
noise levels), so that no negative variance can occur (the lab's version had
no bounds, and negative variances happened).

:func:`tune_method` and :func:`optimise_method_per_trial` run them on a
method of the registry (:mod:`gaitwatch_lib.orientation.methods`): its
parameter object is flattened into named numbers
(:func:`~gaitwatch_lib.orientation.params.flatten`), the registry's
``tuned`` fields are searched (``linear`` ones linearly, within ``bounds``),
and the object is rebuilt for every evaluation; no method needs code of its
own here.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
import scipy.optimize

from gaitwatch_lib.orientation.methods import Method
from gaitwatch_lib.orientation.params import flatten, params_file_text, rebuild


@dataclass(frozen=True)
class TuningResult:
    """Result of :func:`tune_parameters` or :func:`optimise_per_trial`.

    Attributes
    ----------
    params : dict
        Parameter name -> chosen value (floats).
    per_trial : tuple of float
        Score (RMSE, degrees) of each trial with ``params``, in input order.
    mean : float
        Mean of ``per_trial``: the minimised objective.
    n_evaluations : int
        Objective evaluations used (each evaluation runs every trial).
    converged : bool
        Whether the simplex met its tolerances before the evaluation limit.
    """

    params: dict
    per_trial: tuple
    mean: float
    n_evaluations: int
    converged: bool


def _prepare(initial, log_params, bounds):
    if not isinstance(initial, Mapping) or not initial:
        raise ValueError(f"initial must be a non-empty mapping name -> value, got {initial!r}")
    names = list(initial)
    x0 = np.array([float(initial[k]) for k in names])
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"initial values must be finite, got {dict(initial)}")
    log_set = set(names if log_params is None else log_params)
    unknown = log_set - set(names)
    if unknown:
        raise ValueError(f"log_params names {sorted(unknown)} are not in initial ({names})")
    is_log = np.array([k in log_set for k in names])
    bad = [k for k, v, lg in zip(names, x0, is_log) if lg and v <= 0]
    if bad:
        raise ValueError(f"parameters tuned in log space must start positive: {bad}")
    lo = np.full(len(names), -np.inf)
    hi = np.full(len(names), np.inf)
    for k, (a, b) in dict(bounds or {}).items():
        if k not in names:
            raise ValueError(f"bounds name {k!r} is not in initial ({names})")
        i = names.index(k)
        lo[i], hi[i] = float(a), float(b)
        if not lo[i] < hi[i] or not (lo[i] <= x0[i] <= hi[i]):
            raise ValueError(f"bounds of {k!r} must satisfy low < high and contain the initial "
                             f"value {x0[i]}, got ({a}, {b})")
    u0 = np.where(is_log, np.log(np.where(is_log, x0, 1.0)), x0)
    return names, is_log, lo, hi, u0


def _decode(u, names, is_log):
    x = np.where(is_log, np.exp(u), u)
    return {k: float(v) for k, v in zip(names, x)}


def _simplex(u0, is_log, x0_abs, step_log):
    d = u0.size
    s = np.tile(u0, (d + 1, 1))
    for i in range(d):
        s[i + 1, i] += step_log if is_log[i] else max(0.1 * abs(x0_abs[i]), 1e-3)
    return s


def tune_parameters(objective: Callable, trials: Sequence, initial: Mapping, *, log_params=None,
                    bounds=None, max_evaluations: int = 2000, xatol: float = 1e-3,
                    fatol: float = 1e-4, step_log: float = 0.5) -> TuningResult:
    """Tune parameters on a set of training trials: minimise their mean score.

    Parameters
    ----------
    objective : callable ``objective(trial, params) -> float``
        Score of one trial with the parameters ``params`` (a dict name ->
        float), lower is better (the RMSE in degrees). It may raise
        ``ValueError`` for parameters it cannot use: they score ``inf``.
    trials : sequence
        The training trials (anything ``objective`` accepts), at least one.
    initial : mapping name -> float
        Starting values; defines the parameters and their order.
    log_params : iterable of str, optional
        Parameters searched as ``log(value)`` (must stay positive); default
        all of them. The others are searched linearly (e.g. a lever arm).
    bounds : mapping name -> (low, high), optional
        Values outside score ``inf``.
    max_evaluations : int, default 2000
        Limit of objective evaluations (each one runs all trials).
    xatol, fatol : float, default 1e-3, 1e-4
        Nelder-Mead tolerances on the (log-)parameters and on the mean score.
    step_log : float, default 0.5
        Initial simplex step for log parameters (a factor ``e^0.5``); linear
        parameters step by 10 % of their value.

    Returns
    -------
    TuningResult
        The parameters with the lowest mean score seen, and each trial's
        score with them.

    Raises
    ------
    ValueError
        No trials, bad ``initial``/``bounds``/``log_params``, or the initial
        parameters fail on every trial.

    Notes
    -----
    Deterministic: scipy's Nelder-Mead from a fixed initial simplex.
    Minimising the mean RMSE over the set keeps one parameter vector for all
    trials, so the result can be validated on trials not used here.

    Examples
    --------
    >>> from gaitwatch_lib.tuning.search import tune_parameters
    >>> res = tune_parameters(lambda t, p: (p["a"] - t) ** 2, [1.0, 3.0], {"a": 1.0})
    >>> print(round(res.params["a"], 2))
    2.0
    """
    trials = list(trials)
    if not trials:
        raise ValueError("trials must hold at least one training trial")
    names, is_log, lo, hi, u0 = _prepare(initial, log_params, bounds)
    x0_abs = np.array([float(initial[k]) for k in names])

    def mean_score(u):
        p = _decode(u, names, is_log)
        x = np.array(list(p.values()))
        if np.any(x < lo) or np.any(x > hi):
            return math.inf
        try:
            s = [float(objective(t, p)) for t in trials]
        except ValueError:
            return math.inf
        m = float(np.mean(s))
        return m if math.isfinite(m) else math.inf

    if not math.isfinite(mean_score(u0)):
        raise ValueError(f"the initial parameters {dict(initial)} give no finite score")
    r = scipy.optimize.minimize(mean_score, u0, method="Nelder-Mead", options=dict(
        xatol=xatol, fatol=fatol, maxfev=int(max_evaluations),
        initial_simplex=_simplex(u0, is_log, x0_abs, step_log)))
    p = _decode(r.x, names, is_log)
    per = tuple(float(objective(t, p)) for t in trials)
    return TuningResult(params=p, per_trial=per, mean=float(np.mean(per)),
                        n_evaluations=int(r.nfev), converged=bool(r.success))


def optimise_per_trial(objective: Callable, trial, initial: Mapping, *, log_params=None,
                       max_evaluations: int = 5000, tolerance: float = 1e-6) -> TuningResult:
    """The lab's way: optimise the parameters on the scored trial itself (optimistic).

    Parameters
    ----------
    objective : callable ``objective(trial, params) -> float``
        As in :func:`tune_parameters`.
    trial
        The one trial both optimised and scored.
    initial : mapping name -> float
        Starting values (the lab started from its defaults).
    log_params : iterable of str, optional
        Parameters kept positive through a log search; default all (the
        lab's version was unbounded and produced negative variances).
    max_evaluations : int, default 5000
        As ``param_optimization.m``.
    tolerance : float, default 1e-6
        ``xatol`` and ``fatol`` of the simplex, as ``param_optimization.m``.

    Returns
    -------
    TuningResult
        With ``per_trial`` of length one. Label any result produced this way
        "optimised per trial": it is not a validation of the method.

    Notes
    -----
    Adaptive Nelder-Mead (Gao and Han 2012; ``scipy.optimize.minimize``
    with ``adaptive=True``), as the lab's ``param_optimization.m``.

    Examples
    --------
    >>> from gaitwatch_lib.tuning.search import optimise_per_trial
    >>> res = optimise_per_trial(lambda t, p: (p["a"] - t) ** 2, 3.0, {"a": 1.0})
    >>> print(round(res.params["a"], 3))
    3.0
    """
    names, is_log, lo, hi, u0 = _prepare(initial, log_params, None)
    x0_abs = np.array([float(initial[k]) for k in names])

    def score(u):
        try:
            s = float(objective(trial, _decode(u, names, is_log)))
        except ValueError:
            return math.inf
        return s if math.isfinite(s) else math.inf

    if not math.isfinite(score(u0)):
        raise ValueError(f"the initial parameters {dict(initial)} give no finite score")
    r = scipy.optimize.minimize(score, u0, method="Nelder-Mead", options=dict(
        xatol=tolerance, fatol=tolerance, maxfev=int(max_evaluations), adaptive=True,
        initial_simplex=_simplex(u0, is_log, x0_abs, 0.5)))
    p = _decode(r.x, names, is_log)
    s = float(objective(trial, p))
    return TuningResult(params=p, per_trial=(s,), mean=s, n_evaluations=int(r.nfev),
                        converged=bool(r.success))


def _free(method: Method, start):
    if method.params_class is None or not method.tuned:
        raise ValueError(f"method {method.name!r} has no parameters to tune")
    flat = flatten(method.check_params(start))
    return flat, {k: flat[k] for k in method.tuned}


def tune_method(method: Method, start, objective: Callable, trials: Sequence, *,
                max_evaluations: int = 2000) -> tuple:
    """:func:`tune_parameters` on a registered method: its ``tuned`` fields, from ``start``.

    Parameters
    ----------
    method : Method
        From :mod:`gaitwatch_lib.orientation.methods`; its ``tuned`` fields
        are searched in that order, ``linear`` ones linearly, the others in
        log space, within its ``bounds``.
    start : parameter object
        Of ``method.params_class``: the initial values; its other fields are
        kept.
    objective : callable ``objective(trial, params) -> float``
        Score of one trial with a parameter object (lower is better).
    trials : sequence
        The training trials.
    max_evaluations : int, default 2000
        As :func:`tune_parameters`.

    Returns
    -------
    params : parameter object
        ``start`` with the tuned fields set to the result.
    result : TuningResult
        ``result.params`` holds the tuned fields only.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.methods import RIG, method
    >>> from gaitwatch_lib.orientation.params import VqfParams
    >>> target = 1.5
    >>> p, res = tune_method(method("vqf-offline-6d-mount", RIG), VqfParams(3.0, 1.0),
    ...                      lambda t, q: (q.acc_mount_offset_deg - target) ** 2 + np.log(q.tau_acc_s) ** 2, [None])
    >>> print(round(p.acc_mount_offset_deg, 2), round(p.tau_acc_s, 2))
    1.5 1.0
    """
    flat, free = _free(method, start)
    cls = method.params_class
    res = tune_parameters(lambda t, p: objective(t, rebuild(cls, {**flat, **p})), trials, free,
                          log_params=[k for k in free if k not in method.linear],
                          bounds={k: v for k, v in method.bounds.items() if k in free},
                          max_evaluations=max_evaluations)
    return rebuild(cls, {**flat, **res.params}), res


def optimise_method_per_trial(method: Method, start, objective: Callable, trial, *,
                              max_evaluations: int = 5000) -> tuple:
    """:func:`optimise_per_trial` on a registered method (the lab's way: unbounded, on the scored trial).

    Parameters and results as :func:`tune_method` (the method's ``bounds``
    are not applied: the lab's optimisation had none), for the one ``trial``.
    """
    flat, free = _free(method, start)
    cls = method.params_class
    res = optimise_per_trial(lambda t, p: objective(t, rebuild(cls, {**flat, **p})), trial, free,
                             log_params=[k for k in free if k not in method.linear],
                             max_evaluations=max_evaluations)
    return rebuild(cls, {**flat, **res.params}), res


def tuned_params_text(study: str, training_data: str, command: str, params: Mapping, scores: Mapping,
                      required: Sequence[str], comment: str = "", date: str | None = None) -> str:
    """The text of a file of tuned parameters (``gaitwatch_lib/params/STUDY.toml``) from a tuning's results.

    Parameters
    ----------
    study : str
        The study the values were tuned on (the file's name).
    training_data : str
        Which trials, named so that a reader can tell they are not the scored ones.
    command : str
        The command line that tuned them.
    params : mapping method -> parameter object
    scores : mapping method -> float
        Each method's mean RMSE on the training trials (deg); a method that
        was not searched (carried over with its frozen values) has none.
    required : sequence of str
        The methods the file must hold (written in this order).
    comment : str, default ""
        Lines for the top of the file.
    date : str, optional
        ISO date; default today.

    Raises
    ------
    ValueError
        A method of ``required`` missing from ``params``: a partial file would
        drop the others' frozen values.
    """
    missing = [m for m in required if m not in params]
    if missing:
        raise ValueError(f"the parameter file needs every tuned method; missing {missing}")
    source = {"study": study, "training_data": training_data, "command": command,
              "date": date or datetime.date.today().isoformat()}
    return params_file_text(source, {m: params[m] for m in required},
                            {m: scores[m] for m in required if m in scores}, comment)
