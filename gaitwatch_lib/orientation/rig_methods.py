r"""The pitch rig's methods by name, with their frozen parameters (the lab's Wagyromag rig).

The rig methods of the registry (:mod:`gaitwatch_lib.orientation.methods`,
``needs="rig"``; the functions in :mod:`gaitwatch_lib.orientation.rig_pitch`)
run by name on a :class:`~gaitwatch_lib.orientation.rig_pitch.RigSignals`
(:func:`estimate_rig_pitch`; a Wagyromag trial gives its own as
:attr:`gaitwatch_lib.datasets.wagyromag.WagyromagTrial.signals`: the
pitch-rate gyro, the accelerometer and the lab's FSD mask on ``|a|`` at
6 dB). Their parameters are :data:`FROZEN_PARAMS`, read at import from
``gaitwatch_lib/params/wagyromag.toml``, which
:func:`gaitwatch_lib.tuning.search.tune_method` produced on trials 01-08
only, from :data:`gaitwatch_lib.tuning.rig.TUNING_START` (command:
``gaitwatch tune wagyromag DIR --write``). The 2-state filters use the
physical :class:`~gaitwatch_lib.orientation.pitch.kalman.KalmanParams` with
the gyro noise held at the quantisation noise of the rig's gyro
(:data:`gaitwatch_lib.tuning.rig.WAGYROMAG_GYRO_NOISE_DPS`), so only the
accelerometer noise and the bias walk are tuned.

- ``acc-only``: the lab's accelerometer angle; ``gyro-integration``:
  trapezoid integration from the first accelerometer angle.
- ``kf``, ``gated-kf`` (the lab's FSD mask on ``|a|`` at 6 dB, its own
  accelerometer noise when intense), ``smoother``: manual section 4.1.3
  and its offline RTS smoother.
- ``lever-rts-smoother``, the best offline method on the rig: the sensor sits
  ``(lever_x_m, lever_z_m)`` from the rig's axis, so the accelerometer also
  measures the tangential and centripetal acceleration of the rotation,
  :math:`\dot\omega \times p + \omega \times (\omega \times p)`, which
  the rate gyro gives (:func:`~gaitwatch_lib.orientation.rig_pitch.lever_compensated_acc_g`;
  the lab's 10-state EKF removes modelled motion acceleration the same way). The
  compensated accelerometer angle, plus the accelerometer's mounting angle on the rig
  arm relative to the potentiometer's zero (``acc_mount_offset_deg``, one
  constant for the rig, about 1.6 deg), is the observation of the RTS
  smoother. Five constants, all physical: two noise levels, two lever-arm
  coordinates (fitted: about 2 cm and 30 cm, the same within a few mm when
  fitted per trial), one mounting angle (the same within 0.2 deg per trial).
  ``lever-rts-smoother-no-mount`` leaves the mounting angle out.
- ``vqf-offline-6d``: vqf's offline 6D filter (``tauAcc`` tuned);
  ``vqf-offline-6d-mount`` gets the same mounting-angle constant as ours
  (tuned with ``tauAcc``), so that the two are compared on equal terms.
- :data:`PER_TRIAL`: the lab's KF and gated KF, without frozen parameters:
  the Wagyromag benchmark optimises their ``(alpha, beta)`` on each scored
  trial (optimistic by construction) from
  :data:`gaitwatch_lib.tuning.rig.LAB_START`.

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.orientation.rig_methods import estimate_rig_pitch
>>> from gaitwatch_lib.orientation.rig_pitch import RigSignals
>>> n = 400                                              # 10 s at 40 Hz, at rest at 60 deg
>>> acc = np.tile([-0.5, 0.0, 0.75 ** 0.5], (n, 1))
>>> sig = RigSignals(fs_hz=40.0, pitch_rate_dps=np.zeros(n), acc_pitch_deg=np.full(n, 60.0),
...                  gyro_dps=np.zeros((n, 3)), acc_g=acc, gravity_ms2=9.81, intense=np.zeros(n, bool))
>>> print(round(float(estimate_rig_pitch("kf", sig)[-1]), 3))
60.0
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.orientation.methods import RIG, load_params, method as registered, names, tuned_methods
from gaitwatch_lib.orientation.params import PARAMS_DIR
from gaitwatch_lib.orientation.rig_pitch import RigSignals

#: The rig methods, in the order the benchmark prints them.
METHODS = names(RIG)
#: The lab's rig methods: no frozen parameters, optimised on each scored trial.
PER_TRIAL = ("lab-kf", "lab-gated-kf")
#: The rig methods with frozen parameters (tuned on trials 01-08).
TUNED = tuple(n for n in tuned_methods(RIG) if n not in PER_TRIAL)
#: The file of the frozen parameters.
WAGYROMAG_PARAMS_FILE = PARAMS_DIR / "wagyromag.toml"
#: ``wagyromag.toml`` as read (its ``source`` names the training trials, the command and the date).
WAGYROMAG_PARAMS = load_params(WAGYROMAG_PARAMS_FILE, RIG, TUNED)
#: Method -> frozen parameter object, tuned on trials 01-08 ONLY (trials 09-16 never used).
FROZEN_PARAMS = WAGYROMAG_PARAMS.params


def estimate_rig_pitch(method: str, signals: RigSignals, params=None) -> np.ndarray:
    """Rig angle by one of the registry's rig methods.

    Parameters
    ----------
    method : str
        A rig method of :mod:`gaitwatch_lib.orientation.methods` (:data:`METHODS`;
        see the module docstring).
    signals : RigSignals
        The rig's signals (a Wagyromag trial's ``signals``).
    params : parameter object, optional
        Of the method's class; default its :data:`FROZEN_PARAMS` (tuned on
        trials 01-08). Required for the lab's methods (:data:`PER_TRIAL`);
        methods without parameters take none.

    Returns
    -------
    ndarray, shape (n,)
        Rig angle in degrees (its relation to :mod:`gaitwatch_lib.conventions`
        is in :mod:`gaitwatch_lib.datasets.wagyromag`).

    Raises
    ------
    KeyError
        Unknown method (listing the known ones).
    ValueError
        Missing parameters, or parameters of another class.
    """
    m = registered(method, RIG)
    if m.params_class is None:
        m.check_params(params)
        return m.function(signals)
    if params is None:
        if method in PER_TRIAL:
            raise ValueError(f"{method} needs params (it is optimised per trial)")
        if method not in FROZEN_PARAMS:
            raise ValueError(f"no frozen parameters for {method} in {WAGYROMAG_PARAMS_FILE}; run the tuning "
                             f"(gaitwatch tune wagyromag DIR --write)")
        params = FROZEN_PARAMS[method]
    return m.function(signals, m.check_params(params))
