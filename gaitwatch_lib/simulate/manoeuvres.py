"""The manoeuvres of manual chapters 2 (axis identification) and 3 (calibration).

Each manoeuvre is one GaitWatch recording (all 23 channels, 200 Hz) in which
one unit is moved by hand or on the gyroscope calibration device while the
other units lie still on the table. The moved unit's orientation is built
from a list of moves (rotations about a body or a vertical axis with a
smooth, minimum-jerk-like profile), with hand tremor while it is held and
a few centimetres of translation during each move, so that the
accelerometer sees linear acceleration between the quasi-static positions as
in the manual's figure 3.1. The sensors are those of
:mod:`~gaitwatch_lib.simulate.imu` (same noise, bias, saturation and true
constants as the trials). Frames and signs: :mod:`gaitwatch_lib.conventions`.

Names (:data:`MANOEUVRES`):

- ``axes_trunk_acc_{z,y,x}``: box with the axis down, then up (figs. 2.3-2.5);
- ``axes_<leg unit>_acc``: the unit's Z down then up, then X down then up (fig. 2.6);
- ``axes_<unit>_gyro_<axis>``: axis pointing forward, turned right then left,
  four times (figs. 2.7, 2.8);
- ``axes_trunk_mag_{x,y,z}``: the axis vertical, turned through 400 degrees (fig. 2.9);
- ``calib_trunk_acc``: the box in 14 quasi-static positions spread over the sphere (figs. 3.1-3.3);
- ``calib_<leg unit>_acc``: X parallel then antiparallel to gravity, then Z (fig. 3.4);
- ``calib_trunk_mag``: random motion covering the sphere (figs. 3.5-3.7);
- ``calib_<unit>_gyro_<axis>``: the calibration device: a static period, then
  five turns of +180 degrees, each followed by the turn back (figs. 3.8-3.10).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from gaitwatch_lib.device.profile import DeviceProfile
from gaitwatch_lib.io.recording import GaitWatchRecording, make_header
from gaitwatch_lib.simulate.body import (ALL_UNITS, FS_SIM_HZ, LEG_UNITS, rot_x, rot_y, rot_z, smooth_noise,
    smoothstep)
from gaitwatch_lib.simulate.device import true_device_profile
from gaitwatch_lib.simulate.imu import DECIMATE, FS_GW_HZ, earth_field_n, simulate_units
from gaitwatch_lib.simulate.trials import STUDY_START, _rng

GYRO_AXES = {"left_thigh": "y", "left_shank": "y", "right_thigh": "y", "right_shank": "y",
             "left_arm": "xy", "right_arm": "xy", "trunk": "xyz"}


def _catalogue() -> dict:
    cat = {}
    for ax in "zyx":
        cat[f"axes_trunk_acc_{ax}"] = ("axes", "trunk", "acc", ax)
    for u in LEG_UNITS:
        cat[f"axes_{u}_acc"] = ("axes", u, "acc", "xz")
    for u, axes in GYRO_AXES.items():
        for ax in axes:
            cat[f"axes_{u}_gyro_{ax}"] = ("axes", u, "gyro", ax)
    for ax in "xyz":
        cat[f"axes_trunk_mag_{ax}"] = ("axes", "trunk", "mag", ax)
    cat["calib_trunk_acc"] = ("calibration", "trunk", "acc", "xyz")
    for u in LEG_UNITS:
        cat[f"calib_{u}_acc"] = ("calibration", u, "acc", "xz")
    cat["calib_trunk_mag"] = ("calibration", "trunk", "mag", "xyz")
    for u, axes in GYRO_AXES.items():
        for ax in axes:
            cat[f"calib_{u}_gyro_{ax}"] = ("calibration", u, "gyro", ax)
    return cat


#: name -> (chapter, unit, sensor, axis) of every manoeuvre.
MANOEUVRE_INFO = _catalogue()
#: Names of the simulated manoeuvres, in study order.
MANOEUVRES = tuple(MANOEUVRE_INFO)

_E = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def _axis_rot(axis, angle):
    """Rotations (n, 3, 3) about a fixed unit vector by angles (n,) (rad)."""
    return Rotation.from_rotvec(np.outer(np.asarray(angle, dtype=float), axis)).as_matrix()


def _down_to(axis_b: np.ndarray, sign: float) -> np.ndarray:
    """An orientation (body to nav) that points body ``axis_b`` along ``sign`` * nav z (down)."""
    target = np.array([0.0, 0.0, sign])
    v = np.asarray(axis_b, dtype=float)
    # rotation taking v (body) to target (nav)
    c = np.cross(v, target)
    s, d = np.linalg.norm(c), float(np.dot(v, target))
    if s < 1e-9:
        if d > 0:
            return np.eye(3)
        perp = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * perp).as_matrix()
    return Rotation.from_rotvec(c / s * np.arctan2(s, d)).as_matrix()


def _placed(rng: np.random.Generator, yaw_rad: float) -> np.ndarray:
    """A hand's placement error: a random heading within +-``yaw_rad`` and a ~1 deg tilt (nav frame)."""
    tilt = rot_x(np.radians(rng.normal(0, 1.0))) @ rot_y(np.radians(rng.normal(0, 1.0)))
    return rot_z(rng.uniform(-yaw_rad, yaw_rad)) @ tilt


