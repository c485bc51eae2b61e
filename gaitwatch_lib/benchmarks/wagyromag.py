"""The lab's Wagyromag pitch rig: RMSE of every rig method, vqf and the lab's filters against the rig's angle.

Run as ``gaitwatch bench wagyromag DIR [--methods A,B] [--no-lab]``
(:mod:`gaitwatch_lib.cli.bench.wagyromag`). Every ``pitch_fast_slow_*.CSV`` of
``DIR`` is loaded (calibration files from the same folder, see
:mod:`gaitwatch_lib.datasets.wagyromag`) and :func:`run` prints one JSON line
per trial and method::

    {"trial": "01", "method": "kf", "rmse_deg": 2.9}

then one line per method with ``"trial": "mean"``, its ``sd_deg`` (sample
SD over trials) and ``n_trials``. The score is the lab's
(:func:`score_rmse_deg`): RMSE from sample 300 on, against the absolute
reference, no offset removed.

Methods and their parameters:

- every rig method of the registry (:mod:`gaitwatch_lib.orientation.methods`,
  ``needs="rig"``: our estimators and vqf offline, ``vqf-...``) with the
  parameters FROZEN in ``gaitwatch_lib/params/wagyromag.toml``
  (:data:`gaitwatch_lib.orientation.rig_methods.FROZEN_PARAMS`, tuned on trials
  01-08 only by ``gaitwatch tune wagyromag``, :mod:`gaitwatch_lib.tuning.rig`,
  with :func:`trial_score` as the objective);
- the lab's filters (``lab-...-optimised-per-trial``) with their
  ``(alpha, beta)`` optimised on each scored trial itself
  (:func:`gaitwatch_lib.tuning.search.optimise_method_per_trial`, from
  :data:`gaitwatch_lib.tuning.rig.LAB_START`), as the lab's paper did: an
  optimistic figure, not a validation.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.benchmarks import emit
from gaitwatch_lib.orientation.methods import RIG, method as registered
from gaitwatch_lib.orientation.rig_methods import METHODS, PER_TRIAL, estimate_rig_pitch
from gaitwatch_lib.tuning.rig import LAB_START
from gaitwatch_lib.tuning.search import optimise_method_per_trial
from gaitwatch_lib.validation.metrics import rmse_deg

#: First sample the lab scored (0-based), after the filter settles.
WAGYROMAG_SCORE_FROM = 300
#: Suffix of the lines of the lab's filters, optimised on the scored trial.
PER_TRIAL_SUFFIX = "-optimised-per-trial"


def score_rmse_deg(estimate_deg, trial, start: int = WAGYROMAG_SCORE_FROM) -> float:
    r"""RMSE (degrees) of an angle estimate against the trial's reference, as the lab scored it.

    Parameters
    ----------
    estimate_deg : array_like, shape (n,)
        Rig angle estimate (degrees).
    trial : WagyromagTrial
        Its ``reference_pitch_deg`` (degrees, shape (n,)) and ``name``.
    start : int, default 300
        First scored sample (the filter settles before it).

    Returns
    -------
    float
        RMSE over samples ``start ...`` against the absolute reference, no
        offset removed, NaN not skipped
        (:func:`~gaitwatch_lib.validation.metrics.rmse_deg`).

    Raises
    ------
    ValueError
        If the lengths differ or fewer than ``start + 1`` samples exist.

    Notes
    -----
    :math:`\sqrt{\frac{1}{n - s} \sum_{k=s}^{n-1} (\hat\theta_k - \theta_{ref,k})^2}`
    with :math:`s` = ``start``.

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> trial = SimpleNamespace(name="t", reference_pitch_deg=np.zeros(400))
    >>> est = np.r_[np.full(300, 50.0), np.full(100, 2.0)]   # the first 300 samples are not scored
    >>> print(score_rmse_deg(est, trial))
    2.0
    """
    e = np.asarray(estimate_deg, dtype=float)
    if e.shape != trial.reference_pitch_deg.shape:
        raise ValueError(f"estimate_deg has shape {e.shape}, the trial {trial.name} {trial.reference_pitch_deg.shape}")
    if e.shape[0] <= start:
        raise ValueError(f"trial {trial.name} has {e.shape[0]} samples; scoring starts at {start}")
    return rmse_deg(e, trial.reference_pitch_deg, select=slice(start, None), finite_only=False)


def trial_score(trial, method: str, params=None) -> float:
    """The lab's score (:func:`score_rmse_deg`, deg) of a rig method on a trial.

    Parameters
    ----------
    trial : WagyromagTrial
    method : str
        A rig method (:func:`gaitwatch_lib.orientation.rig_methods.estimate_rig_pitch`).
    params : parameter object, optional
        Of the method's class; default its frozen parameters.

    Returns
    -------
    float
        RMSE from sample 300 on against the trial's reference (deg).
    """
    return score_rmse_deg(estimate_rig_pitch(method, trial.signals, params), trial)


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
                                                    trial_score(tr, n, p), t)
                r = res.mean
            else:
                r = trial_score(t, name, None)
            scores.setdefault(label, []).append(r)
            emit({"trial": t.name, "method": label, "rmse_deg": r}, out)
    for label, s in scores.items():
        a = np.asarray(s)
        emit({"trial": "mean", "method": label, "rmse_deg": float(a.mean()),
              "sd_deg": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n_trials": int(a.size)}, out)
    return scores
