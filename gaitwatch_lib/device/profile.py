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

import datetime as _dt
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.atomic import write_text_atomic
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.paths import PROFILES_DIR
from gaitwatch_lib.io.files import read_bytes
from gaitwatch_lib.io.recording import GaitWatchRecording, MAG_CHANNEL, N_CHANNELS, demultiplex_magnetometer
from gaitwatch_lib.io.toml_out import toml_comment_lines, toml_key, toml_string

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


def _table(v, path, where: str) -> dict:
    if not isinstance(v, dict):
        raise FileFormatError(path, f"{where} is {v!r}; expected a table")
    return v


def array_of_tables(doc: dict, key: str, path) -> list:
    """The entries ``[[key]]`` of a TOML document (none when absent); FileFormatError for anything else.

    A ``[key]`` table (single brackets: one table, not a list of them) is
    refused by name, as is an array of other values.

    Examples
    --------
    >>> import tomllib
    >>> len(array_of_tables(tomllib.loads("[[trials]]\\nid = 'a'\\n[[trials]]\\nid = 'b'"), "trials", "s.toml"))
    2
    >>> try:
    ...     array_of_tables(tomllib.loads("[trials]\\nid = 'a'"), "trials", "s.toml")
    ... except FileFormatError as exc:
    ...     print(exc)
    s.toml: trials is a table ([trials]); expected an array of tables: write [[trials]] (double brackets) before each entry
    """
    v = doc.get(key, [])
    if isinstance(v, dict):
        raise FileFormatError(path, f"{key} is a table ([{key}]); expected an array of tables: write "
                                    f"[[{key}]] (double brackets) before each entry")
    if not isinstance(v, list) or not all(isinstance(e, dict) for e in v):
        raise FileFormatError(path, f"{key} is {v!r}; expected an array of tables ([[{key}]])")
    return v


def _text(d: dict, key: str, path, where: str, default=None) -> str:
    v = _need(d, key, path, where) if default is None else d.get(key, default)
    if not isinstance(v, str):
        raise FileFormatError(path, f"{where}.{key} is {v!r}; expected a string")
    return v


def _float(v, path, where) -> float:
    """A finite number of the document (TOML integer or float); a string, boolean or table is refused."""
    try:
        return _checks.finite(where, v)
    except ValueError:
        raise FileFormatError(path, f"{where}: {v!r} is not a finite number") from None


def _int(v, path, where, minimum=None, maximum=None) -> int:
    try:
        return _checks.integer(where, v, minimum, maximum)
    except ValueError as exc:
        raise FileFormatError(path, str(exc)) from None


def _ellipsoid(d, path, where) -> EllipsoidCal:
    d = _table(d, path, where)
    S, b = _need(d, "S", path, where), _need(d, "b", path, where)
    if not (isinstance(S, list) and len(S) == 3 and all(isinstance(r, list) and len(r) == 3 for r in S)
            and isinstance(b, list) and len(b) == 3):
        raise FileFormatError(path, f"{where}: S must be 3x3 and b 3 values; got S = {S!r}, b = {b!r}")
    S = np.array([[_float(x, path, f"{where}.S[{i}][{j}]") for j, x in enumerate(r)] for i, r in enumerate(S)])
    b = np.array([_float(x, path, f"{where}.b[{i}]") for i, x in enumerate(b)])
    if abs(np.linalg.det(S)) < 1e-12:
        raise FileFormatError(path, f"{where}: S is singular or not finite")
    return EllipsoidCal(tuple(tuple(float(x) for x in row) for row in S), tuple(float(x) for x in b))


def _date(v, path) -> str:
    """``calibration_date``: an ISO date (a TOML date or a string), checked (month 13 is no date)."""
    text = v.isoformat() if isinstance(v, _dt.date) and not isinstance(v, _dt.datetime) else v
    if not isinstance(text, str):
        raise FileFormatError(path, f"calibration_date is {v!r}; expected a date YYYY-MM-DD")
    try:
        _dt.date.fromisoformat(text)
    except ValueError as exc:
        raise FileFormatError(path, f"calibration_date is {text!r}: not a date YYYY-MM-DD ({exc})") from None
    return text


