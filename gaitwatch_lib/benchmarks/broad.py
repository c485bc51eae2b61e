"""BROAD benchmark: pitch RMSE of every quaternion filter and of vqf on real trials.

``gaitwatch bench broad DIR`` reads every BROAD trial (``*.hdf5``) in ``DIR``
(Laidig et al., "BROAD - A Benchmark for Robust Inertial Orientation
Estimation", Data 6(7), 2021, CC-BY-4.0), converts it to the project's
convention (:mod:`gaitwatch_lib.conventions`), runs the accelerometer-only
pitch, every filter of :data:`gaitwatch_lib.orientation.quaternion.filters.QUATERNION_FILTERS`
and the vqf peers of :data:`gaitwatch_lib.orientation.peers.VQF_FILTERS` in the same
process, and prints one JSON line per trial and method::

    {"trial": "02_undisturbed_slow_rotation_B", "method": "mekf-offline", "rmse_deg": ..., "n_scored": ...}

then one line per method with ``"trial": "mean"`` (mean of the per-trial
RMSEs). The error is the pitch (elevation of the IMU's x axis above the
horizontal plane, :func:`gaitwatch_lib.conventions.quat_pitch_deg`) of the
estimate minus that of the optical reference, over the samples flagged in
``movement`` whose reference is not NaN. All filters run with their frozen
default parameters: BROAD is a scoring set here, nothing is tuned on it.

Conversion: BROAD's ``imu_acc`` is specific force in m/s^2, so the
gravity-positive reading in g is ``-imu_acc / 9.80665``; ``imu_gyr`` is
already body-frame rad/s; ``opt_quat`` (w, x, y, z) rotates IMU coordinates
into ENU (z up) and becomes ``[0, 1, 0, 0] * opt_quat`` in the project's
z-down frame (derivation in :mod:`gaitwatch_lib.orientation.peers`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2, quat_pitch_deg, trunk_pitch_roll_from_acc_deg
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.benchmarks import emit

ACC_ONLY = "accelerometer-only"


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
    import h5py

    from gaitwatch_lib.orientation.peers import vqf_to_project_quat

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


def pitch_rmse_deg(pitch_deg, ref_pitch_deg, mask):
    """RMSE in degrees of ``pitch_deg - ref_pitch_deg`` over ``mask`` where both are finite.

    Parameters
    ----------
    pitch_deg, ref_pitch_deg : array_like, shape (n,)
        Estimated and reference pitch in degrees (NaN allowed: skipped).
    mask : array_like of bool, shape (n,)
        Samples to score (BROAD's ``movement``).

    Returns
    -------
    rmse_deg : float
    n_scored : int
        Number of samples used.

    Raises
    ------
    ValueError
        If no sample is left to score.

    Examples
    --------
    >>> print(pitch_rmse_deg([1.0, 3.0, 5.0], [0.0, 0.0, float("nan")], [True, True, True]))
    (2.23606797749979, 2)
    """
    err = np.asarray(pitch_deg, dtype=float) - np.asarray(ref_pitch_deg, dtype=float)
    ok = np.asarray(mask, dtype=bool) & np.isfinite(err)
    n = int(ok.sum())
    if n == 0:
        raise ValueError("no sample to score: the mask selects no sample with a finite reference")
    return float(np.sqrt(np.mean(err[ok] ** 2))), n


def methods():
    """Name -> f(gyro_rps, acc_g, fs_hz) -> quaternions: our filters, then the vqf peers."""
    from gaitwatch_lib.orientation.peers import VQF_FILTERS
    from gaitwatch_lib.orientation.quaternion.filters import QUATERNION_FILTERS

    return {**QUATERNION_FILTERS, **VQF_FILTERS}


def score_trial(trial: BroadTrial, filters=None):
    """Pitch RMSE of every method on one trial.

    Parameters
    ----------
    trial : BroadTrial
    filters : dict, optional
        Name -> filter function; default :func:`methods`.

    Returns
    -------
    dict
        Method name -> ``(rmse_deg, n_scored)``; the accelerometer-only pitch
        is under ``"accelerometer-only"``.
    """
    filters = methods() if filters is None else filters
    ref_pitch = quat_pitch_deg(trial.ref_quat)
    out = {ACC_ONLY: pitch_rmse_deg(trunk_pitch_roll_from_acc_deg(trial.acc_g)[0], ref_pitch,
                                    trial.movement)}
    for name, f in filters.items():
        q = f(trial.gyro_rps, trial.acc_g, trial.fs_hz)
        out[name] = pitch_rmse_deg(quat_pitch_deg(q), ref_pitch, trial.movement)
    return out


def main(argv) -> int:
    """``gaitwatch bench broad DIR``: JSON lines of pitch RMSE per trial and method, then means."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench broad", description=__doc__.split("\n")[0])
    parser.add_argument("dir", help="folder with BROAD trial .hdf5 files")
    args = parser.parse_args(argv)
    folder = Path(args.dir)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: BROAD folder not found")
    files = sorted(folder.glob("*.hdf5"))
    if not files:
        raise ValueError(f"{folder}: no BROAD trial (*.hdf5) in this folder")
    per_method = {}
    for path in files:
        trial = load_broad_trial(path)
        for name, (rmse, n) in score_trial(trial).items():
            emit({"trial": trial.name, "method": name, "rmse_deg": rmse, "n_scored": n})
            per_method.setdefault(name, []).append(rmse)
    for name, values in per_method.items():
        emit({"trial": "mean", "method": name, "rmse_deg": float(np.mean(values)), "n_trials": len(values)})
    return 0
