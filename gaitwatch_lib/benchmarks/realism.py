"""Is the simulation as hard as real data? The lab's fixed KF against the simulation's truth.

The lab's treadmill study (docs/results-to-beat.md, "Treadmill study") scored its fixed
2-state Kalman filter (legs: ``alpha = 1000``, ``beta = 0.001``, docs/lab-orientation.md, "The lab's parameter values")
and the accelerometer-only pitch against Qualisys: at 4 km/h 22.48 degrees
(accelerometer) and 4.36 degrees (KF) RMSE, mean over the four leg segments,
after removing the offset over the first 2 s. :func:`realism_table` does the
same on a simulated study, against the simulation's true pitch: if the
simulation were too easy the numbers would be far smaller.

Command (:mod:`gaitwatch_lib.cli.bench.realism`)::

    gaitwatch bench realism data/default_study/study.toml

prints the RMSE of every experiment and leg segment (:func:`format_table`).
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.conventions import leg_pitch_from_acc_deg
from gaitwatch_lib.device.profile import LEG_UNITS, calibrate_recording
from gaitwatch_lib.orientation.pitch.lab import LAB_LEG_KF, lab_kalman_pitch
from gaitwatch_lib.io.recording import read_gaitwatch_mat
from gaitwatch_lib.study_manifest import load_study
from gaitwatch_lib.io.truth import load_truth
from gaitwatch_lib.validation.metrics import rmse_deg

#: The lab's treadmill results at 4 km/h, mean of the four leg segments (docs/results-to-beat.md, "Treadmill study").
LAB_4KMH_ACC_DEG, LAB_4KMH_KF_DEG = 22.48, 4.36


def offset_removed_rmse_deg(estimate_deg, truth_deg, fs_hz: float, offset_s: float = 2.0) -> float:
    """RMSE (deg) after removing the mean difference over the first ``offset_s`` seconds.

    Parameters
    ----------
    estimate_deg, truth_deg : array_like, shape (n,)
        Pitch in degrees on the same time axis.
    fs_hz : float
        Sampling rate (Hz).
    offset_s : float, default 2
        Length of the initial (quiet standing) window whose mean error is removed.

    Returns
    -------
    float
        ``sqrt(mean((e - mean(e[:offset]))^2))`` over the samples after the window,
        with ``e = estimate - truth`` (:func:`~gaitwatch_lib.validation.metrics.rmse_deg`,
        NaN not skipped).
    """
    e = np.asarray(estimate_deg, dtype=float)
    k = int(round(offset_s * fs_hz))
    if not 0 < k < e.size:
        raise ValueError(f"offset_s={offset_s!r}: the recording has only {e.size / fs_hz:.1f} s")
    return rmse_deg(e, truth_deg, select=slice(k, None), offset_from=slice(0, k), finite_only=False)


def recording_realism(rec, true_pitch_deg: dict, profile) -> dict:
    """Accelerometer-only and lab-KF pitch RMSE (deg) of each leg unit of one recording.

    Parameters
    ----------
    rec : GaitWatchRecording
    true_pitch_deg : dict unit -> (n,) true pitch on the recording's time axis (deg)
    profile : DeviceProfile
        The calibration the lab would apply (the study's profile).

    Returns
    -------
    dict unit -> (acc_rmse_deg, kf_rmse_deg)
        See :func:`offset_removed_rmse_deg`; the KF is the lab's
        (:func:`~gaitwatch_lib.orientation.pitch.lab.lab_kalman_pitch`, alpha 1000, beta 0.001)
        on the lab's accelerometer pitch ``atan2(-a_x, a_z)``.
    """
    cal = calibrate_recording(rec, profile)
    out = {}
    for unit in LEG_UNITS:
        gyro, ax, az = cal.leg_pitch_inputs(unit)
        acc_pitch = leg_pitch_from_acc_deg(ax, az)
        kf = lab_kalman_pitch(gyro, acc_pitch, rec.fs_hz, LAB_LEG_KF).pitch_deg
        true = np.asarray(true_pitch_deg[unit], dtype=float)
        out[unit] = (offset_removed_rmse_deg(acc_pitch, true, rec.fs_hz),
                     offset_removed_rmse_deg(kf, true, rec.fs_hz))
    return out


def trial_realism(trial, profile) -> dict:
    """:func:`recording_realism` of a study's trial (its GaitWatch file and truth)."""
    truth = load_truth(trial.truth)["arrays"]
    return recording_realism(read_gaitwatch_mat(trial.gaitwatch),
                             {u: truth[f"pitch_deg/{u}"] for u in LEG_UNITS}, profile)


def realism_table(study) -> list[dict]:
    """One row per trial and leg unit: experiment, trial, unit, acc_rmse_deg, kf_rmse_deg.

    Parameters
    ----------
    study : Study or path
        A simulated study (its trials must have truth).
    """
    if not hasattr(study, "trials"):
        study = load_study(study)
    profile = study.profile()
    rows = []
    for t in study.trials:
        if t.truth is None:
            raise ValueError(f"trial {t.id!r} of {study.path}: no truth; the realism check needs a "
                             "simulated study")
        for unit, (a, k) in trial_realism(t, profile).items():
            rows.append(dict(experiment=t.experiment, trial=t.id, unit=unit, acc_rmse_deg=a, kf_rmse_deg=k))
    return rows


def format_table(rows) -> str:
    """The realism table as printed by ``gaitwatch bench realism``: per trial and unit, then per experiment.

    Parameters
    ----------
    rows : list of dict
        From :func:`realism_table`.

    Returns
    -------
    str
        Lines ending with a newline.
    """
    lines = [f"Pitch RMSE (deg) vs the simulation's truth, offset over the first 2 s removed; lab KF "
             f"alpha={LAB_LEG_KF.alpha:g}, beta={LAB_LEG_KF.beta:g}. Lab treadmill 4 km/h: acc {LAB_4KMH_ACC_DEG}, "
             f"KF {LAB_4KMH_KF_DEG}.",
             f"{'trial':24s} {'unit':12s} {'acc':>6s} {'KF':>6s}"]
    for r in rows:
        lines.append(f"{r['trial']:24s} {r['unit']:12s} {r['acc_rmse_deg']:6.2f} {r['kf_rmse_deg']:6.2f}")
    lines.append(f"{'mean of 4 leg segments':37s}")
    for exp in dict.fromkeys(r["experiment"] for r in rows):
        sel = [r for r in rows if r["experiment"] == exp]
        lines.append(f"  {exp:34s} {np.mean([r['acc_rmse_deg'] for r in sel]):6.2f} "
                     f"{np.mean([r['kf_rmse_deg'] for r in sel]):6.2f}")
    return "\n".join(lines) + "\n"
