"""Qualisys marker files: QTM MAT and TSV exports and C3D, read and written.

Every reader returns one :class:`MarkerData`: labelled marker trajectories in
mm in the capture volume's frame (Z up, see :mod:`gaitwatch_lib.conventions`),
shape ``(n_markers, n_frames, 3)``, NaN where a marker is missing. The layouts
are those of reference facts, section 5:

- QTM MATLAB export (``.mat``, MATLAB v5 via :func:`scipy.io.loadmat` or
  v7.3/HDF5 via :mod:`h5py`): one 1x1 struct with ``File``, ``Timestamp``,
  ``StartFrame``, ``Frames``, ``FrameRate`` and ``Trajectories.Labeled``
  (``Count``, ``Labels``, ``Data`` markers x 4 x frames, optional ``Type``).
- QTM TSV export (``.tsv``/``.txt``): the older layout (no
  ``TRAJECTORY_TYPES``, Time from 1/FREQUENCY) and the newer one
  (``TRAJECTORY_TYPES``, column line with a trailing tab, Time from 0).
- C3D: an own reader of the standard (header block, parameter section,
  interleaved point and analog data), processor types Intel (84), DEC (85)
  and MIPS/SGI (86), float and integer data.

Writers (:func:`write_qtm_mat`, :func:`write_qtm_tsv`) produce the QTM
layouts for the simulator; their output is byte-identical for identical input.
"""

from __future__ import annotations

import datetime as _dt
import difflib
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.io

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.recording import fix_mat_header_date, load_mat_variables

#: The kinds of marker file :func:`read_markers` understands.
MARKER_KINDS = ("qtm-mat", "qtm-tsv", "c3d")

#: QTM's per-frame trajectory type codes in a MAT export's ``.Type``.
QTM_TYPE_CODES = {0: "Missing", 1: "Measured", 2: "Gap-filled", 3: "Virtual"}


