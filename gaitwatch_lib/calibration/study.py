"""Chapters 2 and 3 on a whole study: identify the axes, calibrate every sensor, write a profile.

A study's manifest lists its manoeuvre recordings (``[[recordings]]``, with
``chapter = "axes"`` or ``"calibration"``, the unit, sensor and axis). Here
they are all processed with :mod:`gaitwatch_lib.calibration.axes` and the
calibrations (:mod:`~gaitwatch_lib.calibration.gyro`,
:mod:`~gaitwatch_lib.calibration.two_position`,
:mod:`~gaitwatch_lib.calibration.trunk`), automatically, and the results are
laid out beside the manual's tables 3.1 and 3.2 (and, for a simulated study,
the device's true constants, which the processing itself never reads).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from gaitwatch_lib.calibration.axes import IdentificationTrial, identify_axes
from gaitwatch_lib.calibration.gyro import calibrate_gyro_recording
from gaitwatch_lib.calibration.profile_update import profile_with_calibrations, recording_date
from gaitwatch_lib.calibration.trunk import calibrate_magnetometer_recording, calibrate_trunk_acc_recording
from gaitwatch_lib.calibration.two_position import calibrate_biaxial_unit
from gaitwatch_lib.device.profile import _fmt, load_profile, profile_to_toml
from gaitwatch_lib.io.recording import read_recording


def identification_trials(study) -> list[IdentificationTrial]:
    """The study's chapter-2 recordings as :class:`~gaitwatch_lib.calibration.axes.IdentificationTrial` records.

    A leg unit's accelerometer recording shows Z down and up, then X: the
    manifest's ``axis = "xz"`` names the axes, the trial lists them in the
    recorded order (``"zx"``).
    """
    out = []
    for r in study.recordings:
        if r.chapter == "axes":
            axis = "zx" if (r.sensor == "acc" and r.axis == "xz") else r.axis
            out.append(IdentificationTrial(read_recording(r.gaitwatch), r.unit, r.sensor, axis, r.id))
    return out


def channel_map_toml(profile) -> str:
    """The channel map and magnetometer offsets of a profile, one line per channel, in the profile format.

    The ``[[channels]]`` and ``[magnetometer_demux]`` parts of
    :func:`~gaitwatch_lib.device.profile.profile_to_toml`, with the channels
    written as one array of inline tables (the same TOML document: it parses
    to the same list), so that the 23-channel map fits on a screen.

    Parameters
    ----------
    profile : DeviceProfile

    Returns
    -------
    str
        TOML text.

    Examples
    --------
    >>> from gaitwatch_lib.device.profile import default_profile
    >>> print(channel_map_toml(default_profile()).splitlines()[1])
      { channel = 1, unit = "right_shank", sensor = "gyro", axis = "y", sense = -1 },
    """
    text = profile_to_toml(profile)
    demux = text[text.index("[magnetometer_demux]"):text.index("\n[calibration.")]
    lines = ["channels = ["]
    lines += [f"  {{ channel = {c.channel}, unit = {_fmt(c.unit)}, sensor = {_fmt(c.sensor)}, "
              f"axis = {_fmt(c.axis)}, sense = {c.sense} }}," for c in profile.channels]
    return "\n".join(lines) + "\n]\n\n" + demux


def constants_toml(profile) -> str:
    """The calibration constants of a profile (its ``[calibration.*]`` tables) in the profile format.

    The part of :func:`~gaitwatch_lib.device.profile.profile_to_toml` after
    the header, ranges and channel map: what a calibration changes.

    Parameters
    ----------
    profile : DeviceProfile

    Returns
    -------
    str
        TOML text, starting at the first ``[calibration.`` table.

    Examples
    --------
    >>> from gaitwatch_lib.device.profile import default_profile
    >>> print(constants_toml(default_profile()).splitlines()[0])
    [calibration.acc.left_shank]
    """
    text = profile_to_toml(profile)
    return text[text.index("\n[calibration.") + 1:]


def identify_study_axes(study, reference=None):
    """:func:`~gaitwatch_lib.calibration.axes.identify_axes` on every chapter-2 recording of the study."""
    return identify_axes(identification_trials(study), reference or study.profile())


@dataclass(frozen=True)
class StudyCalibration:
    """Every chapter-3 calibration of a study, and the profile they make."""

    gyro: dict  #: (unit, axis) -> GyroCalibration
    biaxial: dict  #: unit -> BiaxialCalibration
    trunk_acc: object  #: EllipsoidCalibration or None
    trunk_mag: object  #: EllipsoidCalibration or None
    profile: object  #: the base profile with the new constants, dated
    base: object  #: the profile the study names (the constants replaced)
    recordings: dict = field(default_factory=dict)  #: recording id -> GaitWatchRecording
    gyro_recordings: dict = field(default_factory=dict)  #: (unit, axis) -> id of the recording calibrated


def calibrate_study(study, base=None) -> StudyCalibration:
    """Run every chapter-3 calibration the study's manifest lists; no clicking, no truth read."""
    base = base or study.profile()
    gyro, biax, tacc, tmag, recs, dates, gyro_ids = {}, {}, None, None, {}, [], {}
    for r in study.recordings:
        if r.chapter != "calibration":
            continue
        rec = read_recording(r.gaitwatch)
        recs[r.id] = rec
        dates.append(recording_date(rec))
        if r.sensor == "gyro":
            for ax in r.axis:
                gyro[(r.unit, ax)] = calibrate_gyro_recording(rec, r.unit, ax, base)
                gyro_ids[(r.unit, ax)] = r.id
        elif r.sensor == "acc" and r.unit != "trunk":
            biax[r.unit] = calibrate_biaxial_unit(rec, r.unit, base)
        elif r.sensor == "acc":
            tacc = calibrate_trunk_acc_recording(rec, base)
        elif r.sensor == "mag":
            tmag = calibrate_magnetometer_recording(rec, base)
    prof = profile_with_calibrations(
        base,
        gyro={k: c.as_linear() for k, c in gyro.items()},
        acc={(u, ax): getattr(c, ax).as_linear() for u, c in biax.items() for ax in "xz"},
        trunk_acc=tacc.fit.as_cal() if tacc is not None else None,
        trunk_mag=tmag.fit.as_cal() if tmag is not None else None,
        calibration_date=max(dates) if dates else None)
    return StudyCalibration(gyro, biax, tacc, tmag, prof, base, recs, gyro_ids)


def gyro_raw_signals(sc: StudyCalibration) -> dict:
    """Raw counts of every calibrated gyroscope axis, keyed like ``sc.gyro`` by ``(unit, axis)``.

    The channel the base profile names, in the recording the axis was
    calibrated from (``sc.gyro_recordings``).

    Returns
    -------
    dict (unit, axis) -> ndarray, shape (n,)
    """
    return {(unit, ax): sc.recordings[sc.gyro_recordings[(unit, ax)]].channel(sc.base.channel_of(unit, "gyro", ax))
            for (unit, ax) in sc.gyro}


def true_profile(study):
    """The simulated device's true constants (``truth/device_true.toml``), or None for a real study."""
    if study.simulation is None:
        return None
    path = Path(study.root) / "truth" / "device_true.toml"
    return load_profile(path) if path.exists() else None


def gyro_table(sc: StudyCalibration, truth=None):
    """Table 3.2 recovered: k (counts per deg/s) and b (counts) beside the manual's (and the truth).

    Parameters
    ----------
    sc : StudyCalibration
    truth : DeviceProfile, optional
        The simulated device's constants (:func:`true_profile`); adds the
        columns ``k true``, ``k error (%)`` (``100 (k / k_true - 1)``),
        ``b true (counts)`` and ``b error (counts)`` (``b - b_true``). The
        true ``b`` is the device's constant: the simulated sensor's turn-on
        bias of the day is not in it, so ``b error`` is a few counts even for
        a perfect estimate (:func:`~gaitwatch_lib.benchmarks.calibration.evaluate_simulated_calibration`
        compares with the day's bias).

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


def simulated_recovery_table(study, evaluate):
    """Every recovered constant of a simulated study against the simulation's truth, as a table.

    Calls ``evaluate`` with the study's seed and noise scale (its
    ``[simulation]`` table), as ``gaitwatch bench calibration`` does with
    :func:`~gaitwatch_lib.benchmarks.calibration.evaluate_simulated_calibration`
    (which re-simulates the manoeuvres and takes about 6 s). The evaluation
    is passed in: it needs the simulator, which the calibration stage never
    imports.

    Parameters
    ----------
    study : Study
        A loaded study manifest (:func:`~gaitwatch_lib.study_manifest.load_study`).
    evaluate : callable
        ``evaluate(seed: int, noise_scale: float) -> list of RecoveryRow``, e.g.
        :func:`~gaitwatch_lib.benchmarks.calibration.evaluate_simulated_calibration`;
        not called for a real study.

    Returns
    -------
    pandas.DataFrame or None
        One row per :class:`~gaitwatch_lib.benchmarks.calibration.RecoveryRow`
        (columns quantity, recovered, true, error, tolerance, unit, ok,
        counted, standard_error, error_vs_recording, note); None for a real
        study, which has no truth.

    Notes
    -----
    ``ok`` is ``|error| <= tolerance``; the biases and centres are judged
    against the sensor's bias of the day (the device's constant plus its
    simulated turn-on bias and random walk over the samples used).
    """
    import pandas as pd

    if study.simulation is None:
        return None
    rows = evaluate(int(study.simulation.seed), float(study.simulation.noise_scale))
    return pd.DataFrame([{"quantity": r.quantity, "recovered": r.recovered, "true": r.true, "error": r.error,
                          "tolerance": r.tolerance, "unit": r.unit, "ok": r.ok, "counted": r.counted,
                          "standard_error": r.standard_error, "error_vs_recording": r.error_vs_recording,
                          "note": r.note} for r in rows])
