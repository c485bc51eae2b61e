"""The project's best 6D orientation filter: a velocity-aided multiplicative EKF (MEKF).

Not in the manual: an error-state EKF with gyro-bias estimation, a horizontal
mean-velocity state (overground walking), rest and stance detection with
zero-velocity updates, in which the accelerometer corrects the tilt through
the navigation-frame velocity it implies (robust to motion acceleration);
``offline=True`` adds a Rauch-Tung-Striebel smoother over the whole
recording.

- :class:`MekfParams`: its physical parameters (where each default comes from);
- :func:`mekf_orientation`: the filter (numba kernels in
  :mod:`~gaitwatch_lib.orientation.quaternion._mekf_kernels`), the ``"mekf"``
  and ``"mekf-offline"`` entries of
  :data:`~gaitwatch_lib.orientation.quaternion.registry.QUATERNION_FILTERS`.

The readable reference is
:func:`~gaitwatch_lib.orientation.quaternion.mekf_reference.mekf_orientation_reference`.
Quaternions follow :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.orientation.quaternion._inputs import prepare, valid_rows
from gaitwatch_lib.orientation.quaternion._kernel_math import DEG
from gaitwatch_lib.orientation.quaternion._mekf_kernels import G0, STORE_WIDTH, MekfCoefficients, vmekf_kernel
from gaitwatch_lib.orientation.quaternion.gyro import initial_quat

__all__ = ["MekfParams", "mekf_orientation"]


@dataclass(frozen=True)
class MekfParams:
    """Physical parameters of :func:`mekf_orientation`; none was fitted to the benchmark data.

    Attributes
    ----------
    gyro_noise_dps_rthz : float, default 0.01
        Gyro rate noise density, deg/s/sqrt(Hz) (> 0; MEMS data sheets:
        0.004-0.015).
    bias_rw_dps_rts : float, default 0.01
        Gyro bias random walk, deg/s/sqrt(s) (>= 0): the bias wanders about
        0.1 deg/s in 100 s, vqf's model of the bias in motion
        (``biasSigmaMotion`` 0.1 deg/s over ``biasForgettingTime`` 100 s) and
        the order of the warm-up drift of a body-worn MEMS gyroscope;
        0.002-0.01 was compared on the training study (seed 1), 0.01 was best.
    acc_noise_g_rthz : float, default 150e-6
        Accelerometer noise density, g/sqrt(Hz) (> 0; MEMS data sheets:
        100-300 ug/sqrt(Hz)).
    velocity_noise_ms_rts : float, default 0.1
        The sensor's velocity minus its horizontal mean ``u`` (below) is
        modelled as zero-mean white noise of this density, m/s*sqrt(s) (> 0).
        What matters is its density at the sub-Hz frequencies where the tilt
        is corrected: a body segment's excursion about its mean path is
        bounded (a leg's by about half a step, a hand-held unit's by the
        arm), so its velocity has little power there even when it reaches
        1-3 m/s within a stride; slow movement of about 0.07 m/s changing
        sign within a second gives ``0.07 * sqrt(2 * 1 s)`` = 0.1. 0.05-0.3
        was compared on the training study (seed 1), 0.1 was best.
    mean_velocity_rw_ms_rts : float, default 0.01
        Random walk of the horizontal mean velocity ``u`` (navigation frame),
        m/s/sqrt(s) (>= 0): a walking speed that wanders by about 0.1 m/s in
        100 s (steady overground walking; chosen among 0.005-0.05 on the
        project's training study, simulation seed 1). 0 with a tiny
        ``init_mean_velocity_ms`` gives back the zero-mean model of movement
        in place.
    init_mean_velocity_ms : float, default 1.0
        Initial standard deviation of ``u``, m/s (> 0; a recording may start
        during a walk of up to about 1.5 m/s).
    zupt_velocity_ms : float, default 0.02
        Standard deviation of the zero-velocity update, m/s (> 0; a foot in
        stance rolls at a few cm/s; Foxlin 2005, "Pedestrian tracking with
        shoe-mounted inertial sensors", uses 0.01 m/s).
    stance_gyro_dps, stance_acc_g, stance_min_s : float, default 50.0, 0.1, 0.05
        Stance detection (each >= 0), after Jimenez et al. 2009 ("A
        comparison of pedestrian dead-reckoning algorithms using a low-cost
        MEMS IMU", WISP): bias-corrected rate below 50 deg/s and ``|a|``
        within 0.1 g (1 m/s^2) of 1 g (their rate and magnitude conditions),
        here for at least 50 ms (a foot is flat for 0.2-0.6 s of each
        stride). ``stance_gyro_dps=0`` disables it. On a treadmill the stance
        foot moves with the belt, which the gate below is meant to catch (not
        verified on treadmill data).
    zupt_gate_sigma : float, default 3.0
        A stance zero-velocity update is skipped when the filter's velocity
        is more than this many standard deviations from zero on any axis
        (> 0; a chi-square gate, 99.7 %): a sensor that is merely turning
        slowly while moving (a thigh in stance, a hand-held unit) is not
        stopped.
    clipped_excess_g : float or None, default None
        Off by default (``saturated`` rows are not integrated). When the mask
        flags clipping only, a number (g, >= 0) is the standard deviation
        (per sample) of the kinematic acceleration a clipped reading misses,
        and the clipped reading is integrated into the velocity: it is a
        better estimate of an impact than none (integrating zero reads the
        impact's velocity change as a tilt). The impacts of walking exceed a
        2 g range by about 1 g for a few ms; on the training study (seed 1)
        1 g improved walking (fast walking 1.70 -> 1.32 deg) without loss on
        jumping (3 g favours jumping, 0.3 g walking). Not for a mask of
        garbage samples.
    update_hz : float, default 10.0
        Rate of the covariance propagation and of the measurement updates,
        Hz (> 0; the block transition is exact, only the process noise is
        lumped); the attitude and velocity are integrated at every sample.
        10 Hz is about 50 times the bandwidth of the tilt correction (time
        constant of seconds); on BROAD 10, 20 or 285 Hz give the same RMSE to
        0.001 deg.
    init_error_deg, init_bias_dps, init_velocity_ms : float, default 2.0, 0.5, 0.3
        Initial standard deviations (each > 0; ``init_bias_dps`` is vqf's
        ``biasSigmaInit``).
    rest_gyro_dps, rest_acc_g, rest_min_s, rest_tau_s : float, default 2.0, 0.05, 1.5, 0.5
        Rest detection, vqf's defaults (``restThGyr``, ``restThAcc`` =
        0.5 m/s^2, ``restMinT``, ``restFilterTau``); ``rest_min_s >= 0``, the
        others > 0.
    init_window_s : float, default 0.1
        Initial tilt from the mean accelerometer over this first window
        (s, >= 0; at least one sample).

    Raises
    ------
    ValueError
        If a value is out of range (the message names the field).

    Examples
    --------
    >>> c = MekfParams(update_hz=20.0).kernel_coefficients(100.0)
    >>> print(c.block, round(c.rest_alpha, 6))
    5 0.019608
    """

    gyro_noise_dps_rthz: float = 0.01
    bias_rw_dps_rts: float = 0.01
    acc_noise_g_rthz: float = 150e-6
    velocity_noise_ms_rts: float = 0.1
    mean_velocity_rw_ms_rts: float = 0.01
    init_mean_velocity_ms: float = 1.0
    zupt_velocity_ms: float = 0.02
    stance_gyro_dps: float = 50.0
    stance_acc_g: float = 0.1
    stance_min_s: float = 0.05
    zupt_gate_sigma: float = 3.0
    clipped_excess_g: float | None = None
    update_hz: float = 10.0
    init_error_deg: float = 2.0
    init_bias_dps: float = 0.5
    init_velocity_ms: float = 0.3
    rest_gyro_dps: float = 2.0
    rest_acc_g: float = 0.05
    rest_min_s: float = 1.5
    rest_tau_s: float = 0.5
    init_window_s: float = 0.1

    def __post_init__(self):
        _checks.store_checked(self, _checks.positive, "gyro_noise_dps_rthz", "acc_noise_g_rthz",
                    "velocity_noise_ms_rts", "update_hz", "init_error_deg", "init_bias_dps",
                    "init_velocity_ms", "rest_gyro_dps", "rest_acc_g", "rest_tau_s",
                    "zupt_velocity_ms", "zupt_gate_sigma", "init_mean_velocity_ms")
        _checks.store_checked(self, _checks.nonnegative, "bias_rw_dps_rts", "rest_min_s", "init_window_s",
                    "mean_velocity_rw_ms_rts", "stance_gyro_dps", "stance_acc_g", "stance_min_s")
        if self.clipped_excess_g is not None:
            _checks.store_checked(self, _checks.nonnegative, "clipped_excess_g")

    def kernel_coefficients(self, fs_hz: float) -> MekfCoefficients:
        """The kernel's coefficients (SI, per sample or per step) at ``fs_hz``."""
        dt = 1.0 / fs_hz
        sg = self.gyro_noise_dps_rthz * DEG
        return MekfCoefficients(
            dt=dt,
            block=max(1, int(round(fs_hz / self.update_hz))),
            var_att0=(self.init_error_deg * DEG) ** 2,
            var_bias0=(self.init_bias_dps * DEG) ** 2,
            var_vel0=self.init_velocity_ms ** 2,
            var_mean0=self.init_mean_velocity_ms ** 2,
            qth=sg * sg * dt,  # angle random walk per step (rad^2)
            qb=(self.bias_rw_dps_rts * DEG) ** 2 * dt,  # bias random walk per step ((rad/s)^2)
            qv=(G0 * self.acc_noise_g_rthz) ** 2 * dt,  # velocity random walk per step ((m/s)^2)
            qv_unknown=(G0 * dt) ** 2,  # an unusable acc sample: kinematic acc unknown to +-1 g
            # a clipped sample: what the clipping cut off (None: saturated samples not integrated)
            qv_clip=(G0 * dt * (self.clipped_excess_g or 0.0)) ** 2,
            qu=self.mean_velocity_rw_ms_rts ** 2 * dt,  # mean-velocity random walk per step ((m/s)^2)
            var_vel=self.velocity_noise_ms_rts ** 2 * fs_hz,  # per-sample variance of v = 0
            var_rest=sg * sg * fs_hz,  # per-sample gyro noise variance ((rad/s)^2)
            var_zupt=self.zupt_velocity_ms ** 2,
            gate2=self.zupt_gate_sigma ** 2,
            rest_th_gyr=self.rest_gyro_dps * DEG,
            rest_th_acc=self.rest_acc_g,
            rest_min_s=self.rest_min_s,
            rest_alpha=dt / (self.rest_tau_s + dt),
            still_th_gyr=self.stance_gyro_dps * DEG,
            still_th_acc=self.stance_acc_g,
            still_min_s=self.stance_min_s,
        )


def _clipped_acc(acc_g, acc, acc_ok, saturated):
    """Accelerometer rows the velocity integrates: the valid ones and the saturated (clipped)
    but finite, non-zero ones; the same arrays when nothing is saturated."""
    if saturated is None or not np.asarray(saturated).any():
        return acc, acc_ok
    raw = np.asarray(acc_g, dtype=float)
    clipped = np.asarray(saturated).astype(bool) & valid_rows(raw) & ~acc_ok
    use = acc_ok | clipped
    return np.ascontiguousarray(np.where(use[:, None], raw, 0.0)), np.ascontiguousarray(use)


def mekf_inputs(gyro_rps, acc_g, fs_hz, saturated, params):
    """Checked inputs of :func:`mekf_orientation` (shared with its reference).

    Returns ``(gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q0, coefficients)``:
    ``acc_int``, ``acc_int_ok`` are the rows the velocity integrates (see
    ``MekfParams.clipped_excess_g``).
    """
    gyr, acc, fs, _, gyr_ok, acc_ok, _ = prepare(gyro_rps, acc_g, fs_hz, None, saturated)
    coefficients = params.kernel_coefficients(fs)
    q0 = initial_quat(acc, acc_ok, fs, params.init_window_s)
    acc_int, acc_int_ok = _clipped_acc(acc_g, acc, acc_ok,
                                       saturated if params.clipped_excess_g is not None else None)
    return gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q0, coefficients


def mekf_orientation(gyro_rps, acc_g, fs_hz, offline=False, saturated=None, *,
                     params: MekfParams = MekfParams()):
    """The project's best 6D orientation filter: velocity-aided multiplicative EKF.

    Parameters
    ----------
    gyro_rps : array_like, shape (n, 3)
        Body-frame rate in rad/s (see :mod:`gaitwatch_lib.conventions`); NaN
        rows are zero rate with inflated process noise; n >= 2.
    acc_g : array_like, shape (n, 3)
        Gravity-positive accelerometer in g; NaN, all-zero and ``saturated``
        rows are not used (their kinematic acceleration is taken as unknown,
        +-1 g), except that with ``params.clipped_excess_g`` a saturated
        row's clipped reading is integrated into the velocity (it stays out
        of the rest and stance detection).
    fs_hz : float
        Sampling rate in Hz (> 0).
    offline : bool, default False
        ``True``: forward filter plus a Rauch-Tung-Striebel smoother over
        the whole recording (acausal; memory ``O(n)``: the predicted 11x11
        covariance packed, four 3x3 transition blocks and the nominal
        states per update, 123 floats, i.e. about 4.3 floats per sample at
        285 Hz with ``update_hz=10``).
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be trusted (saturated, i.e.
        clipped at its range, or otherwise bad).
    params : MekfParams, default MekfParams()
        Physical parameters (:class:`MekfParams`: defaults, and where they
        come from).

    Returns
    -------
    ndarray, shape (n, 4)
        Quaternions body -> navigation (z down); yaw is the integrated gyro
        (gravity does not observe it).

    Notes
    -----
    The accelerometer is not used as a direct tilt measurement (which
    mistakes every motion acceleration for tilt) but through the velocity
    it implies: with ``a`` gravity-positive, the kinematic acceleration is
    ``g (e_z - R a)`` (:mod:`gaitwatch_lib.conventions`), integrated into a
    navigation-frame velocity ``v``; a tilt error ``dtheta`` makes ``v``
    grow like ``g t dtheta`` while motion accelerations integrate to a
    bounded velocity, and the pseudo-measurement ``v = 0`` (noise density
    ``velocity_noise_ms_rts``) corrects the tilt: a second-order low-pass on
    the motion acceleration, like vqf's filtering of the accelerometer in an
    almost inertial frame, but inside a Kalman filter that also estimates
    the gyro bias. Nominal state ``q``, ``b`` (rad/s), ``v`` (m/s), ``u``
    (m/s, horizontal); error state ``[dtheta, db, dv, du]`` with
    ``q_true = q * exp(dtheta / 2)`` (body frame). Per sample
    ``q_k = q_{k-1} * exp((w_k - b) dt / 2)`` and
    ``v_k = v_{k-1} + g dt (e_z - R_k a_k)``, with the attitude ``R_k`` at the
    time of the sample ``a_k`` (exact for a pure rotation; ``R_{k-1} a_k``
    would read a rotation at ``w`` as a horizontal acceleration of
    ``g w dt``, 0.2 m/s^2 at 120 deg/s and 100 Hz), i.e.

    .. math:: F_k = \\begin{bmatrix} \\Delta R_k^T & -dt I & 0 \\\\ 0 & I & 0 \\\\
       g\\,dt\\,R_k [a_k\\times] \\Delta R_k^T & -g\\,dt^2 R_k [a_k\\times] & I
       \\end{bmatrix}

    (and the identity for ``du``), composed in closed form over blocks of
    ``fs / update_hz`` samples (``prod F_k = [[R_e^T R_s, -dt R_e^T sum R_j, 0],
    [0, I, 0], [g dt [c x] R_s, -g dt^2 sum [(R_j a_j) x] S_j, I]]`` with
    ``c = sum R_j a_j``, ``S_j = sum_{i<=j} R_i``); process noise
    ``diag(sigma_g^2, sigma_b^2, (g sigma_a)^2, sigma_u^2) dt`` per sample. At rest
    (gyro within ``rest_gyro_dps`` of its low-pass and the low-pass within
    ``rest_gyro_dps`` of zero, accelerometer within ``rest_acc_g`` of its
    low-pass, for ``rest_min_s``) the mean gyro of a block measures the bias
    and the velocity is zero (zero-velocity update, ``v = 0`` with standard
    deviation ``zupt_velocity_ms``); in a detected stance (see the
    parameters) the same zero-velocity update is made unless its innovation
    fails the ``zupt_gate_sigma`` gate.
    No gating of the accelerometer by ``| |a| - 1 g |`` is needed, and it
    was tried and rejected for the direct tilt measurement of a plain MEKF:
    it keeps the samples where ``|a|`` is close to 1 g, which are those
    whose motion acceleration is horizontal, exactly the ones that tilt a
    gravity measurement (on BROAD trial 10 it made the error worse). The
    velocity is modelled as its horizontal mean plus a zero-mean movement,
    ``v = [u_x, u_y, 0] + w``: the pseudo-measurement is ``v - [u, 0] = 0``,
    and ``u`` (navigation frame, 2 states, identity transition) follows a
    random walk of density ``mean_velocity_rw_ms_rts``. Overground walking
    then does not bias the tilt: a zero-mean-only model (``u = 0``) reads
    a steady walk at 1.2 m/s as a tilt of up to 1 deg for tens of seconds.
    The tilt stays observable because a tilt error makes the velocity grow
    like ``g t dtheta`` (about 0.17 m/s^2 per degree), which the slow random
    walk of ``u`` cannot follow, and through the zero-velocity updates. The
    full error state is ``[dtheta, db, dv, du]`` (11). The RTS smoother runs on the block states,
    ``dx_j^s = P_j F^T P_{j+1|j}^{-1} (x_{j+1}^s - x_{j+1|j})``, evaluated as
    ``F^{-1} (e - Q P_{j+1|j}^{-1} e)`` with ``e = x_{j+1}^s - x_{j+1|j}`` (the
    same, as ``P_{j+1|j} = F P_j F^T + Q``; it needs neither ``P_j`` nor a
    product with it, and ``F^{-1}`` is closed-form); between block
    ends the forward attitude is corrected by the smoothing correction
    (navigation frame), interpolated linearly from one block end to the next.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.conventions import quat_pitch_deg
    >>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))   # nose up 30 deg, at rest
    >>> q = mekf_orientation(np.zeros((300, 3)), acc, 100.0, offline=True)
    >>> print(round(float(quat_pitch_deg(q[-1])), 4))
    30.0
    """
    gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q0, c = mekf_inputs(
        gyro_rps, acc_g, fs_hz, saturated, params)
    n = gyr.shape[0]
    nb = (n - 1 + c.block - 1) // c.block + 1 if offline else 1  # blocks + the start
    # numpy-allocated (not numba-allocated) output and store: numpy asks the kernel for huge
    # pages for large arrays, which halves the cost of first touching them
    out = np.empty((n, 4))
    st = np.empty((nb, STORE_WIDTH))
    vmekf_kernel(gyr, gyr_ok, acc, acc_ok, acc_int, acc_int_ok, q0, c, bool(offline), out, st)
    return out
