"""Sensor model of the simulated GaitWatch: physics to int16 counts.

From the pose of each unit at :data:`~gaitwatch_lib.simulate.body.FS_SIM_HZ`
(rotation ``R`` body to navigation and position ``p`` in m, navigation frame
of :mod:`gaitwatch_lib.conventions`, z down):

- accelerometer (gravity-positive, conventions module):
  ``a_b = R^T (g_n - p'') / g`` with ``g_n = [0, 0, g]`` and ``p''`` the
  second central difference of the sensor's position at 1 kHz, i.e. at the
  sensor's own position on the segment (so the tangential ``alpha x r`` and
  centripetal ``omega x (omega x r)`` terms and the soft-tissue wobble are in it);
- gyroscope: the body-frame angular rate, ``[omega_b]x = R^T dR/dt`` (central
  difference), in deg/s;
- magnetometer: ``h_b = R^T h_n`` with the Earth field of Munich
  (0.482352 Gauss, inclination 64 deg).

Then the sensor's errors: a cross-axis / misalignment matrix (about 1 %,
fixed for the device), the sensor's anti-alias low-pass (causal 2nd-order Butterworth), sampling
at 200 Hz, white noise, flicker (1/f-like: a sum of Gauss-Markov processes),
a turn-on bias and a random-walk gyro bias, saturation at the sensor's range,
and quantisation to int16 counts through the inverse of the device's TRUE
calibration constants (eq. 3.22-3.25 inverted:
:func:`~gaitwatch_lib.device.profile.counts_from_acc`, ``counts_from_gyro``,
``counts_from_ellipsoid``); channel 23 is multiplexed
(:func:`~gaitwatch_lib.io.recording.multiplex_magnetometer`).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from gaitwatch_lib.device.profile import DeviceProfile, counts_from_acc, counts_from_ellipsoid, counts_from_gyro
from gaitwatch_lib.io.recording import multiplex_magnetometer
from gaitwatch_lib.simulate.body import FS_SIM_HZ, G_MS2, LEG_UNITS

FS_GW_HZ = 200
DECIMATE = FS_SIM_HZ // FS_GW_HZ
#: Earth field of Munich: magnitude (Gauss) and inclination (deg, down from horizontal).
MUNICH_FIELD_GAUSS = 0.482352
MUNICH_INCLINATION_DEG = 64.0


def earth_field_n(heading_deg: float) -> np.ndarray:
    """Earth field (Gauss) in the navigation frame when the subject's heading is ``heading_deg``.

    The navigation x axis points along the heading (degrees east of magnetic
    north); the field points north and 64 deg down.
    """
    inc = np.radians(MUNICH_INCLINATION_DEG)
    psi = np.radians(heading_deg)
    h = MUNICH_FIELD_GAUSS
    # magnetic north expressed in nav axes (x = heading, y = right, z = down)
    return np.array([h * np.cos(inc) * np.cos(psi), -h * np.cos(inc) * np.sin(psi), h * np.sin(inc)])


def body_rate_dps(R: np.ndarray, fs_hz: float) -> np.ndarray:
    """Body-frame angular rate (deg/s) of rotations ``R`` (n, 3, 3): vee(R^T dR/dt)."""
    dR = np.empty_like(R)
    dR[1:-1] = (R[2:] - R[:-2]) * (0.5 * fs_hz)
    dR[0] = (R[1] - R[0]) * fs_hz
    dR[-1] = (R[-1] - R[-2]) * fs_hz

    def W(i, k):  # (R^T dR)[i, k]
        return np.sum(R[:, :, i] * dR[:, :, k], axis=1)

    w = 0.5 * np.stack([W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1)], axis=1)
    return np.degrees(w)


def specific_acc_g(R: np.ndarray, p_m: np.ndarray, fs_hz: float) -> np.ndarray:
    """Gravity-positive accelerometer reading (g) at positions ``p_m`` (n, 3): ``R^T (g_n - p'')/g``."""
    acc = np.empty_like(p_m)
    acc[1:-1] = (p_m[2:] - 2 * p_m[1:-1] + p_m[:-2]) * fs_hz * fs_hz
    acc[0] = acc[1]
    acc[-1] = acc[-2]
    f = np.array([0.0, 0.0, G_MS2]) - acc
    return np.einsum("nji,nj->ni", R, f) / G_MS2


@dataclass(frozen=True)
class IdealSignals:
    """Error-free signals of one unit at 1 kHz (body frame)."""

    acc_g: np.ndarray
    gyro_dps: np.ndarray
    mag_gauss: np.ndarray | None = None


def ideal_signals(R, p_m, field_n=None, fs_hz: float = FS_SIM_HZ) -> IdealSignals:
    """Accelerometer, gyroscope and (if ``field_n``) magnetometer of a rigid unit."""
    mag = None if field_n is None else np.einsum("nji,j->ni", R, np.asarray(field_n, dtype=float))
    return IdealSignals(specific_acc_g(R, p_m, fs_hz), body_rate_dps(R, fs_hz), mag)


# --------------------------------------------------------------------------
# sensor errors
# --------------------------------------------------------------------------

#: Per sensor kind: (low-pass Hz, white noise, flicker, turn-on bias, bias random walk per sqrt(s), range)
SENSOR_SPECS = {
    "leg_acc": dict(lp_hz=50.0, white=0.0025, flicker=0.0010, bias=0.004, rw=0.0, range_=3.0),
    "leg_gyro": dict(lp_hz=100.0, white=0.35, flicker=0.15, bias=1.2, rw=0.04, range_=500.0),
    "arm_gyro": dict(lp_hz=100.0, white=0.35, flicker=0.15, bias=1.2, rw=0.04, range_=500.0),
    "trunk_acc": dict(lp_hz=100.0, white=0.004, flicker=0.0015, bias=0.006, rw=0.0, range_=16.0),
    "trunk_gyro": dict(lp_hz=98.0, white=0.08, flicker=0.04, bias=0.5, rw=0.01, range_=2000.0),
    "trunk_mag": dict(lp_hz=40.0, white=0.0015, flicker=0.0008, bias=0.003, rw=0.0, range_=11.0),
}


def kind_of(unit: str, sensor: str) -> str:
    if unit in LEG_UNITS:
        return f"leg_{sensor}"
    if unit.endswith("_arm"):
        return f"arm_{sensor}"
    return f"trunk_{sensor}"


def flicker_noise(rng: np.random.Generator, n: int, fs_hz: float) -> np.ndarray:
    """1/f-like noise of unit RMS: equal-power Gauss-Markov processes (0.05, 0.5, 5, 50 s)."""
    out = np.zeros(n)
    for tau in (0.05, 0.5, 5.0, 50.0):
        a = np.exp(-1.0 / (tau * fs_hz))
        x = scipy.signal.lfilter([np.sqrt(1 - a * a)], [1.0, -a], rng.standard_normal(n),
                                 zi=[rng.standard_normal() * a])[0]
        out += x
    return out / 2.0


@dataclass(frozen=True)
class SensorErrors:
    """The drawn errors of one unit's sensor (see :data:`SENSOR_SPECS`)."""

    cross: np.ndarray  #: (3, 3) cross-axis sensitivity / misalignment, near identity
    bias: np.ndarray  #: (3,) turn-on bias, physical units
    clip: float  #: saturation level, physical units


