"""BROAD benchmark: pitch RMSE of every quaternion filter and of vqf on real trials.

``gaitwatch bench broad DIR`` (:mod:`gaitwatch_lib.cli.bench.broad`) reads
every BROAD trial (``*.hdf5``) in ``DIR`` with
:func:`gaitwatch_lib.datasets.broad.load_broad_trial` (Laidig et al., "BROAD -
A Benchmark for Robust Inertial Orientation Estimation", Data 6(7), 2021,
CC-BY-4.0; converted to the project's convention, :mod:`gaitwatch_lib.conventions`),
runs the accelerometer-only pitch and every triaxial method of the registry
(:mod:`gaitwatch_lib.orientation.methods`: the quaternion filters, then the vqf
peers) in the same process, and prints one JSON line per trial and method::

    {"trial": "02_undisturbed_slow_rotation_B", "method": "mekf-offline", "rmse_deg": ..., "n_scored": ...}

then one line per method with ``"trial": "mean"`` (mean of the per-trial
RMSEs). The error is the pitch (elevation of the IMU's x axis above the
horizontal plane, :func:`gaitwatch_lib.conventions.quat_pitch_deg`) of the
estimate minus that of the optical reference, over the samples flagged in
``movement`` whose reference is not NaN. All filters run with their frozen
default parameters: BROAD is a scoring set here, nothing is tuned on it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitwatch_lib.benchmarks import emit
from gaitwatch_lib.conventions import quat_pitch_deg, trunk_pitch_roll_from_acc_deg
from gaitwatch_lib.datasets.broad import BroadTrial, load_broad_trial
from gaitwatch_lib.orientation.methods import REGISTRY, TRIAXIAL
from gaitwatch_lib.validation.metrics import rmse_deg

ACC_ONLY = "accelerometer-only"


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
    return rmse_deg(pitch_deg, ref_pitch_deg, select=mask, return_n=True)


def methods():
    """Name -> f(gyro_rps, acc_g, fs_hz) -> quaternions: the registry's triaxial methods (ours, then vqf)."""
    return {name: m.function for name, m in REGISTRY[TRIAXIAL].items()}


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


def run(directory, out=None) -> dict[str, list[float]]:
    """Score every trial of a folder and print the JSON lines (see the module docstring).

    Parameters
    ----------
    directory : str or Path
        Folder with BROAD trial ``.hdf5`` files.
    out : file, optional
        Where the lines go (default stdout).

    Returns
    -------
    dict
        Method name -> per-trial RMSE (deg).

    Raises
    ------
    FileNotFoundError
        No such folder.
    ValueError
        No ``*.hdf5`` file in it.
    """
    folder = Path(directory)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: BROAD folder not found")
    files = sorted(folder.glob("*.hdf5"))
    if not files:
        raise ValueError(f"{folder}: no BROAD trial (*.hdf5) in this folder")
    per_method: dict[str, list[float]] = {}
    for path in files:
        trial = load_broad_trial(path)
        for name, (rmse, n) in score_trial(trial).items():
            emit({"trial": trial.name, "method": name, "rmse_deg": rmse, "n_scored": n}, out)
            per_method.setdefault(name, []).append(rmse)
    for name, values in per_method.items():
        emit({"trial": "mean", "method": name, "rmse_deg": float(np.mean(values)), "n_trials": len(values)}, out)
    return per_method
