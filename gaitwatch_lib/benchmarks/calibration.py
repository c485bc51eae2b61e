"""Recovered against true constants: every calibration of chapters 2 and 3 on simulated manoeuvres, and BROAD.

- :func:`evaluate_simulated_calibration`: re-simulates the study's
  manoeuvres (with the simulator's per-sample sensor errors,
  :class:`~gaitwatch_lib.simulate.imu.RecordingErrors`), runs every calibration on them and puts
  each recovered constant beside the simulated device's true one
  (:class:`RecoveryRow`); :func:`evaluate_seeds` and
  :func:`format_seed_summary` do it over several seeds;
  :func:`simulated_recovery_table` for a study, as a table.
- :func:`gyro_table`, :func:`accelerometer_table`, :func:`ellipsoid_summary`:
  a study's calibration (:func:`~gaitwatch_lib.calibration.study.calibrate_study`)
  beside the manual's tables 3.1 and 3.2 and, for a simulated study, the
  device's true constants (:func:`true_profile`), which the calibration
  itself never reads.
- :func:`evaluate_real_broad` and :func:`broad_sensitivity`: the
  accelerometer's sphere on a real, already calibrated unit turned by hand
  (the BROAD data set), over the detector's settings.

The command line is ``gaitwatch bench calibration``
(:mod:`gaitwatch_lib.cli.bench.calibration`).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from gaitwatch_lib.datasets.broad import load_broad_trial
from gaitwatch_lib.calibration.axes import IdentificationTrial, identify_axes
from gaitwatch_lib.calibration.gyro import calibrate_gyro_recording
from gaitwatch_lib.calibration.study import StudyCalibration
from gaitwatch_lib.calibration.trunk import (BROAD_MIN_DURATION_S, BROAD_TOLERANCE_MS2, EllipsoidCalibration,
    broad_accelerometer_calibration, calibrate_magnetometer_recording, calibrate_trunk_acc_recording)
from gaitwatch_lib.calibration.two_position import calibrate_biaxial_unit
from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.device.profile import DeviceProfile, default_profile, load_profile, profile_to_toml
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import GaitWatchRecording, read_recording
from gaitwatch_lib.paths import shared_dir
from gaitwatch_lib.simulate import manoeuvres as sim
from gaitwatch_lib.simulate.device import true_device_profile


@dataclass(frozen=True)
class RecoveryRow:
    """One recovered constant beside the simulated device's true one.

    ``error`` and ``tolerance`` share ``unit`` ("%" relative, or "counts",
    "m/s^2" absolute); ``ok`` is ``error <= tolerance``.
    """

    quantity: str
    recovered: float
    true: float
    error: float
    tolerance: float
    unit: str
    note: str = ""
    #: False for an informative row that does not count towards the verdict
    counted: bool = True
    #: the calibration's own standard error of ``recovered`` (same unit as ``error`` for absolute
    #: rows), NaN when it gives none
    standard_error: float = float("nan")
    #: for a bias or centre, the error against what the samples used can reveal at best (the true
    #: value plus the mean of the sensor's noise over them); NaN otherwise
    error_vs_recording: float = float("nan")

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.error) and abs(self.error) <= self.tolerance)


def _sphere_grid(n: int = 2000) -> np.ndarray:
    """Fibonacci-lattice unit vectors (n, 3): every orientation, evenly."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5 ** 0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def magnitude_error_pct(S_rec, b_rec, S_true, b_true, radius: float = 1.0) -> float:
    """Largest error of the calibrated magnitude over every orientation, percent of ``radius``.

    A field ``m`` of magnitude ``radius`` in any direction reads ``v = S_true m + b_true``;
    the recovered constants give ``S_rec^-1 (v - b_rec)``; the result is
    ``max | |S_rec^-1 (v - b_rec)| - radius | / radius * 100`` (noise-free).

    Parameters
    ----------
    S_rec, b_rec : array_like, shapes (3, 3) and (3,)
        Recovered scale matrix (counts per reference unit) and offset (counts).
    S_true, b_true : array_like, shapes (3, 3) and (3,)
        The sensor's true ones, same units.
    radius : float, default 1
        Reference magnitude (1 g, or the local field in Gauss).

    Returns
    -------
    float
        Percent of ``radius``, over 2000 evenly spread orientations.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.benchmarks.calibration import magnitude_error_pct
    >>> S = 260.0 * np.eye(3)
    >>> print(round(magnitude_error_pct(S, [2.6, 0.0, 0.0], S, [0.0, 0.0, 0.0]), 2))  # 0.01 g off along x
    1.0
    """
    m = _sphere_grid() * radius
    v = m @ np.asarray(S_true, float).T + np.asarray(b_true, float)
    a = np.linalg.solve(np.asarray(S_rec, float), (v - np.asarray(b_rec, float)).T).T
    return float(100 * np.max(np.abs(np.linalg.norm(a, axis=1) - radius)) / radius)