def draw_errors(rng: np.random.Generator, kind: str, noise_scale: float,
                device_rng: np.random.Generator | None = None) -> SensorErrors:
    """Draw one sensor's errors.

    The cross-axis matrix and the saturation level are properties of the
    device and come from ``device_rng`` (the same in every recording of a
    device); the turn-on bias differs from power-up to power-up and comes
    from ``rng``. For the trunk's triaxial accelerometer and magnetometer,
    whose non-orthogonality is in the ellipsoid matrix ``S`` of the true
    constants, the cross-axis matrix is a pure small rotation (the chip's
    misalignment in the box), which an ellipsoid fit cannot see; for the
    other sensors it is a general near-identity matrix (about 1 %).
    """
    spec = SENSOR_SPECS[kind]
    drng = rng if device_rng is None else device_rng
    off = drng.normal(0, 0.008, (3, 3)) * (1 - np.eye(3))
    if kind in ("trunk_acc", "trunk_mag"):
        a = 0.5 * (off - off.T)  # skew part: a rotation by about 0.5 deg
        cross = scipy.linalg.expm(a)
    else:
        cross = np.eye(3) + off
    # datasheet ranges are minimum full scales; the real part saturates a little beyond
    clip = spec["range_"] * drng.uniform(1.02, 1.10)
    bias = rng.normal(0, spec["bias"], 3) * noise_scale
    return SensorErrors(cross=cross, bias=bias, clip=clip)


