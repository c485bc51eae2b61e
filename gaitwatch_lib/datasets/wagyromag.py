r"""The lab's Wagyromag pitch rig: CSV reader, calibration and trial records.

The Wagyromag is a triaxial IMU (accelerometer, gyroscope, magnetometer) of
the GaitWatch lab mounted on a mechanical rig that turns it about one axis;
a potentiometer on the axis gives the reference angle. The lab used it to
evaluate its gated Kalman filter (Olivares et al., "Gated Sensor Fusion",
INMED 2014). The files (``pitch_fast_slow_NN.CSV``, ``calib_wagyromag.mat``,
``LookUpTableSplineMapRaw2Deg.mat``), their layout and the lab's calibration
are described in docs/datasets.md, "The Wagyromag pitch rig"; they are read
from the shared data folder, never copied into the project.

Pipeline::

    raw = read_wagyromag_csv(path)                      # integer counts
    cal = load_wagyromag_calibration(directory)         # matrices, look-up
    trial = calibrate_wagyromag(raw, cal)               # physical units
    signals = trial.signals                             # what the rig methods take

The rig methods run on :attr:`WagyromagTrial.signals`
(:mod:`gaitwatch_lib.orientation.rig_methods`: by name, with their frozen
parameters); the Wagyromag benchmark scores them
(:mod:`gaitwatch_lib.benchmarks.wagyromag`) and ``gaitwatch tune wagyromag``
tunes them (:mod:`gaitwatch_lib.tuning.rig`).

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
(:func:`imu_frame_signals`);
:func:`~gaitwatch_lib.orientation.rig_pitch.rig_pitch_from_quat_deg` turns an
estimated orientation back into the rig angle.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.io

from gaitwatch_lib.errors import CalibrationError, FileFormatError
from gaitwatch_lib.orientation.pitch.intensity import fsd_intensity
from gaitwatch_lib.orientation.rig_pitch import RigSignals

#: Sampling rate of the Wagyromag recordings (Hz).
WAGYROMAG_FS_HZ = 40.0
#: Gravity the lab divided the calibrated accelerometer by (m/s^2).
WAGYROMAG_GRAVITY_MS2 = 9.797024
#: The column header of the CSV files (line 2).
WAGYROMAG_COLUMNS = ("Time", "Ax", "Ay", "Az", "Gx", "Gy", "Gz",
                     "Hx", "Hy", "Hz", "Temp", "AnBat", "Angle")
#: FSD threshold of the lab's Wagyromag gating on ``|a|`` (dB).
WAGYROMAG_FSD_THRESHOLD_DB = 6.0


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

    @cached_property
    def signals(self) -> RigSignals:
        """The inputs of the rig methods (:class:`~gaitwatch_lib.orientation.rig_pitch.RigSignals`), made once.

        The lab's X/Z-swapped accelerometer and the gyroscope in one frame
        (:func:`imu_frame_signals`), the g of the calibration
        (:data:`WAGYROMAG_GRAVITY_MS2`) and the lab's gating mask,
        :func:`~gaitwatch_lib.orientation.pitch.intensity.fsd_intensity` on
        ``|a|`` at :data:`WAGYROMAG_FSD_THRESHOLD_DB`.
        """
        gyro_dps, acc_g = imu_frame_signals(self)
        mask = fsd_intensity(np.linalg.norm(acc_g, axis=1), WAGYROMAG_FSD_THRESHOLD_DB).mask
        return RigSignals(fs_hz=self.fs_hz, pitch_rate_dps=self.pitch_rate_dps, acc_pitch_deg=self.acc_pitch_deg,
                          gyro_dps=gyro_dps, acc_g=acc_g, gravity_ms2=WAGYROMAG_GRAVITY_MS2, intense=mask)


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
    """Calibrate a Wagyromag recording exactly as the lab did (docs/datasets.md, "The lab's calibration").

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
    :func:`~gaitwatch_lib.orientation.rig_pitch.lever_compensated_acc_g` only reverses
    the fitted lever arm. :func:`~gaitwatch_lib.orientation.rig_pitch.rig_pitch_from_quat_deg`
    turns a filter's quaternion back into the rig angle.
    """
    return trial.gyro_dps, trial.acc_g


def intensity_mask(trial: WagyromagTrial) -> np.ndarray:
    """The lab's Wagyromag gating mask: FSD on ``|a|`` at 6 dB, shape (n,) bool (``trial.signals.intense``)."""
    return trial.signals.intense