def _same_recording_calibration(name: str, rec, recordings, calibrations):
    """``calibrations[name]`` if it was run on a recording equal to ``rec`` (counts and rate), else None."""
    done = (calibrations or {}).get(name)
    given = (recordings or {}).get(name)
    if done is None or given is None or given.fs_hz != rec.fs_hz or not np.array_equal(given.counts, rec.counts):
        return None
    return done


def _static_mean(bias_n3, intervals, axis: int | None = None):
    m = np.zeros(bias_n3.shape[0], dtype=bool)
    for a, b in intervals:
        m[a:b] = True
    if not m.any():
        m[:] = True
    v = bias_n3[m].mean(axis=0)
    return v if axis is None else float(v[axis])


def evaluate_simulated_calibration(seed: int, noise_scale: float = 1.0,
                                   profile: DeviceProfile | None = None,
                                   names: Sequence[str] | None = None,
                                   gyro_lab: bool = False, *,
                                   recordings: Mapping[str, GaitWatchRecording] | None = None,
                                   calibrations: Mapping[str, object] | None = None) -> list[RecoveryRow]:
    """Run every chapter-2 and chapter-3 calibration on the simulated manoeuvres; compare with the truth.

    Parameters
    ----------
    seed : int
        The study's seed (the default study: 20131210).
    noise_scale : float, default 1
        Sensor noise and bias multiplier (2: twice the noise).
    profile : DeviceProfile, optional
        The base profile (channel map, ranges): the manual's by default.
    names : sequence of str, optional
        Only these manoeuvres (:data:`~gaitwatch_lib.simulate.manoeuvres.MANOEUVRES`);
        default all. The axis-map row needs every ``axes_*`` manoeuvre.
    gyro_lab : bool, default False
        Calibrate the gyroscopes by the lab's procedure (bias = mode of the
        static period, one bias for every turn) instead of the default
        (clipped mean of every rest, each turn against its own rests).
    recordings : mapping name -> GaitWatchRecording, optional
        Recordings of these manoeuvres already made with ``seed`` and
        ``noise_scale`` (a simulated study's ``manoeuvres/``). An ``axes_*``
        manoeuvre found here is not simulated again (the axis map needs its
        recording, not its truth); a calibration manoeuvre always is (its
        truth: the sensor's per-sample bias and noise, which the study's
        ``truth/`` keeps only at 2 Hz, or not at all).
    calibrations : mapping name -> calibration, optional
        Calibrations already run with ``profile`` on ``recordings[name]``
        (a :class:`~gaitwatch_lib.calibration.gyro.GyroCalibration`,
        :class:`~gaitwatch_lib.calibration.two_position.BiaxialCalibration`
        or :class:`~gaitwatch_lib.calibration.trunk.EllipsoidCalibration`,
        e.g. from :func:`~gaitwatch_lib.calibration.study.calibrate_study`):
        used instead of calibrating the re-simulated recording when its
        counts and rate equal ``recordings[name]``'s (the same input, so the
        same result); otherwise, and with ``gyro_lab``, the recording is
        calibrated here.

    Returns
    -------
    list of RecoveryRow
        Gyroscope scale (0.5 %) and bias (2 counts) of the 11 axes;
        biaxial ``k`` and ``b`` (0.5 %) of the 8 leg axes; trunk
        accelerometer and magnetometer centre (1 count per axis) and
        calibrated magnitude over every orientation (0.5 %); the identified
        axis map (0 differences from tables 2.1-2.3).

    Notes
    -----
    "True" is the simulated device's constant (:func:`~gaitwatch_lib.simulate.device.true_device_profile`)
    plus, for the biases and centres, the sensor's own simulated bias
    (turn-on bias and random walk) averaged over the samples the
    calibration used (``b + k * bias`` for a gyroscope, ``b - bias`` for a
    biaxial axis, ``b + S bias`` for the triaxial sensors): a calibration
    measures the bias the sensor has that day, which is what it should
    recover. Noise is not bias: the mean of the white and flicker noise
    over those samples, which no estimator can tell from bias, counts as
    error; the row's note gives it (and the bare constant).
    """
    base = profile or default_profile()
    dev = true_device_profile(seed)
    rows: list[RecoveryRow] = []
    trials = []
    recordings = recordings or {}
    if names is not None:
        unknown = sorted(set(names) - set(sim.MANOEUVRE_INFO))
        if unknown:
            raise ValueError(f"names: {unknown} are not manoeuvres; choose from {list(sim.MANOEUVRES)}")
    for name, (chapter, unit, sensor, axis) in sim.MANOEUVRE_INFO.items():
        if names is not None and name not in names:
            continue
        if chapter == "axes":
            rec = recordings.get(name)
            if rec is None:  # the device's true constants given: not drawn again for every manoeuvre
                rec, _ = sim.simulate_manoeuvre(name, seed, noise_scale=noise_scale, device=dev)
            trials.append(IdentificationTrial(rec, unit, sensor, "zx" if axis == "xz" else axis, name))
            continue
        rec, truth, added = sim.simulate_manoeuvre(name, seed, noise_scale=noise_scale, device=dev,
                                                   return_errors=True)
        biases, errors = added.bias, added.error
        done = _same_recording_calibration(name, rec, recordings, calibrations) if not gyro_lab else None
        if sensor == "gyro":
            c = done or calibrate_gyro_recording(rec, unit, axis, base,
                                                 **(dict(bias_method="mode", turn_bias="global") if gyro_lab else {}))
            t = dev.gyro[unit][axis]
            ai = "xyz".index(axis)
            # the day's bias: the constant plus the sensor's turn-on bias and random walk over the rests
            b_on = t.b + t.k * _static_mean(truth["gyro_bias_dps"][unit], c.static_intervals, ai)
            # what the rests can reveal at best: that plus the mean of the noise over them (flicker noise
            # slower than the rests is indistinguishable from bias), for the note
            b_rec = t.b + t.k * _static_mean(errors[(unit, "gyro")], c.static_intervals, ai)
            rows.append(RecoveryRow(f"{unit} gyro {axis} scale k", c.scale, t.k, 100 * (c.scale / t.k - 1), 0.5,
                                    "%", f"{c.n_turns} turns, spread {c.scale_spread_pct:.2f} %"))
            rows.append(RecoveryRow(f"{unit} gyro {axis} bias b", c.bias, b_on, c.bias - b_on, 2.0, "counts",
                                    f"constant {t.b:.1f}; the noise's mean over the rests {b_rec - b_on:+.2f}",
                                    error_vs_recording=float(c.bias - b_rec)))
        elif sensor == "acc" and unit != "trunk":
            r = done or calibrate_biaxial_unit(rec, unit, base)
            for ax in "xz":
                c, t = getattr(r, ax), dev.acc[unit][ax]
                # a = k raw + b reads a + bias with the constant b: the day's offset is b - bias
                used = [c.positions.intervals[c.plus_index], c.positions.intervals[c.minus_index]]
                b_eff = t.b - _static_mean(truth["acc_bias_g"][unit], used, "xyz".index(ax))
                rows.append(RecoveryRow(f"{unit} acc {ax} k", c.k, t.k, 100 * (c.k / t.k - 1), 0.5, "%",
                                        f"{c.positions.n_positions} positions"))
                rows.append(RecoveryRow(f"{unit} acc {ax} b", c.b, b_eff, 100 * (c.b / b_eff - 1), 0.5, "%",
                                        f"constant {t.b:.4f}; |a| residual {r.norm_residual_after_g * 100:.2f} % "
                                        f"at {r.positions.n_positions} positions"))
        elif sensor in ("acc", "mag"):
            if sensor == "acc":
                c = done or calibrate_trunk_acc_recording(rec, base)
                true = dev.trunk_acc
                radius = 1.0
            else:
                c = done or calibrate_magnetometer_recording(rec, base)
                true = dev.trunk_mag
                radius = base.local_field_gauss
            used = c.positions.intervals if c.positions else []
            # the day's offset: the constant plus the sensor's turn-on bias over the samples the fit used
            b_on = true.b_array + true.S_array @ _static_mean(biases[("trunk", sensor)], used)
            # and what those samples can reveal at best: plus the mean of the noise over them, for the note
            b_rec = true.b_array + true.S_array @ _static_mean(errors[("trunk", sensor)], used)
            what = "accelerometer" if sensor == "acc" else "magnetometer"
            for i, ax in enumerate("xyz"):
                rows.append(RecoveryRow(f"trunk {what} centre b{ax}", c.b[i], b_on[i], c.b[i] - b_on[i], 1.0,
                                        "counts", f"constant {true.b_array[i]:.2f}; the noise's mean "
                                                  f"{b_rec[i] - b_on[i]:+.2f}; fit's standard error "
                                                  f"{c.fit.b_se[i]:.2f}",
                                        standard_error=float(c.fit.b_se[i]),
                                        error_vs_recording=float(c.b[i] - b_rec[i])))
            # the sensor's own cross-axis sensitivity C is part of what the ellipsoid calibrates: v = S C m + b
            S_eff = true.S_array @ added.cross[("trunk", sensor)]
            err = magnitude_error_pct(c.S, c.b, S_eff, b_on, radius)
            if sensor == "acc":
                # the manual's figure 3.3: the calibrated positions on the unit sphere
                at = np.linalg.norm(np.linalg.solve(c.S, (c.points - c.b).T).T, axis=1) - 1.0
                worst = float(100 * np.max(np.abs(at)))
                rows.append(RecoveryRow("trunk accelerometer |a| at the positions, after", 100 + worst, 100.0, worst,
                                        0.5, "%", f"{c.n_positions} positions; RMS {c.residual_before_pct:.2f} % "
                                                  f"(manual's constants) -> {c.residual_after_pct:.3f} %"))
                rows.append(RecoveryRow("trunk accelerometer |a|, worst of all orientations", 100 + err, 100.0, err,
                                        0.5, "%", "noise-free, true sensor model; extrapolates beyond the "
                                                  f"{c.n_positions} positions", counted=False))
            else:
                rows.append(RecoveryRow("trunk magnetometer |h| vs local field, worst orientation", 100 + err, 100.0,
                                        err, 0.5, "%", f"noise-free, true sensor model; {c.points.shape[0]} samples, "
                                                       f"residual RMS {c.residual_before_pct:.2f} % -> "
                                                       f"{c.residual_after_pct:.2f} % (noise included)"))
    if not trials:
        return rows
    ident = identify_axes(trials, base)
    rows.append(RecoveryRow("axis map vs tables 2.1-2.3: differences", len(ident.differences), 0, len(ident.differences),
                            0, "count", "; ".join(ident.differences) or f"{len(ident.evidence)} axes identified"))
    return rows