def measure(ideal: np.ndarray, kind: str, err: SensorErrors, rng: np.random.Generator,
            noise_scale: float, filt: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One triaxial sensor: physical (n_sim, 3) -> measured physical (n_gw, 3) at 200 Hz.

    Returns ``(measured, bias)``: the measurement (saturated, not quantised) and
    the total bias (turn-on + random walk) added to it, both at 200 Hz.
    """
    spec = SENSOR_SPECS[kind]
    x = ideal @ err.cross.T
    if filt:
        sos = scipy.signal.butter(2, spec["lp_hz"], fs=FS_SIM_HZ, output="sos")
        zi = scipy.signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
        x, _ = scipy.signal.sosfilt(sos, x, axis=0, zi=zi)
    x = x[::DECIMATE]
    n = x.shape[0]
    bias = np.tile(err.bias, (n, 1))
    if spec["rw"] > 0:
        bias = bias + np.cumsum(rng.standard_normal((n, 3)), axis=0) * spec["rw"] * noise_scale / np.sqrt(FS_GW_HZ)
    noise = (spec["white"] * rng.standard_normal((n, 3))
             + spec["flicker"] * np.stack([flicker_noise(rng, n, FS_GW_HZ) for _ in range(3)], axis=1))
    y = x + bias + noise_scale * noise
    return np.clip(y, -err.clip, err.clip), bias


def to_counts(measured: dict, profile: DeviceProfile, n: int) -> np.ndarray:
    """Quantise measured physical signals through ``profile`` (the TRUE constants).

    Parameters
    ----------
    measured : dict
        ``(unit, sensor) -> (n, 3)`` physical values (g, deg/s, Gauss).
    profile : DeviceProfile
        Channel map and the device's true calibration constants.
    n : int
        Number of samples.

    Returns
    -------
    ndarray of int16, shape (n, 23)
        Channels without a signal read the count of a zero input.
    """
    counts = np.zeros((n, len(profile.channels)))
    idx = {"x": 0, "y": 1, "z": 2}
    for c in profile.channels:
        col = c.channel - 1
        if c.sensor == "mag":
            v = measured.get(("trunk", "mag"), np.zeros((n, 3)))
            counts[:, col] = multiplex_magnetometer(counts_from_ellipsoid(v, profile.trunk_mag))
            continue
        v = measured.get((c.unit, c.sensor), np.zeros((n, 3)))
        if c.unit == "trunk" and c.sensor == "acc":
            raw = counts_from_ellipsoid(v, profile.trunk_acc)
            counts[:, col] = raw[:, idx[c.axis]]
        elif c.sensor == "acc":
            counts[:, col] = counts_from_acc(v[:, idx[c.axis]], profile.acc[c.unit][c.axis])
        else:
            counts[:, col] = counts_from_gyro(v[:, idx[c.axis]], profile.gyro[c.unit][c.axis])
    return np.clip(np.rint(counts), -32768, 32767).astype(np.int16)


@dataclass(frozen=True)
class RecordingErrors:
    """Every sensor error the model put into one recording, per ``(unit, sensor)`` (for evaluations).

    What an evaluation of a calibration needs to know of the simulated
    sensors (:func:`simulate_units` with ``keep_errors=True``,
    :func:`~gaitwatch_lib.simulate.manoeuvres.simulate_manoeuvre` with
    ``return_errors=True``); the counts are the same with or without it.

    Attributes
    ----------
    bias : dict (unit, sensor) -> ndarray, shape (n, 3)
        Bias: turn-on bias plus random walk, physical units (g, deg/s,
        Gauss), at 200 Hz (as ``info["bias"]`` of :func:`simulate_units`).
    error : dict (unit, sensor) -> ndarray, shape (n, 3)
        Total error ``y - (C x)[::DECIMATE]``: the measurement ``y``
        (saturated, not quantised) minus the ideal signal ``x`` through the
        cross-axis matrix ``C``, sampled at 200 Hz; physical units. Bias and
        noise (white and flicker), plus the anti-alias filter's effect and
        saturation, both nil at rest.
    cross : dict (unit, sensor) -> ndarray, shape (3, 3)
        The sensor's cross-axis / misalignment matrix ``C`` (:class:`SensorErrors`).
    """

    bias: dict
    error: dict
    cross: dict


def simulate_units(poses: dict, profile: DeviceProfile, rng: np.random.Generator, noise_scale: float,
                   field_n: np.ndarray, device_seed: int = 0, keep_errors: bool = False):
    """Counts of all units from their poses.

    Parameters
    ----------
    poses : dict unit -> (R (n_sim, 3, 3), p (n_sim, 3))
    profile : DeviceProfile
        The device's TRUE constants.
    rng : numpy Generator
    noise_scale : float
        Multiplies every noise and bias level (1 = the simulated device).
    field_n : (3,)
        Earth field in the navigation frame (Gauss).
    device_seed : int, default 0
        Seed of the device's fixed properties (cross-axis matrices,
        saturation levels): the same in every recording of one device.
    keep_errors : bool, default False
        Also return every sensor's total error and cross-axis matrix
        (``info["errors"]``); draws nothing more, the counts are the same.

    Returns
    -------
    counts : ndarray int16 (n_gw, 23)
    info : dict
        ``bias[(unit, sensor)]`` (n_gw, 3) true biases (physical units),
        ``saturated[(unit, sensor)]`` bool (n_gw,), ``clip`` levels,
        ``ideal[(unit, sensor)]`` the error-free 200 Hz signals; with
        ``keep_errors``, ``errors``: a :class:`RecordingErrors`.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.simulate.device import true_device_profile
    >>> still = (np.tile(np.eye(3), (50, 1, 1)), np.zeros((50, 3)))
    >>> poses = {u: still for u in ("left_shank", "left_arm", "trunk")}
    >>> counts, info = simulate_units(poses, true_device_profile(1), np.random.default_rng(0), 1.0,
    ...                               earth_field_n(0.0), keep_errors=True)
    >>> e = info["errors"]
    >>> print(counts.shape, e.error[("trunk", "gyro")].shape, e.cross[("trunk", "mag")].shape)
    (10, 23) (10, 3) (3, 3)
    """
    measured, biases, sat, clips, ideal_gw, total, cross = {}, {}, {}, {}, {}, {}, {}
    for unit, (R, p) in poses.items():
        sig = ideal_signals(R, p, field_n if unit == "trunk" else None)
        sensors = {"gyro": sig.gyro_dps}
        if not unit.endswith("_arm"):
            sensors["acc"] = sig.acc_g
        if unit == "trunk":
            sensors["mag"] = sig.mag_gauss
        for sensor, x in sensors.items():
            kind = kind_of(unit, sensor)
            drng = np.random.default_rng([int(device_seed) & 0xFFFFFFFF, zlib.crc32(f"{unit}/{sensor}".encode())])
            err = draw_errors(rng, kind, noise_scale, drng)
            y, b = measure(x, kind, err, rng, noise_scale)
            measured[(unit, sensor)] = y
            biases[(unit, sensor)] = b
            sat[(unit, sensor)] = np.any(np.abs(y) >= err.clip, axis=1)
            clips[(unit, sensor)] = err.clip
            ideal_gw[(unit, sensor)] = x[::DECIMATE]
            if keep_errors:
                # what the model added: the measurement minus the ideal signal through the cross-axis matrix
                total[(unit, sensor)] = y - (x @ err.cross.T)[::DECIMATE]
                cross[(unit, sensor)] = np.array(err.cross)
    n = next(iter(measured.values())).shape[0]
    info = dict(bias=biases, saturated=sat, clip=clips, ideal=ideal_gw)
    if keep_errors:
        info["errors"] = RecordingErrors(bias=biases, error=total, cross=cross)
    return to_counts(measured, profile, n), info
