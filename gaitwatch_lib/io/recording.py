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
import struct
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.interpolate
import scipy.io

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.errors import FileFormatError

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

def _scalar(value, path, name):
    a = np.asarray(value)
    if a.size != 1:
        raise FileFormatError(path, f"FileHeader.{name} has {a.size} values; expected one")
    return a.reshape(-1)[0].item()


def _bytes_field(value, n, path, name):
    a = np.asarray(value).reshape(-1)
    if a.size != n:
        raise FileFormatError(path, f"FileHeader.{name} has {a.size} bytes; expected {n}")
    return tuple(int(x) for x in a)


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


def load_mat_variables(path) -> dict:
    """The variables of a MATLAB v5 file (scipy), without scipy's ``__header__`` entries.

    Raises FileFormatError naming the file for content that is not a v5 MAT file.
    """
    path = Path(path)
    try:
        mat = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True, mat_dtype=False)
    except FileNotFoundError:
        raise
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
        Not a MATLAB file, no ``data`` or ``FileHeader`` variable, ``data`` not
        n x NChannels, ``NSamples`` disagreeing with the data, or a sampling
        rate of 0 or not positive.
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

    n_channels = int(_scalar(get("NChannels"), path, "NChannels"))
    fs = _scalar(get("SampFreq"), path, "SampFreq")
    if not fs or fs <= 0:
        raise FileFormatError(path, f"FileHeader.SampFreq is {fs}; expected a rate in Hz "
                                    f"(the device offers {DEVICE_RATES_HZ})")
    n_values = int(_scalar(get("NSamples"), path, "NSamples"))
    data = np.asarray(mat["data"])
    if data.ndim != 2 or data.shape[1] != n_channels:
        raise FileFormatError(path, f"data has shape {data.shape}; FileHeader.NChannels says "
                                    f"{n_channels} columns")
    if n_values != data.size:
        raise FileFormatError(
            path, f"FileHeader.NSamples is {n_values} values ({n_values / n_channels:g} rows of "
                  f"{n_channels}); data has {data.shape[0]} rows ({data.size} values)")
    if data.dtype != np.int16:
        if data.dtype.kind == "f" and not np.all(np.isfinite(data)):
            raise FileFormatError(path, "data has non-finite values; expected int16 counts")
        if data.size and (data.min() < -32768 or data.max() > 32767):
            raise FileFormatError(path, f"data values outside int16 ({data.min()}..{data.max()})")
        data = data.astype(np.int16)
    header = GaitWatchHeader(
        fs_hz=int(fs) if float(fs).is_integer() else fs,
        n_channels=n_channels,
        n_values=n_values,
        time_begin=_bytes_field(get("time_begin", np.zeros(7)), 7, path, "time_begin"),
        time_end=_bytes_field(get("time_end", np.zeros(7)), 7, path, "time_end"),
        file_number=int(_scalar(get("FileNumber", 0), path, "FileNumber")),
        file_prefix=_string(get("Fileprefix", "")),
        channel_names=_channel_names(get("ChannelNames"), n_channels, path)
        if "ChannelNames" in names else tuple(f"ch{k + 1}" for k in range(n_channels)),
        length=int(_scalar(get("length", SD_BLOCK_BYTES), path, "length")),
        version=int(_scalar(get("version", 0), path, "version")),
        first_block=int(_scalar(get("firstBlock", 0), path, "firstBlock")),
        last_block=int(_scalar(get("lastBlock", 0), path, "lastBlock")),
        trig_int=int(_scalar(get("TrigInt", 0), path, "TrigInt")),
        trig_dur=int(_scalar(get("TrigDur", 0), path, "TrigDur")),
        rec_mode=int(_scalar(get("RecMode", 0), path, "RecMode")),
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


def read_sd_dump(path) -> GaitWatchRecording:
    """Read a raw SD-card dump (header block + data blocks) into a recording.

    Raises
    ------
    FileFormatError
        Shorter than one header block, an implausible header (channel count,
        sampling rate), or fewer data blocks than ``NSamples`` needs (truncated).
    """
    path = Path(path)
    raw = path.read_bytes()
    if len(raw) < SD_BLOCK_BYTES:
        raise FileFormatError(path, f"{len(raw)} bytes: shorter than the 512-byte header block")
    f = _SD_HEADER.unpack_from(raw, 0)
    (length, version, n_channels, tb, te, n_values, first, last, number, prefix,
     trig_int, trig_dur, fs, rec_mode, mag_set, acc_set, imu_set) = f
    if n_channels == 0 or 62 + 10 * n_channels > SD_BLOCK_BYTES:
        raise FileFormatError(path, f"header NChannels is {n_channels}: not a GaitWatch SD dump")
    if fs == 0:
        raise FileFormatError(path, "header SampFreq is 0")
    if n_values % n_channels:
        raise FileFormatError(path, f"header NSamples {n_values} is not a multiple of "
                                    f"NChannels {n_channels}")
    names = tuple(raw[62 + 10 * k: 72 + 10 * k].replace(b"\x00", b"").decode("ascii", "replace").rstrip()
                  for k in range(n_channels))
    need = -(-n_values // SD_VALUES_PER_BLOCK)
    have = (len(raw) - SD_BLOCK_BYTES) // SD_BLOCK_BYTES
    if have < need:
        raise FileFormatError(path, f"truncated: NSamples {n_values} needs {need} data blocks; "
                                    f"the file has {have} complete blocks")
    values = np.frombuffer(raw, dtype="<i2", count=n_values, offset=SD_BLOCK_BYTES)
    header = GaitWatchHeader(
        fs_hz=fs, n_channels=n_channels, n_values=n_values, time_begin=tuple(tb), time_end=tuple(te),
        file_number=number, file_prefix=prefix.replace(b"\x00", b"").decode("ascii", "replace"),
        channel_names=names, length=length, version=version, first_block=first, last_block=last,
        trig_int=trig_int, trig_dur=trig_dur, rec_mode=rec_mode, mag_set=tuple(mag_set),
        acc_set=tuple(acc_set), imu_set=tuple(imu_set), file_name=path.name)
    return GaitWatchRecording(header=header, counts=values.reshape(-1, n_channels).astype(np.int16),
                              path=path)


def read_recording(path) -> GaitWatchRecording:
    """Read a GaitWatch recording, ``.mat`` or SD dump (anything else)."""
    path = Path(path)
    with open(path, "rb") as fh:
        magic = fh.read(6)
    if magic.startswith(b"MATLAB"):
        return read_gaitwatch_mat(path)
    return read_sd_dump(path)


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
