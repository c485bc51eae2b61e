"""Body kinematics of the simulated subject: pelvis, two-link legs, trunk, arms.

Everything here is in the navigation frame ``n`` of :mod:`gaitwatch_lib.conventions`
(x forward = the walking direction, y right, z down; origin on the floor, so
the hip is at z of about -0.93 m) and sampled at the simulation rate
(:data:`FS_SIM_HZ`, 1 kHz). A segment's orientation is a rotation matrix
``R`` (body to navigation) with the segment's body Z axis pointing from the
proximal to the distal joint and X forward (conventions module), built as
``R = Rz(yaw) Ry(pitch) Rx(roll)``; its sagittal pitch (0 upright, positive
with the distal end forward) is :func:`sagittal_pitch_deg`.

Legs are two-link chains: ``knee = hip + R_thigh [0, 0, L_thigh]``,
``ankle = knee + R_shank [0, 0, L_shank]``. The motions drive them either
with joint-angle trajectories (gait, leg swing, freezing: hip flexion,
knee flexion, shank pitch = thigh pitch - knee flexion) or by inverse
kinematics of a prescribed hip and ankle path (jumping: feet on the floor,
ballistic flight, landing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.interpolate
import scipy.signal

#: Rate of the continuous-time simulation (Hz); sensors sample it down.
FS_SIM_HZ = 1000
G_MS2 = 9.80665
LEG_UNITS = ("left_thigh", "left_shank", "right_thigh", "right_shank")
ARM_UNITS = ("left_arm", "right_arm")
ALL_UNITS = LEG_UNITS + ARM_UNITS + ("trunk",)


# --------------------------------------------------------------------------
# rotations
# --------------------------------------------------------------------------

def rot_x(a):
    """Rotation matrices (..., 3, 3) about x by angles ``a`` (rad)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a):
    """Rotation matrices (..., 3, 3) about y by angles ``a`` (rad)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a):
    """Rotation matrices (..., 3, 3) about z by angles ``a`` (rad)."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rot_zyx(yaw_rad, pitch_rad, roll_rad):
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (body to navigation), shape (..., 3, 3)."""
    return rot_z(yaw_rad) @ rot_y(pitch_rad) @ rot_x(roll_rad)


def sagittal_pitch_deg(R):
    """Sagittal inclination of a segment, ``atan2(-R[2,0], R[2,2])`` in degrees, whatever the heading.

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Segment (or unit) orientation, body to navigation (nav z down).

    Returns
    -------
    ndarray, shape (...)
        0 upright, positive with the distal end forward: the project's
        segment pitch (:func:`gaitwatch_lib.conventions.segment_pitch_from_quat_deg`).

    Notes
    -----
    The third row of ``R`` is gravity's direction in the body frame, which a
    yaw ``Rz(psi)`` on the left does not change, so the pitch of
    ``Rz(psi) Ry(theta) Rx(phi)``, ``atan2(sin(theta), cos(theta) cos(phi))``,
    is the same for every heading ``psi`` (the inclination in the segment's
    own sagittal plane, not a projection on the navigation x-z plane).

    Examples
    --------
    >>> import numpy as np
    >>> R = rot_z(np.pi) @ rot_y(np.radians(20.0))  # a segment turned 180 deg, 20 deg forward
    >>> print(np.round(sagittal_pitch_deg(R), 6))
    20.0
    """
    R = np.asarray(R)
    return np.degrees(np.arctan2(-R[..., 2, 0], R[..., 2, 2]))


# --------------------------------------------------------------------------
# smooth random signals and helpers
# --------------------------------------------------------------------------

def smooth_noise(rng: np.random.Generator, n: int, fs_hz: float, corr_s: float) -> np.ndarray:
    """Zero-mean, unit-RMS Gaussian noise low-passed with time constant ``corr_s``.

    A 4th-order Butterworth low-pass at ``1 / (2 pi corr_s)`` Hz: steep
    enough that its second derivative (an acceleration, when the noise is a
    position or an angle) is smooth too.
    """
    white = rng.standard_normal(n + int(8 * corr_s * fs_hz) + 1)
    sos = scipy.signal.butter(4, 1.0 / (2 * np.pi * corr_s), fs=fs_hz, output="sos")
    y = scipy.signal.sosfilt(sos, white)[-n:]
    s = np.std(y)
    return (y - y.mean()) / (s if s > 0 else 1.0)


def smoothstep(x):
    """C2 ramp 0 -> 1 on [0, 1] (``6x^5 - 15x^4 + 10x^3``), clipped outside."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * x * (x * (6 * x - 15) + 10)