class _Path:
    """Builder of a unit's orientation and position over time (1 kHz)."""

    def __init__(self, R0: np.ndarray, rng: np.random.Generator):
        self.R = np.asarray(R0, dtype=float)
        self.t = 0.0
        self.segments = []  # (t0, t1, R_start, axis, angle, frame)
        self.holds = []  # (t0, t1)
        self.turns = []  # (t0, t1, axis label, angle_deg)
        self.rng = rng

    def hold(self, dur_s):
        self.holds.append((self.t, self.t + dur_s))
        self.segments.append((self.t, self.t + dur_s, self.R.copy(), _E["z"], 0.0, "body"))
        self.t += dur_s

    def rotate(self, axis, angle_rad, dur_s, frame="body", label=""):
        axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.segments.append((self.t, self.t + dur_s, self.R.copy(), axis, float(angle_rad), frame))
        if label:
            self.turns.append((self.t, self.t + dur_s, label, float(np.degrees(angle_rad))))
        r = _axis_rot(axis, [angle_rad])[0]
        self.R = self.R @ r if frame == "body" else r @ self.R
        self.t += dur_s

    def goto(self, R_target, dur_s):
        rel = Rotation.from_matrix(self.R.T @ R_target).as_rotvec()
        ang = np.linalg.norm(rel)
        if ang < 1e-9:
            self.hold(dur_s)
            return
        self.rotate(rel / ang, ang, dur_s, "body")
        self.R = np.asarray(R_target, dtype=float)

    def build(self, n: int):
        t = np.arange(n) / FS_SIM_HZ
        R = np.tile(self.R, (n, 1, 1))
        moving = np.zeros(n)  # phase 0..1 within each move, 0 while holding
        for t0, t1, Rs, axis, angle, frame in self.segments:
            m = (t >= t0) & (t < t1)
            if not np.any(m):
                continue
            s = smoothstep((t[m] - t0) / (t1 - t0))
            r = _axis_rot(axis, angle * s)
            R[m] = Rs @ r if frame == "body" else r @ Rs
            if angle != 0.0:
                moving[m] = (t[m] - t0) / (t1 - t0)
        return t, R, moving


def _table_poses(n: int, rng: np.random.Generator, exclude: str) -> dict:
    """The units that are not moved lie still on the table."""
    poses = {}
    for i, u in enumerate(ALL_UNITS):
        if u == exclude:
            continue
        R = rot_z(rng.uniform(-np.pi, np.pi)) @ (rot_x(np.pi / 2) if u != "trunk" else np.eye(3))
        p = np.array([0.2 * i, 0.3, -0.75])
        poses[u] = (np.tile(R, (n, 1, 1)), np.tile(p, (n, 1)))
    return poses


