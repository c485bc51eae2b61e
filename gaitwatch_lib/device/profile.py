"""The device profile: channel map and calibration constants, as a TOML file.

A profile says which raw channel holds which sensor axis of which unit
(manual tables 2.1-2.3) and how to turn counts into physical units (tables
3.1, 3.2, eq. 3.7 and 3.12, with their date). The shipped default is
``profiles/gaitwatch_2013-12-10.toml``; the calibration chapter writes new,
dated profiles in the same format (:func:`write_profile`).

Applying a profile to a recording (:func:`calibrate_recording`) gives
:class:`CalibratedSignals`: per unit, accelerometer in g, gyroscope in deg/s
and (trunk) magnetometer in Gauss, in the body frame of
:mod:`gaitwatch_lib.conventions`. The wrap-up equations 3.22-3.25:

- biaxial accelerometer: ``a = k * raw + b``
- gyroscope: ``w = (raw - b) / k`` (``k`` signed: the sense compensation)
- trunk accelerometer and magnetometer: ``v = S^-1 (raw - b)``
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.paths import PROFILES_DIR
from gaitwatch_lib.io.recording import GaitWatchRecording, MAG_CHANNEL, demultiplex_magnetometer

PROFILE_FORMAT = "gaitwatch-device-profile"
PROFILE_FORMAT_VERSION = 1
DEFAULT_PROFILE_PATH = PROFILES_DIR / "gaitwatch_2013-12-10.toml"

LEG_UNITS = ("left_thigh", "left_shank", "right_thigh", "right_shank")
ARM_UNITS = ("left_arm", "right_arm")
UNITS = LEG_UNITS + ARM_UNITS + ("trunk",)
SENSORS = ("acc", "gyro", "mag")
AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class ChannelSpec:
    """One row of the manual's tables 2.1-2.3."""

    channel: int  #: 1-based raw channel
    unit: str  #: e.g. "left_shank", "trunk"
    sensor: str  #: "acc", "gyro" or "mag"
    axis: str  #: "x", "y", "z" ("xyz" for the multiplexed magnetometer)
    sense: int = 1  #: orientation / sense compensation, +1 or -1


@dataclass(frozen=True)
class LinearCal:
    """Calibration of one axis: ``k`` and ``b`` as in tables 3.1 and 3.2."""

    k: float
    b: float


@dataclass(frozen=True)
class EllipsoidCal:
    """Triaxial calibration ``v = S^-1 (raw - b)`` (eq. 3.7, 3.12)."""

    S: tuple[tuple[float, float, float], ...]
    b: tuple[float, float, float]

    @property
    def S_array(self) -> np.ndarray:
        return np.array(self.S, dtype=float)

    @property
    def b_array(self) -> np.ndarray:
        return np.array(self.b, dtype=float)


