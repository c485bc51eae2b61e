"""The gaitmap example recording: foot IMUs and foot markers during real gait, read into the project's frame.

The gaitmap example (``../shared/data/real/gaitmap_example``): 38.7 s of
walking, an IMU on the lateral side of each foot at 204.8 Hz (x towards the
toes, z up; acc in m/s^2, gyro in deg/s; ``imu_sample.csv``) and heel
(``*_FCC``) and toe (``*_TOE``) markers at 100 Hz (mm, z up;
``mocap_sample.csv``), both CSV files with two header rows. The sensor data
are put into the project's frame and signs by :func:`to_project_frame`
(:mod:`gaitwatch_lib.conventions`: X towards the toes, Y right, Z down,
gravity-positive accelerometer in g), a rotation of 180 deg about x; the foot
pitch of the markers is the elevation of the heel-to-toe line
(:func:`foot_pitch_from_markers_deg`). The benchmark that scores the methods
on it is :mod:`gaitwatch_lib.benchmarks.gaitmap`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.errors import FileFormatError

#: Sampling rate of the IMUs (Hz).
IMU_RATE_HZ = 204.8
#: Frame rate of the motion capture (Hz).
MOCAP_RATE_HZ = 100.0
#: sensor frame (x toes, y left, z up) -> project body frame (X toes, Y right, Z down)
SENSOR_TO_BODY = np.diag([1.0, -1.0, -1.0])
#: The feet, each with its IMU (``{foot}_sensor``) and its heel and toe markers.
FEET = ("left", "right")


def _read_two_header_csv(path: Path):
    import pandas as pd  # heavy (0.3 s): loaded when a gaitmap file is read

    try:
        df = pd.read_csv(path, header=[0, 1], index_col=0)
    except Exception as exc:
        raise FileFormatError(path, f"not a gaitmap two-header-row CSV ({exc})") from None
    return df


def read_imu(path) -> dict:
    """``{foot: (acc_ms2 (n, 3), gyro_dps (n, 3))}`` in the sensor frame, from ``imu_sample.csv``."""
    path = Path(path)
    df = _read_two_header_csv(path)
    out = {}
    for foot in FEET:
        sensor = f"{foot}_sensor"
        try:
            acc = np.column_stack([df[(sensor, f"acc_{a}")] for a in "xyz"]).astype(float)
            gyr = np.column_stack([df[(sensor, f"gyr_{a}")] for a in "xyz"]).astype(float)
        except KeyError as exc:
            raise FileFormatError(path, f"column {exc} missing; expected acc_x..z and gyr_x..z of {sensor}") from None
        out[foot] = (acc, gyr)
    return out


def read_mocap(path) -> dict:
    """``{marker: positions_mm (n, 3)}`` from ``mocap_sample.csv``."""
    path = Path(path)
    df = _read_two_header_csv(path)
    markers = {}
    for name in dict.fromkeys(c[0] for c in df.columns):
        markers[name] = np.column_stack([df[(name, a)] for a in "xyz"]).astype(float)
    return markers


def to_project_frame(acc_ms2, gyro_dps):
    """Sensor data -> gravity-positive acc in g and gyro in deg/s in the project's body frame."""
    acc_b = np.asarray(acc_ms2, float) @ SENSOR_TO_BODY.T
    gyr_b = np.asarray(gyro_dps, float) @ SENSOR_TO_BODY.T
    return -acc_b / STANDARD_GRAVITY_MS2, gyr_b


def foot_pitch_from_markers_deg(heel_mm, toe_mm):
    """Elevation of the heel-to-toe line above the horizontal (deg), any walking direction."""
    d = np.asarray(toe_mm, float) - np.asarray(heel_mm, float)
    return np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
