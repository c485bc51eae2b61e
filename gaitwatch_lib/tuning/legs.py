"""Choosing the leg methods' parameters honestly: on training trials, scored on others.

Three ways, all on :class:`~gaitwatch_lib.validation.trial.TrialValidation` results
(their calibrated inputs and synchronised Qualisys reference), for any leg
method of the registry with fields to tune (:data:`TUNABLE`; what is tuned,
within which bounds, is stated there: :mod:`gaitwatch_lib.orientation.methods`):

- :func:`tune` - one parameter set for a set of training trials (the frozen
  defaults of :mod:`gaitwatch_lib.orientation.leg_pitch`, ``gaitwatch_lib/params/legs.toml``,
  come from this, run on a simulated *training* study of another seed by
  ``gaitwatch tune legs``);
- :func:`leave_one_out` - for each trial, parameters tuned on the *other*
  subjects (or, in a one-subject study, the other trials), scored on it;
- :func:`optimise_each` - the lab's way (``param_optimization.m``): tuned on
  the very trial that is scored; optimistic, labelled as such.

Searches start from the frozen parameters
(:data:`~gaitwatch_lib.orientation.leg_pitch.FROZEN_PARAMS`); ``gaitwatch tune
legs``, which makes them, searches from the centre of the bounds too and keeps
the better, tunes the plain KF first and every other method *robustly* against it
(:func:`robust_trial_score`: a training trial and segment where a method is
more than 1 deg worse than the KF is penalised), because a method that wins
on average and fails on one kind of trial (a turn, a short capture) is no
use on a lab's real recordings. The 2-state
filters' results depend only on the ratios of their noise parameters, so the
gyro noise is held at its physical (data-sheet) value and the others are
tuned. The objective is the mean RMSE (degrees) over a trial's segments
against Qualisys after the static alignment, as the reports score it
(:func:`trial_score`).

Every search evaluates the method on every segment of its trials hundreds
of times; what does not depend on the parameters (the checked inputs, the
accelerometer angle, the initial state, the valid samples, ...) is computed
once per segment and call of :func:`tune`, :func:`leave_one_out` or
:func:`optimise_each`
(:func:`~gaitwatch_lib.orientation.leg_pitch.leg_pitch_prepared`, bit-identical
to :func:`~gaitwatch_lib.orientation.leg_pitch.leg_pitch`), and dropped when
the call returns.
"""

from __future__ import annotations

import tempfile

import numpy as np

from gaitwatch_lib.device.profile import default_profile
from gaitwatch_lib.orientation.leg_pitch import (FROZEN_PARAMS, LEGS_FILE_METHODS, leg_pitch, leg_pitch_prepared,
    prepare_inputs)
from gaitwatch_lib.orientation.methods import LEG, method as registered, tuned_methods
from gaitwatch_lib.orientation.params import flatten, rebuild
from gaitwatch_lib.simulate.study import simulate_study
from gaitwatch_lib.tuning.search import TuningResult, optimise_method_per_trial, tune_method, tuned_params_text
from gaitwatch_lib.validation.metrics import rmse_deg
from gaitwatch_lib.validation.trial import validate_trial

#: The leg methods with parameters to tune, in registry order.
TUNABLE = tuned_methods(LEG)


def _method(name: str):
    if name not in TUNABLE:
        raise ValueError(f"method={name!r}: tunable methods are {TUNABLE}")
    return registered(name, LEG)


def trial_score(tv, method: str, params=None) -> float:
    """Mean over segments of the RMSE against Qualisys (deg) of ``method`` with ``params``.

    Parameters
    ----------
    tv : TrialValidation
        Its segments' inputs and synchronised reference, and its quiet standing.
    method : str
        A leg method.
    params : parameter object, optional
        Of the method's class; default its frozen parameters.

    Returns
    -------
    float
        Mean of the segments' RMSE after the static alignment (the mean
        difference over ``tv.quiet`` removed, as
        :func:`~gaitwatch_lib.validation.metrics.static_offset_deg` computes
        it; :func:`~gaitwatch_lib.validation.metrics.rmse_deg`); NaN if no
        segment has a sample to score.
    """
    return _trial_score(tv, method, params, None)


def _trial_score(tv, method, params, prepared) -> float:
    """:func:`trial_score`, on the segments' prepared inputs if ``prepared`` (see :func:`_segment_scores`)."""
    scores = _segment_scores(tv, method, params, prepared)
    return float(np.mean(list(scores.values()))) if scores else float("nan")


