"""Pitch of a thigh or shank from its GaitWatch unit, by every method the project compares.

A leg unit measures the rate about its Y axis and the accelerometer along X
and Z (:mod:`gaitwatch_lib.conventions`: X forward, Z down along the segment,
pitch 0 upright and positive with the distal end forward). Every method takes
the same inputs and returns the pitch in degrees on the recording's time axis,
so that the validation compares like with like; :func:`leg_pitch` runs one by
name (the estimators are in :mod:`gaitwatch_lib.orientation.leg_estimators`,
the registry in :mod:`gaitwatch_lib.orientation.methods`):

=================  =====================================================
method             what it is
=================  =====================================================
``acc``            accelerometer only, eq. 4.3 (``atan2(-a_x, a_z)``)
``gyro``           trapezoidal integration of the rate, eq. 4.1, started
                   at the accelerometer angle of the first 0.1 s
``lab-kf``         the lab's fixed 2-state KF (alpha 1000, beta 0.001)
``kf``             the manual's 2-state KF, physical noise parameters,
                   bias started from the initial quiet standing
``gated-kf``       the KF with calm/intense parameters switched by the
                   FSD intensity detector (docs/lab-orientation.md,
                   "Motion-intensity detectors FSD and LTSD")
``smoother``       offline: RTS smoother with an observation noise that
                   grows with the deviation of ``|a|`` from 1 g, saturated
                   samples not trusted
``inertial``       offline: gyro integration (bias from the initial
                   standing) corrected by the accelerometer low-passed in
                   the navigation frame, where the motion averages out;
                   with the trunk's vertical rate, the turns' leak into
                   the rate removed (``vertical_rate_dps``)
``mekf``           the project's quaternion filter (offline), on the
                   unit's axes with the missing ones set to zero
``vqf``            vqf offline (peer), same inputs
=================  =====================================================

Frozen parameters (:data:`FROZEN_PARAMS`; :data:`LEG_KF`, :data:`LEG_GATED`,
:data:`LEG_SMOOTHER`, :data:`LEG_INERTIAL`, :data:`LEG_MEKF`) are the
library's defaults: they are read at import from
``gaitwatch_lib/params/legs.toml`` (:data:`LEGS_FILE_METHODS`), which names
the data they were chosen on (a simulated TRAINING study of seed 1, never
the default study or any trial the reports score) and the command that
tuned them (``gaitwatch tune legs``: ``mekf`` only its accelerometer noise
density, its ``clipped_excess_g`` chosen by comparison on the same study);
``lab-kf`` takes the lab's own values
(:data:`~gaitwatch_lib.orientation.pitch.lab.LAB_LEG_KF`). The gyro noise of
the 2-state filters is held at 2 deg/s (only the ratios of the noises act).

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.orientation.leg_pitch import leg_pitch
>>> acc = np.tile([-0.5, 0.75 ** 0.5], (400, 1))          # 30 deg, at rest
>>> print(round(float(leg_pitch("kf", np.zeros(400), acc, 200.0)[-1]), 3))
30.0
"""

from __future__ import annotations

from types import MappingProxyType

from gaitwatch_lib.orientation.leg_estimators import (INERTIAL_ITERATIONS, LEG_FSD_THRESHOLD_DB, PreparedInputs,
    initial_bias_dps, intensity_mask, pitch_acc, pitch_gated_kf, pitch_gated_kf_prepared, pitch_gyro, pitch_inertial,
    pitch_inertial_prepared, pitch_kf, pitch_kf_prepared, pitch_lab_kf, pitch_mekf, pitch_smoother,
    pitch_smoother_prepared, pitch_vqf, prepare_inputs, smoother_obs_noise_deg)
from gaitwatch_lib.orientation.methods import LEG, load_params, method as registered, names, tuned_methods
from gaitwatch_lib.orientation.params import PARAMS_DIR, InertialParams, SmootherParams
from gaitwatch_lib.orientation.pitch.kalman import GatedKalmanParams, KalmanParams
from gaitwatch_lib.orientation.pitch.lab import LAB_LEG_KF
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams

__all__ = [
    "METHODS", "TURN_COMPENSATED", "FROZEN_PARAMS", "LEGS_PARAMS_FILE", "LEGS_FILE_METHODS", "LEG_KF", "LEG_GATED",
    "LEG_SMOOTHER",
    "LEG_INERTIAL", "LEG_MEKF", "leg_pitch", "leg_pitch_prepared", "prepare_inputs", "PreparedInputs",
    "PREPARED_METHODS", "KalmanParams", "GatedKalmanParams", "SmootherParams", "InertialParams",
    "MekfParams",
    "pitch_acc", "pitch_gyro", "pitch_lab_kf", "pitch_kf", "pitch_gated_kf", "pitch_smoother", "pitch_inertial",
    "pitch_mekf", "pitch_vqf", "initial_bias_dps", "intensity_mask", "smoother_obs_noise_deg",
    "LEG_FSD_THRESHOLD_DB", "INERTIAL_ITERATIONS",
]

#: The leg methods, in the order the reports show them.
METHODS = names(LEG)
#: Methods that take the trunk's vertical rate (``vertical_rate_dps``) and remove the turns' leak with it.
TURN_COMPENSATED = ("inertial",)
#: The file of the tuned leg parameters.
LEGS_PARAMS_FILE = PARAMS_DIR / "legs.toml"
#: The methods whose frozen parameters ``legs.toml`` holds: the tuned ones, then the others with
#: parameters but ``lab-kf`` (the lab's own values): ``mekf``, chosen on the same training study
#: but not by the search.
LEGS_FILE_METHODS = tuned_methods(LEG) + tuple(
    n for n in METHODS if registered(n, LEG).params_class is not None and not registered(n, LEG).tuned
    and n != "lab-kf")