@dataclass(frozen=True)
class DeviceProfile:
    """A GaitWatch device profile (see the module docstring).

    Attributes
    ----------
    channels : tuple of ChannelSpec
    acc : mapping unit -> mapping axis -> LinearCal
        Biaxial leg accelerometers (table 3.1), ``a[g] = k raw + b``.
    gyro : mapping unit -> mapping axis -> LinearCal
        Gyroscopes (table 3.2), ``w[deg/s] = (raw - b) / k``, ``k`` in counts per deg/s.
    trunk_acc, trunk_mag : EllipsoidCal
    ranges : mapping name -> float
        Sensor measurement ranges (deg/s, g, Gauss) used to flag saturation.
    local_field_gauss : float
        Magnitude of the local Earth field (Munich: 0.482352 Gauss).
    calibration_date : str
        ISO date the constants were determined.
    """

    name: str
    calibration_date: str
    channels: tuple[ChannelSpec, ...]
    acc: Mapping[str, Mapping[str, LinearCal]]
    gyro: Mapping[str, Mapping[str, LinearCal]]
    trunk_acc: EllipsoidCal
    trunk_mag: EllipsoidCal
    ranges: Mapping[str, float] = field(default_factory=dict)
    local_field_gauss: float = 0.482352
    source: str = ""
    mag_offsets_counts: tuple[int, int, int] = (-20000, 0, 20000)
    path: Path | None = field(default=None, compare=False)

    def channel_of(self, unit: str, sensor: str, axis: str) -> int:
        """The raw channel (1-based) of a unit's sensor axis."""
        for c in self.channels:
            if c.unit == unit and c.sensor == sensor and (c.axis == axis or axis in c.axis and sensor == "mag"):
                return c.channel
        have = sorted({(c.unit, c.sensor, c.axis) for c in self.channels})
        raise KeyError(f"profile {self.name!r} has no channel for unit={unit!r} sensor={sensor!r} "
                       f"axis={axis!r}; it has {have}")

    def spec(self, channel: int) -> ChannelSpec:
        for c in self.channels:
            if c.channel == channel:
                return c
        raise KeyError(f"profile {self.name!r} has no channel {channel}")

    def range_of(self, unit: str, sensor: str) -> float:
        kind = "leg" if unit in LEG_UNITS else "arm" if unit in ARM_UNITS else "trunk"
        return float(self.ranges.get(f"{kind}_{sensor}_{ {'acc': 'g', 'gyro': 'dps', 'mag': 'gauss'}[sensor]}",
                                     math.inf))

    # -- replacing calibrations (the calibration chapter writes new profiles) --
    def with_linear(self, sensor: str, unit: str, axis: str, cal: LinearCal) -> "DeviceProfile":
        table = {u: dict(a) for u, a in getattr(self, sensor).items()}
        table.setdefault(unit, {})[axis] = cal
        return replace(self, **{sensor: _freeze(table)})

    def with_ellipsoid(self, which: str, cal: EllipsoidCal) -> "DeviceProfile":
        if which not in ("trunk_acc", "trunk_mag"):
            raise ValueError(f"which={which!r}: must be 'trunk_acc' or 'trunk_mag'")
        return replace(self, **{which: cal})

    def with_channels(self, channels) -> "DeviceProfile":
        return replace(self, channels=tuple(channels))


def _freeze(table) -> Mapping:
    return MappingProxyType({u: MappingProxyType(dict(a)) for u, a in table.items()})


def _need(d: dict, key: str, path, where: str):
    if key not in d:
        raise FileFormatError(path, f"{where}: missing key {key!r}")
    return d[key]


def _float(v, path, where) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise FileFormatError(path, f"{where}: {v!r} is not a number") from None
    if not math.isfinite(x):
        raise FileFormatError(path, f"{where}: {v!r} is not finite")
    return x


def _ellipsoid(d, path, where) -> EllipsoidCal:
    S = np.array(_need(d, "S", path, where), dtype=float)
    b = np.array(_need(d, "b", path, where), dtype=float).reshape(-1)
    if S.shape != (3, 3) or b.shape != (3,):
        raise FileFormatError(path, f"{where}: S must be 3x3 and b 3 values; got {S.shape} and {b.shape}")
    if not np.all(np.isfinite(S)) or abs(np.linalg.det(S)) < 1e-12:
        raise FileFormatError(path, f"{where}: S is singular or not finite")
    return EllipsoidCal(tuple(tuple(float(x) for x in row) for row in S), tuple(float(x) for x in b))