# --------------------------------------------------------------------------
# a study's calibration (gaitwatch_lib.calibration.study) beside the manual's and the truth
# --------------------------------------------------------------------------

def true_profile(study):
    """The simulated device's true constants (``truth/device_true.toml``), or None for a real study.

    Parameters
    ----------
    study : Study
        A loaded study manifest (:func:`~gaitwatch_lib.study_manifest.load_study`).

    Returns
    -------
    DeviceProfile or None
        None for a real study (no ``[simulation]`` table) or without the file.

    Examples
    --------
    >>> from gaitwatch_lib.benchmarks.calibration import true_profile
    >>> from gaitwatch_lib.paths import default_study_manifest
    >>> from gaitwatch_lib.study_manifest import load_study
    >>> print(round(true_profile(load_study(default_study_manifest())).gyro["trunk"]["z"].k, 4))
    16.5117
    """
    if study.simulation is None:
        return None
    path = Path(study.root) / "truth" / "device_true.toml"
    return load_profile(path) if path.exists() else None


def gyro_table(sc: StudyCalibration, truth=None):
    """Table 3.2 recovered: k (counts per deg/s) and b (counts) beside the manual's (and the truth).

    Parameters
    ----------
    sc : StudyCalibration
        :func:`~gaitwatch_lib.calibration.study.calibrate_study` of the study.
    truth : DeviceProfile, optional
        The simulated device's constants (:func:`true_profile`); adds the
        columns ``k true``, ``k error (%)`` (``100 (k / k_true - 1)``),
        ``b true (counts)`` and ``b error (counts)`` (``b - b_true``). The
        true ``b`` is the device's constant: the simulated sensor's turn-on
        bias of the day is not in it, so ``b error`` is a few counts even for
        a perfect estimate (:func:`evaluate_simulated_calibration` compares
        with the day's bias).

    Returns
    -------
    pandas.DataFrame
        Indexed by (unit, axis).
    """
    import pandas as pd

    rows = []
    for (unit, ax), c in sorted(sc.gyro.items()):
        m = sc.base.gyro.get(unit, {}).get(ax)
        row = {"unit": unit.replace("_", " "), "axis": ax.upper(), "k recovered": c.scale, "b recovered": c.bias,
               "k manual": m.k if m else None, "b manual": m.b if m else None,
               "turns": c.n_turns, "turn spread (%)": c.scale_spread_pct}
        if truth is not None:
            t = truth.gyro[unit][ax]
            row.update({"k true": t.k, "k error (%)": 100 * (c.scale / t.k - 1),
                        "b true (counts)": t.b, "b error (counts)": c.bias - t.b})
        rows.append(row)
    return pd.DataFrame(rows).set_index(["unit", "axis"])


