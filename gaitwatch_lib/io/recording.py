"""GaitWatch recordings: the lab's ``.mat`` files and the SD card's raw blocks.

One recording is a :class:`GaitWatchRecording`: the header with its fields
named for what they mean, the raw int16 counts ``(n_samples, 23)`` and the
time axis. The layout is the lab's, so files written here open in the lab's
MATLAB tools and the lab's archive loads unchanged (docs/recording-format.md,
"The .mat file").

Channel ``k`` of the manual is column ``k - 1`` of :attr:`GaitWatchRecording.counts`;
:meth:`GaitWatchRecording.channel` takes the manual's 1-based number.
Channel 23 carries the three magnetometer axes multiplexed; see
:func:`demultiplex_magnetometer`.
"""

from __future__ import annotations

import datetime as _dt
import math
import reprlib
import struct
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

# scipy is imported where it is used: the study run's main process imports this module (through the study
# manifest and the device profile) without reading a recording.

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.files import read_bytes, read_head, regular_file

N_CHANNELS = 23
#: Sampling rates the device offers (Hz).
DEVICE_RATES_HZ = (50, 100, 200, 400)
#: Trigger timing unit of ``TrigInt`` and ``TrigDur`` (ms).
TRIGGER_UNIT_MS = 1.9531
SD_BLOCK_BYTES = 512
SD_VALUES_PER_BLOCK = 256
MAG_CHANNEL = 23
MAG_INVALID_FROM = 32764

DEFAULT_CHANNEL_NAMES = (
    "RShankGyrY", "RShankAccZ", "RShankAccX",
    "RThighGyrY", "RThighAccZ", "RThighAccX",
    "LShankGyrY", "LShankAccZ", "LShankAccX",
    "LThighGyrY", "LThighAccZ", "LThighAccX",
    "LArmGyrY", "LArmGyrX", "RArmGyrY", "RArmGyrX",
    "TrunkGyrZ", "TrunkGyrY", "TrunkGyrX",
    "TrunkAccZ", "TrunkAccY", "TrunkAccX",
    "TrunkMag",
)


def _encode_time(t: _dt.datetime | None) -> tuple[int, ...]:
    if t is None:
        return (0,) * 7
    return (t.second, t.minute, t.hour, 0, t.day, t.month, t.year - 2000)


def _decode_time(b) -> _dt.datetime | None:
    s, mi, h, _unused, d, mo, y = (int(v) for v in b)
    if d == 0 or mo == 0:
        return None
    try:
        return _dt.datetime(2000 + y, mo, d, h, mi, s)
    except ValueError:
        return None


def check_header_time(b, path, name: str) -> tuple[int, ...]:
    """A header date-time (second, minute, hour, unused, day, month, year - 2000), checked.

    Day and month both 0 mean "no date" (what the device writes without a
    clock, and :func:`make_header` without ``start``); otherwise the seven
    bytes must be a real date and time, else FileFormatError naming the
    file, the field and what is wrong (a date is never dropped silently).

    Examples
    --------
    >>> check_header_time((7, 18, 18, 0, 5, 2, 14), None, "time_begin")
    (7, 18, 18, 0, 5, 2, 14)
    >>> try:
    ...     check_header_time((0, 0, 0, 0, 5, 13, 14), "a.mat", "time_begin")
    ... except FileFormatError as exc:
    ...     print(exc)
    a.mat: FileHeader.time_begin is day 5, month 13, year 2014, 00:00:00: not a date-time (month must be in 1..12)
    """
    s, mi, h, _unused, d, mo, y = (int(v) for v in b)
    if d == 0 and mo == 0:
        return tuple(int(v) for v in b)
    try:
        _dt.datetime(2000 + y, mo, d, h, mi, s)
    except ValueError as exc:
        raise FileFormatError(path, f"FileHeader.{name} is day {d}, month {mo}, year {2000 + y}, "
                                    f"{h:02d}:{mi:02d}:{s:02d}: not a date-time ({exc})") from None
    return tuple(int(v) for v in b)