def window(t, t_on, t_off, ramp_s):
    """Smooth window: 0 before ``t_on``, 1 from ``t_on + ramp_s`` to ``t_off - ramp_s``, 0 after."""
    return smoothstep((t - t_on) / ramp_s) * (1.0 - smoothstep((t - (t_off - ramp_s)) / ramp_s))


def periodic_curve(keypoints):
    """Periodic cubic spline through ``(phase, value)`` keypoints on [0, 1)."""
    ph = np.array([k[0] for k in keypoints] + [1.0])
    v = np.array([k[1] for k in keypoints] + [keypoints[0][1]])
    spline = scipy.interpolate.CubicSpline(ph, v, bc_type="periodic")
    return lambda phase: spline(np.mod(phase, 1.0))


#: Thigh pitch over a gait cycle (heel strike at phase 0), degrees, at ~4 km/h:
#: hip flexion ~+25 deg at heel strike, extension ~-15 deg before toe-off.
THIGH_GAIT = periodic_curve([(0.0, 23.0), (0.1, 21.0), (0.3, 5.0), (0.5, -14.0), (0.6, -9.0),
                             (0.75, 14.0), (0.87, 26.0)])
#: Knee flexion over a gait cycle, degrees: loading ~15, swing peak ~60 at 72 %.
KNEE_GAIT = periodic_curve([(0.0, 3.0), (0.13, 16.0), (0.4, 4.0), (0.6, 37.0), (0.72, 57.0),
                            (0.85, 28.0), (0.95, 4.0)])
#: Phase of a leg's toe-off (final contact) in :func:`gait_motion`'s cycle (heel strike at 0): the
#: model's stance ends at 60 % of the cycle, the classic 60/40 stance/swing split with the other leg's
#: heel strike at 50 % and 10 % of double support after it; it is the knee keypoint (0.6, 37 deg) of
#: :data:`KNEE_GAIT` (the knee flexing fast in pre-swing) and, within 0.01 cycle, where the ankle is
#: furthest behind the hip (the most posterior ankle of Zeni et al. 2008's final contact).
TOE_OFF_PHASE = 0.6


def impact_kernel(fs_hz: float, freq_hz: float, zeta: float, pulse_s: float = 0.012,
                  length_s: float = 0.4) -> np.ndarray:
    """Displacement response of a damped soft-tissue resonance to a smooth shock.

    A Hann force pulse of ``pulse_s`` drives ``u'' + 2 zeta w u' + w^2 u = f``
    (``w = 2 pi freq_hz``); the response is scaled so that the peak of ``|u''|``
    is 1 m/s^2. Multiplying it by a peak acceleration in m/s^2 gives the
    displacement (m) of a sensor or marker on the soft tissue.
    """
    n = int(length_s * fs_hz)
    npulse = max(int(pulse_s * fs_hz), 3)
    force = np.zeros(n)
    force[:npulse] = np.hanning(npulse + 2)[1:-1]
    w = 2 * np.pi * freq_hz
    b, a = scipy.signal.bilinear([1.0], [1.0, 2 * zeta * w, w * w], fs=fs_hz)
    u = scipy.signal.lfilter(b, a, force)
    acc = np.gradient(np.gradient(u)) * fs_hz * fs_hz
    return u / np.max(np.abs(acc))


def impact_train(n: int, fs_hz: float, times_s, amps, kernel: np.ndarray) -> np.ndarray:
    """Sum of ``amps[i] * kernel`` started at ``times_s[i]``, shape (n,)."""
    imp = np.zeros(n)
    for t, a in zip(times_s, amps):
        k = int(round(t * fs_hz))
        if 0 <= k < n:
            imp[k] += a
    return scipy.signal.fftconvolve(imp, kernel)[:n] if np.any(imp) else imp


