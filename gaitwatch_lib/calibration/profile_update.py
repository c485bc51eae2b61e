"""A new dated device profile from the calibrations' results (manual chapter 3).

:func:`profile_with_calibrations` replaces a base profile's constants with
the recovered ones; :func:`write_dated_profile` writes it;
:func:`recording_date` dates it by the recordings.
"""

from __future__ import annotations

import datetime as _dt
import re
from dataclasses import replace

from gaitwatch_lib.calibration.trunk import EllipsoidCalibration
from gaitwatch_lib.device.profile import DeviceProfile, EllipsoidCal, write_profile
from gaitwatch_lib.io.recording import GaitWatchRecording


def _recording_date(rec: GaitWatchRecording | None) -> str | None:
    if rec is None:
        return None
    start = rec.header.start
    return start.date().isoformat() if start is not None else None


def profile_with_calibrations(base: DeviceProfile, *, gyro: dict | None = None, acc: dict | None = None,
                              trunk_acc: EllipsoidCalibration | EllipsoidCal | None = None,
                              trunk_mag: EllipsoidCalibration | EllipsoidCal | None = None,
                              calibration_date: str | None = None, name: str | None = None,
                              source: str | None = None) -> DeviceProfile:
    """A new profile: ``base`` with the given calibrations replaced.

    Parameters
    ----------
    base : DeviceProfile
    gyro : mapping (unit, axis) -> GyroCalibration or LinearCal, optional
    acc : mapping (unit, axis) -> TwoPositionCalibration or LinearCal, optional
    trunk_acc, trunk_mag : EllipsoidCalibration or EllipsoidCal, optional
    calibration_date : str, optional
        ISO date; default today.
    name, source : str, optional
        Default name: the base's (without an earlier "(recalibrated ...)"
        suffix) plus "(recalibrated DATE)"; default source: which
        constants were recalibrated, and that the others are the base's
        (the profile has one calibration date for all).

    Returns
    -------
    DeviceProfile
    """
    p = base
    done = []
    for sensor, table in (("gyro", gyro or {}), ("acc", acc or {})):
        for (unit, axis), cal in table.items():
            lc = cal.as_linear() if hasattr(cal, "as_linear") else cal
            p = p.with_linear(sensor, unit, axis, lc)
            done.append(f"{unit} {sensor} {axis}")
    for which, cal in (("trunk_acc", trunk_acc), ("trunk_mag", trunk_mag)):
        if cal is not None:
            p = p.with_ellipsoid(which, cal.as_cal() if hasattr(cal, "as_cal") else cal)
            done.append(which.replace("_", " "))
    date = calibration_date or _dt.date.today().isoformat()
    _dt.date.fromisoformat(date)  # raises ValueError on a bad date
    stem = re.sub(r"( \(recalibrated [^)]*\))+$", "", base.name)
    if source is None:
        source = (f"gaitwatch_lib.calibration: recalibrated {', '.join(done) or 'nothing'} on {date}; every other "
                  f"constant as in {base.name!r} (calibrated {base.calibration_date})")
    return replace(p, calibration_date=date, name=name if name is not None else f"{stem} (recalibrated {date})",
                   source=source, path=None)


def write_dated_profile(profile: DeviceProfile, path, *, overwrite: bool = False, comment: str = ""):
    """Write ``profile`` with :func:`~gaitwatch_lib.device.profile.write_profile` (never overwrites unless asked)."""
    return write_profile(profile, path, comment=comment or f"Calibrated {profile.calibration_date} "
                                                           "by gaitwatch_lib.calibration", overwrite=overwrite)


def recording_date(rec: GaitWatchRecording | None) -> str:
    """ISO date of a recording's start, or today when the header has none."""
    return _recording_date(rec) or _dt.date.today().isoformat()