def parse_profile(doc: dict, path=None) -> DeviceProfile:
    """Build a :class:`DeviceProfile` from a parsed TOML document."""
    if doc.get("format") != PROFILE_FORMAT:
        raise FileFormatError(path, f"format is {doc.get('format')!r}; expected {PROFILE_FORMAT!r}")
    ver = doc.get("format_version")
    if ver != PROFILE_FORMAT_VERSION:
        raise FileFormatError(path, f"format_version is {ver!r}; this library reads {PROFILE_FORMAT_VERSION}")
    chans = []
    seen = set()
    for i, c in enumerate(_need(doc, "channels", path, "profile")):
        where = f"channels[{i}]"
        ch = int(_need(c, "channel", path, where))
        if ch in seen:
            raise FileFormatError(path, f"{where}: channel {ch} listed twice")
        seen.add(ch)
        unit, sensor, axis = (str(_need(c, k, path, where)) for k in ("unit", "sensor", "axis"))
        if sensor not in SENSORS:
            raise FileFormatError(path, f"{where}: sensor {sensor!r} not one of {SENSORS}")
        sense = int(c.get("sense", 1))
        if sense not in (1, -1):
            raise FileFormatError(path, f"{where}: sense {sense} must be +1 or -1")
        chans.append(ChannelSpec(ch, unit, sensor, axis, sense))
    cal = _need(doc, "calibration", path, "profile")
    tables = {}
    for sensor in ("acc", "gyro"):
        t = {}
        for unit, axes in cal.get(sensor, {}).items():
            t[unit] = {ax: LinearCal(_float(_need(v, "k", path, f"calibration.{sensor}.{unit}.{ax}"), path,
                                            f"calibration.{sensor}.{unit}.{ax}.k"),
                                     _float(_need(v, "b", path, f"calibration.{sensor}.{unit}.{ax}"), path,
                                            f"calibration.{sensor}.{unit}.{ax}.b"))
                       for ax, v in axes.items()}
            for ax, lc in t[unit].items():
                if lc.k == 0:
                    raise FileFormatError(path, f"calibration.{sensor}.{unit}.{ax}.k is 0")
        tables[sensor] = _freeze(t)
    demux = doc.get("magnetometer_demux", {})
    return DeviceProfile(
        name=str(doc.get("name", "")),
        calibration_date=str(_need(doc, "calibration_date", path, "profile")),
        channels=tuple(chans),
        acc=tables["acc"],
        gyro=tables["gyro"],
        trunk_acc=_ellipsoid(_need(cal, "trunk_acc", path, "calibration"), path, "calibration.trunk_acc"),
        trunk_mag=_ellipsoid(_need(cal, "trunk_mag", path, "calibration"), path, "calibration.trunk_mag"),
        ranges=MappingProxyType({k: float(v) for k, v in doc.get("ranges", {}).items()}),
        local_field_gauss=_float(doc.get("local_field_gauss", 0.482352), path, "local_field_gauss"),
        source=str(doc.get("source", "")),
        mag_offsets_counts=(int(demux.get("x_offset_counts", -20000)), int(demux.get("y_offset_counts", 0)),
                            int(demux.get("z_offset_counts", 20000))),
        path=Path(path) if path else None,
    )


def load_profile(path=None) -> DeviceProfile:
    """Load a device profile TOML file (default: the manual's 2013-12-10 constants)."""
    path = Path(path) if path is not None else DEFAULT_PROFILE_PATH
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(path, f"not valid TOML: {exc}") from None
    return parse_profile(doc, path)


def default_profile() -> DeviceProfile:
    """The manual's profile (tables 2.1-3.2, eq. 3.7, 3.12; 2013-12-10)."""
    return load_profile(DEFAULT_PROFILE_PATH)


# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------

def _fmt(x) -> str:
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    return repr(float(x))


def profile_to_toml(p: DeviceProfile, comment: str = "") -> str:
    """Serialise a profile to the TOML format :func:`load_profile` reads."""
    out = ["# GaitWatch device profile (gaitwatch_lib.device.profile)."]
    out += [f"# {line}" for line in comment.splitlines()]
    out += ["", f"format = {_fmt(PROFILE_FORMAT)}", f"format_version = {PROFILE_FORMAT_VERSION}",
            f"name = {_fmt(p.name)}", f"calibration_date = {_fmt(p.calibration_date)}",
            f"source = {_fmt(p.source)}", f"local_field_gauss = {_fmt(p.local_field_gauss)}", "", "[ranges]"]
    out += [f"{k} = {_fmt(v)}" for k, v in p.ranges.items()]
    for c in p.channels:
        out += ["", "[[channels]]", f"channel = {c.channel}", f"unit = {_fmt(c.unit)}",
                f"sensor = {_fmt(c.sensor)}", f"axis = {_fmt(c.axis)}", f"sense = {c.sense}"]
    ox, oy, oz = p.mag_offsets_counts
    out += ["", "[magnetometer_demux]", f"x_offset_counts = {ox}", f"y_offset_counts = {oy}",
            f"z_offset_counts = {oz}", "invalid_from_counts = 32764"]
    for sensor in ("acc", "gyro"):
        for unit, axes in getattr(p, sensor).items():
            out += ["", f"[calibration.{sensor}.{unit}]"]
            out += [f"{ax} = {{ k = {_fmt(c.k)}, b = {_fmt(c.b)} }}" for ax, c in axes.items()]
    for which in ("trunk_acc", "trunk_mag"):
        e = getattr(p, which)
        rows = ",\n".join("    [" + ", ".join(_fmt(x) for x in row) + "]" for row in e.S)
        out += ["", f"[calibration.{which}]", f"S = [\n{rows},\n]", "b = [" + ", ".join(_fmt(x) for x in e.b) + "]"]
    return "\n".join(out) + "\n"


