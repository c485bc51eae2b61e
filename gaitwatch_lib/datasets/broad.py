"""The BROAD benchmark's trials (Laidig et al., "BROAD - A Benchmark for Robust Inertial Orientation
Estimation", Data 6(7), 2021, CC-BY-4.0), read and put into the project's convention.

Each trial is one ``.hdf5`` file (:func:`load_broad_trial`). Conversion
(:mod:`gaitwatch_lib.conventions`): BROAD's ``imu_acc`` is specific force in
m/s^2, so the gravity-positive reading in g is ``-imu_acc / 9.80665``;
``imu_gyr`` is already body-frame rad/s; ``opt_quat`` (w, x, y, z) rotates
IMU coordinates into ENU (z up) and becomes ``[0, 1, 0, 0] * opt_quat`` in
the project's z-down frame (derivation in :mod:`gaitwatch_lib.orientation.peers`).
The benchmark that scores the filters on them is
:mod:`gaitwatch_lib.benchmarks.broad`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.orientation.peers import vqf_to_project_quat


@dataclass(frozen=True)
class BroadTrial:
    """One BROAD trial in the project's convention (see :mod:`gaitwatch_lib.conventions`).

    Attributes
    ----------
    name : str
        File stem, e.g. ``02_undisturbed_slow_rotation_B``.
    fs_hz : float
        Sampling rate (285.714 Hz).
    gyro_rps : ndarray, shape (n, 3)
        Gyroscope, rad/s, IMU frame.
    acc_g : ndarray, shape (n, 3)
        Gravity-positive accelerometer, g.
    mag_ut : ndarray, shape (n, 3)
        Magnetometer, uT.
    ref_quat : ndarray, shape (n, 4)
        Optical reference, body -> navigation (z down); NaN during dropouts.
    movement : ndarray of bool, shape (n,)
        Samples to score.
    """

    name: str
    fs_hz: float
    gyro_rps: np.ndarray
    acc_g: np.ndarray
    mag_ut: np.ndarray
    ref_quat: np.ndarray
    movement: np.ndarray


def load_broad_trial(path) -> BroadTrial:
    """Read a BROAD ``.hdf5`` trial and convert it to the project's convention.

    Parameters
    ----------
    path : str or Path
        The trial file.

    Returns
    -------
    BroadTrial

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    FileFormatError
        If a dataset or the ``sampling_rate`` attribute is missing or has the
        wrong shape.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such BROAD trial file")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise FileFormatError(path, f"not an HDF5 file ({exc})") from None
    with h5:
        data = {}
        for key in ("imu_acc", "imu_gyr", "imu_mag", "opt_quat", "movement"):
            if key not in h5:
                raise FileFormatError(path, f"dataset {key!r} missing (found {sorted(h5.keys())})")
            data[key] = h5[key][()]
        if "sampling_rate" not in h5.attrs:
            raise FileFormatError(path, "attribute 'sampling_rate' missing")
        fs = float(h5.attrs["sampling_rate"])
    n = data["imu_gyr"].shape[0]
    for key, width in (("imu_acc", 3), ("imu_gyr", 3), ("imu_mag", 3), ("opt_quat", 4)):
        if data[key].shape != (n, width):
            raise FileFormatError(path, f"dataset {key!r} has shape {data[key].shape}, expected ({n}, {width})")
    if data["movement"].shape != (n,):
        raise FileFormatError(path, f"dataset 'movement' has shape {data['movement'].shape}, expected ({n},)")
    if not np.isfinite(fs) or fs <= 0:
        raise FileFormatError(path, f"sampling_rate must be positive, got {fs}")
    return BroadTrial(
        name=path.stem,
        fs_hz=fs,
        gyro_rps=np.ascontiguousarray(data["imu_gyr"], dtype=float),
        acc_g=-np.asarray(data["imu_acc"], dtype=float) / STANDARD_GRAVITY_MS2,
        mag_ut=np.asarray(data["imu_mag"], dtype=float),
        ref_quat=vqf_to_project_quat(data["opt_quat"]),
        movement=np.asarray(data["movement"], dtype=bool),
    )