@dataclass(frozen=True)
class GaitWatchHeader:
    """The ``FileHeader`` of a recording, field by field (docs/recording-format.md, "FileHeader fields").

    Attributes keep the lab's raw values (so a file round-trips exactly);
    properties give their meaning (:attr:`start`, :attr:`end`, :attr:`n_rows`).
    """

    fs_hz: int
    n_channels: int = N_CHANNELS
    n_values: int = 0  #: ``NSamples``: int16 values (rows x channels), not rows
    time_begin: tuple[int, ...] = (0,) * 7  #: second, minute, hour, unused, day, month, year-2000
    time_end: tuple[int, ...] = (0,) * 7
    file_number: int = 0
    file_prefix: str = "GaitWatch_"
    channel_names: tuple[str, ...] = DEFAULT_CHANNEL_NAMES
    length: int = SD_BLOCK_BYTES  #: header bytes
    version: int = 1
    first_block: int = 1
    last_block: int = 0
    trig_int: int = 0  #: units of 1.9531 ms
    trig_dur: int = 0
    rec_mode: int = 0
    mag_set: tuple[int, ...] = (0, 0, 0, 0)
    acc_set: tuple[int, ...] = (0, 0, 0, 0)
    imu_set: tuple[int, ...] = (0, 0, 0, 0)
    file_name: str = ""

    @property
    def start(self) -> _dt.datetime | None:
        """Start date-time of the recording, or None when the header has none."""
        return _decode_time(self.time_begin)

    @property
    def end(self) -> _dt.datetime | None:
        return _decode_time(self.time_end)

    @property
    def n_rows(self) -> int:
        """Samples per channel implied by ``NSamples``."""
        return self.n_values // max(self.n_channels, 1)

    def default_file_name(self) -> str:
        """``<Fileprefix><FileNumber as 4 digits>.mat``."""
        return f"{self.file_prefix}{self.file_number:04d}.mat"