def segment_scores(tv, method: str, params=None) -> dict:
    """Per segment: the RMSE against Qualisys (deg) after the static alignment (see :func:`trial_score`)."""
    return _segment_scores(tv, method, params, None)


def _prepare_segments(validations) -> dict:
    """``id(tv)`` -> segment -> its prepared inputs (``leg_pitch.prepare_inputs``), for one call's searches.

    Keyed by identity: the caller holds the trials for as long as it uses the
    result, which it drops when it returns (no cache outlives a call). A
    segment whose inputs cannot be prepared gets None: it runs the plain way,
    which raises where and as it always did.
    """
    return {id(tv): {seg: _prepare_one(sv, tv.fs_hz) for seg, sv in tv.segments.items()} for tv in validations}


def _prepare_one(sv, fs_hz):
    try:
        return prepare_inputs(sv.gyro_y_dps, sv.acc_xz_g, fs_hz, sv.acc_saturated, sv.vertical_rate_dps)
    except ValueError:
        return None


def _segment_scores(tv, method, params, prepared) -> dict:
    """:func:`segment_scores`; with ``prepared`` (from :func:`_prepare_segments`) on the prepared inputs: the same."""
    scores = {}
    segs = {} if prepared is None else prepared[id(tv)]
    for seg, sv in tv.segments.items():
        prep = segs.get(seg)
        if prep is None:
            est = leg_pitch(method, sv.gyro_y_dps, sv.acc_xz_g, tv.fs_hz, saturated=sv.acc_saturated, params=params,
                            vertical_rate_dps=sv.vertical_rate_dps)
        else:
            est = leg_pitch_prepared(method, prep, params=params)
        try:
            scores[seg] = rmse_deg(est, sv.reference_deg, offset_from=tv.quiet)
        except ValueError:  # no finite sample in this segment
            continue
    return scores


#: Robust tuning: on a training trial and segment, RMSE beyond the plain KF's plus this margin (deg) is
#: penalised (stricter than the 2-deg robustness rule it must meet on trials it was not tuned on) ...
ROBUST_TRAINING_MARGIN_DEG = 1.0
#: ... with this weight per degree of excess, averaged over the segments.
ROBUST_PENALTY_PER_DEG = 5.0


def robust_trial_score(tv, method: str, params, kf_scores: dict, margin_deg: float = ROBUST_TRAINING_MARGIN_DEG,
                       penalty_per_deg: float = ROBUST_PENALTY_PER_DEG) -> float:
    r""":func:`trial_score` plus a penalty where the method is worse than the plain KF by more than a margin.

    .. math:: s = \frac{1}{N}\sum_{seg} \left(r_{seg} + w \max(0,\, r_{seg} - r^{kf}_{seg} - m)\right)

    with :math:`r` the RMSE (deg) after the static alignment, :math:`m` =
    ``margin_deg`` and :math:`w` = ``penalty_per_deg``: parameters that win on
    average but fail badly on one trial (a turn, a short capture) lose. The
    issue's rule, checked on untuned studies by ``gaitwatch bench lab``: no
    method more than 2 deg worse than the plain KF anywhere.

    Parameters
    ----------
    kf_scores : dict segment -> float
        :func:`segment_scores` of ``"kf"`` (its frozen or freshly tuned parameters) on ``tv``.
    """
    return _robust_trial_score(tv, method, params, kf_scores, margin_deg, penalty_per_deg, None)


def _robust_trial_score(tv, method, params, kf_scores, margin_deg, penalty_per_deg, prepared) -> float:
    """:func:`robust_trial_score`, on the segments' prepared inputs if ``prepared`` (see :func:`_segment_scores`)."""
    scores = _segment_scores(tv, method, params, prepared)
    if not scores:
        return float("nan")
    return float(np.mean([r + penalty_per_deg * max(0.0, r - kf_scores.get(seg, np.inf) - margin_deg)
                          for seg, r in scores.items()]))


def bounds_centre(method: str):
    """The method's frozen parameters with every tuned field at the centre of its search bounds.

    Geometric centre ``sqrt(lo hi)`` for fields searched in log space,
    arithmetic for linear ones (:mod:`gaitwatch_lib.orientation.methods`):
    a start that owes nothing to an earlier tuning.
    """
    m = _method(method)
    flat = flatten(FROZEN_PARAMS[method])
    for k in m.tuned:
        lo, hi = m.bounds[k]
        flat[k] = 0.5 * (lo + hi) if (k in m.linear or lo <= 0) else float(np.sqrt(lo * hi))
    return rebuild(m.params_class, flat)