class MarkerNotFoundError(KeyError, ValueError):
    """A marker label that the file does not contain.

    ``str(exc)`` is the full message (KeyError would otherwise quote it).
    """

    def __str__(self):
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True, eq=False)
class MarkerData:
    """Labelled marker trajectories of one capture.

    Attributes
    ----------
    labels : tuple of str
        Marker labels, in file order.
    positions_mm : ndarray of float, shape (n_markers, n_frames, 3)
        X, Y, Z in mm in the capture volume's frame (Z up; see
        :mod:`gaitwatch_lib.conventions`). NaN where the marker is missing
        (TSV ``0, 0, 0`` or empty cells, C3D negative residual word, MAT NaN).
        Read-only.
    rate_hz : float
        Frame rate (Hz).
    first_frame : int, default 1
        1-based number of the first frame as the file says (TSV: the first
        ``Frame`` value; MAT: ``StartFrame``; C3D: header word 4).
    timestamp : datetime or None
        Capture start from the TSV ``TIME_STAMP`` or MAT ``Timestamp``.
    residuals_mm : ndarray of float, shape (n_markers, n_frames), or None
        3D residual (mm), NaN where missing; None when the file has none (TSV).
    types : ndarray or None
        TSV: ``TRAJECTORY_TYPES``, str, shape (n_markers,). MAT: ``.Type``
        codes (see :data:`QTM_TYPE_CODES`), shape (n_markers, n_frames).
    path : Path or None
    kind : str
        ``'qtm-mat'``, ``'qtm-tsv'`` or ``'c3d'`` (``''`` for data made in memory).
    n_cameras : int or None
        ``NO_OF_CAMERAS`` of a TSV file.
    clock_s : float or None
        The time stamp's second value: seconds since the QTM computer
        started (TSV ``TIME_STAMP`` / MAT ``Timestamp`` after the tab).

    Notes
    -----
    Equality is identity (``eq=False``): compare arrays explicitly.
    """

    labels: tuple
    positions_mm: np.ndarray
    rate_hz: float
    first_frame: int = 1
    timestamp: _dt.datetime | None = None
    residuals_mm: np.ndarray | None = None
    types: np.ndarray | None = None
    path: Path | None = field(default=None, compare=False)
    kind: str = ""
    n_cameras: int | None = None
    clock_s: float | None = None

    def __post_init__(self):
        labels = tuple(str(x) for x in self.labels)
        object.__setattr__(self, "labels", labels)
        p = np.array(self.positions_mm, dtype=float)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[0] != len(labels):
            raise ValueError(f"positions_mm has shape {p.shape}; expected "
                             f"(n_markers={len(labels)}, n_frames, 3)")
        p.flags.writeable = False
        object.__setattr__(self, "positions_mm", p)
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz={self.rate_hz!r}: must be a positive frame rate in Hz")
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "first_frame", int(self.first_frame))
        if self.residuals_mm is not None:
            r = np.array(self.residuals_mm, dtype=float)
            if r.shape != p.shape[:2]:
                raise ValueError(f"residuals_mm has shape {r.shape}; expected {p.shape[:2]}")
            r.flags.writeable = False
            object.__setattr__(self, "residuals_mm", r)
        if self.types is not None:
            t = np.array(self.types)
            t.flags.writeable = False
            object.__setattr__(self, "types", t)
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))

    @property
    def n_markers(self) -> int:
        return int(self.positions_mm.shape[0])

    @property
    def n_frames(self) -> int:
        return int(self.positions_mm.shape[1])

    @property
    def time_s(self) -> np.ndarray:
        """Time of every frame (s): ``(first_frame - 1 + arange(n_frames)) / rate_hz``.

        Frame 1 of the capture is t = 0 (the newer QTM TSV convention). This
        is computed, not read: the older TSV layout's Time column (which
        starts at 1/FREQUENCY) is ``time_s + 1 / rate_hz``.
        """
        return (self.first_frame - 1 + np.arange(self.n_frames)) / self.rate_hz

    def _index(self, label: str) -> int:
        try:
            return self.labels.index(label)
        except ValueError:
            pass
        where = f"in {self.path}" if self.path is not None else "found"
        close = difflib.get_close_matches(str(label), self.labels, n=1, cutoff=0.5)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise MarkerNotFoundError(
            f"marker {label!r} not {where}{hint}; labels are: {', '.join(self.labels) or 'none'}")

    def marker(self, label: str) -> np.ndarray:
        """Positions of one marker, shape (n_frames, 3), mm (NaN where missing).

        Raises
        ------
        MarkerNotFoundError
            (a KeyError and ValueError) naming the file, the closest label and
            every label there is.
        """
        return self.positions_mm[self._index(label)]

    def gap_fraction(self, label: str) -> float:
        """Fraction (0..1) of frames where marker ``label`` is missing."""
        p = self.marker(label)
        if p.shape[0] == 0:
            return 0.0
        return float(np.mean(np.isnan(p).any(axis=1)))


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _parse_timestamp(text) -> _dt.datetime | None:
    """QTM time stamp ``'YYYY-MM-DD, HH:MM:SS[.fff]\\t<ticks>'`` -> datetime, else None."""
    if text is None:
        return None
    s = str(text).split("\t")[0].strip()
    for fmt in ("%Y-%m-%d, %H:%M:%S.%f", "%Y-%m-%d, %H:%M:%S", "%Y-%m-%d %H:%M:%S.%f",
                "%Y-%m-%d %H:%M:%S"):
        try:
            return _dt.datetime.strptime(s, fmt)
        except ValueError:
            continue
    return None


def _parse_clock(text) -> float | None:
    """The seconds-since-boot value after the tab of a QTM time stamp, or None."""
    parts = str(text or "").split("\t")
    try:
        return float(parts[1]) if len(parts) > 1 else None
    except ValueError:
        return None


def _format_timestamp(t: _dt.datetime | None, millis: bool) -> str:
    if t is None:
        t = _dt.datetime(2000, 1, 1)
    s = t.strftime("%Y-%m-%d, %H:%M:%S")
    if millis:
        s += f".{t.microsecond // 1000:03d}"
    return s


def _format_rate(rate_hz: float) -> str:
    return str(int(rate_hz)) if float(rate_hz).is_integer() else repr(float(rate_hz))


# --------------------------------------------------------------------------
# QTM MAT export
# --------------------------------------------------------------------------

def _mat_string(value) -> str:
    a = np.asarray(value)
    if a.dtype == object:
        return "".join(_mat_string(x) for x in a.reshape(-1))
    if a.dtype.kind in "US":
        return "".join(str(x) for x in a.reshape(-1, order="F"))
    if a.size == 0:
        return ""
    return "".join(chr(int(x)) for x in a.reshape(-1, order="F"))