@dataclass(frozen=True)
class GaitWatchRecording:
    """A GaitWatch recording: header and raw counts.

    Attributes
    ----------
    header : GaitWatchHeader
    counts : ndarray of int16, shape (n_samples, 23)
        Raw ADC counts, one column per channel (channel k is column k-1).
        Read-only.
    path : Path or None
        The file it was read from.
    """

    header: GaitWatchHeader
    counts: np.ndarray
    path: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        c = np.asarray(self.counts)
        if c.ndim != 2 or c.shape[1] != self.header.n_channels:
            raise FileFormatError(
                self.path,
                f"data has shape {c.shape}; expected (n_samples, {self.header.n_channels}) "
                "as FileHeader.NChannels says",
            )
        if c.dtype != np.int16:
            c = c.astype(np.int16)
        c = c.view()
        c.flags.writeable = False
        object.__setattr__(self, "counts", c)

    @property
    def fs_hz(self) -> float:
        return float(self.header.fs_hz)

    @property
    def n_samples(self) -> int:
        return int(self.counts.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Time axis ``(0..n-1) / SampFreq`` in seconds."""
        return np.arange(self.n_samples) / self.fs_hz

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.fs_hz

    def channel(self, number: int) -> np.ndarray:
        """Raw counts of channel ``number`` (1-based, as in the manual's tables)."""
        if not 1 <= number <= self.header.n_channels:
            raise ValueError(f"channel={number!r}: must be 1..{self.header.n_channels}")
        return self.counts[:, number - 1]

    @property
    def channel_names(self) -> tuple[str, ...]:
        return self.header.channel_names

    def magnetometer_counts(self, **kwargs) -> np.ndarray:
        """Channel 23 de-multiplexed onto the main time axis, shape (n, 3) (x, y, z) counts."""
        return demultiplex_magnetometer(self.channel(MAG_CHANNEL), **kwargs)


def make_header(n_samples: int, fs_hz: int = 200, start: _dt.datetime | None = None,
                file_number: int = 0, file_prefix: str = "GaitWatch_", **fields) -> GaitWatchHeader:
    """A consistent header for ``n_samples`` rows (used by the simulator and tests)."""
    n_values = n_samples * N_CHANNELS
    n_blocks = -(-n_values // SD_VALUES_PER_BLOCK)
    end = None
    if start is not None:
        end = start + _dt.timedelta(seconds=round(n_samples / fs_hz))
    return GaitWatchHeader(
        fs_hz=int(fs_hz), n_values=n_values, time_begin=_encode_time(start),
        time_end=_encode_time(end), file_number=int(file_number), file_prefix=file_prefix,
        first_block=1, last_block=n_blocks, **fields,
    )


# --------------------------------------------------------------------------
# Channel 23
# --------------------------------------------------------------------------

def split_magnetometer(raw) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Split multiplexed channel-23 counts into the three axes by value range.

    Returns
    -------
    ((idx_x, val_x), (idx_y, val_y), (idx_z, val_z))
        Sample indices on the main time axis and de-offset values (counts) of
        each axis. ``v < -10000`` is X (``v + 20000``), ``-10000 <= v < 10000``
        is Y (``v``), ``10000 <= v < 32764`` is Z (``v - 20000``); values
        ``>= 32764`` are invalid and dropped.
    """
    v = np.asarray(raw).astype(np.int32)
    n = np.arange(v.size)
    mx = v < -10000
    my = (v >= -10000) & (v < 10000)
    mz = (v >= 10000) & (v < MAG_INVALID_FROM)
    return ((n[mx], v[mx] + 20000), (n[my], v[my]), (n[mz], v[mz] - 20000))


def multiplex_magnetometer(mag_counts) -> np.ndarray:
    """Inverse of :func:`split_magnetometer` for simulated data.

    Parameters
    ----------
    mag_counts : array_like, shape (n, 3)
        Magnetometer counts x, y, z on the main time axis; sample ``i``
        carries axis ``i % 3`` (round robin), as the device sends them.

    Returns
    -------
    ndarray of int16, shape (n,)
    """
    m = np.rint(np.asarray(mag_counts, dtype=float)).astype(np.int64)
    n = m.shape[0]
    axis = np.arange(n) % 3
    v = m[np.arange(n), axis]
    out = np.where(axis == 0, np.clip(v, -12768, 9999) - 20000,
                   np.where(axis == 1, np.clip(v, -10000, 9999), np.clip(v, -10000, 12763) + 20000))
    return out.astype(np.int16)


def remove_spikes(values, threshold_counts: float) -> np.ndarray:
    """Replace single-sample spikes above ``mean + threshold_counts`` by the neighbours' mean.

    This is the lab's automatic spike removal (docs/recording-format.md, "Channel 23: the multiplexed magnetometer"):
    2000 counts on X, 1000 on Y and Z.
    """
    v = np.asarray(values, dtype=float).copy()
    if v.size < 3:
        return v
    limit = np.mean(v) + threshold_counts
    idx = np.flatnonzero(v > limit)
    idx = idx[(idx > 0) & (idx < v.size - 1)]
    # a spike is a single sample: its neighbours are not above the limit
    idx = idx[(v[idx - 1] <= limit) & (v[idx + 1] <= limit)]
    v[idx] = 0.5 * (v[idx - 1] + v[idx + 1])
    return v


def demultiplex_magnetometer(raw, spike_counts=(2000.0, 1000.0, 1000.0)) -> np.ndarray:
    """De-multiplex channel 23 onto the main time axis.

    Parameters
    ----------
    raw : array_like, shape (n,)
        Channel-23 counts.
    spike_counts : (3,) float or None, default (2000, 1000, 1000)
        Spike thresholds above the mean for x, y, z (counts); None keeps spikes.

    Returns
    -------
    ndarray, shape (n, 3)
        x, y, z counts (float) at every sample, by cubic-spline interpolation of
        each axis's own samples at their true sample times (the lab cropped
        to the shortest axis and resampled by index; we keep each sample's
        time). NaN where an axis has fewer than 4 samples.
    """
    import scipy.interpolate

    raw = np.asarray(raw)
    n = raw.size
    out = np.full((n, 3), np.nan)
    t = np.arange(n, dtype=float)
    for k, (idx, val) in enumerate(split_magnetometer(raw)):
        if idx.size < 4:
            continue
        v = val.astype(float)
        if spike_counts is not None:
            v = remove_spikes(v, spike_counts[k])
        spline = scipy.interpolate.CubicSpline(idx.astype(float), v, extrapolate=True)
        out[:, k] = spline(t)
        # hold the edge values rather than extrapolate a cubic beyond the data
        out[t < idx[0], k] = v[0]
        out[t > idx[-1], k] = v[-1]
    return out


# --------------------------------------------------------------------------
# .mat files
# --------------------------------------------------------------------------

def _numbers(value, path, name) -> np.ndarray:
    """A header field's values as a flat array of real numbers; FileFormatError for text, logical, complex."""
    a = np.asarray(value)
    if a.dtype.kind in "USO":
        text = _string(a) if a.dtype.kind in "US" else reprlib.repr(value)
        raise FileFormatError(path, f"FileHeader.{name} is text {text!r}; expected a number")
    if a.dtype.kind not in "iuf":
        what = {"b": "a logical", "c": "complex"}.get(a.dtype.kind, f"of type {a.dtype}")
        raise FileFormatError(path, f"FileHeader.{name} is {what} ({reprlib.repr(a.tolist())}); expected a number")
    return a.reshape(-1)


def _whole(value, path, name, lo: int, hi: int, what: str = "a whole number") -> int:
    """One whole number in ``lo..hi`` (the range of the field's type in the lab's files)."""
    a = _numbers(value, path, name)
    if a.size != 1:
        raise FileFormatError(path, f"FileHeader.{name} has {a.size} values; expected one")
    v = a[0].item()
    if not (isinstance(v, int) or (math.isfinite(v) and float(v).is_integer())) or not lo <= v <= hi:
        raise FileFormatError(path, f"FileHeader.{name} is {v!r}; expected {what} in {lo}..{hi}")
    return int(v)


def _bytes_field(value, n, path, name):
    a = _numbers(value, path, name)
    if a.size != n:
        raise FileFormatError(path, f"FileHeader.{name} has {a.size} bytes; expected {n}")
    if not np.all(np.isfinite(a)) or np.any(a != np.round(a)) or np.any(a < 0) or np.any(a > 255):
        raise FileFormatError(path, f"FileHeader.{name} is {a.tolist()}; expected {n} bytes (whole numbers 0..255)")
    return tuple(int(x) for x in a)


def _counts(data: np.ndarray, path) -> np.ndarray:
    """``data`` as int16 counts, refusing what a cast would alter (fractions, complex, out of range)."""
    if data.dtype == np.int16:
        return data
    kind = data.dtype.kind
    if kind not in "iuf":
        what = {"b": "logical", "c": "complex", "U": "text", "S": "text", "O": "a cell or struct"}.get(
            kind, str(data.dtype))
        raise FileFormatError(path, f"data is {what} ({data.dtype}); expected int16 counts")
    if kind == "f":
        bad = ~np.isfinite(data)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise FileFormatError(path, f"data has {int(bad.sum())} non-finite values (the first, "
                                        f"{data[r, c]}, at row {r + 1}, channel {c + 1}); expected int16 counts")
        frac = data != np.round(data)
        if frac.any():
            r, c = np.argwhere(frac)[0]
            raise FileFormatError(path, f"data is {data.dtype} with {int(frac.sum())} fractional values (the "
                                        f"first, {data[r, c].item()!r}, at row {r + 1}, channel {c + 1}): not "
                                        "int16 counts (physical units?); they are not rounded or cut here")
    if data.size and (data.min() < -32768 or data.max() > 32767):
        raise FileFormatError(path, f"data values outside int16 ({data.min()}..{data.max()})")
    return data.astype(np.int16)


def _string(value) -> str:
    a = np.asarray(value)
    if a.dtype.kind in "US":
        s = "".join(str(x) for x in a.reshape(-1))
    elif a.size == 0:
        s = ""
    else:
        s = "".join(chr(int(x)) for x in a.reshape(-1))
    return s.replace("\x00", "").rstrip()


def _channel_names(value, n_channels, path) -> tuple[str, ...]:
    a = np.asarray(value)
    if a.dtype.kind in "US":
        if a.ndim == 0:
            a = a.reshape(1)
        names = [str(x).replace("\x00", "").rstrip() for x in a.reshape(-1)]
        if len(names) == 1 and n_channels > 1 and len(names[0]) > 10:
            s = str(a.reshape(-1)[0])
            names = [s[i:i + 10].strip() for i in range(0, len(s), 10)]
    elif a.ndim == 2:
        names = ["".join(chr(int(c)) for c in row).replace("\x00", "").rstrip() for row in a]
    else:
        names = [_string(a)]
    if len(names) != n_channels:
        raise FileFormatError(path, f"FileHeader.ChannelNames has {len(names)} names; "
                                    f"NChannels says {n_channels}")
    return tuple(names)


REQUIRED_HEADER_FIELDS = ("NChannels", "NSamples", "SampFreq")
#: Largest sampling rate a header can hold (``SampFreq`` is a 16-bit unsigned number of Hz).
MAX_RATE_HZ = 65535


def load_mat_variables(path) -> dict:
    """The variables of a MATLAB v5 file (scipy), without scipy's ``__header__`` entries.

    Raises FileFormatError naming the file for content that is not a v5 MAT
    file, and for what is not a regular file (:func:`~gaitwatch_lib.io.files.regular_file`).
    """
    import scipy.io

    path = regular_file(path)
    try:
        mat = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True, mat_dtype=False)
    except FileNotFoundError:
        raise
    except MemoryError:
        raise FileFormatError(path, "a variable of this MAT file does not fit in memory") from None
    except Exception as exc:  # scipy raises several types for non-MAT content
        raise FileFormatError(path, f"not a MATLAB v5 .mat file ({exc})") from None
    return {k: v for k, v in mat.items() if not k.startswith("__")}


def read_gaitwatch_mat(path) -> GaitWatchRecording:
    """Read a GaitWatch ``.mat`` recording (variables ``data`` and ``FileHeader``).

    Parameters
    ----------
    path : str or Path
        The file, as it is in the lab's archive (it is never modified).

    Returns
    -------
    GaitWatchRecording

    Raises
    ------
    FileFormatError
        Naming the file and the field: not a regular file or not a MATLAB
        file; no ``data`` or ``FileHeader`` variable; a header field that is
        text, logical, complex, fractional where a whole number is stored or
        outside its type's range; ``NChannels`` other than 23 (not a
        GaitWatch recording) or disagreeing with ``data``; ``NSamples``
        disagreeing with the data; ``SampFreq`` not a whole number of Hz in
        1..65535 (NaN, inf, 1e-9, text, 0 are refused); a ``time_begin`` or
        ``time_end`` that is no date-time (:func:`check_header_time`);
        ``data`` that int16 cannot hold unaltered (fractional, complex,
        non-finite or out-of-range values: nothing is rounded or cut).
    """
    path = Path(path)
    mat = load_mat_variables(path)
    missing = [k for k in ("data", "FileHeader") if k not in mat]
    if missing:
        present = sorted(mat)
        raise FileFormatError(path, f"not a GaitWatch recording: no variable {' or '.join(missing)} "
                                    f"(variables present: {present or 'none'})")
    fh = mat["FileHeader"]
    if fh.dtype.names is None or fh.size != 1:
        raise FileFormatError(path, "FileHeader is not a 1x1 struct")
    fh = fh.reshape(-1)[0]
    names = fh.dtype.names
    absent = [f for f in REQUIRED_HEADER_FIELDS if f not in names]
    if absent:
        raise FileFormatError(path, f"FileHeader lacks field(s) {absent}")

    def get(name, default=None):
        return fh[name] if name in names else default

    def whole(name, default, bits):
        return _whole(get(name, default), path, name, 0, 2 ** bits - 1)

    n_channels = _whole(get("NChannels"), path, "NChannels", 1, 2 ** 16 - 1)
    fs = _whole(get("SampFreq"), path, "SampFreq", 1, MAX_RATE_HZ,
                f"a sampling rate in whole Hz (the device offers {', '.join(map(str, DEVICE_RATES_HZ))})")
    n_values = whole("NSamples", None, 32)
    data = np.asarray(mat["data"])
    if data.ndim != 2 or data.shape[1] != n_channels:
        raise FileFormatError(path, f"data has shape {data.shape}; FileHeader.NChannels says "
                                    f"{n_channels} columns")
    if n_channels != N_CHANNELS:
        raise FileFormatError(path, f"FileHeader.NChannels says {n_channels} channels and data has "
                                    f"{data.shape[1]} columns: not a GaitWatch recording, which has "
                                    f"{N_CHANNELS} channels (manual tables 2.1-2.3)")
    if n_values != data.size:
        raise FileFormatError(
            path, f"FileHeader.NSamples is {n_values} values ({n_values / n_channels:g} rows of "
                  f"{n_channels}); data has {data.shape[0]} rows ({data.size} values)")
    data = _counts(data, path)
    header = GaitWatchHeader(
        fs_hz=fs,
        n_channels=n_channels,
        n_values=n_values,
        time_begin=check_header_time(_bytes_field(get("time_begin", np.zeros(7)), 7, path, "time_begin"),
                                     path, "time_begin"),
        time_end=check_header_time(_bytes_field(get("time_end", np.zeros(7)), 7, path, "time_end"),
                                   path, "time_end"),
        file_number=whole("FileNumber", 0, 16),
        file_prefix=_string(get("Fileprefix", "")),
        channel_names=_channel_names(get("ChannelNames"), n_channels, path)
        if "ChannelNames" in names else tuple(f"ch{k + 1}" for k in range(n_channels)),
        length=whole("length", SD_BLOCK_BYTES, 16),
        version=whole("version", 0, 16),
        first_block=whole("firstBlock", 0, 32),
        last_block=whole("lastBlock", 0, 32),
        trig_int=whole("TrigInt", 0, 16),
        trig_dur=whole("TrigDur", 0, 16),
        rec_mode=whole("RecMode", 0, 8),
        mag_set=_bytes_field(get("Mag_set", np.zeros(4)), 4, path, "Mag_set"),
        acc_set=_bytes_field(get("ACC_set", np.zeros(4)), 4, path, "ACC_set"),
        imu_set=_bytes_field(get("IMU_set", np.zeros(4)), 4, path, "IMU_set"),
        file_name=_string(get("FileName", "")),
    )
    return GaitWatchRecording(header=header, counts=data, path=path)


def _header_struct(h: GaitWatchHeader) -> dict:
    names = np.array([n.ljust(10)[:10] for n in h.channel_names], dtype="U10")
    return {
        "length": np.uint16(h.length),
        "version": np.uint16(h.version),
        "NChannels": np.uint16(h.n_channels),
        "time_begin": np.array(h.time_begin, dtype=np.uint8).reshape(1, 7),
        "time_end": np.array(h.time_end, dtype=np.uint8).reshape(1, 7),
        "NSamples": np.uint32(h.n_values),
        "firstBlock": np.uint32(h.first_block),
        "lastBlock": np.uint32(h.last_block),
        "FileNumber": np.uint16(h.file_number),
        "Fileprefix": h.file_prefix,
        "TrigInt": np.uint16(h.trig_int),
        "TrigDur": np.uint16(h.trig_dur),
        "SampFreq": np.uint16(h.fs_hz),
        "RecMode": np.uint8(h.rec_mode),
        "Mag_set": np.array(h.mag_set, dtype=np.uint8).reshape(1, 4),
        "ACC_set": np.array(h.acc_set, dtype=np.uint8).reshape(1, 4),
        "IMU_set": np.array(h.imu_set, dtype=np.uint8).reshape(1, 4),
        "ChannelNames": names,
        "ScaleFactors": np.ones((1, h.n_channels)),
        "Offsets": np.zeros((1, h.n_channels)),
        "FileName": h.file_name,
    }


def write_gaitwatch_mat(recording: GaitWatchRecording, path, overwrite: bool = False) -> Path:
    """Write a recording in the lab's ``.mat`` layout (MATLAB v5), atomically.

    Byte-identical output for identical input (the MATLAB header's creation
    date is fixed), so a seeded simulation gives identical files.
    """
    import scipy.io

    path = Path(path)
    header = recording.header
    if not header.file_name:
        header = replace(header, file_name=path.name)
    with atomic_path(path, overwrite) as tmp:
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, {"data": np.asarray(recording.counts, dtype=np.int16),
                                  "FileHeader": _header_struct(header)},
                             do_compression=True, oned_as="row")
        fix_mat_header_date(tmp)
    return path


