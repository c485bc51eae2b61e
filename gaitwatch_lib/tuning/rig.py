"""Choosing the pitch rig methods' parameters: on the Wagyromag's training trials, where the search starts.

The frozen parameters of the rig methods
(:data:`gaitwatch_lib.orientation.rig_methods.FROZEN_PARAMS`,
``gaitwatch_lib/params/wagyromag.toml``) come from :func:`tune_all`, run on
trials 01-08 of the lab's Wagyromag rig (:data:`TRAIN_DEFAULT`) by
``gaitwatch tune wagyromag DIR --write`` (:mod:`gaitwatch_lib.cli.tune`):
for every method of :data:`~gaitwatch_lib.orientation.rig_methods.TUNED`,
:func:`gaitwatch_lib.tuning.search.tune_method` from its
:data:`TUNING_START`, over the fields the registry names
(:mod:`gaitwatch_lib.orientation.methods`), minimising the mean of a score
over the training trials. The score is the Wagyromag benchmark's, the lab's
RMSE from sample 300 on
(:func:`gaitwatch_lib.benchmarks.wagyromag.trial_score`), passed in by the
caller: the tuning sits below the benchmarks.

The 2-state filters' results depend only on the ratios of their noises, so
their gyro noise is held at the quantisation noise of the rig's gyro
(:data:`WAGYROMAG_GYRO_NOISE_DPS`) and the others are tuned; the lever arm's
low-pass cut-off (:data:`WAGYROMAG_LEVER_CUTOFF_HZ`) and the absent mounting
angle of ``lever-rts-smoother-no-mount`` are held too. The lab's filters
(:data:`~gaitwatch_lib.orientation.rig_methods.PER_TRIAL`) are not tuned
here: the benchmark optimises them on each scored trial from
:data:`LAB_START`.

Examples
--------
>>> from gaitwatch_lib.tuning.rig import TUNING_START, WAGYROMAG_GYRO_NOISE_DPS
>>> print(round(WAGYROMAG_GYRO_NOISE_DPS, 4), TUNING_START["kf"].acc_noise_deg)
3.695 5.0
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.methods import RIG, method as registered
from gaitwatch_lib.orientation.params import LeverSmootherParams, VqfParams
from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams, KalmanParams
from gaitwatch_lib.orientation.pitch.lab import LAB_GATED_CALM, LAB_GATED_INTENSE, LAB_LEG_KF, LabGatedKalmanParams
from gaitwatch_lib.orientation.rig_methods import TUNED
from gaitwatch_lib.tuning.search import tune_method, tuned_params_text

#: The trials the frozen parameters are tuned on.
TRAIN_DEFAULT = ("01", "02", "03", "04", "05", "06", "07", "08")

#: Standard deviation of the gyro's quantisation noise (deg/s): one count of
#: the pitch-rate axis is 1 / Kg[1, 1] = 12.8 deg/s, a uniform rounding error
#: has SD step / sqrt(12). Used, not tuned, as ``KalmanParams.gyro_noise_dps``
#: of every 2-state filter here: it fixes the scale of Q and R (only their
#: ratios change the estimate), so the tuned values stay physical.
WAGYROMAG_GYRO_NOISE_DPS = 12.8 / np.sqrt(12.0)
#: Cut-off (Hz) of the zero-phase low-pass before differentiating the rate
#: for the lever-arm model (the rig's motion is below 3 Hz; the 12.8 deg/s
#: quantisation is not).
WAGYROMAG_LEVER_CUTOFF_HZ = 6.0


def _kp(acc_noise_deg, bias_walk_dps_per_s):
    return KalmanParams(gyro_noise_dps=WAGYROMAG_GYRO_NOISE_DPS, bias_walk_dps_per_s=bias_walk_dps_per_s,
                        acc_noise_deg=acc_noise_deg)


#: Where the tuning of each rig method with parameters starts (its fields not
#: in the registry's ``tuned`` keep these values: the gyro noise, the cut-off,
#: the absent mount angle of the ``-no-mount`` variant).
TUNING_START = {
    "kf": _kp(5.0, 0.1),
    "gated-kf": GatedKalmanParams(gyro_noise_dps=WAGYROMAG_GYRO_NOISE_DPS, bias_walk_dps_per_s=0.1,
                                  calm_acc_noise_deg=5.0, intense_acc_noise_deg=20.0),
    "smoother": _kp(5.0, 0.1),
    "lever-rts-smoother": LeverSmootherParams(_kp(5.0, 0.1), lever_x_m=0.05, lever_z_m=0.3, acc_mount_offset_deg=1.0,
                                              cutoff_hz=WAGYROMAG_LEVER_CUTOFF_HZ),
    "lever-rts-smoother-no-mount": LeverSmootherParams(_kp(5.0, 0.1), lever_x_m=0.05, lever_z_m=0.3,
                                                       acc_mount_offset_deg=0.0, cutoff_hz=WAGYROMAG_LEVER_CUTOFF_HZ),
    "vqf-offline-6d": VqfParams(tau_acc_s=3.0),
    "vqf-offline-6d-mount": VqfParams(tau_acc_s=3.0, acc_mount_offset_deg=1.0),
}
#: The lab's filters, optimised on each scored trial (docs/qualisys.md, "The lab's parameter optimisation"),
#: from the lab's own values (docs/lab-orientation.md, "The lab's parameter values"); the benchmark prints
#: them as ``NAME-optimised-per-trial``.
LAB_START = {
    "lab-kf": LAB_LEG_KF,
    "lab-gated-kf": LabGatedKalmanParams(LAB_GATED_CALM.alpha, LAB_GATED_CALM.beta, LAB_GATED_INTENSE.alpha,
                                         LAB_GATED_INTENSE.beta),
}


def tune_all(trials, score, methods=None):
    """Tune every rig method with frozen parameters on ``trials``; yield ``(name, params, TuningResult)``.

    Parameters
    ----------
    trials : list of WagyromagTrial
        The training trials (:func:`gaitwatch_lib.datasets.wagyromag.load_wagyromag_trials`).
    score : callable
        ``score(trial, method, params) -> float``, the RMSE (deg) of
        ``method`` with ``params`` on one trial; the benchmark's
        :func:`gaitwatch_lib.benchmarks.wagyromag.trial_score`.
    methods : collection of str, optional
        Those of :data:`~gaitwatch_lib.orientation.rig_methods.TUNED` to
        tune (default all), tuned in the order of ``TUNED``.

    Yields
    ------
    name : str
    params : parameter object
        The tuned parameters (the held fields as in :data:`TUNING_START`).
    result : TuningResult
        Its ``params`` hold the tuned fields only; ``per_trial`` in the
        order of ``trials``.

    Notes
    -----
    Each from :data:`TUNING_START`, over the registry's ``tuned`` fields
    (``linear`` ones linearly, the rest in log space), by
    :func:`gaitwatch_lib.tuning.search.tune_method` with its default
    number of evaluations. One method at a time, so that a caller can print
    each as it is done.
    """
    for name in TUNED:
        if methods and name not in methods:
            continue
        params, res = tune_method(registered(name, RIG), TUNING_START[name], lambda t, p, n=name: score(t, n, p),
                                  trials)
        yield name, params, res


def params_file(tuned, train_names, command: str, date: str | None = None) -> str:
    """The text of ``wagyromag.toml`` from :func:`tune_all`'s results (every method of ``TUNED``).

    Parameters
    ----------
    tuned : iterable of (str, parameter object, TuningResult)
        :func:`tune_all`'s tuples.
    train_names : sequence of str
        The training trials (``"01"`` ...).
    command : str
        The command line that tuned them.
    date : str, optional
        ISO date; default today (as
        :func:`~gaitwatch_lib.tuning.search.tuned_params_text`).

    Returns
    -------
    str
        The file's text (:func:`gaitwatch_lib.orientation.params.write_params_file` writes it).

    Raises
    ------
    ValueError
        A method of ``TUNED`` missing from ``tuned``
        (:func:`~gaitwatch_lib.tuning.search.tuned_params_text`).
    """
    tuned = list(tuned)
    training = (f"trials {', '.join(train_names)} of the lab's Wagyromag pitch rig (pitch_fast_slow_NN.CSV); "
                f"the other trials were not used")
    comment = ("Frozen parameters of the Wagyromag rig's methods "
               "(gaitwatch_lib.orientation.rig_methods.FROZEN_PARAMS),\n"
               "read when the library is imported. Tuned by gaitwatch_lib.tuning.search.tune_method on the training\n"
               "trials of [source] only; training_mean_rmse_deg: each method's mean RMSE on them (deg).\n"
               "Do not edit by hand: re-run the command (add --overwrite to replace this file).")
    return tuned_params_text("wagyromag", training, command, {n: p for n, p, _r in tuned},
                             {n: r.mean for n, _p, r in tuned}, TUNED, comment, date)


__all__ = ["TRAIN_DEFAULT", "WAGYROMAG_GYRO_NOISE_DPS", "WAGYROMAG_LEVER_CUTOFF_HZ", "TUNING_START", "LAB_START",
           "tune_all", "params_file"]