def _mat_scalar(value, path, name) -> float:
    a = np.asarray(value)
    if a.dtype == object and a.size == 1:
        a = np.asarray(a.reshape(-1)[0])
    if a.size != 1 or a.dtype.kind not in "biuf":
        raise FileFormatError(path, f"{name} is {a!r}; expected one number")
    return float(a.reshape(-1)[0])


class _V5Struct:
    """Uniform view of a scipy.io.loadmat struct (fields by name)."""

    def __init__(self, arr):
        self.a = arr.reshape(-1)[0] if arr.size else None
        self.names = tuple(arr.dtype.names or ())

    def __contains__(self, name):
        return name in self.names

    def get(self, name):
        return self.a[name]


def _v5_is_struct(v) -> bool:
    return isinstance(v, np.ndarray) and v.dtype.names is not None and v.size == 1


def _v5_cell_strings(v) -> list[str]:
    a = np.asarray(v)
    if a.dtype == object:
        return [_mat_string(x).rstrip("\x00") for x in a.reshape(-1, order="F")]
    if a.dtype.kind in "US":  # a char matrix, one name per row (scipy joins the rows)
        return [str(x).rstrip() for x in a.reshape(-1)]
    return [_mat_string(a)]


def _is_hdf5(path: Path) -> bool:
    with open(path, "rb") as fh:
        head = fh.read(520)
    return head[512:520] == b"\x89HDF\r\n\x1a\n" or head[:8] == b"\x89HDF\r\n\x1a\n"


def _mat_variables(path: Path) -> dict:
    """Variables of a v5 file (scipy) as a dict; raises FileFormatError for non-MAT content."""
    return load_mat_variables(path)


def _qtm_result(path, labels, data, rate, start_frame, stamp, types, n_frames_field):
    data = np.asarray(data, dtype=float)
    n = len(labels)
    if data.ndim == 2 and n == 1:
        data = data[None]
    if data.ndim != 3 or data.shape[0] != n or data.shape[1] < 3:
        raise FileFormatError(path, f"Trajectories.Labeled.Data has shape {data.shape}; "
                                    f"expected ({n} markers, 4, frames) for {n} Labels")
    if n_frames_field is not None and int(n_frames_field) != data.shape[2]:
        raise FileFormatError(path, f"Frames is {int(n_frames_field)} but "
                                    f"Trajectories.Labeled.Data has {data.shape[2]} frames")
    pos = np.transpose(data[:, :3, :], (0, 2, 1)).copy()
    res = data[:, 3, :].copy() if data.shape[1] >= 4 else None
    if types is not None:
        types = np.asarray(types)
        if types.ndim == 1 and n == 1:
            types = types[None]
        if types.ndim == 2 and types.shape == (data.shape[2], n) and n != data.shape[2]:
            types = types.T
    return MarkerData(labels=tuple(labels), positions_mm=pos, rate_hz=rate,
                      first_frame=int(start_frame), timestamp=_parse_timestamp(stamp),
                      clock_s=_parse_clock(stamp),
                      residuals_mm=res, types=types, path=path, kind="qtm-mat")


def _no_labelled(path, traj_fields, top_fields):
    return FileFormatError(
        path, "QTM MAT export has no labelled trajectories (Trajectories.Labeled absent or "
              f"Count 0); Trajectories fields present: {list(traj_fields) or 'none'}; "
              f"struct fields present: {list(top_fields)}")