# --------------------------------------------------------------------------
# kinematic state of the whole body
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Anthropometry:
    """Segment lengths and sensor/marker mounting of one subject (metres)."""

    thigh_m: float = 0.43
    shank_m: float = 0.42
    ankle_height_m: float = 0.08
    hip_half_width_m: float = 0.09
    #: IMU position on the segment (segment frame: x anterior, y lateral, z along).
    thigh_sensor_m: tuple = (0.05, 0.06, 0.24)
    shank_sensor_m: tuple = (0.04, 0.04, 0.22)
    trunk_sensor_m: tuple = (-0.12, 0.0, -0.08)
    shoulder_height_m: float = 0.50
    shoulder_half_width_m: float = 0.19
    arm_sensor_m: float = 0.45

    @property
    def leg_m(self) -> float:
        return self.thigh_m + self.shank_m

    @property
    def hip_height_m(self) -> float:
        return self.leg_m + self.ankle_height_m


@dataclass
class BodyMotion:
    """The body's motion at :data:`FS_SIM_HZ` (navigation frame, metres, radians).

    Attributes
    ----------
    t_s : (n,)
    pelvis_m : (n, 3) pelvis centre (midpoint of the hip joints)
    pelvis_R : (n, 3, 3)
    trunk_R : (n, 3, 3) trunk (box) orientation
    thigh_R, shank_R : dict side -> (n, 3, 3), sides ``'left'``, ``'right'``
    arm_R : dict side -> (n, 3, 3)
    hip_m : dict side -> (n, 3) hip joint centres
    heel_strikes_s : dict side -> list of float
        Times of foot contacts (impacts), with ``impact_g`` the shank peak of each.
    impact_g : dict side -> list of float
    events : list of (t_s, label)
    toe_offs_s : dict side -> list of float
        Times of the final contacts (toe-offs): gait at :data:`TOE_OFF_PHASE`
        of each leg's cycle while walking, jumps at take-off; empty where
        there are none (leg swing), or where a motion does not define them.
    """

    t_s: np.ndarray
    pelvis_m: np.ndarray
    pelvis_R: np.ndarray
    trunk_R: np.ndarray
    thigh_R: dict
    shank_R: dict
    arm_R: dict
    hip_m: dict
    heel_strikes_s: dict = field(default_factory=dict)
    impact_g: dict = field(default_factory=dict)
    events: list = field(default_factory=list)
    anthro: Anthropometry = field(default_factory=Anthropometry)
    toe_offs_s: dict = field(default_factory=dict)

    def knee_m(self, side):
        return self.hip_m[side] + self.thigh_R[side][:, :, 2] * self.anthro.thigh_m

    def ankle_m(self, side):
        return self.knee_m(side) + self.shank_R[side][:, :, 2] * self.anthro.shank_m


def _side_sign(side: str) -> float:
    return 1.0 if side == "right" else -1.0


def _assemble(t, pelvis, pel_yaw, pel_roll, trunk_ypr, legs, arms, anthro, **extra) -> BodyMotion:
    """Build a :class:`BodyMotion` from pelvis path and angle trajectories (rad).

    ``legs[side] = (thigh_pitch, thigh_roll, thigh_yaw, shank_pitch, shank_roll, shank_yaw)``,
    ``arms[side] = (pitch, roll)``, ``trunk_ypr = (yaw, pitch, roll)``.
    """
    pelvis_R = rot_zyx(pel_yaw, np.zeros_like(t), pel_roll)
    hips, thighs, shanks, arm_r = {}, {}, {}, {}
    for side in ("left", "right"):
        s = _side_sign(side)
        hips[side] = pelvis + pelvis_R @ np.array([0.0, s * anthro.hip_half_width_m, 0.0])
        tp, tr, ty, sp, sr, sy = legs[side]
        thighs[side] = rot_zyx(pel_yaw + ty, tp, tr)
        shanks[side] = rot_zyx(pel_yaw + sy, sp, sr)
        ap, ar = arms[side]
        arm_r[side] = rot_zyx(trunk_ypr[0], ap, ar)
    return BodyMotion(t_s=t, pelvis_m=pelvis, pelvis_R=pelvis_R,
                      trunk_R=rot_zyx(*trunk_ypr), thigh_R=thighs, shank_R=shanks, arm_R=arm_r,
                      hip_m=hips, anthro=anthro, **extra)