#: Further starts of the search that makes the frozen parameters (``from_bounds_centre``), spread over
#: the bounds (:func:`spread_starts`): the robust objective has local minima that a simplex started from
#: the frozen values or the centre does not leave (the smoother's rate gain sat at its bound, 1.9 deg
#: worse than the KF on a training trial, where a gain of 0.3 scores better with the penalty).
SPREAD_STARTS = 4


def spread_starts(method: str, n: int, seed: int = 0) -> list:
    """``n`` parameter sets spread over the tuned fields' bounds: a Latin hypercube, seeded (deterministic).

    Each tuned field takes one value from each of ``n`` equal strata of its
    bounds (in log space for fields searched so, :func:`bounds_centre`), the
    strata shuffled independently per field; the held fields keep their
    frozen values.
    """
    m = _method(method)
    rng = np.random.default_rng(seed)
    cols = {}
    for k in m.tuned:
        lo, hi = m.bounds[k]
        u = (rng.permutation(n) + rng.uniform(0.1, 0.9, n)) / n
        log = not (k in m.linear or lo <= 0)
        cols[k] = np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))) if log else lo + u * (hi - lo)
    flat = flatten(FROZEN_PARAMS[method])
    return [rebuild(m.params_class, {**flat, **{k: float(v[i]) for k, v in cols.items()}}) for i in range(n)]


def tune(method: str, validations, start=None, max_evaluations: int = 400, kf_params=None,
         from_bounds_centre: bool = False) -> tuple:
    """One parameter set for all ``validations``.

    Parameters
    ----------
    method : str
        One of :data:`TUNABLE`.
    validations : iterable of TrialValidation
        The training trials.
    start : parameter object, optional
        Where the search starts; default the method's frozen parameters.
    max_evaluations : int, default 400
        Per search.
    kf_params : KalmanParams, optional
        Tune robustly (:func:`robust_trial_score`) against the plain KF with
        these parameters; default: plain :func:`trial_score` (and always for
        ``"kf"`` itself).
    from_bounds_centre : bool, default False
        Search again from the centre of the bounds (:func:`bounds_centre`)
        and from :data:`SPREAD_STARTS` points spread over them
        (:func:`spread_starts`), and keep the best (the first on a tie): a
        simplex started in a corner of the bounds stays there when the
        objective is flat, as the 2-state KF's is, or in a local minimum. ``gaitwatch tune legs``
        does, when it makes the frozen parameters; the leave-one-out and
        per-trial searches of every study run start from those and search once.

    Returns
    -------
    params : parameter object
        The tuned parameters (the held gyro noise unchanged).
    result : TuningResult
        Its ``params`` hold the tuned fields only.
    """
    m = _method(method)
    vals = list(validations)
    return _tune(m, method, vals, start, max_evaluations, kf_params, from_bounds_centre, _prepare_segments(vals))


def _tune(m, method, vals, start, max_evaluations, kf_params, from_bounds_centre, prepared) -> tuple:
    """:func:`tune` of the registry's method ``m`` on the list ``vals``, prepared (:func:`_prepare_segments`)."""
    starts = [FROZEN_PARAMS[method] if start is None else start]
    if from_bounds_centre:
        starts.append(bounds_centre(method))
        starts += spread_starts(method, SPREAD_STARTS)
    best = None
    if kf_params is not None and method != "kf":
        kf = {tv.trial_id: _segment_scores(tv, "kf", kf_params, prepared) for tv in vals}

        def objective(tv, p):
            return _robust_trial_score(tv, method, p, kf[tv.trial_id], ROBUST_TRAINING_MARGIN_DEG,
                                       ROBUST_PENALTY_PER_DEG, prepared)
    else:
        def objective(tv, p):
            return _trial_score(tv, method, p, prepared)
    for s0 in starts:
        out = tune_method(m, s0, objective, vals, max_evaluations=max_evaluations)
        if best is None or out[1].mean < best[1].mean - 1e-9:
            best = out
    return best