def accelerometer_table(sc: StudyCalibration, truth=None):
    """Table 3.1 recovered: k (g per count) and b (g) beside the manual's (and the truth).

    Parameters
    ----------
    sc : StudyCalibration
        :func:`~gaitwatch_lib.calibration.study.calibrate_study` of the study.
    truth : DeviceProfile, optional
        The simulated device's constants (:func:`true_profile`); adds
        ``k true``, ``k error (%)`` (``100 (k / k_true - 1)``), ``b true (g)``
        and ``b error (%)`` (``100 (b / b_true - 1)``, relative like ``k``:
        ``b`` is about -5.5 g, eq. 3.9-3.10). The true ``b`` is the device's
        constant, without the day's turn-on bias of the simulated sensor.

    Returns
    -------
    pandas.DataFrame
        Indexed by (unit, axis).
    """
    import pandas as pd

    rows = []
    for unit, r in sorted(sc.biaxial.items()):
        for ax in "xz":
            c = getattr(r, ax)
            m = sc.base.acc.get(unit, {}).get(ax)
            row = {"unit": unit.replace("_", " "), "axis": ax.upper(), "k recovered": c.k, "b recovered": c.b,
                   "k manual": m.k if m else None, "b manual": m.b if m else None,
                   "|a| residual after (g)": r.norm_residual_after_g}
            if truth is not None:
                t = truth.acc[unit][ax]
                row.update({"k true": t.k, "k error (%)": 100 * (c.k / t.k - 1),
                            "b true (g)": t.b, "b error (%)": 100 * (c.b / t.b - 1)})
            rows.append(row)
    return pd.DataFrame(rows).set_index(["unit", "axis"])