# --------------------------------------------------------------------------
# gait (normal, fast, freezing)
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class GaitPlan:
    """Time-varying gait parameters on the simulation grid (arrays of shape (n,))."""

    activity: np.ndarray  #: 0 standing .. 1 walking (amplitude envelope)
    stride_hz: np.ndarray  #: stride frequency
    amplitude: np.ndarray  #: joint-angle amplitude scale (1 = 4 km/h)
    speed_ms: np.ndarray  #: walking speed
    treadmill: bool  #: pelvis stays in place (belt) or progresses overground
    tremble: np.ndarray | None = None  #: trembling envelope (freezing), 0..1
    tremble_hz: float = 5.0
    #: walking direction in the navigation frame (rad, yaw: positive turning right), overground
    #: only; None: straight along nav +x (:mod:`~gaitwatch_lib.simulate.walkway` plans the turns)
    heading_rad: np.ndarray | None = None


def gait_motion(t, plan: GaitPlan, rng: np.random.Generator, anthro: Anthropometry) -> BodyMotion:
    """Walking driven by joint-angle trajectories (hip flexion, knee flexion).

    Thigh pitch ``= A * THIGH_GAIT(phase)``, knee flexion ``= A * KNEE_GAIT(phase)``
    with per-stride variability, left leg half a cycle behind the right;
    shank pitch = thigh pitch - knee flexion. The pelvis bobs twice per stride
    (about +-2 cm), sways once per stride, rotates (yaw +-4 deg) and tilts;
    legs have out-of-plane roll (ab/adduction) and yaw (internal rotation) of
    a few degrees, so the sagittal model of a biaxial unit is not exact.
    Foot contacts are at phase 0 of each leg, toe-offs at
    :data:`TOE_OFF_PHASE` (both only where the activity exceeds 0.3: not in
    standing, not in the trembling of a freeze); neither draws a random number.

    Overground with ``plan.heading_rad`` (``psi``), the pelvis follows
    ``p = integral of speed [cos psi, sin psi] dt`` with the bob, surge and
    sway in the walking direction; pelvis and legs yaw by ``psi``, the trunk
    leads it by 0.15 s, and the body leans into the turn by
    ``atan(speed psi' / g)`` (the pelvis fully, trunk and legs by 70 %).
    """
    fs = FS_SIM_HZ
    n = t.size
    act = plan.activity
    var_f = 1.0 + 0.025 * smooth_noise(rng, n, fs, 1.5)
    f = plan.stride_hz * var_f
    phase_r = np.cumsum(f) / fs + rng.uniform(0, 1)
    phase_l = phase_r + 0.5
    amp = plan.amplitude * (1.0 + 0.06 * smooth_noise(rng, n, fs, 1.0))
    sway = lambda s: np.radians(s) * smooth_noise(rng, n, fs, 2.0)  # noqa: E731
    legs, hs, imp, to = {}, {}, {}, {}
    speed_scale = np.clip(plan.speed_ms / 1.11, 0.2, 2.0)
    for side, ph in (("right", phase_r), ("left", phase_l)):
        offs = rng.normal(0, 1.0)
        a = act * amp
        thigh = np.radians(a * (THIGH_GAIT(ph) + offs)) + sway(0.4)
        knee = np.radians(a * KNEE_GAIT(ph)) + sway(0.3) + np.radians(2.0) * (1 - act)
        shank = thigh - knee
        two = 2 * np.pi * ph
        s = _side_sign(side)
        thigh_roll = s * np.radians(act * (3.0 * np.sin(two + 0.5) + 1.5))  # adduction in stance
        thigh_yaw = s * np.radians(act * 5.0 * np.sin(two - 0.3))
        shank_roll = s * np.radians(act * (2.5 * np.sin(two + 0.9) + 1.0))
        shank_yaw = s * np.radians(act * 7.0 * np.sin(two - 0.1))
        if plan.tremble is not None:
            # trembling in place: knees alternate at 3-8 Hz, small amplitude
            trem_ph = 2 * np.pi * np.cumsum(plan.tremble_hz * (1 + 0.05 * smooth_noise(rng, n, fs, 0.7))) / fs
            trem_ph += (0 if side == "right" else np.pi) + rng.uniform(0, 0.3)
            ta = plan.tremble * np.radians(rng.uniform(2.5, 4.0))
            thigh = thigh + ta * np.sin(trem_ph)
            shank = shank - 1.6 * ta * np.sin(trem_ph + 0.3)
            shank_roll = shank_roll + 0.3 * ta * np.sin(trem_ph)
        legs[side] = (thigh, thigh_roll, thigh_yaw, shank, shank_roll, shank_yaw)
        # foot contacts: phase crosses an integer while walking
        k = np.flatnonzero(np.diff(np.floor(ph)) > 0) + 1
        k = k[act[k] > 0.3]
        hs[side] = list(t[k])
        k_to = np.flatnonzero(np.diff(np.floor(ph - TOE_OFF_PHASE)) > 0) + 1
        to[side] = list(t[k_to[act[k_to] > 0.3]])
        imp[side] = list((1.2 + 1.6 * speed_scale[k] ** 1.5) * amp[k] * act[k]
                         * rng.uniform(0.75, 1.25, k.size))
    # pelvis path
    two_r = 2 * np.pi * phase_r
    bob = act * plan.amplitude * 0.022 * np.cos(2 * two_r - 2 * np.pi * 0.3 * 2)
    z = -(anthro.hip_height_m - 0.015 * act) - bob
    surge = act * 0.012 * speed_scale * np.sin(2 * two_r)
    if plan.treadmill:
        x = 0.02 * smooth_noise(rng, n, fs, 3.0) + surge
    else:
        x = np.cumsum(plan.speed_ms) / fs + surge
    y = act * 0.025 * np.sin(two_r + 0.4) + 0.004 * smooth_noise(rng, n, fs, 2.0)
    psi = np.zeros(n) if plan.heading_rad is None or plan.treadmill else np.asarray(plan.heading_rad, float)
    lean = np.zeros(n)
    if np.any(psi):
        # the walking direction turns: path integral of the speed, local surge and sway rotated by psi
        c, s_ = np.cos(psi), np.sin(psi)
        px, py = np.cumsum(plan.speed_ms * c) / fs, np.cumsum(plan.speed_ms * s_) / fs
        x, y = px + c * surge - s_ * y, py + s_ * surge + c * y
        lean = np.arctan(plan.speed_ms * np.gradient(psi) * fs / G_MS2)
        for side in legs:
            tp, tr, ty, sp, sr, sy = legs[side]
            legs[side] = (tp, tr + 0.7 * lean, ty, sp, sr + 0.7 * lean, sy)
    pelvis = np.stack([x, y, z], axis=1)
    pel_osc = act * np.radians(4.0 * plan.amplitude) * np.sin(two_r + np.pi) + np.radians(0.8) * smooth_noise(rng, n, fs, 3.0)
    pel_yaw = psi + pel_osc
    pel_roll = act * np.radians(3.0) * np.sin(two_r + 0.2) + np.radians(0.3) * smooth_noise(rng, n, fs, 2.0) + lean
    trunk = (np.interp(t + 0.15, t, psi) + pel_osc * 0.4 + np.radians(1.0) * smooth_noise(rng, n, fs, 3.0),
             np.radians(-3.0 - 4.0 * act * speed_scale + 1.5 * act * np.sin(2 * two_r))
             + np.radians(0.5) * smooth_noise(rng, n, fs, 2.0),
             pel_roll * 0.7 + np.radians(0.4) * smooth_noise(rng, n, fs, 2.0))
    arms = {}
    for side, ph in (("right", phase_r), ("left", phase_l)):
        swing = act * np.radians(18.0 * plan.amplitude) * -np.sin(2 * np.pi * ph + 0.3)
        arms[side] = (swing + np.radians(2.0) * smooth_noise(rng, n, fs, 1.5),
                      _side_sign(side) * np.radians(8.0) + np.radians(2.0) * act * np.sin(4 * np.pi * ph))
    return _assemble(t, pelvis, pel_yaw, pel_roll, trunk, legs, arms, anthro,
                     heel_strikes_s=hs, impact_g=imp, toe_offs_s=to)