def _channel(c: dict, i: int, path) -> ChannelSpec:
    where = f"channels[{i}]"
    ch = _int(_need(c, "channel", path, where), path, f"{where}.channel", 1, N_CHANNELS)
    unit, sensor, axis = (_text(c, k, path, where) for k in ("unit", "sensor", "axis"))
    if sensor not in SENSORS:
        raise FileFormatError(path, f"{where}: sensor {sensor!r} not one of {SENSORS}")
    if sensor == "mag":
        if not axis or any(a not in AXIS_INDEX for a in axis):
            raise FileFormatError(path, f"{where}: axis {axis!r} of the magnetometer must be letters of 'xyz'")
    elif axis not in AXIS_INDEX:
        raise FileFormatError(path, f"{where}: axis {axis!r} not one of {tuple(AXIS_INDEX)}")
    sense = _int(c.get("sense", 1), path, f"{where}.sense")
    if sense not in (1, -1):
        raise FileFormatError(path, f"{where}: sense {sense} must be +1 or -1")
    return ChannelSpec(ch, unit, sensor, axis, sense)


def parse_profile(doc: dict, path=None) -> DeviceProfile:
    """Build a :class:`DeviceProfile` from a parsed TOML document, checking every entry.

    Parameters
    ----------
    doc : dict
        The TOML document (``tomllib``).
    path : str or Path, optional
        The file it came from (named in every message).

    Returns
    -------
    DeviceProfile

    Raises
    ------
    FileFormatError
        Naming the file and the key: a wrong ``format`` or
        ``format_version``; ``[[channels]]`` written as a table; a channel
        number that is not a whole number 1..23 or is listed twice; an
        unknown sensor or axis; a sense other than +1 or -1; a constant
        (``k``, ``b``, ``S``, ``ranges``, ``local_field_gauss``) that is
        missing, text, a boolean or not finite; ``k`` = 0; a singular ``S``;
        an accelerometer or gyroscope channel without its constants (found
        here, not when the first recording is calibrated); a
        ``calibration_date`` that is no date.
    """
    if doc.get("format") != PROFILE_FORMAT:
        raise FileFormatError(path, f"format is {doc.get('format')!r}; expected {PROFILE_FORMAT!r}")
    ver = doc.get("format_version")
    if type(ver) is not int or ver != PROFILE_FORMAT_VERSION:
        raise FileFormatError(path, f"format_version is {ver!r}; this library reads {PROFILE_FORMAT_VERSION}")
    chans = []
    seen = set()
    _need(doc, "channels", path, "profile")
    for i, c in enumerate(array_of_tables(doc, "channels", path)):
        spec = _channel(c, i, path)
        if spec.channel in seen:
            raise FileFormatError(path, f"channels[{i}]: channel {spec.channel} listed twice")
        seen.add(spec.channel)
        chans.append(spec)
    cal = _table(_need(doc, "calibration", path, "profile"), path, "calibration")
    tables = {}
    for sensor in ("acc", "gyro"):
        t = {}
        for unit, axes in _table(cal.get(sensor, {}), path, f"calibration.{sensor}").items():
            where_u = f"calibration.{sensor}.{unit}"
            t[unit] = {}
            for ax, v in _table(axes, path, where_u).items():
                v = _table(v, path, f"{where_u}.{ax}")
                t[unit][ax] = LinearCal(_float(_need(v, "k", path, f"{where_u}.{ax}"), path, f"{where_u}.{ax}.k"),
                                        _float(_need(v, "b", path, f"{where_u}.{ax}"), path, f"{where_u}.{ax}.b"))
            for ax, lc in t[unit].items():
                if lc.k == 0:
                    raise FileFormatError(path, f"calibration.{sensor}.{unit}.{ax}.k is 0")
        tables[sensor] = _freeze(t)
    for c in chans:  # every linear channel needs its constants (the trunk accelerometer is an ellipsoid)
        if c.sensor in ("acc", "gyro") and not (c.unit == "trunk" and c.sensor == "acc") \
                and c.axis not in tables[c.sensor].get(c.unit, {}):
            raise FileFormatError(path, f"calibration.{c.sensor}.{c.unit}.{c.axis} is missing: channel {c.channel} "
                                        f"({c.unit} {c.sensor} {c.axis}) has no constants k and b")
    ranges = {k: _float(v, path, f"ranges.{k}") for k, v in _table(doc.get("ranges", {}), path, "ranges").items()}
    for k, v in ranges.items():
        if v <= 0:
            raise FileFormatError(path, f"ranges.{k} is {v!r}; a measurement range must be > 0")
    field_gauss = _float(doc.get("local_field_gauss", 0.482352), path, "local_field_gauss")
    if field_gauss <= 0:
        raise FileFormatError(path, f"local_field_gauss is {field_gauss!r}; expected the field's magnitude, > 0")
    demux = _table(doc.get("magnetometer_demux", {}), path, "magnetometer_demux")
    offsets = tuple(_int(demux.get(f"{a}_offset_counts", d), path, f"magnetometer_demux.{a}_offset_counts")
                    for a, d in (("x", -20000), ("y", 0), ("z", 20000)))
    return DeviceProfile(
        name=_text(doc, "name", path, "profile", default=""),
        calibration_date=_date(_need(doc, "calibration_date", path, "profile"), path),
        channels=tuple(chans),
        acc=tables["acc"],
        gyro=tables["gyro"],
        trunk_acc=_ellipsoid(_need(cal, "trunk_acc", path, "calibration"), path, "calibration.trunk_acc"),
        trunk_mag=_ellipsoid(_need(cal, "trunk_mag", path, "calibration"), path, "calibration.trunk_mag"),
        ranges=MappingProxyType(ranges),
        local_field_gauss=field_gauss,
        source=_text(doc, "source", path, "profile", default=""),
        mag_offsets_counts=offsets,
        path=Path(path) if path else None,
    )