def write_profile(p: DeviceProfile, path, comment: str = "", overwrite: bool = False) -> Path:
    """Write a profile as TOML, atomically; it loads back equal (tested)."""
    return write_text_atomic(path, profile_to_toml(p, comment), overwrite=overwrite)


# --------------------------------------------------------------------------
# Applying a profile
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class CalibratedSignals:
    """Calibrated signals of one recording (manual eq. 3.22-3.25).

    Every array is on the recording's time axis. Units and frames: see
    :mod:`gaitwatch_lib.conventions`.

    Attributes
    ----------
    time_s : ndarray (n,)
    fs_hz : float
    acc_g : mapping unit -> ndarray (n, 3)
        Accelerometer (x, y, z) in g, gravity-positive; axes a unit lacks
        (y of the biaxial leg units) are NaN.
    gyro_dps : mapping unit -> ndarray (n, 3)
        Angular rate (x, y, z) in deg/s; absent axes NaN.
    mag_gauss : ndarray (n, 3)
        Trunk magnetometer (x, y, z) in Gauss, de-multiplexed onto the time axis.
    saturated : mapping "unit/sensor" -> bool ndarray (n,)
        Samples at or beyond 99 % of the sensor's range on any axis.
    """

    time_s: np.ndarray
    fs_hz: float
    acc_g: Mapping[str, np.ndarray]
    gyro_dps: Mapping[str, np.ndarray]
    mag_gauss: np.ndarray
    saturated: Mapping[str, np.ndarray]
    profile_name: str = ""
    source: str = ""

    def leg_pitch_inputs(self, unit: str):
        """``(gyro_y_dps, acc_x_g, acc_z_g)`` of a leg unit."""
        return self.gyro_dps[unit][:, 1], self.acc_g[unit][:, 0], self.acc_g[unit][:, 2]


def apply_linear_acc(raw, cal: LinearCal):
    """Biaxial accelerometer, eq. 3.23: ``a[g] = k * raw + b``."""
    return cal.k * np.asarray(raw, dtype=float) + cal.b


def apply_gyro(raw, cal: LinearCal):
    """Gyroscope, eq. 3.25: ``w[deg/s] = (raw - b) / k``."""
    return (np.asarray(raw, dtype=float) - cal.b) / cal.k


def apply_ellipsoid(raw, cal: EllipsoidCal):
    """Triaxial, eq. 3.22/3.24: ``v = S^-1 (raw - b)`` for raw of shape (n, 3)."""
    raw = np.asarray(raw, dtype=float)
    return np.linalg.solve(cal.S_array, (raw - cal.b_array).T).T