#: ``legs.toml`` as read (its ``source`` names the training data, the command and the date).
LEGS_PARAMS = load_params(LEGS_PARAMS_FILE, LEG, LEGS_FILE_METHODS)
#: Method -> its frozen parameter object (methods without parameters are absent).
FROZEN_PARAMS = MappingProxyType({name: ({"lab-kf": LAB_LEG_KF} | LEGS_PARAMS.params)[name]
                                  for name in METHODS if registered(name, LEG).params_class is not None})
LEG_KF: KalmanParams = FROZEN_PARAMS["kf"]
LEG_GATED: GatedKalmanParams = FROZEN_PARAMS["gated-kf"]
LEG_SMOOTHER: SmootherParams = FROZEN_PARAMS["smoother"]
LEG_INERTIAL: InertialParams = FROZEN_PARAMS["inertial"]
LEG_MEKF: MekfParams = FROZEN_PARAMS["mekf"]
#: Method -> its estimator on prepared inputs (:func:`~gaitwatch_lib.orientation.leg_estimators.prepare_inputs`),
#: bit-identical to the registry's function: the tuned methods, which a search runs many times on the same inputs.
PREPARED_METHODS = MappingProxyType({"kf": pitch_kf_prepared, "gated-kf": pitch_gated_kf_prepared,
                                     "smoother": pitch_smoother_prepared, "inertial": pitch_inertial_prepared})


def leg_pitch(method: str, gyro_y_dps, acc_xz_g, fs_hz, saturated=None, params=None, vertical_rate_dps=None):
    """Pitch of a leg segment by ``method`` (one of :data:`METHODS`), degrees.

    Parameters
    ----------
    method : str
        A leg method of the registry (:data:`METHODS`).
    gyro_y_dps : array_like, shape (n,)
        Rate about the unit's Y axis (deg/s), see :mod:`gaitwatch_lib.conventions`.
    acc_xz_g : array_like, shape (n, 2)
        Gravity-positive accelerometer X and Z (g).
    fs_hz : float
        Sampling rate (Hz), > 0.
    saturated : array_like of bool, shape (n,), optional
        Samples where the accelerometer is saturated (not trusted).
    params : parameter object, optional
        Of the method's class (:mod:`gaitwatch_lib.orientation.methods`);
        default its :data:`FROZEN_PARAMS`. Methods without parameters take none.
    vertical_rate_dps : array_like, shape (n,), optional
        The trunk's rate about the vertical (deg/s), where the trunk unit
        recorded: the methods of :data:`TURN_COMPENSATED` remove the turns' leak
        into the rate with it (:mod:`gaitwatch_lib.orientation.pitch.turn_crosstalk`);
        the others do not use it.

    Returns
    -------
    ndarray, shape (n,)
        Pitch (deg).

    Raises
    ------
    ValueError
        An unknown method, parameters of the wrong class, or bad inputs
        (naming the argument).
    """
    try:
        m = registered(method, LEG)
    except KeyError:
        raise ValueError(f"method={method!r}: must be one of {list(METHODS)}") from None
    if m.params_class is None:
        m.check_params(params)
        return m.function(gyro_y_dps, acc_xz_g, fs_hz, saturated=saturated)
    p = FROZEN_PARAMS[method] if params is None else m.check_params(params)
    if method in TURN_COMPENSATED:
        return m.function(gyro_y_dps, acc_xz_g, fs_hz, saturated=saturated, params=p,
                          vertical_rate_dps=vertical_rate_dps)
    return m.function(gyro_y_dps, acc_xz_g, fs_hz, saturated=saturated, params=p)


def leg_pitch_prepared(method: str, prepared: PreparedInputs, params=None):
    """:func:`leg_pitch` on a segment's prepared inputs: the same pitch, bit for bit (deg).

    For running a method many times on the same segment with other
    parameters (a tuning): what does not depend on the parameters is
    computed once, in ``prepared``.

    Parameters
    ----------
    method : str
        A leg method of the registry (:data:`METHODS`); those of
        :data:`PREPARED_METHODS` use ``prepared``'s kept values, the others run
        as :func:`leg_pitch` on its inputs.
    prepared : PreparedInputs
        From :func:`~gaitwatch_lib.orientation.leg_estimators.prepare_inputs`
        (the rate, accelerometer, sampling rate and saturated samples).
    params : parameter object, optional
        As :func:`leg_pitch`.

    Returns
    -------
    ndarray, shape (n,)
        Pitch (deg), equal (``np.array_equal``) to :func:`leg_pitch` on the same inputs.

    Raises
    ------
    ValueError
        As :func:`leg_pitch`; ``prepared`` not a :class:`PreparedInputs`.
    """
    if not isinstance(prepared, PreparedInputs):
        raise ValueError(f"prepared must be a PreparedInputs (prepare_inputs), got {type(prepared).__name__}")
    function = PREPARED_METHODS.get(method)
    if function is None:
        return leg_pitch(method, prepared.gyro_y_dps, prepared.acc_xz_g, prepared.fs_hz,
                         saturated=prepared.saturated, params=params, vertical_rate_dps=prepared.vertical_rate_dps)
    m = registered(method, LEG)
    p = FROZEN_PARAMS[method] if params is None else m.check_params(params)
    return function(prepared, params=p)
