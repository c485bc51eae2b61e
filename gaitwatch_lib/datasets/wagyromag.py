r"""The lab's Wagyromag pitch rig: CSV reader, calibration and trial records.

The Wagyromag is a triaxial IMU (accelerometer, gyroscope, magnetometer) of
the GaitWatch lab mounted on a mechanical rig that turns it about one axis;
a potentiometer on the axis gives the reference angle. The lab used it to
evaluate its gated Kalman filter (Olivares et al., "Gated Sensor Fusion",
INMED 2014). The files (``pitch_fast_slow_NN.CSV``, ``calib_wagyromag.mat``,
``LookUpTableSplineMapRaw2Deg.mat``) and their layout are described in
``shared/data/real/README.md`` (section ``wagyromag/``); they are read from
there, never copied into the project.

Pipeline::

    raw = read_wagyromag_csv(path)                      # integer counts
    cal = load_wagyromag_calibration(directory)         # matrices, look-up
    trial = calibrate_wagyromag(raw, cal)               # physical units

Rig pitch and the project convention
------------------------------------
The rig's angle (the potentiometer reference and the lab's accelerometer
pitch) is the *inclination* of the sensor's (swapped) ``-X`` axis from the
measured accelerometer vector, ``atan2(sqrt(ay^2 + az^2), -ax)``, in
[0, 180] degrees: an unsigned angle, which on this rig spans about 17 ... 90
degrees. Over the trials the rig turns about the calibrated gyro **Y** axis
and the calibrated gyro Y rate is positive when the rig angle increases
(correlation 0.99 with the derivative of the reference), so the rig angle
behaves as a pitch in the sense of :mod:`gaitwatch_lib.conventions`
(rotation about body Y, right-hand rule) up to a constant offset and sign
choice fixed by the rig: ``rig_pitch = offset + project_pitch`` with the
rate ``d(rig_pitch)/dt = gyro_y_dps``. The 2-state filters of
:mod:`gaitwatch_lib.orientation.pitch.kalman` therefore run directly on
``(pitch_rate_dps, acc_pitch_deg)`` and return the rig angle, which is
scored against ``reference_pitch_deg`` without any offset removed, as the
lab did.

For 3-D filters (vqf, the quaternion filters) the accelerometer of this
record, ``acc_g``, is in the lab's swapped axes, which are the gyro's axes
(:func:`imu_frame_signals`); :func:`rig_pitch_from_quat_deg` turns an
estimated orientation back into the rig angle.

Estimators (:data:`METHODS`, :func:`estimate_pitch`)
----------------------------------------------------
All run on the pitch-rate gyro and the accelerometer; their parameters are
:data:`FROZEN_PARAMS`, chosen by :func:`gaitwatch_lib.tuning.search.tune_parameters`
on trials 01-08 only. The 2-state filters use the physical
:class:`~gaitwatch_lib.orientation.pitch.kalman.KalmanParams` with the gyro noise fixed
at the quantisation noise of the gyro (:data:`WAGYROMAG_GYRO_NOISE_DPS`),
so only the accelerometer noise and the bias walk are tuned.

- ``acc-only``: the lab's accelerometer angle; ``gyro-integration``:
  trapezoid integration from the first accelerometer angle.
- ``kf``, ``gated-kf`` (the lab's FSD mask on ``|a|`` at 6 dB, its own
  accelerometer noise when intense), ``rts-smoother``: manual section 4.1.3
  and its offline smoother.
- ``lever-rts-smoother``, the best offline method here: the sensor sits
  ``(lever_x_m, lever_z_m)`` from the rig's axis, so the accelerometer also
  measures the tangential and centripetal acceleration of the rotation,
  :math:`\dot\omega \times p + \omega \times (\omega \times p)`, which
  the rate gyro gives (:func:`lever_compensated_acc_g`; the lab's 10-state
  EKF removes modelled motion acceleration the same way). The compensated
  accelerometer angle, plus the accelerometer's mounting angle on the rig
  arm relative to the potentiometer's zero (``acc_mount_offset_deg``, one
  constant for the rig, about 1.6 deg), is the observation of the RTS
  smoother. Five constants, all physical: two noise levels, two lever-arm
  coordinates (fitted: about 2 cm and 30 cm, the same within a few mm when
  fitted per trial), one mounting angle (the same within 0.2 deg per trial).
  ``lever-rts-smoother-no-mount`` leaves the mounting angle out.
- ``vqf-offline-6d``: vqf's offline 6D filter (``tauAcc`` tuned);
  ``vqf-offline-6d-mount`` gets the same mounting-angle constant as ours
  (tuned with ``tauAcc``), so that the two are compared on equal terms.
- :data:`LAB_METHODS`: the lab's KF and gated KF with ``(alpha, beta)``
  optimised on each scored trial (optimistic by construction).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io

from gaitwatch_lib.errors import CalibrationError, FileFormatError

#: Sampling rate of the Wagyromag recordings (Hz).
WAGYROMAG_FS_HZ = 40.0
#: Gravity the lab divided the calibrated accelerometer by (m/s^2).
WAGYROMAG_GRAVITY_MS2 = 9.797024
#: The column header of the CSV files (line 2).
WAGYROMAG_COLUMNS = ("Time", "Ax", "Ay", "Az", "Gx", "Gy", "Gz",
                     "Hx", "Hy", "Hz", "Temp", "AnBat", "Angle")
#: First sample the lab scored (0-based), after the filter settles.
WAGYROMAG_SCORE_FROM = 300


@dataclass(frozen=True)
class WagyromagRaw:
    """One Wagyromag CSV file as integer counts.

    Attributes
    ----------
    path : str
        The file read.
    counts : ndarray of int64, shape (n, 13)
        The data rows (first row, ``Time = 0``, dropped as the lab did), in the
        order of :data:`WAGYROMAG_COLUMNS`.
    """

    path: str
    counts: np.ndarray

    def column(self, name: str) -> np.ndarray:
        """Counts of one column by its header name (e.g. ``"Gy"``), shape (n,)."""
        if name not in WAGYROMAG_COLUMNS:
            raise KeyError(f"column {name!r} is not one of {WAGYROMAG_COLUMNS}")
        return self.counts[:, WAGYROMAG_COLUMNS.index(name)]

    @property
    def n_samples(self) -> int:
        return int(self.counts.shape[0])


@dataclass(frozen=True)
class WagyromagCalibration:
    """The lab's calibration of the Wagyromag (``calib_wagyromag.mat``) and look-up table.

    Attributes
    ----------
    ka, ra : ndarray, shape (3, 3)
        Accelerometer scale (counts per m/s^2, diagonal) and misalignment.
    ba : ndarray, shape (3,)
        Accelerometer offset (counts).
    kg, rg : ndarray, shape (3, 3)
        Gyroscope scale (counts per deg/s, diagonal) and misalignment.
    bg : ndarray, shape (3,)
        Gyroscope offset (counts, cast to float from the file's uint16).
    s, t : ndarray, shape (3, 3)
        Magnetometer scale and misalignment.
    b : ndarray, shape (3,)
        Magnetometer offset (counts).
    y_spline : ndarray, shape (644,)
        Reference angle in degrees of raw potentiometer values 1 ... 644.
    """

    ka: np.ndarray
    ra: np.ndarray
    ba: np.ndarray
    kg: np.ndarray
    rg: np.ndarray
    bg: np.ndarray
    s: np.ndarray
    t: np.ndarray
    b: np.ndarray
    y_spline: np.ndarray


@dataclass(frozen=True)
class WagyromagTrial:
    """One calibrated Wagyromag trial (see :mod:`gaitwatch_lib.datasets.wagyromag` for the rig angle).

    Attributes
    ----------
    name : str
        Trial number as in the file name (``"01"``), or the file stem.
    fs_hz : float
        Sampling rate, 40 Hz.
    time_s : ndarray, shape (n,)
        ``arange(n) / fs_hz`` (the file's ``Time`` counts modulo 100 and is
        not a clock).
    acc_g : ndarray, shape (n, 3)
        Calibrated accelerometer in g, in the lab's axes (X and Z swapped).
    gyro_dps : ndarray, shape (n, 3)
        Calibrated gyroscope in deg/s, first sample of each axis subtracted,
        Z negated (the lab's processing).
    mag : ndarray, shape (n, 3)
        Calibrated magnetometer (arbitrary units), Y and Z negated.
    pitch_rate_dps : ndarray, shape (n,)
        The pitch-rate gyro: ``gyro_dps[:, 1]``.
    acc_pitch_deg : ndarray, shape (n,)
        Accelerometer rig angle ``atan2(sqrt(ay^2 + az^2), -ax)`` (degrees).
    reference_pitch_deg : ndarray, shape (n,)
        Potentiometer reference ``y_spline[Angle - 1]`` (degrees).
    """

    name: str
    fs_hz: float
    time_s: np.ndarray
    acc_g: np.ndarray
    gyro_dps: np.ndarray
    mag: np.ndarray
    pitch_rate_dps: np.ndarray
    acc_pitch_deg: np.ndarray
    reference_pitch_deg: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])


def read_wagyromag_csv(path) -> WagyromagRaw:
    """Read a Wagyromag CSV file (``pitch_fast_slow_NN.CSV``).

    Parameters
    ----------
    path : str or Path
        The file. Line 1 is ``WAGYRO;10``, line 2 the header
        ``Time;Ax;Ay;Az;Gx;Gy;Gz;Hx;Hy;Hz;Temp;AnBat;Angle``, then rows of
        integer counts, each ending with ``;``.

    Returns
    -------
    WagyromagRaw
        The counts with the first data row (``Time = 0``) dropped, as the
        lab's loader did.

    Raises
    ------
    FileFormatError
        If the first line, the header or a data row does not match, naming
        the file, the line number and what was found.

    Examples
    --------
    >>> from gaitwatch_lib.paths import shared_dir
    >>> raw = read_wagyromag_csv(shared_dir() / "data/real/wagyromag/pitch_fast_slow_01.CSV")
    ... # doctest: +SKIP
    >>> raw.counts.shape  # doctest: +SKIP
    (2799, 13)
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not an ASCII Wagyromag CSV file ({exc})") from None
    lines = text.splitlines()
    if len(lines) < 3:
        raise FileFormatError(path, f"expected a 'WAGYRO;10' line, a header and data rows, "
                                    f"found {len(lines)} line(s)")
    if not lines[0].strip().startswith("WAGYRO"):
        raise FileFormatError(path, f"line 1 should be 'WAGYRO;10', found {lines[0][:40]!r}")
    header = tuple(c.strip() for c in lines[1].strip().rstrip(";").split(";"))
    if header != WAGYROMAG_COLUMNS:
        raise FileFormatError(path, f"line 2 (header) should be {';'.join(WAGYROMAG_COLUMNS)!r}, "
                                    f"found {lines[1].strip()!r}")
    rows = []
    for i, line in enumerate(lines[2:], start=3):
        s = line.strip()
        if not s:
            continue
        fields = s.rstrip(";").split(";")
        if len(fields) != len(WAGYROMAG_COLUMNS):
            raise FileFormatError(path, f"line {i}: expected {len(WAGYROMAG_COLUMNS)} values, "
                                        f"found {len(fields)}: {s[:60]!r}")
        try:
            rows.append([int(f) for f in fields])
        except ValueError:
            raise FileFormatError(path, f"line {i}: non-integer value in {s[:60]!r}") from None
    if len(rows) < 2:
        raise FileFormatError(path, "no data rows after the first (Time = 0) row")
    counts = np.asarray(rows[1:], dtype=np.int64)
    return WagyromagRaw(path=str(path), counts=counts)


def _mat_field(path, d, name, shape):
    if name not in d:
        raise FileFormatError(path, f"variable {name!r} missing (found {sorted(k for k in d if not k.startswith('__'))})")
    v = np.asarray(d[name]).astype(float)  # bg is uint16 in the file: cast before any subtraction
    if v.size != int(np.prod(shape)):
        raise FileFormatError(path, f"variable {name!r} has shape {v.shape}, expected {shape}")
    return v.reshape(shape)


def load_wagyromag_calibration(directory) -> WagyromagCalibration:
    """Load ``calib_wagyromag.mat`` and ``LookUpTableSplineMapRaw2Deg.mat`` from a folder.

    Parameters
    ----------
    directory : str or Path
        Folder holding both files (the trials' folder).

    Returns
    -------
    WagyromagCalibration
        All matrices as float64 (``bg``, stored as uint16, is cast so that
        ``raw - bg`` can be negative).

    Raises
    ------
    FileNotFoundError
        If a file is missing (naming it).
    FileFormatError
        If a variable is missing or of the wrong size, or the look-up table is
        not strictly increasing.
    """
    directory = Path(directory)
    cal_path = directory / "calib_wagyromag.mat"
    lut_path = directory / "LookUpTableSplineMapRaw2Deg.mat"
    for p in (cal_path, lut_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p}: Wagyromag calibration file not found")
    d = scipy.io.loadmat(cal_path)
    m = {k: _mat_field(cal_path, d, k, (3, 3)) for k in ("Ka", "Ra", "Kg", "Rg", "S", "T")}
    v = {k: _mat_field(cal_path, d, k, (3,)) for k in ("ba", "bg", "b")}
    lut = scipy.io.loadmat(lut_path)
    if "y_spline" not in lut:
        raise FileFormatError(lut_path, "variable 'y_spline' missing")
    y = np.asarray(lut["y_spline"], dtype=float).ravel()
    if y.size < 2 or not np.all(np.diff(y) > 0):
        raise FileFormatError(lut_path, "'y_spline' must be a strictly increasing vector")
    return WagyromagCalibration(ka=m["Ka"], ra=m["Ra"], ba=v["ba"], kg=m["Kg"], rg=m["Rg"],
                                bg=v["bg"], s=m["S"], t=m["T"], b=v["b"], y_spline=y)


def calibrate_wagyromag(raw: WagyromagRaw, calibration: WagyromagCalibration,
                        name: str | None = None) -> WagyromagTrial:
    """Calibrate a Wagyromag recording exactly as the lab did (shared README).

    Parameters
    ----------
    raw : WagyromagRaw
        From :func:`read_wagyromag_csv`.
    calibration : WagyromagCalibration
        From :func:`load_wagyromag_calibration`.
    name : str, optional
        Trial name; default: the two digits at the end of the file stem
        (``"01"``), or the stem.

    Returns
    -------
    WagyromagTrial

    Raises
    ------
    CalibrationError
        If a raw ``Angle`` value falls outside the look-up table (1 ... 644).

    Notes
    -----
    Accelerometer: :math:`a = R_a^{-1} K_a^{-1} (raw - b_a)` in m/s^2, divided
    by g = 9.797024 m/s^2, then X and Z swapped. Gyroscope:
    :math:`\\omega = R_g^{-1} K_g^{-1} (raw - b_g)` in deg/s, the first sample
    of each axis subtracted, Z negated. Magnetometer:
    :math:`h = T^{-1} S^{-1} (raw - b)`, Y and Z negated. Accelerometer pitch
    :math:`\\operatorname{atan2}(\\sqrt{a_y^2 + a_z^2}, -a_x)` with the swapped X.
    Reference: ``y_spline[Angle - 1]`` (MATLAB's 1-based index).
    """
    c = calibration
    acc_raw = np.column_stack([raw.column(k) for k in ("Ax", "Ay", "Az")]).astype(float)
    gyr_raw = np.column_stack([raw.column(k) for k in ("Gx", "Gy", "Gz")]).astype(float)
    mag_raw = np.column_stack([raw.column(k) for k in ("Hx", "Hy", "Hz")]).astype(float)
    acc = np.linalg.solve(c.ra @ c.ka, (acc_raw - c.ba).T).T / WAGYROMAG_GRAVITY_MS2
    acc = acc[:, [2, 1, 0]]
    gyr = np.linalg.solve(c.rg @ c.kg, (gyr_raw - c.bg).T).T
    gyr = gyr - gyr[0]
    gyr[:, 2] *= -1.0
    mag = np.linalg.solve(c.t @ c.s, (mag_raw - c.b).T).T
    mag[:, 1:] *= -1.0
    angle = raw.column("Angle")
    bad = (angle < 1) | (angle > c.y_spline.size)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise CalibrationError(f"{raw.path}: raw Angle {int(angle[i])} at data row {i} is outside "
                               f"the look-up table 1 ... {c.y_spline.size}")
    ref = c.y_spline[angle - 1]
    acc_pitch = np.degrees(np.arctan2(np.hypot(acc[:, 1], acc[:, 2]), -acc[:, 0]))
    if name is None:
        stem = Path(raw.path).stem
        name = stem[-2:] if stem[-2:].isdigit() else stem
    n = raw.n_samples
    return WagyromagTrial(name=name, fs_hz=WAGYROMAG_FS_HZ,
                          time_s=np.arange(n) / WAGYROMAG_FS_HZ, acc_g=acc, gyro_dps=gyr,
                          mag=mag, pitch_rate_dps=gyr[:, 1].copy(), acc_pitch_deg=acc_pitch,
                          reference_pitch_deg=ref)


def load_wagyromag_trials(directory, pattern: str = "pitch_fast_slow_*.CSV") -> list[WagyromagTrial]:
    """Read and calibrate every trial CSV of a folder (calibration files from the same folder).

    Parameters
    ----------
    directory : str or Path
        Folder with the CSV files and the two calibration files.
    pattern : str, default ``"pitch_fast_slow_*.CSV"``
        Glob of the trial files, sorted by name.

    Returns
    -------
    list of WagyromagTrial

    Raises
    ------
    FileNotFoundError
        If the folder holds no file matching ``pattern`` or a calibration
        file is missing.
    """
    directory = Path(directory)
    files = sorted(directory.glob(pattern))
    if not files:
        raise FileNotFoundError(f"{directory}: no Wagyromag trial matching {pattern!r}")
    cal = load_wagyromag_calibration(directory)
    return [calibrate_wagyromag(read_wagyromag_csv(f), cal) for f in files]


def imu_frame_signals(trial: WagyromagTrial):
    """Gyro and accelerometer of a trial in one frame, for 3-D filters.

    Parameters
    ----------
    trial : WagyromagTrial

    Returns
    -------
    gyro_dps : ndarray, shape (n, 3)
        ``trial.gyro_dps``.
    acc_g : ndarray, shape (n, 3)
        ``trial.acc_g`` (the lab's swapped axes), to be used as a
        gravity-positive reading (see :mod:`gaitwatch_lib.conventions`).

    Notes
    -----
    The lab's X/Z swap puts the accelerometer in the gyro's axes: in the
    coordinates ``(x_lab, y, z_lab)`` a world-fixed vector ``v`` evolves as
    ``dv/dt = -omega x v`` with ``omega = gyro`` (checked on the data by
    ``tests/test_wagyromag.py``: the planar angle ``atan2(-a_z, -a_x)``
    increases at the gyro Y rate). The calibrated accelerometer is taken
    as gravity-positive, the lab's sign (its pitch formula measures the angle
    from ``-X``). The data alone cannot tell the two signs apart: the
    kinematics are invariant under ``v -> -v``, and reversing the sign in
    :func:`lever_compensated_acc_g` only reverses the fitted lever arm.
    :func:`rig_pitch_from_quat_deg` turns a filter's quaternion back into
    the rig angle.
    """
    return trial.gyro_dps, trial.acc_g


def rig_pitch_from_gravity_deg(vec) -> np.ndarray:
    """Rig angle of an accelerometer (or estimated vertical) in the lab's axes.

    Parameters
    ----------
    vec : array_like, shape (..., 3)
        Vector in the lab's swapped axes (those of ``WagyromagTrial.acc_g``).

    Returns
    -------
    ndarray, shape (...)
        ``atan2(sqrt(v_y^2 + v_z^2), -v_x)`` in degrees, in [0, 180].
    """
    v = np.asarray(vec, dtype=float)
    return np.degrees(np.arctan2(np.hypot(v[..., 1], v[..., 2]), -v[..., 0]))


def rig_pitch_from_quat_deg(quat, nav_frame: str = "ned") -> np.ndarray:
    """Rig angle of orientation quaternions estimated from :func:`imu_frame_signals`.

    Parameters
    ----------
    quat : array_like, shape (n, 4)
        Scalar-first unit quaternions, body to navigation.
    nav_frame : {"ned", "enu"}, default "ned"
        ``"ned"``: this project's z-down navigation frame, the filter fed
        ``acc_g`` as gravity-positive (see :mod:`gaitwatch_lib.conventions`);
        ``"enu"``: a z-up frame, the filter fed the specific force
        ``-acc_g`` (vqf).

    Returns
    -------
    ndarray, shape (n,)
        :func:`rig_pitch_from_gravity_deg` of the estimated direction of
        gravity in the body frame, ``R.T @ [0, 0, 1]`` (ned) or
        ``-R.T @ [0, 0, 1]`` (enu), i.e. of the accelerometer at rest.

    Raises
    ------
    ValueError
        For another ``nav_frame``.
    """
    from gaitwatch_lib.conventions import quat_to_matrix

    if nav_frame not in ("ned", "enu"):
        raise ValueError(f"nav_frame must be 'ned' or 'enu', got {nav_frame!r}")
    down = quat_to_matrix(quat)[..., 2, :]
    return rig_pitch_from_gravity_deg(down if nav_frame == "ned" else -down)


# ---------------------------------------------------------------------------
# pitch estimators on a trial, and their frozen parameters
# ---------------------------------------------------------------------------

#: Standard deviation of the gyro's quantisation noise (deg/s): one count of
#: the pitch-rate axis is 1 / Kg[1, 1] = 12.8 deg/s, a uniform rounding error
#: has SD step / sqrt(12). Used, not tuned, as ``KalmanParams.gyro_noise_dps``
#: of every 2-state filter here: it fixes the scale of Q and R (only their
#: ratios change the estimate), so the tuned values stay physical.
WAGYROMAG_GYRO_NOISE_DPS = 12.8 / np.sqrt(12.0)
#: FSD threshold of the lab's Wagyromag gating on ``|a|`` (dB).
WAGYROMAG_FSD_THRESHOLD_DB = 6.0
#: Cut-off (Hz) of the zero-phase low-pass before differentiating the rate
#: for the lever-arm model (the rig's motion is below 3 Hz; the 12.8 deg/s
#: quantisation is not).
WAGYROMAG_LEVER_CUTOFF_HZ = 6.0

# FROZEN_PARAMS: produced by tune_parameters (gaitwatch_lib.tuning.search) on trials
# 01-08 ONLY, by the command
#     gaitwatch bench wagyromag ../shared/data/real/wagyromag --tune
# (which prints them as JSON); trials 09-16 were never used. Do not edit by
# hand: re-run the command and paste its output.
FROZEN_PARAMS = {
    "kf": {  # mean RMSE on 01-08: 2.958 deg
        "acc_noise_deg": 8.051973941713245,
        "bias_walk_dps_per_s": 0.5239949688056028,
    },
    "gated-kf": {  # mean RMSE on 01-08: 2.579 deg
        "acc_noise_deg": 10.509815716081333,
        "intense_acc_noise_deg": 36.77779152420638,
        "bias_walk_dps_per_s": 0.7372803081234583,
    },
    "rts-smoother": {  # mean RMSE on 01-08: 1.749 deg
        "acc_noise_deg": 14.422397658509892,
        "bias_walk_dps_per_s": 0.16665317784630973,
    },
    "lever-rts-smoother": {  # mean RMSE on 01-08: 0.585 deg
        "acc_noise_deg": 0.7111841678306268,
        "bias_walk_dps_per_s": 0.31955871909128747,
        "lever_x_m": 0.020152004314190335,
        "lever_z_m": 0.3044914603135586,
        "acc_mount_offset_deg": 1.5649968245852937,
    },
    "lever-rts-smoother-no-mount": {  # mean RMSE on 01-08: 1.457 deg
        "acc_noise_deg": 4.454752952000932,
        "bias_walk_dps_per_s": 0.6349361132594096,
        "lever_x_m": 0.05383880110359386,
        "lever_z_m": 0.4342110792698846,
    },
    "vqf-offline-6d": {  # mean RMSE on 01-08: 1.736 deg
        "tau_acc_s": 0.7562998164371353,
    },
    "vqf-offline-6d-mount": {  # mean RMSE on 01-08: 0.708 deg
        "tau_acc_s": 0.7198393805949007,
        "acc_mount_offset_deg": 1.5850183585043522,
    },
}


def _rmse(estimate_deg, trial: WagyromagTrial, start: int = WAGYROMAG_SCORE_FROM) -> float:
    e = np.asarray(estimate_deg)[start:] - trial.reference_pitch_deg[start:]
    return float(np.sqrt(np.mean(e * e)))


def score_rmse_deg(estimate_deg, trial: WagyromagTrial, start: int = WAGYROMAG_SCORE_FROM) -> float:
    """RMSE (degrees) of an angle estimate against the trial's reference, as the lab scored it.

    Parameters
    ----------
    estimate_deg : array_like, shape (n,)
        Rig angle estimate (degrees).
    trial : WagyromagTrial
    start : int, default 300
        First scored sample (the filter settles before it).

    Returns
    -------
    float
        RMSE over samples ``start ...`` against the absolute reference, no
        offset removed.

    Raises
    ------
    ValueError
        If the lengths differ or fewer than ``start + 1`` samples exist.
    """
    e = np.asarray(estimate_deg, dtype=float)
    if e.shape != trial.reference_pitch_deg.shape:
        raise ValueError(f"estimate_deg has shape {e.shape}, the trial {trial.name} {trial.reference_pitch_deg.shape}")
    if e.shape[0] <= start:
        raise ValueError(f"trial {trial.name} has {e.shape[0]} samples; scoring starts at {start}")
    return _rmse(e, trial, start)


_MASK_CACHE: dict = {}


def intensity_mask(trial: WagyromagTrial) -> np.ndarray:
    """The lab's Wagyromag gating mask: FSD on ``|a|`` at 6 dB, shape (n,) bool.

    Cached per trial object (tuning evaluates it thousands of times); the
    cache holds the trial itself, so an id is never reused while cached.
    """
    from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity

    hit = _MASK_CACHE.get(id(trial))
    if hit is not None and hit[0] is trial:
        return hit[1]
    mask = fsd_intensity(np.linalg.norm(trial.acc_g, axis=1), WAGYROMAG_FSD_THRESHOLD_DB).mask
    if len(_MASK_CACHE) > 64:
        _MASK_CACHE.clear()
    _MASK_CACHE[id(trial)] = (trial, mask)
    return mask


def lever_compensated_acc_g(trial: WagyromagTrial, lever_x_m: float, lever_z_m: float) -> np.ndarray:
    """Accelerometer of a trial with the rig's rotational acceleration removed, shape (n, 3), g.

    The sensor turns about a fixed axis parallel to its Y axis at
    ``(lever_x_m, lever_z_m)`` from it (lab axes, metres); see
    :func:`gaitwatch_lib.orientation.pitch.kalman.lever_arm_acceleration_g` (the
    accelerometer is gravity-positive in these axes).
    """
    from gaitwatch_lib.orientation.pitch.kalman import lever_arm_acceleration_g

    return trial.acc_g + lever_arm_acceleration_g(trial.pitch_rate_dps, trial.fs_hz,
                                                  (lever_x_m, lever_z_m), WAGYROMAG_LEVER_CUTOFF_HZ,
                                                  WAGYROMAG_GRAVITY_MS2)


def _kp(acc_noise_deg, bias_walk_dps_per_s):
    from gaitwatch_lib.orientation.pitch.kalman import KalmanParams

    return KalmanParams(gyro_noise_dps=WAGYROMAG_GYRO_NOISE_DPS,
                        bias_walk_dps_per_s=bias_walk_dps_per_s, acc_noise_deg=acc_noise_deg)


def _m_acc(trial, p):
    return trial.acc_pitch_deg


def _m_gyro(trial, p):
    from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid

    return integrate_trapezoid(trial.pitch_rate_dps, trial.fs_hz, trial.acc_pitch_deg[0])


def _m_kf(trial, p):
    from gaitwatch_lib.orientation.pitch.kalman import kalman_pitch

    return kalman_pitch(trial.pitch_rate_dps, trial.acc_pitch_deg, trial.fs_hz,
                        _kp(p["acc_noise_deg"], p["bias_walk_dps_per_s"])).pitch_deg


def _m_gated(trial, p, smooth=False):
    from gaitwatch_lib.orientation.pitch.kalman import gated_kalman_pitch

    return gated_kalman_pitch(trial.pitch_rate_dps, trial.acc_pitch_deg, trial.fs_hz,
                              intensity_mask(trial),
                              calm=_kp(p["acc_noise_deg"], p["bias_walk_dps_per_s"]),
                              intense_params=_kp(p["intense_acc_noise_deg"], p["bias_walk_dps_per_s"]),
                              smooth=smooth).pitch_deg


def _m_rts(trial, p):
    from gaitwatch_lib.orientation.pitch.kalman import smooth_pitch

    return smooth_pitch(trial.pitch_rate_dps, trial.acc_pitch_deg, trial.fs_hz,
                        _kp(p["acc_noise_deg"], p["bias_walk_dps_per_s"])).pitch_deg


def _m_lever_rts(trial, p):
    from gaitwatch_lib.orientation.pitch.kalman import smooth_pitch

    acc = lever_compensated_acc_g(trial, p["lever_x_m"], p["lever_z_m"])
    z = rig_pitch_from_gravity_deg(acc) + p.get("acc_mount_offset_deg", 0.0)
    return smooth_pitch(trial.pitch_rate_dps, z, trial.fs_hz,
                        _kp(p["acc_noise_deg"], p["bias_walk_dps_per_s"])).pitch_deg


def _m_vqf(trial, p):
    import vqf

    from gaitwatch_lib.conventions import specific_force_from_gravity_positive

    gyro, acc_g = imu_frame_signals(trial)
    gyr = np.ascontiguousarray(np.radians(gyro))
    # vqf: rad/s, specific force in m/s^2, z-up (ENU) navigation frame
    acc = np.ascontiguousarray(specific_force_from_gravity_positive(acc_g) * WAGYROMAG_GRAVITY_MS2)
    out = vqf.offlineVQF(gyr, acc, None, 1.0 / trial.fs_hz, {"tauAcc": float(p["tau_acc_s"])})
    # a mounting offset of the accelerometer about the rig axis shifts the
    # rig angle by the same amount: added to the output
    return rig_pitch_from_quat_deg(out["quat6D"], "enu") + p.get("acc_mount_offset_deg", 0.0)


def _m_lab_kf(trial, p):
    from gaitwatch_lib.orientation.pitch.kalman import lab_kalman_pitch

    return lab_kalman_pitch(trial.pitch_rate_dps, trial.acc_pitch_deg, trial.fs_hz,
                            p["alpha"], p["beta"]).pitch_deg


def _m_lab_gated(trial, p):
    from gaitwatch_lib.orientation.pitch.kalman import lab_gated_kalman_pitch

    return lab_gated_kalman_pitch(trial.pitch_rate_dps, trial.acc_pitch_deg, trial.fs_hz,
                                  intensity_mask(trial), (p["alpha_calm"], p["beta_calm"]),
                                  (p["alpha_intense"], p["beta_intense"])).pitch_deg


#: Estimators on a trial: name -> (function(trial, params) -> pitch_deg (n,),
#: initial parameters for tuning, names tuned linearly rather than in log space).
METHODS = {
    "acc-only": (_m_acc, {}, ()),
    "gyro-integration": (_m_gyro, {}, ()),
    "kf": (_m_kf, {"acc_noise_deg": 5.0, "bias_walk_dps_per_s": 0.1}, ()),
    "gated-kf": (_m_gated, {"acc_noise_deg": 5.0, "intense_acc_noise_deg": 20.0,
                            "bias_walk_dps_per_s": 0.1}, ()),
    "rts-smoother": (_m_rts, {"acc_noise_deg": 5.0, "bias_walk_dps_per_s": 0.1}, ()),
    "lever-rts-smoother": (_m_lever_rts, {"acc_noise_deg": 5.0, "bias_walk_dps_per_s": 0.1,
                                          "lever_x_m": 0.05, "lever_z_m": 0.3,
                                          "acc_mount_offset_deg": 1.0},
                           ("lever_x_m", "lever_z_m", "acc_mount_offset_deg")),
    "lever-rts-smoother-no-mount": (_m_lever_rts, {"acc_noise_deg": 5.0, "bias_walk_dps_per_s": 0.1,
                                                   "lever_x_m": 0.05, "lever_z_m": 0.3},
                                    ("lever_x_m", "lever_z_m")),
    "vqf-offline-6d": (_m_vqf, {"tau_acc_s": 3.0}, ()),
    "vqf-offline-6d-mount": (_m_vqf, {"tau_acc_s": 3.0, "acc_mount_offset_deg": 1.0},
                             ("acc_mount_offset_deg",)),
}
#: The lab's filters, optimised on each scored trial (reference facts section 6).
LAB_METHODS = {
    "lab-kf-optimised-per-trial": (_m_lab_kf, {"alpha": 1000.0, "beta": 0.001}, ()),
    "lab-gated-kf-optimised-per-trial": (_m_lab_gated, {"alpha_calm": 100.0, "beta_calm": 0.001,
                                                        "alpha_intense": 10000.0,
                                                        "beta_intense": 1e-5}, ()),
}


def estimate_pitch(trial: WagyromagTrial, method: str, params: dict | None = None) -> np.ndarray:
    """Rig angle of a trial by one of :data:`METHODS` or :data:`LAB_METHODS`.

    Parameters
    ----------
    trial : WagyromagTrial
    method : str
        A key of :data:`METHODS` (see the module docstring) or of
        :data:`LAB_METHODS`.
    params : dict, optional
        Parameters; default :data:`FROZEN_PARAMS` of the method (tuned on
        trials 01-08). Required for the lab's methods.

    Returns
    -------
    ndarray, shape (n,)
        Rig angle in degrees (see the module docstring for its relation to
        :mod:`gaitwatch_lib.conventions`).

    Raises
    ------
    KeyError
        Unknown method (listing the known ones).
    ValueError
        Missing parameters.
    """
    table = {**METHODS, **LAB_METHODS}
    if method not in table:
        raise KeyError(f"unknown method {method!r}; known: {sorted(table)}")
    fn, initial, _lin = table[method]
    if params is None:
        if method in LAB_METHODS:
            raise ValueError(f"{method} needs params (it is optimised per trial)")
        params = FROZEN_PARAMS.get(method, {} if not initial else None)
        if params is None:
            raise ValueError(f"no frozen parameters for {method}; run the tuning "
                             f"(gaitwatch bench wagyromag DIR --tune)")
    missing = set(initial) - set(params)
    if missing:
        raise ValueError(f"{method}: params lack {sorted(missing)}")
    return fn(trial, params)