def leave_one_out(method: str, validations, max_evaluations: int = 400) -> list[dict]:
    """For each trial: parameters tuned on trials it does not share a fold with, and its score.

    Folds are the subjects when the study has several (leave one subject out:
    no data of the scored subject in the training set), else the single trials
    (leave one trial out). Each fold is tuned once.

    Returns
    -------
    list of dict
        Per trial: ``trial``, ``fold``, ``params`` (parameter object),
        ``rmse_deg``.
    """
    vals = list(validations)
    subjects = {tv.subject for tv in vals}
    key = (lambda tv: tv.subject) if len(subjects) > 1 else (lambda tv: tv.trial_id)
    folds = list(dict.fromkeys(key(tv) for tv in vals))
    if len(folds) < 2:
        raise ValueError(f"leave_one_out needs at least 2 trials or subjects; got {len(folds)}")
    m = _method(method)
    prepared = _prepare_segments(vals)
    params = {}
    for f in folds:
        train = [tv for tv in vals if key(tv) != f]
        params[f] = _tune(m, method, train, None, max_evaluations, None, False, prepared)[0]
    return [{"trial": tv.trial_id, "fold": key(tv), "params": params[key(tv)],
             "rmse_deg": _trial_score(tv, method, params[key(tv)], prepared)} for tv in vals]


def optimise_each(method: str, validations, max_evaluations: int = 400) -> list[dict]:
    """The lab's way: parameters optimised on each trial itself (optimistic; unbounded, in log space).

    Returns
    -------
    list of dict
        Per trial: ``trial``, ``params`` (parameter object), ``rmse_deg``.
    """
    m = _method(method)
    out = []
    for tv in validations:
        prepared = _prepare_segments([tv])  # this trial's only: dropped before the next one's

        def objective(t, p):
            return _trial_score(t, method, p, prepared)

        params, _res = optimise_method_per_trial(m, FROZEN_PARAMS[method], objective, tv,
                                                 max_evaluations=max_evaluations)
        out.append({"trial": tv.trial_id, "params": params, "rmse_deg": objective(tv, params)})
    return out


def training_validations(seed: int = 1, trials_per_experiment: int = 2) -> list:
    """The validated trials of a simulated TRAINING study (written to a temporary folder, then removed).

    Parameters
    ----------
    seed : int, default 1
        The study's seed (never the default study's, 20131210: its trials are
        the ones the reports score).
    trials_per_experiment : int, default 2

    Returns
    -------
    list of TrialValidation
        Those with segments, validated with the default profile and without
        the truth (only the reference is used).
    """
    with tempfile.TemporaryDirectory() as tmp:
        st = simulate_study(tmp, seed=seed, trials_per_experiment=trials_per_experiment)
        prof = default_profile()
        vals = [validate_trial(t, prof, ["acc"], with_truth=False) for t in st.trials]
    return [v for v in vals if v.segments]


def params_file(tuned: dict, scores: dict, seed: int, trials_per_experiment: int, n_trials: int, command: str,
                date: str | None = None) -> str:
    """The text of ``legs.toml`` from :func:`tune`'s results (every method of :data:`TUNABLE`).

    ``tuned``: method -> parameter object; ``scores``: method -> mean RMSE
    on the training trials; ``seed``, ``trials_per_experiment``, ``n_trials``:
    the training study (:func:`training_validations`); the rest as
    :func:`~gaitwatch_lib.tuning.search.tuned_params_text`.
    """
    training = (f"simulated TRAINING study of seed {seed} (gaitwatch_lib.simulate.simulate_study, "
                f"{trials_per_experiment} trials per experiment: {n_trials} trials), validated without "
                "its truth; never the default study (seed 20131210) nor any trial the reports score")
    comment = ("Frozen parameters of the leg pitch methods (gaitwatch_lib.orientation.leg_pitch), read when the\n"
               "library is imported. Tuned on simulated training data only (see [source]) by\n"
               "gaitwatch_lib.tuning.legs.tune; the gyro noise of the 2-state filters is held, the search bounded\n"
               "to physical values (gaitwatch_lib.orientation.methods). training_mean_rmse_deg: each method's\n"
               "mean RMSE over the training trials. Do not edit by hand: re-run the command (add --overwrite\n"
               "to replace this file).")
    # the file's methods that are not searched (mekf) keep their frozen values, so that the file the
    # command writes holds every method the library reads from it
    kept = {m: FROZEN_PARAMS[m] for m in LEGS_FILE_METHODS if m not in TUNABLE}
    if kept:
        comment += ("\n" + ", ".join(kept) + ": not searched by the command; their values are carried over "
                    "from the\nfile it replaced (see gaitwatch_lib.orientation.leg_pitch).")
    return tuned_params_text("legs", training, command, {**kept, **tuned}, scores,
                             [*TUNABLE, *(m for m in LEGS_FILE_METHODS if m not in TUNABLE)], comment, date)


__all__ = ["TUNABLE", "TuningResult", "trial_score", "tune", "leave_one_out", "optimise_each", "training_validations",
           "params_file"]