# --------------------------------------------------------------------------
# leg swing (each leg in turn, standing on the other)
# --------------------------------------------------------------------------

def leg_swing_motion(t, swings, rng: np.random.Generator, anthro: Anthropometry) -> BodyMotion:
    """Pendulum-like swings of one leg at a time while standing on the other.

    ``swings`` is a list of ``(side, t_on, t_off, freq_hz, thigh_amp_deg)``.
    The swinging thigh follows ``A sin(2 pi f t)``; the shank lags it like the
    second link of a double pendulum (knee flexes on the back swing). The
    pelvis shifts over the stance leg and tilts a little.
    """
    fs = FS_SIM_HZ
    n = t.size
    legs = {}
    shift = np.zeros(n)
    for side in ("left", "right"):
        thigh = np.radians(0.5) * smooth_noise(rng, n, fs, 2.0)
        knee = np.radians(2.0 + 0.5 * smooth_noise(rng, n, fs, 2.0))
        roll = np.zeros(n)
        yaw = np.radians(1.0) * smooth_noise(rng, n, fs, 3.0)
        for sd, t_on, t_off, f, a_deg in swings:
            w = window(t, t_on, t_off, 1.2)
            if sd == side:
                ph = 2 * np.pi * f * (t - t_on)
                a = np.radians(a_deg) * (1 + 0.05 * smooth_noise(rng, n, fs, 1.0))
                thigh = thigh + w * (a * np.sin(ph) + np.radians(5.0))
                knee = knee + w * np.radians(12.0 + 14.0 * (1 - np.sin(ph + 0.7)))
                roll = roll + w * _side_sign(side) * np.radians(2.0) * np.sin(ph + 0.4)
                yaw = yaw + w * _side_sign(side) * np.radians(4.0) * np.sin(ph)
            else:
                shift = shift + w * _side_sign(side) * 0.07  # weight over this stance leg
        legs[side] = (thigh, roll, yaw, thigh - knee, 0.8 * roll, 1.3 * yaw)
    pelvis = np.stack([0.01 * smooth_noise(rng, n, fs, 3.0), shift + 0.005 * smooth_noise(rng, n, fs, 2.0),
                       -(anthro.hip_height_m - 0.01) + 0.003 * smooth_noise(rng, n, fs, 2.0)], axis=1)
    pel_roll = -np.radians(40.0) * shift + np.radians(0.5) * smooth_noise(rng, n, fs, 2.0)
    pel_yaw = np.radians(1.0) * smooth_noise(rng, n, fs, 3.0)
    trunk = (pel_yaw, np.radians(-3.0) + np.radians(1.0) * smooth_noise(rng, n, fs, 2.0), 0.5 * pel_roll)
    arms = {s: (np.radians(3.0) * smooth_noise(rng, n, fs, 1.5),
                _side_sign(s) * np.radians(15.0) + np.radians(3.0) * smooth_noise(rng, n, fs, 2.0))
            for s in ("left", "right")}
    return _assemble(t, pelvis, pel_yaw, pel_roll, trunk, legs, arms, anthro,
                     heel_strikes_s={"left": [], "right": []}, impact_g={"left": [], "right": []},
                     toe_offs_s={"left": [], "right": []})