def ellipsoid_summary(sc: StudyCalibration, truth=None):
    """S diagonal and b of the trunk accelerometer and magnetometer: recovered, manual, true.

    Parameters
    ----------
    sc : StudyCalibration
        :func:`~gaitwatch_lib.calibration.study.calibrate_study` of the study.
    truth : DeviceProfile, optional
        The simulated device's constants; adds ``S true``, ``b true
        (constant)`` and ``b error (counts)`` = recovered - true constant
        (the day's turn-on bias of the simulated sensor, ``S bias``, is not in
        the constant).

    Returns
    -------
    pandas.DataFrame
        Indexed by (sensor, axis); ``b SE (counts)`` is the fit's standard
        error of ``b`` (:attr:`~gaitwatch_lib.calibration.ellipsoid_fit.EllipsoidFit.b_se`).
    """
    import pandas as pd

    rows = []
    for which, cal, base in (("trunk accelerometer", sc.trunk_acc, sc.base.trunk_acc),
                             ("trunk magnetometer", sc.trunk_mag, sc.base.trunk_mag)):
        if cal is None:
            continue
        true = None
        if truth is not None:
            true = truth.trunk_acc if "acc" in which else truth.trunk_mag
        for i, ax in enumerate("xyz"):
            row = {"sensor": which, "axis": ax, "S recovered": cal.S[i, i], "b recovered": cal.b[i],
                   "b SE (counts)": float(cal.fit.b_se[i]), "S manual": base.S_array[i, i], "b manual": base.b_array[i],
                   "residual before (%)": cal.residual_before_pct, "residual after (%)": cal.residual_after_pct}
            if true is not None:
                row.update({"S true": true.S_array[i, i], "b true (constant)": true.b_array[i],
                            "b error (counts)": cal.b[i] - true.b_array[i]})
            rows.append(row)
    return pd.DataFrame(rows).set_index(["sensor", "axis"])


def recovery_table(rows: Sequence[RecoveryRow]):
    """Rows of :func:`evaluate_simulated_calibration` as a table, one row each.

    Parameters
    ----------
    rows : sequence of RecoveryRow

    Returns
    -------
    pandas.DataFrame
        Columns quantity, recovered, true, error, tolerance, unit, ok,
        counted, standard_error, error_vs_recording, note.

    Examples
    --------
    >>> from gaitwatch_lib.benchmarks.calibration import RecoveryRow, recovery_table
    >>> tab = recovery_table([RecoveryRow("trunk gyro z bias b", 3.0, 2.0, 1.0, 2.0, "counts")])
    >>> print(tab.loc[0, "quantity"], bool(tab.loc[0, "ok"]))
    trunk gyro z bias b True
    """
    import pandas as pd

    return pd.DataFrame([{"quantity": r.quantity, "recovered": r.recovered, "true": r.true, "error": r.error,
                          "tolerance": r.tolerance, "unit": r.unit, "ok": r.ok, "counted": r.counted,
                          "standard_error": r.standard_error, "error_vs_recording": r.error_vs_recording,
                          "note": r.note} for r in rows])


def simulated_recovery_table(study, calibration: StudyCalibration | None = None):
    """Every recovered constant of a simulated study against the simulation's truth, as a table.

    :func:`evaluate_simulated_calibration` with the study's seed and noise
    scale (its ``[simulation]`` table), as ``gaitwatch bench calibration``
    runs it, through :func:`recovery_table`; the same rows, computed with
    less: the chapter-2 manoeuvres are the study's own recordings (read, not
    simulated again), and a chapter-3 manoeuvre's calibration is
    ``calibration``'s when that ran on the same counts with the same base
    profile. The chapter-3 manoeuvres are still simulated again: their
    truth (each sample's sensor bias and noise, and the triaxial sensors'
    cross-axis matrices) is what the rows compare with, and the study's
    ``truth/`` folder holds the biases only at 2 Hz, rounded, and neither
    the noise nor the cross-axis matrices (about 3 s for the default study,
    instead of 6-9 s).

    Parameters
    ----------
    study : Study
        A loaded study manifest (:func:`~gaitwatch_lib.study_manifest.load_study`).
    calibration : StudyCalibration, optional
        :func:`~gaitwatch_lib.calibration.study.calibrate_study` of ``study``;
        used where its base profile is the manual's (the evaluation's) and
        its recording is the re-simulated one; default: every manoeuvre
        calibrated here.

    Returns
    -------
    pandas.DataFrame or None
        One row per :class:`RecoveryRow` (see :func:`recovery_table`); None
        for a real study, which has no truth.

    Notes
    -----
    ``ok`` is ``|error| <= tolerance``; the biases and centres are judged
    against the sensor's bias of the day (the device's constant plus its
    simulated turn-on bias and random walk over the samples used).
    """
    if study.simulation is None:
        return None
    base = default_profile()
    known = {r.id: r for r in study.recordings
             if sim.MANOEUVRE_INFO.get(r.manoeuvre, ())[:3] == (r.chapter, r.unit, r.sensor)}
    recordings = {r.manoeuvre: read_recording(r.gaitwatch) for r in known.values() if r.chapter == "axes"}
    calibrations = {}
    if calibration is not None and profile_to_toml(calibration.base) == profile_to_toml(base):
        for rid, rec in calibration.recordings.items():
            r = known.get(rid)
            if r is None:
                continue
            axis = sim.MANOEUVRE_INFO[r.manoeuvre][3]
            done = (calibration.gyro.get((r.unit, axis)) if r.sensor == "gyro" and
                    calibration.gyro_recordings.get((r.unit, axis)) == rid
                    else calibration.biaxial.get(r.unit) if r.sensor == "acc" and r.unit != "trunk"
                    else calibration.trunk_acc if r.sensor == "acc" else calibration.trunk_mag)
            if done is not None:
                recordings[r.manoeuvre] = rec
                calibrations[r.manoeuvre] = done
    return recovery_table(evaluate_simulated_calibration(int(study.simulation.seed),
                                                         float(study.simulation.noise_scale),
                                                         recordings=recordings, calibrations=calibrations))