def fix_mat_header_date(path: Path) -> None:
    """Replace the creation date scipy writes into the 116-byte MAT text header."""
    with open(path, "r+b") as fh:
        head = fh.read(116)
        text = b"MATLAB 5.0 MAT-file Platform: posix, Created on: gaitwatch_lib"
        fh.seek(0)
        fh.write(text.ljust(116, b" ")[:116] if head.startswith(b"MATLAB") else head)


# --------------------------------------------------------------------------
# SD-card block dumps
# --------------------------------------------------------------------------

# Little-endian header block; ChannelNames start at byte 62 (docs/recording-format.md, "SD-card layout").
_SD_HEADER = struct.Struct("<HHB7s7sIIIH10sHHHB4s4s4s")
assert _SD_HEADER.size == 62


def write_sd_dump(recording: GaitWatchRecording, path, overwrite: bool = False) -> Path:
    """Write the SD card's layout: a 512-byte header block, then 512-byte data blocks."""
    h = recording.header
    values = np.asarray(recording.counts, dtype="<i2").reshape(-1)
    n_blocks = -(-values.size // SD_VALUES_PER_BLOCK)
    head = _SD_HEADER.pack(
        h.length, h.version, h.n_channels, bytes(h.time_begin), bytes(h.time_end), values.size,
        h.first_block, h.first_block + n_blocks - 1, h.file_number,
        h.file_prefix.encode("ascii")[:10].ljust(10, b"\x00"), h.trig_int, h.trig_dur,
        int(h.fs_hz), h.rec_mode, bytes(h.mag_set), bytes(h.acc_set), bytes(h.imu_set))
    head += b"".join(n.encode("ascii")[:10].ljust(10, b"\x00") for n in h.channel_names)
    body = np.zeros(n_blocks * SD_VALUES_PER_BLOCK, dtype="<i2")
    body[:values.size] = values
    with atomic_path(path, overwrite) as tmp:
        tmp.write_bytes(head.ljust(SD_BLOCK_BYTES, b"\x00") + body.tobytes())
    return Path(path)


def _sd_text(raw: bytes, path, name: str) -> str:
    """A NUL-padded ASCII field of the SD header block; FileFormatError for other bytes."""
    b = raw.replace(b"\x00", b"")
    try:
        return b.decode("ascii")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"header {name} holds the byte 0x{b[exc.start]:02x}, which is not "
                                    f"ASCII ({raw!r}): a corrupt header block?") from None


