"""``gaitwatch bench gaitmap DIR``: real gait, foot IMUs against foot markers.

The gaitmap example (``../shared/data/real/gaitmap_example``, read by
:mod:`gaitwatch_lib.datasets.gaitmap`): 38.7 s of walking, an IMU on the
lateral side of each foot at 204.8 Hz (x towards the toes, z up; acc in
m/s^2, gyro in deg/s) and heel (``*_FCC``) and toe (``*_TOE``) markers at
100 Hz (mm, z up). The same machinery as the study's validation runs on it:

1. the sensor data are put into the project's frame and signs
   (:mod:`gaitwatch_lib.conventions`: X towards the toes, Y right, Z down,
   gravity-positive accelerometer in g), a rotation of 180 deg about x;
2. the foot pitch from the markers is the elevation of the heel-to-toe line;
3. the clocks are synchronised by :func:`gaitwatch_lib.validation.synchronisation.estimate_sync`
   from the gyro rate and the marker pitch (the streams start together, so
   the offset found should be 0; ``--shift-s`` removes that much of the start
   of the marker stream to show that a known offset is found);
4. every method estimates the foot pitch, its static offset over the quiet
   standing at the start is removed, and the pitch RMSE against the markers is
   scored over the overlap.

The planar methods (leg methods of the registry, :mod:`gaitwatch_lib.orientation.methods`:
``acc``, ``kf``, ``smoother``, ``inertial``, with their frozen parameters) use only the
pitch-axis gyroscope and the X/Z accelerometer, as a GaitWatch leg unit provides; a foot also
rolls and turns in swing, which costs them here, while the 6D methods (triaxial:
``mekf-offline``, ``vqf-offline-6d``) use all axes. ``inertial+turns`` is ``inertial`` given the
rate about the vertical (:mod:`gaitwatch_lib.orientation.pitch.turn_crosstalk`), here from the foot
unit's own three axes (a GaitWatch takes the trunk box's): the subject turns several times in this
walk, and each turn leaks into the pitch-axis gyroscope.

Prints one JSON line per foot and method ``{"trial", "method", "rmse_deg",
"offset_s"}`` and one per method with ``"trial": "mean"``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitwatch_lib.benchmarks import emit
from gaitwatch_lib.conventions import quat_pitch_deg
from gaitwatch_lib.datasets.gaitmap import (FEET, IMU_RATE_HZ, MOCAP_RATE_HZ, foot_pitch_from_markers_deg, read_imu,
    read_mocap, to_project_frame)
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.orientation.leg_pitch import leg_pitch
from gaitwatch_lib.orientation.methods import LEG, TRIAXIAL, method
from gaitwatch_lib.orientation.pitch.turn_crosstalk import vertical_rate_dps
from gaitwatch_lib.validation.metrics import agreement, quiet_period, static_offset_deg
from gaitwatch_lib.validation.synchronisation import estimate_sync


#: The registry's methods run on each foot: (family, name), in print order.
FOOT_METHODS = ((LEG, "acc"), (LEG, "kf"), (LEG, "smoother"), (LEG, "inertial"), (LEG, "inertial+turns"),
                (TRIAXIAL, "mekf-offline"), (TRIAXIAL, "vqf-offline-6d"))


def foot_methods(acc_g, gyro_dps, fs_hz) -> dict:
    """Foot pitch (deg) by each of :data:`FOOT_METHODS`: ours and vqf in the same run.

    Leg methods get the pitch-axis rate and the X/Z accelerometer (frozen
    parameters, :func:`~gaitwatch_lib.orientation.leg_pitch.leg_pitch`; ``inertial+turns``
    with the foot's rate about the vertical); triaxial ones all axes (rad/s), their quaternion's pitch.
    """
    w, a2 = gyro_dps[:, 1], acc_g[:, [0, 2]]
    gyr_rps = np.radians(gyro_dps)
    out = {}
    for needs, name in FOOT_METHODS:
        if name == "inertial+turns":
            out[name] = leg_pitch("inertial", w, a2, fs_hz, vertical_rate_dps=vertical_rate_dps(gyro_dps, acc_g, fs_hz))
        elif needs == LEG:
            out[name] = leg_pitch(name, w, a2, fs_hz)
        else:
            out[name] = quat_pitch_deg(method(name, TRIAXIAL).function(gyr_rps, acc_g, fs_hz))
    return out


def run(directory, shift_s: float = 0.0, out=None) -> list[dict]:
    """Run the benchmark (see the module docstring); returns the records printed."""
    directory = Path(directory)
    imu = read_imu(directory / "imu_sample.csv")
    mocap = read_mocap(directory / "mocap_sample.csv")
    drop = int(round(shift_s * MOCAP_RATE_HZ))
    if drop < 0:
        raise ValueError(f"shift_s={shift_s!r}: must be >= 0 (the marker stream's start is removed)")
    records = []
    for foot in FEET:
        acc_g, gyr = to_project_frame(*imu[foot])
        n = len(gyr)
        t = np.arange(n) / IMU_RATE_HZ
        side = foot[0].upper()
        try:
            heel, toe = mocap[f"{side}_FCC"], mocap[f"{side}_TOE"]
        except KeyError as exc:
            raise FileFormatError(directory / "mocap_sample.csv", f"marker {exc} missing; markers are "
                                                                   f"{sorted(mocap)}") from None
        mp = foot_pitch_from_markers_deg(heel, toe)[drop:]
        sync = estimate_sync({foot: gyr[:, 1]}, IMU_RATE_HZ, {foot: mp}, MOCAP_RATE_HZ, max_offset_s=10.0)
        ref = sync.resample(np.arange(mp.size) / MOCAP_RATE_HZ, mp, t)
        try:
            quiet = quiet_period([gyr[:, 1]], IMU_RATE_HZ, threshold_dps=20.0, min_s=0.5)
        except ValueError:
            quiet = slice(0, int(IMU_RATE_HZ))
        if np.isfinite(ref[quiet]).sum() < 0.25 * IMU_RATE_HZ:  # the quiet part lies before the shifted capture
            quiet = slice(int(np.argmax(np.isfinite(ref))), int(np.argmax(np.isfinite(ref)) + IMU_RATE_HZ))
        for method, est in foot_methods(acc_g, gyr, IMU_RATE_HZ).items():
            est = est - static_offset_deg(est, ref, quiet)
            rec = {"trial": foot, "method": method, "rmse_deg": agreement(est, ref).rmse_deg,
                   "offset_s": sync.offset_s, "expected_offset_s": drop / MOCAP_RATE_HZ,
                   "drift_ppm": sync.drift_ppm}
            records.append(rec)
            emit(rec, out)
    for method in dict.fromkeys(r["method"] for r in records):
        vals = [r["rmse_deg"] for r in records if r["method"] == method]
        rec = {"trial": "mean", "method": method, "rmse_deg": float(np.mean(vals))}
        records.append(rec)
        emit(rec, out)
    return records