# --------------------------------------------------------------------------
# jumping (countermovement jumps, inverse kinematics with feet on the floor)
# --------------------------------------------------------------------------

def _hermite(s, p0, v0, p1, v1, T):
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * T * v0 + (-2 * s3 + 3 * s2) * p1
            + (s3 - s2) * T * v1)


def jump_height_profile(t, jumps, anthro: Anthropometry, rng: np.random.Generator):
    """Hip height above the ankle level and the flight flags for countermovement jumps.

    Each jump ``(t0, depth_m, takeoff_ms)``: countermovement down by
    ``depth_m`` (0.45 s), push-off (0.30 s) reaching nearly full extension at
    ``takeoff_ms`` upward, a ballistic flight of ``2 v / g``, landing with the
    same speed and an absorption down by ~0.6 ``depth_m`` in 0.25 s, and a
    recovery to standing (0.8 s). Returns ``(height_m, flight_mask, landings_s, takeoffs_s)``.
    """
    h_stand = anthro.leg_m * 0.9985
    h = np.full(t.size, h_stand)
    flight = np.zeros(t.size, dtype=bool)
    landings, takeoffs = [], []
    for t0, depth, v0 in jumps:
        h_low = h_stand - depth
        h_to = anthro.leg_m * 0.998
        T_cm, T_push = 0.45, 0.30
        T_fl = 2 * v0 / G_MS2
        t1, t2 = t0 + T_cm, t0 + T_cm + T_push
        t3 = t2 + T_fl
        absorb = 0.6 * depth
        T_abs, T_rec = 0.25, 0.8
        t4, t5 = t3 + T_abs, t3 + T_abs + T_rec
        m = (t >= t0) & (t < t1)
        h[m] = _hermite((t[m] - t0) / T_cm, h_stand, 0.0, h_low, 0.0, T_cm)
        m = (t >= t1) & (t < t2)
        h[m] = _hermite((t[m] - t1) / T_push, h_low, 0.0, h_to, v0, T_push)
        m = (t >= t2) & (t < t3)
        tau = t[m] - t2
        h[m] = h_to + v0 * tau - 0.5 * G_MS2 * tau * tau
        flight[m] = True
        m = (t >= t3) & (t < t4)
        h[m] = _hermite((t[m] - t3) / T_abs, h_to, -v0, h_to - absorb, 0.0, T_abs)
        m = (t >= t4) & (t < t5)
        h[m] = _hermite((t[m] - t4) / T_rec, h_to - absorb, 0.0, h_stand, 0.0, T_rec)
        landings.append(t3)
        takeoffs.append(t2)
    return h, flight, landings, takeoffs