#: The BROAD trial of the benchmark, under ``data/real/broad`` of the shared folder: the unit turned
#: slowly by hand through every orientation, without disturbance.
BROAD_TRIAL = "02_undisturbed_slow_rotation_B.hdf5"


def default_broad_trial() -> Path:
    """Path of :data:`BROAD_TRIAL` in the shared folder (:func:`~gaitwatch_lib.paths.shared_dir`); it may not exist.

    Examples
    --------
    >>> from gaitwatch_lib.benchmarks.calibration import default_broad_trial
    >>> print(default_broad_trial().name)
    02_undisturbed_slow_rotation_B.hdf5
    """
    return shared_dir() / "data" / "real" / "broad" / BROAD_TRIAL


def _read_broad_imu(path) -> tuple[np.ndarray, np.ndarray, float]:
    """BROAD's specific force (m/s^2), rate (rad/s) and sampling rate, through the data set's loader."""
    trial = load_broad_trial(path)
    # the loader's gravity-positive g, back to the file's specific force in m/s^2 (same IMU axes as the gyro)
    return -trial.acc_g * STANDARD_GRAVITY_MS2, trial.gyro_rps, trial.fs_hz


def evaluate_real_broad(path, *, tolerance_ms2: float = BROAD_TOLERANCE_MS2,
                        min_duration_s: float = BROAD_MIN_DURATION_S, lever_arm: bool = True,
                        gravity_ms2: float = 9.81) -> tuple[list[RecoveryRow], EllipsoidCalibration]:
    """Quasi-static detector and ellipsoid fit on a real, already calibrated accelerometer (BROAD).

    Parameters
    ----------
    path : str or Path
        A BROAD trial (HDF5: ``imu_acc`` (N, 3) m/s^2, ``imu_gyr`` (N, 3)
        rad/s, attribute ``sampling_rate``).
    tolerance_ms2 : float, default 1.13
        Detector tolerance, m/s^2.
    min_duration_s : float, default 0.035
        Shortest position, seconds.
    lever_arm : bool, default True
        See :func:`~gaitwatch_lib.calibration.trunk.broad_accelerometer_calibration`.
    gravity_ms2 : float, default 9.81
        Local gravity the fitted radius is compared with.

    Returns
    -------
    rows : list of RecoveryRow
        Radius (within 0.5 % of ``gravity_ms2``; the note gives the fitted
        lever arm) and offsets (under 0.05 m/s^2, the unit being calibrated
        already) with their standard errors.
    calibration : EllipsoidCalibration
    """
    acc, gyr, fs = _read_broad_imu(path)
    c = broad_accelerometer_calibration(acc, gyr, fs, tolerance_ms2=tolerance_ms2,
                                        min_duration_s=min_duration_s, lever_arm=lever_arm)
    r = float(np.cbrt(np.linalg.det(c.S)))
    ev = np.linalg.eigvalsh(c.S)
    note = f"{c.n_positions} positions; semi-axes {np.round(ev, 3).tolist()}"
    if c.fit.lever_arm_m is not None:
        note += (f"; lever arm {np.round(100 * c.fit.lever_arm_m, 1).tolist()} "
                 f"+- {np.round(100 * c.fit.lever_arm_se_m, 1).tolist()} cm")
    rows = [RecoveryRow("BROAD accelerometer sphere radius (m/s^2)", r, gravity_ms2, 100 * (r / gravity_ms2 - 1),
                        0.5, "%", note)]
    for i, ax in enumerate("xyz"):
        rows.append(RecoveryRow(f"BROAD accelerometer offset {ax} (m/s^2)", c.b[i], 0.0, c.b[i], 0.05, "m/s^2",
                                f"standard error {c.fit.b_se[i]:.3f}"))
    return rows, c


