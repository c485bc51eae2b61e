"""C3D files: the 3D points, by an own reader of the C3D standard.

C3D (manual section 5.1; ``docs/qualisys.md``, "C3D") is the motion-capture
exchange format QTM also exports. A file is 512-byte blocks: the header
block (byte 1: the parameter section's block; byte 2: 0x50; 16-bit words:
2 number of points, 3 analog values per frame, 4 and 5 first and last frame,
7-8 scale, 9 data start block, 11-12 frame rate), the parameter section
(groups and parameters; its 4th byte is the processor type) and the
interleaved point and analog data. :func:`read_c3d` reads

- the processor types Intel (84, little-endian IEEE), DEC (85, VAX F
  floats) and MIPS/SGI (86, big-endian IEEE) (:data:`C3D_PROCESSORS`),
- float (``POINT:SCALE`` < 0) and integer (``POINT:SCALE`` > 0) data,
- ``POINT:USED``, ``POINT:RATE``, ``POINT:SCALE``, ``POINT:DATA_START``,
  ``POINT:FRAMES``, ``POINT:LABELS`` (and ``LABELS2``, ...), ``ANALOG:USED``,
  ``ANALOG:RATE`` and ``TRIAL:ACTUAL_START_FIELD``/``END_FIELD`` (the frame
  numbers of captures beyond frame 65535), falling back on the header words
  where a parameter is absent.

It checks that the file is a regular file at least the header and one
parameter block long, has 0x50 in byte 2, a parameter block inside the file,
a supported processor type, parameters inside the file whose "next"
pointers lead forward (a pointer back, or onto itself, would loop for ever),
a ``POINT:RATE`` of 1..100000 Hz agreeing with header word 11-12, a
``POINT:SCALE`` whose sign (float or integer data) agrees with header word
7-8, the bytes every frame needs and no more than one frame's worth beyond
them (float data read as integers leave half the file over), whole-numbered
residual words in float data (what a wrong number format, e.g. DEC floats
read as Intel, breaks), unique non-empty labels and finite coordinates;
anything else is refused with a :class:`~gaitwatch_lib.errors.FileFormatError`
naming the file and the field. A label is read as UTF-8 where it is valid
UTF-8, else as Latin-1. Analog data are skipped; C3D files are not written.

Examples
--------
>>> import os, tempfile
>>> from gaitwatch_lib.errors import FileFormatError
>>> p = os.path.join(tempfile.mkdtemp(), "zeros.c3d")
>>> _ = open(p, "wb").write(bytes(1024))
>>> try:
...     read_c3d(p)
... except FileFormatError as exc:
...     print(str(exc).split(": ", 1)[1])
byte 2 is 0x00; a C3D file has 0x50 there: not a C3D file
>>> C3D_PROCESSORS[84]
'Intel'
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.files import read_bytes
from gaitwatch_lib.io.markers import MarkerData, check_coordinates, check_frame_rate, check_labels

#: C3D processor types this reader supports.
C3D_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS/SGI"}


def _dec_to_float(raw: bytes | np.ndarray, count: int) -> np.ndarray:
    """DEC (VAX F) 32-bit floats -> float32: swap the 16-bit words, divide by 4."""
    u = np.frombuffer(raw, dtype="<u2", count=2 * count).reshape(-1, 2)[:, ::-1].copy()
    v = u.view("<f4").reshape(-1).astype(np.float64) / 4.0
    exp_zero = (u[:, 1] & 0x7F80) == 0
    v[exp_zero] = 0.0
    return v


def _text(b: bytes) -> str:
    """A C3D character parameter: ASCII by the standard; UTF-8 where it is valid UTF-8, else Latin-1."""
    try:
        return b.decode("utf-8").strip()
    except UnicodeDecodeError:
        return b.decode("latin-1").strip()


class _C3DReader:
    def __init__(self, path: Path, raw: bytes):
        self.path, self.raw = path, raw
        if len(raw) < 1024:
            raise FileFormatError(path, f"{len(raw)} bytes: too short for a C3D header and "
                                        "parameter block (truncated?)")
        param_block = raw[0]
        if raw[1] != 0x50:
            raise FileFormatError(path, f"byte 2 is 0x{raw[1]:02x}; a C3D file has 0x50 there: "
                                        "not a C3D file")
        self.param_start = (param_block - 1) * 512
        if param_block < 2 or self.param_start + 4 > len(raw):
            raise FileFormatError(path, f"parameter block {param_block} is outside the file "
                                        "(truncated?)")
        proc = raw[self.param_start + 3]
        if proc not in C3D_PROCESSORS:
            raise FileFormatError(path, f"processor type {proc}: supported are "
                                        + ", ".join(f"{k} ({v})" for k, v in C3D_PROCESSORS.items()))
        self.proc = proc
        self.e = ">" if proc == 86 else "<"

    def i16(self, off, n=1):
        return struct.unpack_from(f"{self.e}{n}h", self.raw, off)

    def u16(self, off, n=1):
        return struct.unpack_from(f"{self.e}{n}H", self.raw, off)

    def floats(self, off, n):
        if self.proc == 85:
            return _dec_to_float(self.raw[off:off + 4 * n], n)
        return np.frombuffer(self.raw, dtype=f"{self.e}f4", count=n, offset=off).astype(float)

    def parameters(self) -> dict:
        raw, path = self.raw, self.path
        n_blocks = raw[self.param_start + 2]
        end = min(len(raw), self.param_start + max(n_blocks, 1) * 512)
        groups: dict[int, str] = {}
        params: list[tuple[int, str, object]] = []
        off = self.param_start + 4
        while off + 2 <= end:
            nlen = struct.unpack_from("b", raw, off)[0]
            gid = struct.unpack_from("b", raw, off + 1)[0]
            nlen = abs(nlen)
            if nlen == 0:
                break
            name = raw[off + 2: off + 2 + nlen].decode("latin-1").strip().upper()
            p = off + 2 + nlen
            if p + 2 > end:
                break
            nxt = self.i16(p)[0]
            body = p + 2
            if gid < 0:
                groups[-gid] = name
            else:
                dtype = struct.unpack_from("b", raw, body)[0]
                ndim = raw[body + 1]
                dims = list(raw[body + 2: body + 2 + ndim])
                d = body + 2 + ndim
                size = abs(dtype)
                count = int(np.prod(dims)) if ndim else 1
                if d + size * count > len(raw):
                    raise FileFormatError(path, f"parameter {name} runs past the end of the file "
                                                "(truncated?)")
                if dtype == -1:
                    b = raw[d: d + count]
                    if ndim <= 1:
                        value = _text(b)
                    else:
                        w = dims[0]
                        value = [_text(b[k * w:(k + 1) * w]) for k in range(count // max(w, 1))]
                elif dtype == 1:
                    value = np.frombuffer(raw, dtype=np.uint8, count=count, offset=d).copy()
                elif dtype == 2:
                    value = np.frombuffer(raw, dtype=f"{self.e}i2", count=count, offset=d).copy()
                elif dtype == 4:
                    value = self.floats(d, count)
                else:
                    value = None
                params.append((gid, name, value))
            if nxt == 0:
                break
            if nxt < 0:
                raise FileFormatError(path, f"parameter section: the 'next' pointer of "
                                            f"{'group' if gid < 0 else 'parameter'} {name} (byte {p + 1}) is "
                                            f"{nxt}: it points backwards (a loop); the parameter section is "
                                            "corrupt")
            off = p + nxt
        out: dict[str, object] = {}
        for gid, name, value in params:
            out[f"{groups.get(gid, str(gid))}:{name}"] = value
        return out


def _first(v, default=None):
    if v is None:
        return default
    if isinstance(v, (list, str)):
        return v
    a = np.asarray(v).reshape(-1)
    return a[0].item() if a.size else default


def _trial_frame(v) -> int | None:
    """``TRIAL:ACTUAL_START_FIELD``/``END_FIELD``: two 16-bit words, low then high."""
    if v is None:
        return None
    a = np.asarray(v).reshape(-1).astype(np.int64) & 0xFFFF
    if a.size != 2:
        return None
    return int(a[0] + 65536 * a[1])


def read_c3d(path) -> MarkerData:
    """Read the 3D points of a C3D file (own reader of the C3D standard).

    Parameters
    ----------
    path : str or Path
        C3D file from QTM or any writer with processor type Intel (84), DEC
        (85) or MIPS/SGI (86); float (``POINT:SCALE`` < 0) or integer
        (``POINT:SCALE`` > 0, scaled by it) data.

    Returns
    -------
    MarkerData
        ``kind='c3d'``; labels from ``POINT:LABELS`` (and ``LABELS2``, ...),
        stripped, cut to ``POINT:USED``; positions in the file's unit
        (``POINT:UNITS``, mm for QTM); ``first_frame`` from header word 4
        (or ``TRIAL:ACTUAL_START_FIELD`` when the file has it, for captures
        beyond frame 65535);
        ``residuals_mm`` = low byte of the residual word times ``|scale|``;
        points whose residual word is negative (-1) are NaN.

    Notes
    -----
    Every frame holds ``4 * POINT:USED`` point values (X, Y, Z, residual word)
    followed by the analog samples, ``ANALOG:USED * round(ANALOG:RATE /
    POINT:RATE)`` values (header word 3), which are skipped. The data start at
    block ``POINT:DATA_START`` (header word 9), byte ``512 * (block - 1)``.

    Raises
    ------
    FileFormatError
        Not a C3D file (byte 2 not 0x50), an unsupported processor type, a
        parameter section whose "next" pointer points backwards (a loop), a
        header and parameters that disagree (rate, the sign of the scale), a
        frame rate outside 1..100000 Hz, data that are not in the file's
        number format (fractional residual words), a repeated or empty label,
        an infinite coordinate, or truncated (fewer bytes than the frames
        need) or longer by frames the header does not describe.
    """
    path = Path(path)
    raw = read_bytes(path)
    r = _C3DReader(path, raw)
    prm = r.parameters()
    n_points_hdr = r.u16(2)[0]
    analog_per_frame_hdr = r.u16(4)[0]
    first_frame, last_frame = r.u16(6, 2)
    scale_hdr = float(r.floats(12, 1)[0])
    data_start_hdr = r.u16(16)[0]
    rate_hdr = float(r.floats(20, 1)[0])

    n_points = int(_first(prm.get("POINT:USED"), n_points_hdr))
    if n_points < 0:
        n_points &= 0xFFFF
    rate = float(_first(prm.get("POINT:RATE"), rate_hdr))
    scale = float(_first(prm.get("POINT:SCALE"), scale_hdr))
    data_start = int(_first(prm.get("POINT:DATA_START"), data_start_hdr)) & 0xFFFF
    n_frames = last_frame - first_frame + 1 if last_frame >= first_frame else 0
    trial = [_trial_frame(prm.get(f"TRIAL:ACTUAL_{k}_FIELD")) for k in ("START", "END")]
    if trial[0] is not None and trial[1] is not None and trial[1] >= trial[0]:
        # 32-bit frame numbers of long captures (the header's words stop at 65535)
        first_frame, n_frames = trial[0], trial[1] - trial[0] + 1
    elif last_frame == 0xFFFF or n_frames <= 0:
        pf = prm.get("POINT:FRAMES")
        n_frames = int(_first(pf, 0)) & 0xFFFF if pf is not None else n_frames
    analog_used = int(_first(prm.get("ANALOG:USED"), 0))
    analog_rate = float(_first(prm.get("ANALOG:RATE"), 0.0))
    if analog_used and rate > 0 and analog_rate > 0:
        analog_per_frame = analog_used * int(round(analog_rate / rate))
    else:
        analog_per_frame = analog_per_frame_hdr
    fmt = f"processor type {r.proc} ({C3D_PROCESSORS[r.proc]}: byte 4 of the parameter section)"
    if not rate > 0:
        raise FileFormatError(path, f"POINT:RATE is {rate}; expected a positive frame rate")
    rate = check_frame_rate(path, "POINT:RATE", rate, f": is the number format, {fmt}, the file's?")
    if "POINT:SCALE" in prm and math.isfinite(scale_hdr) and scale_hdr != 0 and (scale_hdr < 0) != (scale < 0):
        raise FileFormatError(path, f"POINT:SCALE is {scale:g} but header word 7-8 says {scale_hdr:g}: the sign "
                                    "says whether the data are floats (< 0) or integers (> 0), and they disagree")
    if "POINT:RATE" in prm and math.isfinite(rate_hdr) and rate_hdr > 0 and abs(rate_hdr / rate - 1) > 1e-3:
        raise FileFormatError(path, f"POINT:RATE is {rate:g} Hz but header word 11-12 says {rate_hdr:g} Hz")
    labels: list[str] = []
    for key in ["POINT:LABELS"] + [f"POINT:LABELS{k}" for k in range(2, 100)]:
        v = prm.get(key)
        if v is None:
            if key != "POINT:LABELS":
                break
            continue
        labels.extend([v] if isinstance(v, str) else list(v))
    labels = labels[:n_points]
    labels += [f"point{k + 1}" for k in range(len(labels), n_points)]
    labels = list(check_labels(path, labels, "POINT:LABELS"))

    is_float = scale < 0
    word = 4 if is_float else 2
    per_frame = 4 * n_points + analog_per_frame
    start = 512 * (data_start - 1)
    need = start + per_frame * word * n_frames
    if data_start < 2 or need > len(raw):
        have = max(0, (len(raw) - start) // max(per_frame * word, 1))
        raise FileFormatError(path, f"truncated: {n_frames} frames of {per_frame} values from "
                                    f"block {data_start} need {need} bytes; the file has "
                                    f"{len(raw)} ({have} complete frames) (or the header is misread: "
                                    f"is the byte order, {fmt}, the file's?)")
    spare = len(raw) - need
    if per_frame and spare >= max(512, per_frame * word):
        raise FileFormatError(path, f"the file holds {spare} bytes ({spare // (per_frame * word)} frames of "
                                    f"{per_frame} {'floats' if is_float else 'integers'}) beyond the {n_frames} "
                                    "frames its header and parameters describe: the frame count, or POINT:SCALE's "
                                    "sign (< 0: float data, > 0: integer data), is wrong")
    count = per_frame * n_frames
    if is_float:
        vals = r.floats(start, count)
    else:
        vals = np.frombuffer(raw, dtype=f"{r.e}i2", count=count, offset=start).astype(float)
    vals = vals.reshape(n_frames, per_frame)[:, :4 * n_points].reshape(n_frames, n_points, 4)
    xyz = vals[:, :, :3].transpose(1, 0, 2).copy()
    resid_word = vals[:, :, 3].T
    if not is_float:
        xyz *= scale
    if is_float:
        frac = np.isfinite(resid_word) & (resid_word != np.round(resid_word))
        if frac.any():
            i, k = np.argwhere(frac)[0]
            raise FileFormatError(path, f"the residual word of point {labels[i]!r} at frame {first_frame + k} is "
                                        f"{float(resid_word[i, k])!r}, not a whole number as in every float C3D file: "
                                        f"the data are not in the number format of {fmt}")
        bad = ~np.isfinite(resid_word)
        if bad.any():
            i, k = np.argwhere(bad)[0]
            raise FileFormatError(path, f"the residual word of point {labels[i]!r} at frame {first_frame + k} is "
                                        f"{float(resid_word[i, k])!r}: not the number format of {fmt}")
    rw = np.rint(resid_word).astype(np.int64)
    invalid = rw < 0
    res = (rw & 0xFF).astype(float) * abs(scale)
    res[invalid] = np.nan
    xyz[invalid] = np.nan
    check_coordinates(path, xyz, labels, "point data", int(first_frame))
    return MarkerData(labels=tuple(labels), positions_mm=xyz, rate_hz=rate,
                      first_frame=int(first_frame), residuals_mm=res, path=path, kind="c3d")