def calibrate_recording(rec: GaitWatchRecording, profile: DeviceProfile | None = None) -> CalibratedSignals:
    """Apply a device profile to a recording.

    Parameters
    ----------
    rec : GaitWatchRecording
    profile : DeviceProfile, optional
        Default: :func:`default_profile`.

    Returns
    -------
    CalibratedSignals
    """
    p = profile or default_profile()
    n = rec.n_samples
    acc, gyro, sat = {}, {}, {}
    for unit in UNITS:
        for sensor, table, store in (("acc", p.acc, acc), ("gyro", p.gyro, gyro)):
            out = np.full((n, 3), np.nan)
            used = False
            for c in p.channels:
                if c.unit != unit or c.sensor != sensor or c.axis not in AXIS_INDEX:
                    continue
                raw = rec.channel(c.channel)
                if unit == "trunk" and sensor == "acc":
                    continue  # handled by the ellipsoid below
                cal = table.get(unit, {}).get(c.axis)
                if cal is None:
                    raise KeyError(f"profile {p.name!r}: no {sensor} calibration for {unit}.{c.axis} "
                                   f"(channel {c.channel})")
                out[:, AXIS_INDEX[c.axis]] = apply_linear_acc(raw, cal) if sensor == "acc" else apply_gyro(raw, cal)
                used = True
            if unit == "trunk" and sensor == "acc":
                chans = [p.channel_of("trunk", "acc", ax) for ax in "xyz"]
                raw3 = np.stack([rec.channel(ch) for ch in chans], axis=1)
                out = apply_ellipsoid(raw3, p.trunk_acc)
                used = True
            if used:
                store[unit] = out
                rng = p.range_of(unit, sensor)
                sat[f"{unit}/{sensor}"] = np.any(np.abs(np.nan_to_num(out)) >= 0.99 * rng, axis=1)
    mag_counts = demultiplex_magnetometer(rec.channel(MAG_CHANNEL))
    mag = apply_ellipsoid(mag_counts, p.trunk_mag)
    return CalibratedSignals(
        time_s=rec.time_s, fs_hz=rec.fs_hz, acc_g=MappingProxyType(acc), gyro_dps=MappingProxyType(gyro),
        mag_gauss=mag, saturated=MappingProxyType(sat), profile_name=p.name,
        source=str(rec.path) if rec.path else "")


# --------------------------------------------------------------------------
# The inverse, for the simulator: physical units -> raw counts
# --------------------------------------------------------------------------

def counts_from_acc(a_g, cal: LinearCal):
    """Inverse of eq. 3.23: ``raw = (a - b) / k`` (float counts, not yet quantised)."""
    return (np.asarray(a_g, dtype=float) - cal.b) / cal.k


def counts_from_gyro(w_dps, cal: LinearCal):
    """Inverse of eq. 3.25: ``raw = k * w + b``."""
    return cal.k * np.asarray(w_dps, dtype=float) + cal.b


def counts_from_ellipsoid(v, cal: EllipsoidCal):
    """Inverse of eq. 3.22/3.24: ``raw = S v + b`` for v of shape (n, 3)."""
    return np.asarray(v, dtype=float) @ cal.S_array.T + cal.b_array


# --------------------------------------------------------------------------
# Tables in the manual's layout (for reports)
# --------------------------------------------------------------------------

def channel_table(p: DeviceProfile):
    """The channel map as the manual's tables 2.1-2.3 (a pandas DataFrame)."""
    import pandas as pd

    rows = [{"channel": c.channel, "unit": c.unit.replace("_", " "), "sensor": c.sensor, "axis": c.axis.upper(),
             "compensation": "No (+1)" if c.sense == 1 else "Yes (-1)"} for c in p.channels]
    return pd.DataFrame(rows).set_index("channel")


def linear_calibration_table(p: DeviceProfile, sensor: str):
    """Tables 3.1 (``sensor='acc'``) and 3.2 (``'gyro'``): scale factor and bias per unit and axis."""
    import pandas as pd

    if sensor not in ("acc", "gyro"):
        raise ValueError(f"sensor={sensor!r}: must be 'acc' or 'gyro'")
    unit_k = "g per count" if sensor == "acc" else "counts per deg/s"
    unit_b = "g" if sensor == "acc" else "counts"
    rows = [{"unit": u.replace("_", " "), "axis": ax.upper(), f"scale factor k ({unit_k})": c.k,
             f"bias b ({unit_b})": c.b} for u, axes in getattr(p, sensor).items() for ax, c in axes.items()]
    return pd.DataFrame(rows).set_index(["unit", "axis"])


def ellipsoid_table(p: DeviceProfile, which: str):
    """S and b of eq. 3.7 (``'trunk_acc'``) or 3.12 (``'trunk_mag'``) as a DataFrame."""
    import pandas as pd

    e = getattr(p, which)
    df = pd.DataFrame(e.S_array, index=["x", "y", "z"], columns=["S x", "S y", "S z"])
    df["b"] = e.b_array
    return df