def _read_qtm_mat_v5(path: Path) -> MarkerData:
    variables = _mat_variables(path)
    structs = [k for k, v in variables.items() if _v5_is_struct(v)]
    if len(variables) != 1 or len(structs) != 1:
        raise FileFormatError(path, "not a QTM MAT export: expected exactly one 1x1 struct "
                                    f"variable; variables present: {sorted(variables) or 'none'}")
    s = _V5Struct(variables[structs[0]])
    if "Trajectories" not in s or "FrameRate" not in s:
        raise FileFormatError(path, "not a QTM MAT export: struct "
                                    f"{structs[0]!r} has fields {list(s.names)}; expected "
                                    "FrameRate and Trajectories")
    traj = s.get("Trajectories")
    if not _v5_is_struct(traj):
        raise FileFormatError(path, "Trajectories is not a 1x1 struct")
    t = _V5Struct(traj)
    if "Labeled" not in t or not _v5_is_struct(t.get("Labeled")):
        raise _no_labelled(path, t.names, s.names)
    lab = _V5Struct(t.get("Labeled"))
    count = int(_mat_scalar(lab.get("Count"), path, "Trajectories.Labeled.Count")) \
        if "Count" in lab else None
    if count == 0 or "Data" not in lab or "Labels" not in lab:
        raise _no_labelled(path, t.names, s.names)
    labels = _v5_cell_strings(lab.get("Labels"))
    if count is not None and count != len(labels):
        raise FileFormatError(path, f"Trajectories.Labeled.Count is {count} but Labels has "
                                    f"{len(labels)} names")
    rate = _mat_scalar(s.get("FrameRate"), path, "FrameRate")
    start = _mat_scalar(s.get("StartFrame"), path, "StartFrame") if "StartFrame" in s else 1
    frames = _mat_scalar(s.get("Frames"), path, "Frames") if "Frames" in s else None
    stamp = _mat_string(s.get("Timestamp")) if "Timestamp" in s else None
    types = np.asarray(lab.get("Type")) if "Type" in lab else None
    return _qtm_result(path, labels, lab.get("Data"), rate, start, stamp, types, frames)


# ---- MATLAB v7.3 (HDF5) ---------------------------------------------------

def _h5_class(obj) -> str:
    c = obj.attrs.get("MATLAB_class", b"")
    return c.decode() if isinstance(c, bytes) else str(c)


def _h5_value(f, obj):
    """A MATLAB v7.3 object as Python: dict (struct), list (cell), str (char), ndarray."""
    import h5py

    if isinstance(obj, h5py.Group):
        return {k: _h5_value(f, obj[k]) for k in obj.keys()}
    cls = _h5_class(obj)
    raw = obj[()]
    if obj.attrs.get("MATLAB_empty", 0):
        return "" if cls == "char" else ([] if cls == "cell" else np.zeros((0,)))
    if cls == "cell" or (isinstance(raw, np.ndarray) and raw.dtype == object):
        refs = np.asarray(raw).T  # MATLAB order
        return [_h5_value(f, f[r]) for r in refs.reshape(-1, order="F")]
    arr = np.asarray(raw)
    if cls == "char":
        return "".join(chr(int(c)) for c in arr.T.reshape(-1, order="F"))
    return arr.T  # HDF5 stores MATLAB arrays with the dimensions reversed


def _read_qtm_mat_v73(path: Path) -> MarkerData:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise FileFormatError(path, f"not a readable MATLAB v7.3 (HDF5) file ({exc})") from None
    with f:
        names = [k for k in f.keys() if not k.startswith("#")]
        structs = [k for k in names if isinstance(f[k], h5py.Group)]
        if len(names) != 1 or len(structs) != 1:
            raise FileFormatError(path, "not a QTM MAT export: expected exactly one struct "
                                        f"variable; variables present: {sorted(names) or 'none'}")
        g = f[structs[0]]
        top = list(g.keys())
        if "Trajectories" not in g or "FrameRate" not in g:
            raise FileFormatError(path, f"not a QTM MAT export: struct {structs[0]!r} has "
                                        f"fields {top}; expected FrameRate and Trajectories")
        tg = g["Trajectories"]
        tfields = list(tg.keys()) if isinstance(tg, h5py.Group) else []
        if "Labeled" not in tfields or not isinstance(tg["Labeled"], h5py.Group):
            raise _no_labelled(path, tfields, top)
        lab = _h5_value(f, tg["Labeled"])
        count = int(_mat_scalar(lab["Count"], path, "Trajectories.Labeled.Count")) \
            if "Count" in lab else None
        if count == 0 or "Data" not in lab or "Labels" not in lab:
            raise _no_labelled(path, tfields, top)
        labels = lab["Labels"]
        labels = [labels] if isinstance(labels, str) else [str(x) for x in labels]
        if count is not None and count != len(labels):
            raise FileFormatError(path, f"Trajectories.Labeled.Count is {count} but Labels has "
                                        f"{len(labels)} names")
        val = {k: _h5_value(f, g[k]) for k in ("FrameRate", "StartFrame", "Frames", "Timestamp")
               if k in g}
    rate = _mat_scalar(val["FrameRate"], path, "FrameRate")
    start = _mat_scalar(val["StartFrame"], path, "StartFrame") if "StartFrame" in val else 1
    frames = _mat_scalar(val["Frames"], path, "Frames") if "Frames" in val else None
    return _qtm_result(path, labels, lab["Data"], rate, start, val.get("Timestamp"),
                       lab.get("Type"), frames)