def jumping_motion(t, jumps, rng: np.random.Generator, anthro: Anthropometry) -> BodyMotion:
    """Countermovement jumps in place, by two-link inverse kinematics.

    The hip height above the ankles follows :func:`jump_height_profile`. On
    the floor the ankles stay where they are and the knee angle follows from
    the hip-ankle distance (law of cosines, knee forward); in flight the
    ankles follow the hips with the legs tucked a few cm and re-extended, and
    touch down with the hips' downward speed, which the soft contact (about
    5 ms) stops: the landing impact. Impact peaks of 6-12 g at the shank are
    far beyond the +-3 g of the leg accelerometers.
    """
    fs = FS_SIM_HZ
    n = t.size
    h, flight, landings, takeoffs = jump_height_profile(t, jumps, anthro, rng)
    # tuck in flight
    tuck = np.zeros(n)
    for (t0, depth, v0), t_to in zip(jumps, takeoffs):
        T_fl = 2 * v0 / G_MS2
        m = (t >= t_to) & (t < t_to + T_fl)
        tuck[m] = 0.07 * np.sin(np.pi * (t[m] - t_to) / T_fl) ** 2
    D_free = anthro.leg_m * 0.998 - tuck
    ankle_free = h - D_free  # ankle height above its floor level if the legs were free
    soft = 0.004
    ankle_h = soft * (np.logaddexp(0.0, ankle_free / soft) - np.log(2.0))  # soft floor contact
    hip_z = -(h + anthro.ankle_height_m) + 0.003 * smooth_noise(rng, n, fs, 2.0)
    x_pel = 0.01 * smooth_noise(rng, n, fs, 3.0)
    pelvis = np.stack([x_pel, 0.004 * smooth_noise(rng, n, fs, 2.0), hip_z], axis=1)
    pel_yaw = np.radians(1.5) * smooth_noise(rng, n, fs, 3.0)
    legs = {}
    for side in ("left", "right"):
        D_vec_z = (h - ankle_h)  # vertical hip-ankle distance
        dx = 0.01 + 0.003 * rng.standard_normal()  # ankle slightly forward of the hip
        D = np.sqrt(D_vec_z ** 2 + dx * dx)
        D = np.minimum(D, anthro.leg_m * 0.9995)
        Lt, Ls = anthro.thigh_m, anthro.shank_m
        beta = np.arctan2(dx, D_vec_z)
        at = np.arccos(np.clip((Lt * Lt + D * D - Ls * Ls) / (2 * Lt * D), -1, 1))
        as_ = np.arccos(np.clip((Ls * Ls + D * D - Lt * Lt) / (2 * Ls * D), -1, 1))
        asym = 1 + 0.05 * rng.standard_normal()
        thigh = beta + at * asym
        shank = beta - as_ * asym
        s = _side_sign(side)
        flex = np.clip(at + as_, 0, None)
        roll = s * (np.radians(1.5) + 0.08 * flex) + np.radians(0.5) * smooth_noise(rng, n, fs, 1.0)
        yaw = s * 0.12 * flex + np.radians(1.0) * smooth_noise(rng, n, fs, 2.0)
        legs[side] = (thigh, roll, yaw, shank, 0.6 * roll, 0.8 * yaw)
    flex_r = legs["right"][0] - legs["right"][3]
    trunk = (pel_yaw, np.radians(-4.0) - 0.45 * flex_r + np.radians(0.5) * smooth_noise(rng, n, fs, 2.0),
             np.radians(0.8) * smooth_noise(rng, n, fs, 2.0))
    arms = {}
    for side in ("left", "right"):
        ap = np.zeros(n)
        for (t0, depth, v0) in jumps:
            ap += np.radians(-45.0) * window(t, t0, t0 + 0.75, 0.3)  # back in the countermovement
            ap += np.radians(70.0) * window(t, t0 + 0.6, t0 + 1.3, 0.2)  # forward at take-off
        arms[side] = (ap + np.radians(2.0) * smooth_noise(rng, n, fs, 1.5),
                      _side_sign(side) * np.radians(10.0) + np.radians(2.0) * smooth_noise(rng, n, fs, 1.5))
    pel_roll = np.radians(0.5) * smooth_noise(rng, n, fs, 2.0)
    imp = [rng.uniform(7.0, 12.0) for _ in landings]
    return _assemble(t, pelvis, pel_yaw, pel_roll, trunk, legs, arms, anthro,
                     heel_strikes_s={"left": list(landings), "right": list(landings)},
                     toe_offs_s={"left": list(takeoffs), "right": list(takeoffs)},
                     impact_g={"left": [0.4 * a for a in imp], "right": [0.4 * a for a in imp]},
                     events=[(x, "takeoff") for x in takeoffs] + [(x, "landing") for x in landings])