def load_profile(path=None) -> DeviceProfile:
    """Load a device profile TOML file (default: the manual's 2013-12-10 constants), checked (:func:`parse_profile`).

    Raises
    ------
    FileNotFoundError
        No such file.
    FileFormatError
        Not a regular file (:func:`~gaitwatch_lib.io.files.regular_file`),
        not UTF-8, not valid TOML, or refused by :func:`parse_profile`.
    """
    path = Path(path) if path is not None else DEFAULT_PROFILE_PATH
    try:
        doc = tomllib.loads(read_bytes(path).decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not UTF-8 text ({exc})") from None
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
        return toml_string(x)
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    return repr(float(x))


def profile_to_toml(p: DeviceProfile, comment: str = "") -> str:
    """Serialise a profile to the TOML format :func:`load_profile` reads."""
    out = ["# GaitWatch device profile (gaitwatch_lib.device.profile)."]
    out += toml_comment_lines(comment)
    out += ["", f"format = {_fmt(PROFILE_FORMAT)}", f"format_version = {PROFILE_FORMAT_VERSION}",
            f"name = {_fmt(p.name)}", f"calibration_date = {_fmt(p.calibration_date)}",
            f"source = {_fmt(p.source)}", f"local_field_gauss = {_fmt(p.local_field_gauss)}", "", "[ranges]"]
    out += [f"{toml_key(k)} = {_fmt(v)}" for k, v in p.ranges.items()]
    for c in p.channels:
        out += ["", "[[channels]]", f"channel = {c.channel}", f"unit = {_fmt(c.unit)}",
                f"sensor = {_fmt(c.sensor)}", f"axis = {_fmt(c.axis)}", f"sense = {c.sense}"]
    ox, oy, oz = p.mag_offsets_counts
    out += ["", "[magnetometer_demux]", f"x_offset_counts = {ox}", f"y_offset_counts = {oy}",
            f"z_offset_counts = {oz}", "invalid_from_counts = 32764"]
    for sensor in ("acc", "gyro"):
        for unit, axes in getattr(p, sensor).items():
            out += ["", f"[calibration.{sensor}.{toml_key(unit)}]"]
            out += [f"{toml_key(ax)} = {{ k = {_fmt(c.k)}, b = {_fmt(c.b)} }}" for ax, c in axes.items()]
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
