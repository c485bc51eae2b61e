"""Chapters 2 and 3 on a whole study: identify the axes, calibrate every sensor, write a profile.

A study's manifest lists its manoeuvre recordings (``[[recordings]]``, with
``chapter = "axes"`` or ``"calibration"``, the unit, sensor and axis). Here
they are all processed with :mod:`gaitwatch_lib.calibration.axes` and the
calibrations (:mod:`~gaitwatch_lib.calibration.gyro`,
:mod:`~gaitwatch_lib.calibration.two_position`,
:mod:`~gaitwatch_lib.calibration.trunk`), automatically, and the new
constants make a dated profile. No truth is read here: the tables of the
recovered constants beside the manual's tables 3.1 and 3.2 and, for a
simulated study, the device's true constants are evaluation
(:mod:`gaitwatch_lib.benchmarks.calibration`: ``gyro_table``,
``accelerometer_table``, ``ellipsoid_summary``, ``simulated_recovery_table``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gaitwatch_lib.calibration.axes import IdentificationTrial, identify_axes
from gaitwatch_lib.calibration.gyro import calibrate_gyro_recording
from gaitwatch_lib.calibration.profile_update import profile_with_calibrations, recording_date
from gaitwatch_lib.calibration.trunk import calibrate_magnetometer_recording, calibrate_trunk_acc_recording
from gaitwatch_lib.calibration.two_position import calibrate_biaxial_unit
from gaitwatch_lib.device.profile import _fmt, profile_to_toml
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