def read_sd_dump(path) -> GaitWatchRecording:
    """Read a raw SD-card dump (header block + data blocks) into a recording.

    Raises
    ------
    FileFormatError
        Not a regular file, shorter than one header block, a header that is
        not a GaitWatch one (``NChannels`` other than 23), a ``SampFreq`` of
        0, a date-time that is no date (:func:`check_header_time`), a name
        that is not ASCII, or fewer data blocks than ``NSamples`` needs
        (truncated).
    """
    path = Path(path)
    raw = read_bytes(path)
    if len(raw) < SD_BLOCK_BYTES:
        raise FileFormatError(path, f"{len(raw)} bytes: shorter than the 512-byte header block")
    f = _SD_HEADER.unpack_from(raw, 0)
    (length, version, n_channels, tb, te, n_values, first, last, number, prefix,
     trig_int, trig_dur, fs, rec_mode, mag_set, acc_set, imu_set) = f
    if n_channels != N_CHANNELS:
        raise FileFormatError(path, f"header NChannels is {n_channels}: not a GaitWatch SD dump "
                                    f"(a GaitWatch recording has {N_CHANNELS} channels)")
    if fs == 0:
        raise FileFormatError(path, "header SampFreq is 0")
    if n_values % n_channels:
        raise FileFormatError(path, f"header NSamples {n_values} is not a multiple of "
                                    f"NChannels {n_channels}")
    names = tuple(_sd_text(raw[62 + 10 * k: 72 + 10 * k], path, f"ChannelNames[{k}]").rstrip()
                  for k in range(n_channels))
    need = -(-n_values // SD_VALUES_PER_BLOCK)
    have = (len(raw) - SD_BLOCK_BYTES) // SD_BLOCK_BYTES
    if have < need:
        raise FileFormatError(path, f"truncated: NSamples {n_values} needs {need} data blocks; "
                                    f"the file has {have} complete blocks")
    values = np.frombuffer(raw, dtype="<i2", count=n_values, offset=SD_BLOCK_BYTES)
    header = GaitWatchHeader(
        fs_hz=fs, n_channels=n_channels, n_values=n_values,
        time_begin=check_header_time(tuple(tb), path, "time_begin"),
        time_end=check_header_time(tuple(te), path, "time_end"),
        file_number=number, file_prefix=_sd_text(prefix, path, "Fileprefix"),
        channel_names=names, length=length, version=version, first_block=first, last_block=last,
        trig_int=trig_int, trig_dur=trig_dur, rec_mode=rec_mode, mag_set=tuple(mag_set),
        acc_set=tuple(acc_set), imu_set=tuple(imu_set), file_name=path.name)
    return GaitWatchRecording(header=header, counts=values.reshape(-1, n_channels).astype(np.int16),
                              path=path)


def _looks_like(head: bytes) -> str:
    """What a file that is no GaitWatch recording seems to be, for the message ('' when unknown)."""
    text = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
    if text.startswith(b"NO_OF_FRAMES") or b"\nMARKER_NAMES\t" in text:
        return " (it looks like a QTM TSV export: a marker file, see gaitwatch inspect)"
    if len(head) >= 2 and head[1] == 0x50 and head[0] >= 2:
        return " (it looks like a C3D file: a marker file, see gaitwatch inspect)"
    if head.startswith(b"\x89HDF"):
        return " (an HDF5 file: a MATLAB v7.3 file? GaitWatch recordings are MATLAB v5)"
    if head[:2] in (b"\xff\xfe", b"\xfe\xff") or head.lstrip()[:1] in (b"{", b"<", b"#"):
        return " (it looks like a text file)"
    return ""


def read_recording(path) -> GaitWatchRecording:
    """Read a GaitWatch recording: a ``.mat`` file or an SD-card dump, told apart by content.

    Parameters
    ----------
    path : str or Path
        A MATLAB v5 file (text header ``MATLAB``) with ``data`` and
        ``FileHeader`` (:func:`read_gaitwatch_mat`), or an SD-card dump
        whose 512-byte header block says 23 channels at byte 5
        (:func:`read_sd_dump`).

    Returns
    -------
    GaitWatchRecording

    Raises
    ------
    FileNotFoundError
        No such file.
    FileFormatError
        Not a regular file (a directory, FIFO or device is refused before it
        is opened), or neither kind of recording: the message says "not a
        GaitWatch recording", names the file and, where it can tell, what the
        file looks like instead (a marker file, text); or from the reader.

    Examples
    --------
    >>> import os, tempfile
    >>> p = os.path.join(tempfile.mkdtemp(), "notes.txt")
    >>> _ = open(p, "w").write("NO_OF_FRAMES" + chr(9) + "3" + chr(10))
    >>> try:
    ...     read_recording(p)
    ... except FileFormatError as exc:
    ...     print(str(exc).split(": ", 1)[1][:60])
    not a GaitWatch recording: neither a MATLAB .mat file nor an
    """
    path = Path(path)
    head = read_head(path, SD_BLOCK_BYTES)
    if head.startswith(b"MATLAB"):
        return read_gaitwatch_mat(path)
    if len(head) >= 5 and head[4] == N_CHANNELS:
        return read_sd_dump(path)
    found = f"byte 5 is {head[4]}" if len(head) >= 5 else f"the file has {len(head)} bytes"
    raise FileFormatError(path, "not a GaitWatch recording: neither a MATLAB .mat file nor an SD-card dump "
                                f"(whose header block says {N_CHANNELS} channels at byte 5; {found})"
                                + _looks_like(head))


def header_table(rec: GaitWatchRecording):
    """The recording's header, field by field with its meaning (a pandas DataFrame)."""
    import pandas as pd

    h = rec.header
    rows = [
        ("SampFreq", h.fs_hz, "sampling rate (Hz)"),
        ("time_begin", h.start.isoformat(sep=" ") if h.start else "-", "start date-time"),
        ("time_end", h.end.isoformat(sep=" ") if h.end else "-", "end date-time"),
        ("NChannels", h.n_channels, "channels"),
        ("NSamples", h.n_values, f"int16 values = {h.n_rows} rows x {h.n_channels} channels"),
        ("duration", f"{rec.duration_s:.2f}", "seconds"),
        ("FileNumber", h.file_number, "file id"),
        ("Fileprefix", h.file_prefix, "file name prefix"),
        ("firstBlock / lastBlock", f"{h.first_block} / {h.last_block}", "SD-card 512-byte blocks"),
        ("TrigInt / TrigDur", f"{h.trig_int} / {h.trig_dur}", f"trigger (units of {TRIGGER_UNIT_MS} ms)"),
        ("RecMode", h.rec_mode, "recording mode"),
        ("FileName", h.file_name or (rec.path.name if rec.path else "-"), "file"),
    ]
    return pd.DataFrame(rows, columns=["field", "value", "meaning"]).set_index("field")