# --------------------------------------------------------------------------
# unit poses on the body
# --------------------------------------------------------------------------

def unit_poses(body: BodyMotion, mount_R: dict, rng: np.random.Generator):
    """Orientation and position of every GaitWatch unit (rigid on its bone).

    Parameters
    ----------
    body : BodyMotion
    mount_R : dict unit -> (3, 3)
        Fixed mounting rotation of each unit on its segment (the unit's axes in
        the segment frame): the IMU-to-segment misalignment.

    Returns
    -------
    dict unit -> (R (n, 3, 3), p_m (n, 3))
    """
    a = body.anthro
    out = {}
    for side in ("left", "right"):
        s = _side_sign(side)
        for seg, R, origin, off in (("thigh", body.thigh_R[side], body.hip_m[side], a.thigh_sensor_m),
                                    ("shank", body.shank_R[side], body.knee_m(side), a.shank_sensor_m)):
            r = np.array([off[0], s * off[1], off[2]])
            out[f"{side}_{seg}"] = (R @ mount_R[f"{side}_{seg}"], origin + R @ r)
        shoulder = body.pelvis_m + body.trunk_R @ np.array([0.0, s * a.shoulder_half_width_m,
                                                              -a.shoulder_height_m])
        Ra = body.arm_R[side]
        out[f"{side}_arm"] = (Ra @ mount_R[f"{side}_arm"], shoulder + Ra @ np.array([0.02, s * 0.04, a.arm_sensor_m]))
    out["trunk"] = (body.trunk_R @ mount_R["trunk"], body.pelvis_m + body.trunk_R @ np.array(a.trunk_sensor_m))
    return out