def broad_sensitivity(path, *, tolerances_ms2=(0.7, 1.0, 1.13, 1.5),
                      durations_s=(0.025, 0.035, 0.05, 0.07, 0.1)) -> list[dict]:
    """The BROAD offsets over a grid of detector settings, with and without the lever arm.

    Parameters
    ----------
    path : str or Path
        A BROAD trial.
    tolerances_ms2, durations_s : sequence of float
        Detector tolerances (m/s^2) and shortest positions (s).

    Returns
    -------
    list of dict
        One per setting and model: ``tolerance_ms2``, ``min_duration_s``,
        ``lever_arm`` (bool), ``n_positions``, ``radius_ms2``, ``b`` (3),
        ``b_se`` (3), ``max_abs_offset_ms2`` and ``error`` (the message when
        the fit failed, else None).
    """
    acc, gyr, fs = _read_broad_imu(path)
    out = []
    for tol in tolerances_ms2:
        for dur in durations_s:
            for lever in (False, True):
                row = {"tolerance_ms2": float(tol), "min_duration_s": float(dur), "lever_arm": lever,
                       "n_positions": 0, "radius_ms2": float("nan"), "b": [float("nan")] * 3,
                       "b_se": [float("nan")] * 3, "max_abs_offset_ms2": float("nan"), "error": None}
                try:
                    c = broad_accelerometer_calibration(acc, gyr, fs, tolerance_ms2=tol, min_duration_s=dur,
                                                        lever_arm=lever)
                except (CalibrationError, ValueError) as e:
                    row["error"] = str(e)
                else:
                    row.update(n_positions=c.n_positions, radius_ms2=float(np.cbrt(np.linalg.det(c.S))),
                               b=c.b.tolist(), b_se=c.fit.b_se.tolist(),
                               max_abs_offset_ms2=float(np.max(np.abs(c.b))))
                out.append(row)
    return out


def format_sensitivity(rows: Sequence[dict]) -> str:
    """:func:`broad_sensitivity` as a table, the 9-parameter fit beside the one with the lever arm."""
    lines = [f"{'tol m/s2':>8} {'min s':>6} | {'9 parameters: n':>15} {'radius':>7} {'b_x':>7} {'b_y':>7} "
             f"{'b_z':>7} {'max':>6} | {'+ lever arm: n':>14} {'radius':>7} {'b_x':>7} {'b_y':>7} {'b_z':>7} "
             f"{'max':>6} {'se_x':>5}"]
    counts = {False: [0, 0, 0], True: [0, 0, 0]}
    by = {}
    for r in rows:
        by.setdefault((r["tolerance_ms2"], r["min_duration_s"]), {})[r["lever_arm"]] = r
    for (tol, dur), pair in by.items():
        cells = []
        for lever in (False, True):
            r = pair.get(lever)
            if r is None or r["error"] is not None:
                cells.append(f"{'fit failed':>{53 if not lever else 52}}")
                continue
            counts[lever][1] += 1
            counts[lever][0] += r["max_abs_offset_ms2"] < 0.05
            counts[lever][2] += abs(r["radius_ms2"] / 9.81 - 1) <= 0.005
            b = r["b"]
            cell = (f"{r['n_positions']:>{15 if not lever else 14}d} {r['radius_ms2']:7.3f} {b[0]:+7.3f} "
                    f"{b[1]:+7.3f} {b[2]:+7.3f} {r['max_abs_offset_ms2']:6.3f}")
            if lever:
                cell += f" {r['b_se'][0]:5.3f}"
            cells.append(cell)
        lines.append(f"{tol:8.3g} {dur:6.3f} | " + " | ".join(cells))
    lines.append(f"largest offset under 0.05 m/s^2: 9 parameters {counts[False][0]} of {counts[False][1]} "
                 f"settings, with the lever arm {counts[True][0]} of {counts[True][1]}; radius within 0.5 % of "
                 f"9.81: {counts[False][2]} and {counts[True][2]}")
    return "\n".join(lines)


def format_rows(rows: Sequence[RecoveryRow]) -> str:
    """The rows as an aligned text table (recovered, true, error, tolerance, ok, note)."""
    lines = [f"{'quantity':<52} {'recovered':>13} {'true':>13} {'error':>9} {'tol':>6} {'unit':<6} ok   note"]
    for r in rows:
        verdict = ("yes" if r.ok else "NO ") if r.counted else ("(ok)" if r.ok else "(no)")
        lines.append(f"{r.quantity:<52} {r.recovered:>13.6g} {r.true:>13.6g} {r.error:>+9.3f} {r.tolerance:>6g} "
                     f"{r.unit:<6} {verdict:<4} {r.note}")
    counted = [r for r in rows if r.counted]
    lines.append(f"{sum(r.ok for r in counted)} of {len(counted)} within tolerance"
                 + (f" ({len(rows) - len(counted)} informative rows in parentheses)" if len(counted) < len(rows) else ""))
    return "\n".join(lines)


