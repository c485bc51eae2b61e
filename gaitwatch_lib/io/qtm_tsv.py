"""QTM 3D TSV export (``.tsv``/``.txt``): read and write, older and newer layout.

The layout QTM writes (manual section 5.1; ``docs/qualisys.md``, "QTM TSV export"): header
lines ``KEY<TAB>value...`` (``NO_OF_FRAMES``, ``NO_OF_CAMERAS``,
``NO_OF_MARKERS``, ``FREQUENCY``, ``NO_OF_ANALOG``, ``ANALOG_FREQUENCY``,
``DESCRIPTION``, ``TIME_STAMP``, ``EVENT``, ``DATA_INCLUDED``,
``MARKER_NAMES``, optional ``TRAJECTORY_TYPES``), an optional column line
(``Frame<TAB>Time<TAB><m> X<TAB><m> Y<TAB><m> Z ...``), then one row per
frame, CRLF or LF. The older layout (QTM 2014) has no ``TRAJECTORY_TYPES``,
no trailing tab on the column line, Time from 1/FREQUENCY and missing markers
as ``0, 0, 0``; the newer one (QTM 2020s) has ``TRAJECTORY_TYPES``, a trailing
tab, Time from 0 and missing markers as empty cells.

:func:`read_qtm_tsv` checks: the file is a regular file of text (UTF-8,
with or without a byte-order mark, or Latin-1 throughout; no NUL byte; a
file mixing the two, or UTF-16, is refused) starting with a header line,
``DATA_INCLUDED`` is 3D (not a 6D rigid-body, angle or 2D export),
``FREQUENCY`` is present and a frame rate of 1..100000 Hz, ``MARKER_NAMES``
is present and lists unique, non-empty names, ``NO_OF_MARKERS`` agrees with
it, ``NO_OF_FRAMES``/``NO_OF_CAMERAS`` are integers, the column line and
every row have 3 columns per marker (plus Frame and/or Time), every cell is
a finite number or empty (``1e400``, ``inf`` and ``nan`` are refused: a
missing marker is an empty cell or ``0, 0, 0``), ``NO_OF_FRAMES`` agrees
with the rows, the Frame column counts up by one from a whole number, and
the Time column advances by ``1 / FREQUENCY`` per row (a ``FREQUENCY`` that
contradicts it would make a 20-s capture 2 s long). Anything else is refused
with a :class:`~gaitwatch_lib.errors.FileFormatError` naming the file, the
line and the field. :func:`write_qtm_tsv` writes either layout; its output is
byte-identical for identical input, and a real QTM export read and written
back in its own layout is byte-identical to the original.

Examples
--------
>>> import numpy as np, tempfile, os
>>> from gaitwatch_lib.io.markers import MarkerData
>>> p = os.path.join(tempfile.mkdtemp(), "walk.tsv")
>>> _ = write_qtm_tsv(MarkerData(("knee",), np.full((1, 3, 3), 4.0), 100.0), p, layout="old")
>>> open(p, "rb").read().splitlines()[-1]
b'3\\t0.03000\\t4.000\\t4.000\\t4.000'
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.files import read_bytes
from gaitwatch_lib.io.markers import (MarkerData, check_frame_rate, check_labels, format_qtm_timestamp,
    parse_qtm_clock, parse_qtm_timestamp)

_HEADER_KEY = re.compile(r"^[A-Z][A-Z0-9_]*$")
#: A UTF-8 sequence of two to four bytes (for telling UTF-8 text with one stray byte from Latin-1 text).
_UTF8_MULTIBYTE = re.compile(rb"[\xc2-\xdf][\x80-\xbf]|[\xe0-\xef][\x80-\xbf]{2}|[\xf0-\xf4][\x80-\xbf]{3}")


def _parse_rows(path, rows: list[str], ncol: int, first_line: int) -> np.ndarray:
    """Tab-separated numeric rows -> float array (n_rows, ncol); empty cells -> NaN."""
    if not rows:
        return np.zeros((0, ncol))
    import pandas as pd  # here, not at the top: 0.2 s to import, and only the data rows need it

    try:
        values = pd.read_csv(io.StringIO("\n".join(rows)), sep="\t", header=None, dtype=float,
                             names=range(ncol), skip_blank_lines=False,
                             na_values=[""], keep_default_na=False, engine="c").to_numpy()
    except (ValueError, pd.errors.ParserError):
        values = None
    if values is not None and values.shape == (len(rows), ncol):
        return values
    for k, row in enumerate(rows):  # find the culprit for the message
        for c in row.split("\t"):
            try:
                v = float(c) if c.strip() else 0.0
            except ValueError:
                raise FileFormatError(path, f"line {first_line + k}: {c!r} is not a number") from None
            if not np.isfinite(v):
                raise FileFormatError(path, f"line {first_line + k}: {c.strip()!r} is not a finite number (a "
                                            "missing marker is an empty cell or 0, 0, 0)")
    raise FileFormatError(path, f"lines {first_line}..{first_line + len(rows) - 1}: "
                                "cannot parse the data rows as numbers")


def _decode(path, raw: bytes) -> str:
    """The file's text: UTF-8 (a byte-order mark is dropped), or Latin-1 when no byte of it is UTF-8.

    A file that is UTF-8 in places and not in others (one Latin-1 byte among
    UTF-8 labels) is refused with the line of the first undecodable byte:
    read as Latin-1 it would turn every non-ASCII label into mojibake.
    """
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise FileFormatError(path, "UTF-16 text (byte-order mark 0x" + raw[:2].hex() + "): QTM writes UTF-8; "
                                    "save the export as UTF-8 and read it again")
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    if b"\x00" in raw:
        line = raw[:raw.index(b"\x00")].count(b"\n") + 1
        raise FileFormatError(path, f"line {line}: binary content (a NUL byte): not a QTM TSV export")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        if _UTF8_MULTIBYTE.search(raw):
            line = raw[:exc.start].count(b"\n") + 1
            raise FileFormatError(path, f"line {line}: the byte 0x{raw[exc.start]:02x} is not UTF-8, but other "
                                        "non-ASCII text of the file is: mixed encodings (a label edited in "
                                        "another program?); save the file as UTF-8") from None
    return raw.decode("latin-1")


def _check_time_column(path, values, lead, rate, first_row_line) -> None:
    """The Time column must advance by 1 / FREQUENCY per row (QTM writes it with 5 decimals)."""
    t = values[:, lead.index("Time")]
    if np.isnan(t).any():
        k = int(np.flatnonzero(np.isnan(t))[0])
        raise FileFormatError(path, f"line {first_row_line + k}: Time is empty; every row has its time")
    if t.size < 2:
        return
    step = np.diff(t)
    bad = ~(np.abs(step - 1.0 / rate) <= 0.005 / rate + 1.1e-5)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        span = (t[-1] - t[0]) / (t.size - 1)
        implied = f"; the whole column implies {1.0 / span:.6g} Hz" if span > 0 else ""
        raise FileFormatError(path, f"line {first_row_line + k + 1}: Time goes from {float(t[k])!r} to {float(t[k + 1])!r} s, "
                                    f"a step of {step[k]:.6g} s, but FREQUENCY {rate:g} Hz means "
                                    f"{1.0 / rate:.6g} s per frame{implied}: FREQUENCY contradicts the "
                                    "Time column")


def _check_frame_column(path, values, lead, first_row_line) -> int:
    """The Frame column: whole numbers, one more per row; returns the first."""
    f = values[:, lead.index("Frame")]
    expect = f[0] + np.arange(f.size)
    bad = ~np.isfinite(f) | (f != np.round(f)) | (f != expect)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        if k == 0:
            raise FileFormatError(path, f"line {first_row_line}: Frame is {f[0]}; expected an integer")
        raise FileFormatError(path, f"line {first_row_line + k}: Frame is {f[k]:g}; expected {expect[k]:g} "
                                    "(one more than the row before: frames are consecutive)")
    return int(f[0])


def _check_cells(path, rows: list[str], values, ncol: int, first_row_line: int) -> None:
    """NaN only from an empty cell, never from the text 'nan'; no infinity (an overflow such as 1e400)."""
    bad = np.isinf(values)
    for k in np.unique(np.flatnonzero(np.isnan(values).any(axis=1))):
        cells = rows[k].split("\t")
        for c in np.flatnonzero(np.isnan(values[k])):
            if c < len(cells) and cells[c].strip():
                bad[k, c] = True
    if bad.any():
        k, c = np.argwhere(bad)[0]
        cell = rows[k].split("\t")[c]
        raise FileFormatError(path, f"line {first_row_line + k}, column {c + 1}: {cell.strip()!r} is not a finite "
                                    "number (a missing marker is an empty cell or 0, 0, 0)")


def read_qtm_tsv(path) -> MarkerData:
    """Read a QTM 3D TSV export, older or newer layout.

    Parameters
    ----------
    path : str or Path
        Header lines ``KEY<TAB>value...`` (``NO_OF_FRAMES``, ``NO_OF_CAMERAS``,
        ``NO_OF_MARKERS``, ``FREQUENCY``, ..., ``TIME_STAMP``, ``EVENT``,
        ``DATA_INCLUDED``, ``MARKER_NAMES``, optional ``TRAJECTORY_TYPES``),
        optionally a column line (``Frame<TAB>Time<TAB><m> X ...``, maybe with a
        trailing tab), then one row per frame. CRLF or LF.

    Returns
    -------
    MarkerData
        ``kind='qtm-tsv'``; ``first_frame`` is the first ``Frame`` value (1
        without a Frame column); ``0, 0, 0`` and empty cells become NaN;
        ``types`` is ``TRAJECTORY_TYPES`` (str per marker) or None. Rows may
        carry Frame and Time columns or not: that is inferred from the column
        count (3 per marker, + 2, or + 1 for one of them).

    Raises
    ------
    FileFormatError
        With the file, line number and problem: ``DATA_INCLUDED`` other than
        3D (a 6D rigid-body or angle export), no ``FREQUENCY`` or one outside
        1..100000 Hz or contradicting the Time column, no ``MARKER_NAMES`` or
        a repeated or empty name, ``NO_OF_MARKERS`` disagreeing with
        ``MARKER_NAMES``, a row with a wrong number of columns, a non-number
        or a non-finite number, ``NO_OF_FRAMES`` disagreeing with the rows,
        a Frame column that does not count up by one, mixed or UTF-16 text.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> m = MarkerData(("knee",), np.full((1, 3, 3), 12.5), 120.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "t.tsv")
    >>> _ = write_qtm_tsv(m, p)
    >>> float(read_qtm_tsv(p).marker("knee")[2, 0])
    12.5
    """
    path = Path(path)
    text = _decode(path, read_bytes(path))
    lines = text.splitlines()
    header: dict[str, list[str]] = {}
    header_line: dict[str, int] = {}
    i = 0
    while i < len(lines):
        cells = lines[i].split("\t")
        key = cells[0].strip()
        if not _HEADER_KEY.match(key):
            break
        if key == "EVENT":
            header.setdefault("EVENT", []).append("\t".join(cells[1:]))
        else:
            header[key] = [c.strip() for c in cells[1:]]
            header_line[key] = i + 1
        i += 1
    if not header:
        raise FileFormatError(path, "line 1: no QTM header line (expected NO_OF_FRAMES, "
                                    "FREQUENCY, MARKER_NAMES ...): not a QTM TSV export")
    included = (header.get("DATA_INCLUDED") or [""])[0]
    if "DATA_INCLUDED" in header and included.upper() != "3D":
        raise FileFormatError(path, f"line {header_line['DATA_INCLUDED']}: DATA_INCLUDED is "
                                    f"{included!r}: this is not a 3D marker export (6D rigid "
                                    "body, angle or 2D data cannot be read as markers)")
    if "FREQUENCY" not in header or not header["FREQUENCY"]:
        raise FileFormatError(path, "no FREQUENCY header line: the frame rate is unknown")
    try:
        rate = float(header["FREQUENCY"][0])
    except ValueError:
        raise FileFormatError(path, f"line {header_line['FREQUENCY']}: FREQUENCY is "
                                    f"{header['FREQUENCY'][0]!r}; expected a number in Hz "
                                    "(external time base 'EXT' is not supported)") from None
    if not rate > 0:
        raise FileFormatError(path, f"line {header_line['FREQUENCY']}: FREQUENCY is {rate}; "
                                    "expected a positive rate in Hz")
    rate = check_frame_rate(path, f"line {header_line['FREQUENCY']}: FREQUENCY", rate)
    if "MARKER_NAMES" not in header:
        raise FileFormatError(path, "no MARKER_NAMES header line: not a 3D marker export")
    names = list(header["MARKER_NAMES"])
    while names and names[-1] == "":
        names.pop()
    if not names:
        raise FileFormatError(path, f"line {header_line['MARKER_NAMES']}: MARKER_NAMES lists no marker")
    names = list(check_labels(path, names, f"line {header_line['MARKER_NAMES']}: MARKER_NAMES"))
    m = len(names)

    def _int(key):
        if key not in header or not header[key]:
            return None
        try:
            return int(header[key][0])
        except ValueError:
            raise FileFormatError(path, f"line {header_line[key]}: {key} is {header[key][0]!r}; "
                                        "expected an integer") from None

    n_markers_hdr = _int("NO_OF_MARKERS")
    if n_markers_hdr is not None and n_markers_hdr != m:
        raise FileFormatError(path, f"line {header_line['NO_OF_MARKERS']}: NO_OF_MARKERS is "
                                    f"{n_markers_hdr} but MARKER_NAMES (line "
                                    f"{header_line['MARKER_NAMES']}) lists {m} names")
    types = None
    if "TRAJECTORY_TYPES" in header:
        tt = list(header["TRAJECTORY_TYPES"])[:m]
        types = np.array(tt + [""] * (m - len(tt)), dtype=str)

    # optional column line
    col_names = None
    if i < len(lines) and lines[i].split("\t")[0].strip() in ("Frame", "Time") \
            or (i < len(lines) and m and f"{names[0]} X" in lines[i]):
        col_names = [c.strip() for c in lines[i].split("\t")]
        while col_names and col_names[-1] == "":
            col_names.pop()
        i += 1
    first_row_line = i + 1
    rows = lines[i:]
    while rows and not rows[-1].strip():
        rows.pop()
    n_rows = len(rows)

    # how many leading columns
    if col_names is not None:
        lead = [c for c in col_names[:2] if c in ("Frame", "Time")]
        n_lead = len(lead)
        if len(col_names) != 3 * m + n_lead:
            raise FileFormatError(path, f"line {first_row_line - 1}: column line has "
                                        f"{len(col_names)} names; expected {3 * m + n_lead} "
                                        f"for {m} markers")
    else:
        nc = len(rows[0].rstrip("\t").split("\t")) if rows else 3 * m
        n_lead = nc - 3 * m
        if n_lead not in (0, 1, 2):
            raise FileFormatError(path, f"line {first_row_line}: {nc} columns; expected "
                                        f"{3 * m}, {3 * m + 1} or {3 * m + 2} for {m} markers")
        if n_lead == 2:
            lead = ["Frame", "Time"]
        elif n_lead == 1:
            first = rows[0].split("\t")[0]
            lead = ["Frame"] if re.fullmatch(r"\s*\d+\s*", first) else ["Time"]
        else:
            lead = []
    ncol = 3 * m + n_lead

    # column counts by counting tabs (cheap), then one C-level parse of the block
    for k, row in enumerate(rows):
        nc = row.count("\t") + 1
        if nc != ncol:
            if nc == ncol + 1 and row.endswith("\t"):
                rows[k] = row[:-1]
                continue
            raise FileFormatError(path, f"line {first_row_line + k}: {nc} columns; "
                                        f"expected {ncol} ({' + '.join(lead + [f'3 x {m} markers'])})")
    values = _parse_rows(path, rows, ncol, first_row_line)
    _check_cells(path, rows, values, ncol, first_row_line)
    n_frames_hdr = _int("NO_OF_FRAMES")
    if n_frames_hdr is not None and n_frames_hdr != n_rows:
        raise FileFormatError(path, f"line {header_line['NO_OF_FRAMES']}: NO_OF_FRAMES is "
                                    f"{n_frames_hdr} but the file has {n_rows} data rows "
                                    f"(lines {first_row_line}..{first_row_line + n_rows - 1})")
    first_frame = 1
    if "Frame" in lead and n_rows:
        first_frame = _check_frame_column(path, values, lead, first_row_line)
    if "Time" in lead:
        _check_time_column(path, values, lead, rate, first_row_line)
    xyz = values[:, n_lead:].reshape(n_rows, m, 3).transpose(1, 0, 2).copy()
    zero = (xyz == 0).all(axis=2)
    xyz[zero] = np.nan
    xyz[np.isnan(xyz).any(axis=2)] = np.nan
    n_cam = _int("NO_OF_CAMERAS")
    return MarkerData(labels=tuple(names), positions_mm=xyz, rate_hz=rate,
                      first_frame=first_frame,
                      timestamp=parse_qtm_timestamp("\t".join(header.get("TIME_STAMP", [""]))),
                      residuals_mm=None, types=types, path=path, kind="qtm-tsv",
                      n_cameras=n_cam, clock_s=parse_qtm_clock("\t".join(header.get("TIME_STAMP", [""]))))


def _format_rate(rate_hz: float) -> str:
    return str(int(rate_hz)) if float(rate_hz).is_integer() else repr(float(rate_hz))


def write_qtm_tsv(markers: MarkerData, path, overwrite: bool = False, layout: str = "new") -> Path:
    """Write ``markers`` as a QTM 3D TSV export, atomically.

    Parameters
    ----------
    markers : MarkerData
        The trajectories (mm, shape (n_markers, n_frames, 3)); coordinates
        are rounded to 3 decimals.
    path : str or Path
        Target ``.tsv`` (or ``.txt``).
    overwrite : bool, default False
        Replace an existing file (else FileExistsError).
    layout : {'new', 'old'}, default 'new'
        ``'new'``: as QTM 2020s: ``TRAJECTORY_TYPES`` line, column line
        ``Frame<TAB>Time<TAB><m> X<TAB><m> Y<TAB><m> Z ... <TAB>`` with a
        trailing tab, Time from 0 (``(frame - 1) / FREQUENCY``), time stamp with
        milliseconds, missing markers as empty cells. ``'old'``: as QTM 2014: no
        ``TRAJECTORY_TYPES``, column line without trailing tab, Time from
        1/FREQUENCY (``frame / FREQUENCY``), time stamp without milliseconds,
        missing markers as ``0.000 0.000 0.000``.

    Returns
    -------
    Path

    Notes
    -----
    CRLF line ends, coordinates with 3 decimals (mm), Time with 5. The
    time stamp's second value is ``markers.clock_s`` (0 when unknown). A real
    QTM 3D export read by :func:`read_qtm_tsv` and written back in its layout
    is byte-identical to the original. The missing-marker convention per layout is the project's
    choice (docs/qualisys.md, "QTM TSV export": zeros or empty cells): the real files
    at hand have no gaps. :func:`read_qtm_tsv` reads both back as NaN.
    """
    if layout not in ("new", "old"):
        raise ValueError(f"layout={layout!r}: must be 'new' or 'old'")
    new = layout == "new"
    pos = np.asarray(markers.positions_mm, dtype=float)
    n, nf = pos.shape[:2]
    for lab in markers.labels:
        if "\t" in lab or "\n" in lab or "\r" in lab:
            raise ValueError(f"marker label {lab!r} contains a tab or line break")
    out = [
        f"NO_OF_FRAMES\t{nf}",
        f"NO_OF_CAMERAS\t{markers.n_cameras or 0}",
        f"NO_OF_MARKERS\t{n}",
        f"FREQUENCY\t{_format_rate(markers.rate_hz)}",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        f"TIME_STAMP\t{format_qtm_timestamp(markers.timestamp, millis=new)}\t{markers.clock_s or 0.0:.8f}",
        "DATA_INCLUDED\t3D",
        "MARKER_NAMES\t" + "\t".join(markers.labels),
    ]
    if new:
        t = markers.types
        if t is not None and np.asarray(t).shape == (n,) and np.asarray(t).dtype.kind in "US":
            tt = [str(x) for x in np.asarray(t)]
        else:
            tt = ["Measured"] * n
        out.append("TRAJECTORY_TYPES\t" + "\t".join(tt))
    cols = ["Frame", "Time"] + [f"{lab} {ax}" for lab in markers.labels for ax in "XYZ"]
    out.append("\t".join(cols) + ("\t" if new else ""))
    frames = markers.first_frame + np.arange(nf)
    time = (frames - (1 if new else 0)) / markers.rate_hz
    missing = np.isnan(pos).any(axis=2)  # (n, nf)
    flat = np.transpose(pos, (1, 0, 2)).reshape(nf, 3 * n)
    strs = np.char.mod("%.3f", np.where(np.isnan(flat), 0.0, flat))
    strs[strs == "-0.000"] = "0.000"
    miss_cols = np.repeat(missing.T, 3, axis=1)
    strs[miss_cols] = "" if new else "0.000"
    lead = np.char.add(np.char.add(frames.astype(str), "\t"), np.char.mod("%.5f", time))
    body = [lead[k] + "\t" + "\t".join(strs[k]) if n else lead[k] for k in range(nf)]
    text = "\r\n".join(out + body) + "\r\n"
    path = Path(path)
    with atomic_path(path, overwrite) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
    return path
