"""``gaitwatch bench gaitmap DIR``: real gait, foot IMUs against foot markers.

The gaitmap example (``../shared/data/real/gaitmap_example``): 38.7 s of
walking, an IMU on the lateral side of each foot at 204.8 Hz (x towards the
toes, z up; acc in m/s^2, gyro in deg/s) and heel (``*_FCC``) and toe
(``*_TOE``) markers at 100 Hz (mm, z up). The same machinery as the study's
validation runs on it:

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

The planar methods (``kf``, ``smoother``, ``inertial``) use only the pitch-axis gyroscope
and the X/Z accelerometer, as a GaitWatch leg unit provides; a foot also rolls and turns in
swing, which costs them here, while the 6D quaternion filters (``mekf-offline``, vqf) use all
axes.

Prints one JSON line per foot and method ``{"trial", "method", "rmse_deg",
"offset_s"}`` and one per method with ``"trial": "mean"``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2, quat_pitch_deg
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.orientation.leg_pitch import pitch_acc, pitch_inertial, pitch_kf, pitch_smoother
from gaitwatch_lib.validation.metrics import agreement, quiet_period, static_offset_deg
from gaitwatch_lib.orientation.peers import vqf_orientation
from gaitwatch_lib.orientation.quaternion.filters import mekf_orientation
from gaitwatch_lib.validation.synchronisation import estimate_sync
from gaitwatch_lib.benchmarks import emit

IMU_RATE_HZ = 204.8
MOCAP_RATE_HZ = 100.0
#: sensor frame (x toes, y left, z up) -> project body frame (X toes, Y right, Z down)
SENSOR_TO_BODY = np.diag([1.0, -1.0, -1.0])
FEET = ("left", "right")


def _read_two_header_csv(path: Path):
    import pandas as pd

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


def foot_methods(acc_g, gyro_dps, fs_hz) -> dict:
    """Foot pitch (deg) by each method: ours and vqf in the same run."""
    w, a2 = gyro_dps[:, 1], acc_g[:, [0, 2]]
    gyr_rps = np.radians(gyro_dps)
    return {
        "acc": pitch_acc(w, a2, fs_hz),
        "kf": pitch_kf(w, a2, fs_hz),
        "smoother": pitch_smoother(w, a2, fs_hz),
        "inertial": pitch_inertial(w, a2, fs_hz),
        "mekf-offline": quat_pitch_deg(mekf_orientation(gyr_rps, acc_g, fs_hz, offline=True)),
        "vqf-offline-6d": quat_pitch_deg(vqf_orientation(gyr_rps, acc_g, fs_hz, offline=True)),
    }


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


def main(argv) -> int:
    parser = argparse.ArgumentParser(prog="gaitwatch bench gaitmap", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directory", help="folder with imu_sample.csv and mocap_sample.csv")
    parser.add_argument("--shift-s", type=float, default=0.0,
                        help="remove this many seconds from the start of the marker stream (a known offset)")
    args = parser.parse_args(argv)
    run(args.directory, args.shift_s)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