def parse_seeds(text: str) -> list[int]:
    """``"1-10"``, ``"3,7,9"`` or ``"1-5,20131210"`` as a list of seeds.

    Parameters
    ----------
    text : str
        Comma-separated seeds (integers >= 0) and ranges ``A-B`` (both included, ``A <= B``).

    Returns
    -------
    list of int

    Raises
    ------
    ValueError
        A part that is neither, named in the message.

    Examples
    --------
    >>> from gaitwatch_lib.benchmarks.calibration import parse_seeds
    >>> print(parse_seeds("1-3,7"))
    [1, 2, 3, 7]
    """
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        try:
            a, _, b = part.partition("-")
            lo, hi = int(a), int(b if b else a)   # int() refuses "" and signs inside
            if (b == "" and "-" in part) or lo < 0 or hi < lo:
                raise ValueError
            seeds.extend(range(lo, hi + 1))
        except ValueError:
            raise ValueError(f"seeds={text!r}: {part!r} is not a seed (>= 0) or a range A-B with "
                             "0 <= A <= B") from None
    return seeds


def _evaluate_seed(args) -> list[RecoveryRow]:
    seed, noise, gyro_lab = args
    return evaluate_simulated_calibration(seed, noise, gyro_lab=gyro_lab)


def evaluate_seeds(seeds: Sequence[int], noise_scale: float = 1.0,
                   processes: int | None = None, gyro_lab: bool = False) -> dict[int, list[RecoveryRow]]:
    """:func:`evaluate_simulated_calibration` for several seeds (in parallel processes).

    Returns
    -------
    dict
        seed -> its rows, in the order of ``seeds``.
    """
    seeds = [int(s) for s in seeds]
    n = max(1, min(len(seeds), processes or os.cpu_count() or 1))
    if n == 1:
        return {s: _evaluate_seed((s, noise_scale, gyro_lab)) for s in seeds}
    with ProcessPoolExecutor(n) as ex:
        results = list(ex.map(_evaluate_seed, [(s, float(noise_scale), bool(gyro_lab)) for s in seeds]))
    return dict(zip(seeds, results))


def format_seed_summary(by_seed: dict[int, list[RecoveryRow]]) -> str:
    """One line per row of :func:`evaluate_simulated_calibration` over seeds.

    Per row: the worst error and its seed, the RMS error over the seeds,
    the mean of the calibration's own standard error where it gives one
    (an honest standard error is close to the RMS error), and how many
    seeds are within tolerance; for biases and centres also the worst error
    against what the samples used can reveal at best (true value plus the
    mean of the sensor's noise over them), which separates the estimator's
    error from the noise's.
    """
    seeds = list(by_seed)
    names = [r.quantity for r in by_seed[seeds[0]]]
    lines = [f"{'quantity':<52} {'tol':>6} {'unit':<6} {'worst error':>11} {'(seed)':>10} {'RMS error':>9} "
             f"{'mean s.e.':>9} {'within':>8} | vs recording: {'RMS':>6} {'worst':>7} {'within':>6}"]
    for i, name in enumerate(names):
        rows = [by_seed[s][i] for s in seeds]
        worst = max(range(len(rows)), key=lambda k: abs(rows[k].error))
        n_ok = sum(r.ok for r in rows)
        rms = float(np.sqrt(np.mean([r.error ** 2 for r in rows])))
        se = [r.standard_error for r in rows if np.isfinite(r.standard_error)]
        se_txt = f"{np.mean(se):9.3f}" if se else f"{'':9}"
        rec = [r.error_vs_recording for r in rows if np.isfinite(r.error_vs_recording)]
        rec_txt = ""
        if rec:
            w = max(rec, key=abs)
            rec_txt = (f" | {'':13} {np.sqrt(np.mean(np.square(rec))):6.3f} {w:>+7.3f} "
                       f"{sum(abs(e) <= rows[0].tolerance for e in rec):>3}/{len(rec):<3}")
        tag = "" if rows[0].counted else " (informative)"
        lines.append(f"{name:<52} {rows[0].tolerance:>6g} {rows[0].unit:<6} {rows[worst].error:>+11.3f} "
                     f"{seeds[worst]:>10} {rms:9.3f} {se_txt} {n_ok:>4}/{len(rows):<3}{rec_txt}{tag}")
    all_ok = [s for s in seeds if all(r.ok for r in by_seed[s] if r.counted)]
    failing = {s: [r.quantity for r in by_seed[s] if r.counted and not r.ok] for s in seeds if s not in all_ok}
    lines.append(f"seeds with every counted row within tolerance: {len(all_ok)} of {len(seeds)}"
                 + "".join(f"\n  seed {s}: {', '.join(q)}" for s, q in failing.items()))
    return "\n".join(lines)