def read_qtm_mat(path) -> MarkerData:
    """Read a QTM MATLAB export (v5 or v7.3/HDF5).

    Parameters
    ----------
    path : str or Path
        The ``.mat`` file: one 1x1 struct variable with ``FrameRate``,
        ``StartFrame``, ``Frames``, ``Timestamp`` and ``Trajectories.Labeled``
        (``Count``, ``Labels``, ``Data`` markers x 4 x frames, optional ``Type``),
        reference facts section 5.

    Returns
    -------
    MarkerData
        ``kind='qtm-mat'``; ``residuals_mm`` from the 4th row of ``Data``;
        ``types`` from ``Type`` (markers x frames) when present.

    Raises
    ------
    FileFormatError
        Not a MAT file, not exactly one struct variable, no ``Trajectories``
        or ``FrameRate`` field, no labelled trajectories (only
        ``Unidentified``, or ``Count`` 0: the message lists the fields
        present), or ``Data`` inconsistent with ``Labels`` or ``Frames``.

    Examples
    --------
    >>> import numpy as np, tempfile, os
    >>> m = MarkerData(("a",), np.ones((1, 4, 3)), 100.0)
    >>> p = os.path.join(tempfile.mkdtemp(), "trial.mat")
    >>> _ = write_qtm_mat(m, p)
    >>> read_qtm_mat(p).positions_mm.shape
    (1, 4, 3)
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if _is_hdf5(path):
        return _read_qtm_mat_v73(path)
    return _read_qtm_mat_v5(path)


def mat_variable_name(path) -> str:
    """The struct name QTM gives an export: the file stem, made a valid MATLAB identifier.

    Characters other than letters, digits and ``_`` become ``_``; a name not
    starting with an English letter gets the prefix ``qtm_`` (reference facts,
    section 5); at most 63 characters (MATLAB's limit).

    Examples
    --------
    >>> mat_variable_name("2014-06 walk.mat")
    'qtm_2014_06_walk'
    """
    stem = re.sub(r"[^A-Za-z0-9_]", "_", Path(path).stem)
    if not re.match(r"[A-Za-z]", stem):
        stem = "qtm_" + stem
    return stem[:63]


def write_qtm_mat(markers: MarkerData, path, overwrite: bool = False, version: str = "5") -> Path:
    """Write ``markers`` as a QTM MATLAB export (MATLAB v5), atomically.

    Parameters
    ----------
    markers : MarkerData
    path : str or Path
        Target ``.mat``; the struct is named by :func:`mat_variable_name`.
    overwrite : bool, default False
        Replace an existing file (else FileExistsError).
    version : {'5'}, default '5'
        MAT-file version; v7.3 writing is not supported.

    Returns
    -------
    Path

    Notes
    -----
    Fields: ``File``, ``Timestamp`` (``'YYYY-MM-DD, HH:MM:SS.fff\\t<clock_s>'``),
    ``StartFrame``, ``Frames``, ``FrameRate``, ``Trajectories.Labeled`` with
    ``Count``, ``Labels`` (1 x n cell of char), ``Data`` (n x 4 x frames:
    X, Y, Z mm, residual; NaN where missing; residual 0 where a present
    point has no residual) and ``Type`` (n x frames: 0 missing, 1 measured,
    unless ``markers.types`` already holds such codes). The MAT header's date
    is fixed, so identical input gives identical bytes.
    """
    if str(version) != "5":
        raise ValueError(f"version={version!r}: only '5' (MATLAB v5) can be written")
    path = Path(path)
    pos = np.asarray(markers.positions_mm, dtype=float)
    n, nf = pos.shape[:2]
    missing = np.isnan(pos).any(axis=2)
    res = (np.zeros((n, nf)) if markers.residuals_mm is None
           else np.asarray(markers.residuals_mm, dtype=float).copy())
    res[missing] = np.nan
    res[~missing & np.isnan(res)] = 0.0
    data = np.empty((n, 4, nf))
    data[:, :3, :] = np.transpose(pos, (0, 2, 1))
    data[:, :3, :][np.broadcast_to(missing[:, None, :], (n, 3, nf))] = np.nan
    data[:, 3, :] = res
    types = markers.types
    if types is None or np.asarray(types).shape != (n, nf) or np.asarray(types).dtype.kind not in "biuf":
        types = np.where(missing, 0, 1)
    labels = np.empty((1, n), dtype=object)
    for k, lab in enumerate(markers.labels):
        labels[0, k] = lab
    struct_ = {
        "File": str(markers.path or path.name),
        "Timestamp": (_format_timestamp(markers.timestamp, millis=True)
                      + f"\t{markers.clock_s or 0.0:.8f}"),
        "StartFrame": float(markers.first_frame),
        "Frames": float(nf),
        "FrameRate": float(markers.rate_hz),
        "Trajectories": {"Labeled": {"Count": float(n), "Labels": labels, "Data": data,
                                     "Type": np.asarray(types, dtype=float)}},
    }
    with atomic_path(path, overwrite) as tmp:
        with open(tmp, "wb") as fh:
            scipy.io.savemat(fh, {mat_variable_name(path): struct_}, do_compression=True,
                             oned_as="row")
        fix_mat_header_date(tmp)
    return path


# --------------------------------------------------------------------------
# QTM TSV export
# --------------------------------------------------------------------------

_HEADER_KEY = re.compile(r"^[A-Z][A-Z0-9_]*$")


def _parse_rows(path, rows: list[str], ncol: int, first_line: int) -> np.ndarray:
    """Tab-separated numeric rows -> float array (n_rows, ncol); empty cells -> NaN."""
    if not rows:
        return np.zeros((0, ncol))
    import io

    import pandas as pd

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
                float(c) if c.strip() else None
            except ValueError:
                raise FileFormatError(path, f"line {first_line + k}: {c!r} is not a number") from None
    raise FileFormatError(path, f"lines {first_line}..{first_line + len(rows) - 1}: "
                                "cannot parse the data rows as numbers")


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
        3D (a 6D rigid-body or angle export), no ``FREQUENCY``, no
        ``MARKER_NAMES``, ``NO_OF_MARKERS`` disagreeing with ``MARKER_NAMES``,
        a row with a wrong number of columns or a non-number, or
        ``NO_OF_FRAMES`` disagreeing with the rows.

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
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if "\x00" in text[:4096]:
        raise FileFormatError(path, "binary content: not a QTM TSV export")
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
    if "MARKER_NAMES" not in header:
        raise FileFormatError(path, "no MARKER_NAMES header line: not a 3D marker export")
    names = list(header["MARKER_NAMES"])
    while names and names[-1] == "":
        names.pop()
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
    n_frames_hdr = _int("NO_OF_FRAMES")
    if n_frames_hdr is not None and n_frames_hdr != n_rows:
        raise FileFormatError(path, f"line {header_line['NO_OF_FRAMES']}: NO_OF_FRAMES is "
                                    f"{n_frames_hdr} but the file has {n_rows} data rows "
                                    f"(lines {first_row_line}..{first_row_line + n_rows - 1})")
    first_frame = 1
    if "Frame" in lead and n_rows:
        f0 = values[0, lead.index("Frame")]
        if not np.isfinite(f0) or f0 != int(f0):
            raise FileFormatError(path, f"line {first_row_line}: Frame is {f0}; expected an integer")
        first_frame = int(f0)
    xyz = values[:, n_lead:].reshape(n_rows, m, 3).transpose(1, 0, 2).copy()
    zero = (xyz == 0).all(axis=2)
    xyz[zero] = np.nan
    xyz[np.isnan(xyz).any(axis=2)] = np.nan
    n_cam = _int("NO_OF_CAMERAS")
    return MarkerData(labels=tuple(names), positions_mm=xyz, rate_hz=rate,
                      first_frame=first_frame,
                      timestamp=_parse_timestamp("\t".join(header.get("TIME_STAMP", [""]))),
                      residuals_mm=None, types=types, path=path, kind="qtm-tsv",
                      n_cameras=n_cam, clock_s=_parse_clock("\t".join(header.get("TIME_STAMP", [""]))))


def write_qtm_tsv(markers: MarkerData, path, overwrite: bool = False, layout: str = "new") -> Path:
    """Write ``markers`` as a QTM 3D TSV export, atomically.

    Parameters
    ----------
    markers : MarkerData
    path : str or Path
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
    choice (reference facts, section 5: zeros or empty cells): the real files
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
        f"TIME_STAMP\t{_format_timestamp(markers.timestamp, millis=new)}\t{markers.clock_s or 0.0:.8f}",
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


# --------------------------------------------------------------------------
# C3D
# --------------------------------------------------------------------------

#: C3D processor types this reader supports.
C3D_PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS/SGI"}


def _dec_to_float(raw: bytes | np.ndarray, count: int) -> np.ndarray:
    """DEC (VAX F) 32-bit floats -> float32: swap the 16-bit words, divide by 4."""
    u = np.frombuffer(raw, dtype="<u2", count=2 * count).reshape(-1, 2)[:, ::-1].copy()
    v = u.view("<f4").reshape(-1).astype(np.float64) / 4.0
    exp_zero = (u[:, 1] & 0x7F80) == 0
    v[exp_zero] = 0.0
    return v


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
                        value = b.decode("latin-1").strip()
                    else:
                        w = dims[0]
                        value = [b[k * w:(k + 1) * w].decode("latin-1").strip()
                                 for k in range(count // max(w, 1))]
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
        Not a C3D file (byte 2 not 0x50), an unsupported processor type, an
        inconsistent header, or truncated (fewer bytes than the frames need).
    """
    path = Path(path)
    raw = path.read_bytes()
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
    if not rate > 0:
        raise FileFormatError(path, f"POINT:RATE is {rate}; expected a positive frame rate")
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

    is_float = scale < 0
    word = 4 if is_float else 2
    per_frame = 4 * n_points + analog_per_frame
    start = 512 * (data_start - 1)
    need = start + per_frame * word * n_frames
    if data_start < 2 or need > len(raw):
        have = max(0, (len(raw) - start) // max(per_frame * word, 1))
        raise FileFormatError(path, f"truncated: {n_frames} frames of {per_frame} values from "
                                    f"block {data_start} need {need} bytes; the file has "
                                    f"{len(raw)} ({have} complete frames)")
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
    rw = np.rint(resid_word).astype(np.int64)
    invalid = rw < 0
    res = (rw & 0xFF).astype(float) * abs(scale)
    res[invalid] = np.nan
    xyz[invalid] = np.nan
    return MarkerData(labels=tuple(labels), positions_mm=xyz, rate_hz=rate,
                      first_frame=int(first_frame), residuals_mm=res, path=path, kind="c3d")


# --------------------------------------------------------------------------
# dispatch
# --------------------------------------------------------------------------

def marker_file_kind(path) -> str | None:
    """``'qtm-mat'``, ``'qtm-tsv'``, ``'c3d'`` by content and extension, or None.

    A ``.mat`` file is reported as ``'qtm-mat'`` only by its extension and
    MATLAB signature; :func:`read_qtm_mat` checks the struct.
    """
    path = Path(path)
    with open(path, "rb") as fh:
        head = fh.read(1024)
    ext = path.suffix.lower()
    if head.startswith(b"MATLAB") or (ext == ".mat" and head[:8] == b"\x89HDF\r\n\x1a\n"):
        return "qtm-mat"
    if ext == ".c3d":
        return "c3d"
    if len(head) >= 2 and head[1] == 0x50 and head[0] >= 2:
        with open(path, "rb") as fh:
            fh.seek(512 * (head[0] - 1) + 3)
            proc = fh.read(1)
        if proc and proc[0] in C3D_PROCESSORS:
            return "c3d"
    if (ext in (".tsv", ".txt") or head.startswith(b"NO_OF_FRAMES")) and b"\x00" not in head:
        return "qtm-tsv"
    return None


def read_markers(path) -> MarkerData:
    """Read any supported marker file: QTM ``.mat`` (v5 or v7.3), QTM ``.tsv``/``.txt``, ``.c3d``.

    Raises
    ------
    FileFormatError
        For any other file, listing the supported kinds; or from the reader.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    kind = marker_file_kind(path)
    if kind == "qtm-mat":
        return read_qtm_mat(path)
    if kind == "qtm-tsv":
        return read_qtm_tsv(path)
    if kind == "c3d":
        return read_c3d(path)
    raise FileFormatError(path, "not a supported marker file; supported: QTM MAT export "
                                "(.mat, v5 or v7.3), QTM TSV export (.tsv/.txt), C3D (.c3d)")
