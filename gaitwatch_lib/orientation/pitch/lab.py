"""The lab's own 2-state pitch filters, kept for comparison with the project's.

What the lab's MATLAB code did: the filter of manual section 4.1.3.2
(state eq. 4.19, prediction eq. 4.36 and 4.31, update eq. 4.32-4.34), with
the noise not given in physical units but scaled from the recording's own
variances by two numbers, ``alpha`` and ``beta`` (:class:`LabKalmanParams`),
and a gated variant that switches between two such pairs
(:class:`LabGatedKalmanParams`) with a motion-intensity mask
(:mod:`gaitwatch_lib.orientation.pitch.intensity`).
The project's filters with physical noise parameters are in
:mod:`gaitwatch_lib.orientation.pitch.kalman`; these run through the same
numba kernels, so the two families differ only in how Q and R are chosen.
Angles and rates follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

from dataclasses import dataclass

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.pitch.kalman import PitchEstimate, _initial_state, _nanvar, _run, _signals


@dataclass(frozen=True)
class LabKalmanParams:
    """The lab's two scale factors of the pitch filter's noise.

    Attributes
    ----------
    alpha : float
        Observation scale (dimensionless), > 0: ``R = alpha * var(z)``, with
        ``z`` the accelerometer angle (deg^2). The manual defines R as the
        variance of the accelerometer angle (section 4.1.3.2, step 3); the
        lab's code multiplies it by ``alpha``.
    beta : float
        Process scale (dimensionless), > 0:
        ``Q = beta * diag(var(w), var(z))``, with ``w`` the measured rate. The
        manual's eq. 4.35 puts the variances of the angle and of the rate on
        the diagonal, in that order; the lab's code puts the rate's first (its
        ``(deg/s)^2`` then stand for the angle's deg^2 per step) and multiplies
        both by ``beta``.

    Raises
    ------
    ValueError
        If ``alpha`` or ``beta`` is not a finite positive number (naming it).

    Notes
    -----
    Both are stored as floats (an int or a NumPy scalar is converted when
    the object is made). Only ``beta / alpha`` and the data's variances
    shape the filter once it has converged (the initial covariance is the
    identity, which ``alpha`` and ``beta`` do not scale). In physical terms
    (:class:`~gaitwatch_lib.orientation.pitch.kalman.KalmanParams`, with
    :math:`\\Delta t = 1/f_s`):

    .. math::
        \\sigma_\\omega = \\sqrt{\\beta\\,\\mathrm{var}(w)} / \\Delta t,\\quad
        \\sigma_b = \\sqrt{\\beta\\,\\mathrm{var}(z)} / \\Delta t,\\quad
        \\sigma_a = \\sqrt{\\alpha\\,\\mathrm{var}(z)}

    Examples
    --------
    >>> from gaitwatch_lib.orientation.pitch.lab import LabKalmanParams
    >>> p = LabKalmanParams(alpha=1000, beta=0.001)
    >>> print(p.alpha, [round(v, 6) for v in p.noise(4.0, 9.0)])   # Q[0, 0], Q[1, 1], R
    1000.0 [0.004, 0.009, 9000.0]
    """

    alpha: float
    beta: float

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive)

    def noise(self, var_gyro: float, var_acc: float) -> tuple[float, float, float]:
        """``(Q[0, 0], Q[1, 1], R)`` from the variances of the rate ((deg/s)^2) and of the angle (deg^2)."""
        return self.beta * var_gyro, self.beta * var_acc, self.alpha * var_acc


@dataclass(frozen=True)
class LabGatedKalmanParams:
    """The lab's gated filter: two ``(alpha, beta)`` pairs, calm and intense (docs/lab-orientation.md, "The gated Kalman filter").

    The parameters of :func:`lab_gated_kalman_pitch`.

    Attributes
    ----------
    alpha_calm, beta_calm : float
        The calm samples' pair (each > 0), see :class:`LabKalmanParams`.
    alpha_intense, beta_intense : float
        The intense samples' pair (each > 0).

    Raises
    ------
    ValueError
        If a value is not a finite positive number (naming the class and field).

    Notes
    -----
    Every value is stored as a float.

    Examples
    --------
    >>> from gaitwatch_lib.orientation.pitch.lab import LabGatedKalmanParams
    >>> print(LabGatedKalmanParams(100, 0.001, 10000.0, 1e-5).calm)
    LabKalmanParams(alpha=100.0, beta=0.001)
    """

    alpha_calm: float
    beta_calm: float
    alpha_intense: float
    beta_intense: float

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive)

    @property
    def calm(self) -> LabKalmanParams:
        """The calm samples' :class:`LabKalmanParams`."""
        return LabKalmanParams(self.alpha_calm, self.beta_calm)

    @property
    def intense(self) -> LabKalmanParams:
        """The intense samples' :class:`LabKalmanParams`."""
        return LabKalmanParams(self.alpha_intense, self.beta_intense)


#: The lab's fixed leg parameters (docs/lab-orientation.md, "The lab's parameter values").
LAB_LEG_KF = LabKalmanParams(alpha=1000.0, beta=0.001)
#: The lab's default gating sets, calm and intense (docs/lab-orientation.md, "The lab's parameter values").
LAB_GATED_CALM = LabKalmanParams(alpha=100.0, beta=0.001)
LAB_GATED_INTENSE = LabKalmanParams(alpha=10000.0, beta=1e-5)
#: The same two sets as the one parameter object of :func:`lab_gated_kalman_pitch` (its default).
LAB_GATED = LabGatedKalmanParams(LAB_GATED_CALM.alpha, LAB_GATED_CALM.beta, LAB_GATED_INTENSE.alpha,
                                 LAB_GATED_INTENSE.beta)


def _lab_variances(w, z):
    vg = float(_nanvar(w))
    va = float(_nanvar(z))
    if not (vg > 0 and va > 0):
        raise ValueError(f"gyro_dps and acc_pitch_deg must vary (their variances scale Q and R), got "
                         f"variances {vg!r} (deg/s)^2 and {va!r} deg^2")
    return vg, va


def lab_kalman_pitch(gyro_dps, acc_pitch_deg, fs_hz, params: LabKalmanParams, *,
                     obs_valid=None) -> PitchEstimate:
    """The lab's 2-state Kalman filter with its ``(alpha, beta)`` parametrisation (docs/lab-orientation.md, "The lab's 2-state Kalman filter").

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz
        As in :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`.
    params : LabKalmanParams
        ``alpha`` and ``beta`` (e.g. :data:`LAB_LEG_KF`, the lab's legs).
    obs_valid : array_like of bool, shape (n,), optional
        As in :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`.

    Returns
    -------
    PitchEstimate
        As :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch` returns it.

    Raises
    ------
    ValueError
        As :func:`~gaitwatch_lib.orientation.pitch.kalman.kalman_pitch`; if
        ``params`` is not a :class:`LabKalmanParams`; if the rate or the
        angle does not vary (their variances scale Q and R).

    Notes
    -----
    As the lab ran it: ``Q = beta diag(var(w), var(z))`` (the order of the
    lab's code; the manual's eq. 4.35 writes the angle variance first),
    ``R = alpha var(z)``, ``P0 = I``, the state started at the first
    accelerometer angle; only ``beta / alpha`` and the data's variances
    matter. Defects of the lab's code NOT copied: its loop skipped the last
    sample (here every sample has an estimate); it started the bias at the
    first gyro sample (here at 0, since a first sample taken in motion is
    not a bias); its variances were taken with NaNs propagating (here
    ``nanvar``).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.lab import LAB_LEG_KF, lab_kalman_pitch
    >>> t = np.arange(1000) / 100.0
    >>> est = lab_kalman_pitch(10 * np.cos(t), 10 * np.sin(t), 100.0, LAB_LEG_KF)
    >>> print(est.pitch_deg.shape)
    (1000,)
    """
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    params = _checks.instance("params", params, LabKalmanParams)
    w, z, valid = _signals(gyro_dps, acc_pitch_deg, obs_valid)
    qr = params.noise(*_lab_variances(w, z))
    x0, b0 = _initial_state(z, valid, None, 0.0)
    return _run(w, z, valid, fs, x0, b0, 1.0, 1.0, [qr])


def lab_gated_kalman_pitch(gyro_dps, acc_pitch_deg, fs_hz, intense, params: LabGatedKalmanParams = LAB_GATED, *,
                           obs_valid=None) -> PitchEstimate:
    """The lab's gated Kalman filter: :func:`lab_kalman_pitch` with ``(alpha, beta)`` switched by a mask.

    Parameters
    ----------
    gyro_dps, acc_pitch_deg, fs_hz
        As in :func:`lab_kalman_pitch`.
    intense : array_like of bool, shape (n,)
        True where motion is intense (e.g. the mask of
        :func:`gaitwatch_lib.orientation.pitch.intensity.fsd_intensity`).
    params : LabGatedKalmanParams, default :data:`LAB_GATED`
        ``params.calm`` (``alpha``, ``beta``) where ``intense`` is False,
        ``params.intense`` where it is True; default the lab's (100, 0.001)
        and (10000, 1e-5).
    obs_valid : array_like of bool, shape (n,), optional
        As in :func:`lab_kalman_pitch`.

    Returns
    -------
    PitchEstimate

    Raises
    ------
    ValueError
        As :func:`lab_kalman_pitch`; ``params`` not a
        :class:`LabGatedKalmanParams`, ``intense`` not a boolean array of
        the signals' shape.

    Notes
    -----
    At sample k, Q and R are those of :func:`lab_kalman_pitch` with
    ``params.intense`` if ``intense[k]`` else with ``params.calm``; both
    sets scale the variances of the whole recording.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.lab import lab_gated_kalman_pitch
    >>> t = np.arange(2000) / 100.0
    >>> hot = t >= 10.0
    >>> est = lab_gated_kalman_pitch(10 * np.cos(t), 10 * np.sin(t), 100.0, hot)
    >>> print(bool(est.gain[1500:, 0].mean() < est.gain[500:1000, 0].mean()))   # trusts z less
    True
    """
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    params = _checks.instance("params", params, LabGatedKalmanParams)
    calm, hot = params.calm, params.intense
    w, z, valid = _signals(gyro_dps, acc_pitch_deg, obs_valid)
    m = _checks.bool_mask("intense", intense, w.shape)
    v = _lab_variances(w, z)
    sets = [calm.noise(*v), hot.noise(*v)]
    x0, b0 = _initial_state(z, valid, None, 0.0)
    return _run(w, z, valid, fs, x0, b0, 1.0, 1.0, sets, sel=m)