def _plan(name: str, rng: np.random.Generator) -> tuple[_Path, float, bool]:
    """The moves of one manoeuvre. Returns (path, total duration s, handheld)."""
    chapter, unit, sensor, axis = MANOEUVRE_INFO[name]
    handheld = True
    if sensor == "acc" and chapter == "axes" and unit == "trunk":
        e = _E[axis]
        path = _Path(np.eye(3), rng)
        path.hold(rng.uniform(2.0, 3.0))
        path.goto(_placed(rng, 0.3) @ _down_to(e, 1.0), 1.2)
        path.hold(rng.uniform(3.0, 4.0))
        path.goto(_placed(rng, 0.3) @ _down_to(e, -1.0), 1.5)
        path.hold(rng.uniform(3.0, 4.0))
        path.goto(np.eye(3), 1.2)
        path.hold(2.0)
        handheld = False
    elif sensor == "acc" and unit in LEG_UNITS:
        path = _Path(np.eye(3), rng)  # the unit as worn: Z down
        path.hold(rng.uniform(2.0, 3.0))
        order = ("z", "x") if chapter == "axes" else ("x", "z")
        for ax in order:
            path.goto(_placed(rng, 0.4) @ _down_to(_E[ax], 1.0), 1.2)
            path.hold(rng.uniform(2.5, 3.5))
            path.goto(_placed(rng, 0.4) @ _down_to(_E[ax], -1.0), 1.5)
            path.hold(rng.uniform(2.5, 3.5))
        path.goto(np.eye(3), 1.2)
        path.hold(1.5)
    elif sensor == "acc":  # calib_trunk_acc: random quasi-static positions
        path = _Path(np.eye(3), rng)
        path.hold(rng.uniform(2.0, 3.0))
        # "trying to cover all the orientations": 14 directions of gravity in the box frame,
        # spread over the sphere (a jittered Fibonacci lattice), each at a random heading
        k = np.arange(14) + 0.5
        polar, az = np.arccos(1 - 2 * k / 14), np.pi * (1 + 5 ** 0.5) * k
        dirs = np.stack([np.sin(polar) * np.cos(az), np.sin(polar) * np.sin(az), np.cos(polar)], axis=1)
        dirs = dirs @ Rotation.random(random_state=np.random.RandomState(int(rng.integers(2**31)))).as_matrix().T
        for d in dirs[rng.permutation(len(dirs))]:
            d = d + rng.normal(0, 0.12, 3)
            path.goto(_placed(rng, np.pi) @ _down_to(d / np.linalg.norm(d), 1.0), rng.uniform(1.0, 1.6))
            path.hold(rng.uniform(2.0, 3.0))
        path.goto(np.eye(3), 1.2)
        path.hold(1.5)
    elif sensor == "gyro" and chapter == "axes":
        # axis pointing forward, turned right then left, four times
        e = _E[axis]
        R0 = Rotation.align_vectors([[1.0, 0, 0]], [e])[0].as_matrix() if axis != "x" else np.eye(3)
        path = _Path(R0, rng)
        path.hold(rng.uniform(2.0, 3.0))
        for _ in range(4):
            a = np.radians(rng.uniform(50, 80))
            d = rng.uniform(0.5, 0.8)
            path.rotate(e, a, d, "body", label=f"{axis}+")
            path.rotate(e, -2 * a, 2 * d, "body", label=f"{axis}-")
            path.rotate(e, a, d, "body")
            path.hold(rng.uniform(0.4, 0.8))
        path.hold(1.5)
    elif sensor == "gyro":  # the calibration device: +180 deg turns about a vertical axis
        e = _E[axis]
        R0 = _down_to(e, 1.0)  # the axis under calibration points down (along nav z)
        path = _Path(R0, rng)
        path.hold(rng.uniform(4.0, 5.0))  # static period for the bias
        for _ in range(5):
            d = rng.uniform(0.9, 1.4)
            path.rotate(e, np.pi, d, "body", label=f"{axis}+180")
            path.hold(rng.uniform(0.6, 1.0))
            path.rotate(e, -np.pi, d * rng.uniform(0.9, 1.1), "body", label=f"{axis}-180")
            path.hold(rng.uniform(0.6, 1.0))
        path.hold(1.0)
        handheld = False
    elif chapter == "axes":  # magnetometer: axis vertical, turned through 400 degrees
        e = _E[axis]
        R0 = _down_to(e, -1.0 if rng.uniform() < 0.5 else 1.0)
        path = _Path(R0, rng)
        path.hold(2.0)
        path.rotate([0, 0, 1.0], np.radians(rng.uniform(380, 420)), rng.uniform(7.0, 9.0), "nav",
                    label="turn")
        path.hold(2.0)
    else:  # calib_trunk_mag: random motion covering the sphere (built in _random_motion)
        path = _Path(np.eye(3), rng)
        path.hold(2.0)
    return path, path.t, handheld


def _random_motion(n: int, t0_s: float, rng: np.random.Generator) -> np.ndarray:
    """Orientations (n, 3, 3) of a box turned by hand at random, covering the sphere.

    The body rate is smooth Gaussian noise (RMS about 100 deg/s per axis,
    correlation 0.6 s) integrated from the identity; still before ``t0_s``.
    """
    w = np.stack([smooth_noise(rng, n, FS_SIM_HZ, 0.6) for _ in range(3)], axis=1) * np.radians(100.0)
    t = np.arange(n) / FS_SIM_HZ
    w *= smoothstep((t - t0_s) / 1.0)[:, None] * (1 - smoothstep((t - (t[-1] - 2.5)) / 1.0))[:, None]
    rots = Rotation.from_rotvec(w / FS_SIM_HZ)
    R = np.empty((n, 3, 3))
    inc = rots.as_matrix()
    M = np.eye(3)
    for k in range(n):  # R_k = R_{k-1} exp([w_k dt]x): body-rate integration
        M = M @ inc[k]
        R[k] = M
    # re-orthonormalise the accumulated product
    u, _, vt = np.linalg.svd(R)
    return u @ vt


def simulate_manoeuvre(name: str, seed: int, noise_scale: float = 1.0,
                       device: DeviceProfile | None = None, return_errors: bool = False):
    """Simulate one manoeuvre recording of manual chapter 2 or 3.

    Parameters
    ----------
    name : str
        One of :data:`MANOEUVRES`.
    seed : int
        Seed; the same arguments give identical counts.
    noise_scale : float, default 1
        Multiplies every sensor noise and bias level (2 = twice as noisy).
    device : DeviceProfile, optional
        The device's TRUE constants (default :func:`true_device_profile` of ``seed``).
    return_errors : bool, default False
        Also return the per-sample errors the sensor model added (for an
        evaluation that compares a calibration with the truth); the
        recording and the truth are the same with or without them.

    Returns
    -------
    recording : GaitWatchRecording
        200 Hz, 23 channels.
    truth : dict
        ``name``, ``chapter``, ``unit``, ``sensor``, ``axis``, ``time_s`` (n,),
        ``quat`` (n, 4) orientation of the moved unit (body to navigation,
        scalar first), ``static_intervals_s`` [(t0, t1)], ``turns``
        [(t0, t1, label, angle_deg)], ``gyro_bias_dps`` {unit: (n, 3)} and
        ``acc_bias_g`` {unit: (n, 3)} true biases, ``saturated``, ``device``
        (the DeviceProfile of the true constants), ``seed``, ``noise_scale``.
    errors : RecordingErrors
        Only with ``return_errors``: every sensor's bias, total error (bias
        and noise) and cross-axis matrix
        (:class:`~gaitwatch_lib.simulate.imu.RecordingErrors`).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.simulate.manoeuvres import simulate_manoeuvre
    >>> rec, truth = simulate_manoeuvre("calib_left_shank_gyro_y", seed=3)
    >>> print(len([t for t in truth["turns"] if t[3] > 0]), rec.fs_hz)
    5 200.0
    >>> rec2, _, errors = simulate_manoeuvre("calib_left_shank_gyro_y", seed=3, return_errors=True)
    >>> print(np.array_equal(rec2.counts, rec.counts), errors.error[("left_shank", "gyro")].shape[0] == rec.n_samples)
    True True
    """
    if name not in MANOEUVRE_INFO:
        raise ValueError(f"name={name!r}: not a manoeuvre; choose one of {list(MANOEUVRES)}")
    if noise_scale < 0 or not np.isfinite(noise_scale):
        raise ValueError(f"noise_scale={noise_scale!r}: must be a finite number >= 0")
    chapter, unit, sensor, axis = MANOEUVRE_INFO[name]
    rng = _rng(seed, "manoeuvre", name)
    device = device or true_device_profile(seed)
    path, dur, handheld = _plan(name, rng)
    if name == "calib_trunk_mag":
        dur = rng.uniform(30.0, 34.0)
    n_gw = int(np.ceil(dur * FS_GW_HZ)) + 1
    n = n_gw * DECIMATE
    if name == "calib_trunk_mag":
        t = np.arange(n) / FS_SIM_HZ
        R = _random_motion(n, 2.0, rng)
        moving = np.clip((t - 2.0) / (t[-1] - 2.0), 0.0, 1.0)
    else:
        t, R, moving = path.build(n)
    # hand: tremor and a lift of a few cm during each move; the unit rests still
    # (on the table or a support) while it holds a position, as the manual asks
    p = np.tile(np.array([0.0, 0.0, -0.8]), (n, 1))
    if handheld:
        # a lift of the hand within each move (zero at its start and end), tremor while it moves
        lift = np.sin(np.pi * moving) ** 2
        env = (0.05 + 0.95 * lift)[:, None]
        trem = np.stack([smooth_noise(rng, n, FS_SIM_HZ, 0.02) for _ in range(3)], axis=1) * env
        R = R @ Rotation.from_rotvec(np.radians(0.15) * trem).as_matrix()
        p = p + np.stack([0.015 * smooth_noise(rng, n, FS_SIM_HZ, 0.8) * lift,
                          0.015 * smooth_noise(rng, n, FS_SIM_HZ, 0.8) * lift, -0.025 * lift], axis=1)
        p = p + 0.0002 * trem
    elif sensor == "gyro":
        # the unit sits 4 cm from the device's hinge: centripetal and tangential terms
        p = p + np.einsum("nij,j->ni", R, np.array([0.04, 0.0, 0.0]))
    poses = _table_poses(n, rng, unit)
    poses[unit] = (R, p)
    poses = {u: poses[u] for u in ALL_UNITS}
    heading = rng.uniform(0, 360)
    counts, info = simulate_units(poses, device, rng, noise_scale, earth_field_n(heading),
                                  device_seed=seed, keep_errors=return_errors)
    header = make_header(n_gw, FS_GW_HZ, start=STUDY_START, file_number=0)
    rec = GaitWatchRecording(header=header, counts=counts)
    sl = slice(None, None, DECIMATE)
    q = Rotation.from_matrix(R[sl]).as_quat()  # x, y, z, w
    quat = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    truth = dict(
        name=name, chapter=chapter, unit=unit, sensor=sensor, axis=axis, seed=int(seed),
        noise_scale=float(noise_scale), time_s=np.arange(n_gw) / FS_GW_HZ, quat=quat,
        static_intervals_s=[(float(a), float(b)) for a, b in path.holds] if name != "calib_trunk_mag"
        else [(0.0, 2.0)],
        turns=[(float(a), float(b), str(c), float(d)) for a, b, c, d in path.turns],
        gyro_bias_dps={u: b for (u, s), b in info["bias"].items() if s == "gyro"},
        acc_bias_g={u: b for (u, s), b in info["bias"].items() if s == "acc"},
        saturated={f"{u}/{s}": v for (u, s), v in info["saturated"].items()},
        heading_deg=float(heading), device=device,
    )
    if return_errors:
        return rec, truth, info["errors"]
    return rec, truth
