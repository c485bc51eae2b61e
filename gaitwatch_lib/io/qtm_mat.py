"""QTM MATLAB export (``.mat``, MATLAB v5 or v7.3/HDF5): read and write.

The layout QTM writes (manual section 5.1; ``docs/qualisys.md``, "QTM MATLAB export"): one
1x1 struct variable, named after the file (:func:`mat_variable_name`), with
the fields

- ``FrameRate`` (Hz, one number; required),
- ``StartFrame`` (1-based number of the first frame; 1 when absent),
- ``Frames`` (number of frames; when present it must equal ``Data``'s),
- ``Timestamp`` (``'YYYY-MM-DD, HH:MM:SS.fff<TAB><clock s>'``, see
  :func:`gaitwatch_lib.io.markers.parse_qtm_timestamp`),
- ``File`` (the capture's file name; not read),
- ``Trajectories.Labeled`` (required) with ``Count`` (when present it must
  equal the number of ``Labels``), ``Labels`` (cell of char, one per
  marker), ``Data`` (markers x 4 x frames: X, Y, Z in mm, residual) and
  optional ``Type`` (markers x frames, :data:`~gaitwatch_lib.io.markers.QTM_TYPE_CODES`).

:func:`read_qtm_mat` checks each of these and refuses anything else with a
:class:`~gaitwatch_lib.errors.FileFormatError` naming the file and the field:
not a regular file, not a MAT file, not exactly one struct variable, no
``FrameRate`` or ``Trajectories``, no labelled trajectories (only
``Unidentified``, or ``Count`` 0), a ``FrameRate`` that is no frame rate of
1..100000 Hz (NaN, inf, text), a ``StartFrame``/``Frames``/``Count`` that is
no whole number, ``Count`` or ``Frames`` disagreeing with ``Labels`` or
``Data``, a repeated or empty label, complex ``Data`` or an infinite
coordinate (NaN marks a missing marker). Version 5
files are read with :func:`scipy.io.loadmat`, version 7.3 (HDF5, as QTM
writes large captures) with :mod:`h5py`. :func:`write_qtm_mat` writes v5;
its output is byte-identical for identical input (the MAT header's date is
fixed).

Examples
--------
>>> import numpy as np, tempfile, os
>>> from gaitwatch_lib.io.markers import MarkerData
>>> p = os.path.join(tempfile.mkdtemp(), "walk.mat")
>>> _ = write_qtm_mat(MarkerData(("knee",), np.full((1, 3, 3), 4.0), 100.0), p)
>>> m = read_qtm_mat(p)
>>> m.kind, m.n_frames, float(m.marker("knee")[0, 2])
('qtm-mat', 3, 4.0)
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import h5py
import numpy as np
import scipy.io

from gaitwatch_lib.atomic import atomic_path
from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.files import regular_file
from gaitwatch_lib.io.markers import (MarkerData, check_coordinates, check_frame_rate, check_labels,
    format_qtm_timestamp, parse_qtm_clock, parse_qtm_timestamp)
from gaitwatch_lib.io.recording import fix_mat_header_date, load_mat_variables


# --------------------------------------------------------------------------
# field values (v5 and v7.3), MATLAB v5 (scipy)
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
    if a.size != 1 or a.dtype.kind not in "iuf":
        raise FileFormatError(path, f"{name} is {a!r}; expected one number")
    return float(a.reshape(-1)[0])


def _mat_whole(value, path, name, minimum: int = 0) -> int:
    """One whole number >= ``minimum`` (a frame number or count); FileFormatError otherwise."""
    v = _mat_scalar(value, path, name)
    if not (math.isfinite(v) and v.is_integer() and v >= minimum):
        raise FileFormatError(path, f"{name} is {v!r}; expected a whole number >= {minimum}")
    return int(v)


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


def _qtm_result(path, labels, data, rate, start_frame, stamp, types, n_frames_field):
    labels = check_labels(path, labels, "Trajectories.Labeled.Labels")
    rate = check_frame_rate(path, "FrameRate", rate)
    data = np.asarray(data)
    if data.dtype.kind not in "iuf":
        raise FileFormatError(path, f"Trajectories.Labeled.Data is of type {data.dtype} "
                                    f"({'complex' if data.dtype.kind == 'c' else 'not real numbers'}); "
                                    "expected real numbers (mm)")
    data = data.astype(float)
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
    check_coordinates(path, pos, labels, "Trajectories.Labeled.Data", int(start_frame))
    res = data[:, 3, :].copy() if data.shape[1] >= 4 else None
    if types is not None:
        types = np.asarray(types)
        if types.ndim == 1 and n == 1:
            types = types[None]
        if types.ndim == 2 and types.shape == (data.shape[2], n) and n != data.shape[2]:
            types = types.T
    return MarkerData(labels=tuple(labels), positions_mm=pos, rate_hz=rate,
                      first_frame=int(start_frame), timestamp=parse_qtm_timestamp(stamp),
                      clock_s=parse_qtm_clock(stamp),
                      residuals_mm=res, types=types, path=path, kind="qtm-mat")


def _no_labelled(path, traj_fields, top_fields):
    return FileFormatError(
        path, "QTM MAT export has no labelled trajectories (Trajectories.Labeled absent or "
              f"Count 0); Trajectories fields present: {list(traj_fields) or 'none'}; "
              f"struct fields present: {list(top_fields)}")


def _read_qtm_mat_v5(path: Path) -> MarkerData:
    variables = load_mat_variables(path)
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
    count = _mat_whole(lab.get("Count"), path, "Trajectories.Labeled.Count") if "Count" in lab else None
    if count == 0 or "Data" not in lab or "Labels" not in lab:
        raise _no_labelled(path, t.names, s.names)
    labels = _v5_cell_strings(lab.get("Labels"))
    if count is not None and count != len(labels):
        raise FileFormatError(path, f"Trajectories.Labeled.Count is {count} but Labels has "
                                    f"{len(labels)} names")
    rate = _mat_scalar(s.get("FrameRate"), path, "FrameRate")
    start = _mat_whole(s.get("StartFrame"), path, "StartFrame") if "StartFrame" in s else 1
    frames = _mat_whole(s.get("Frames"), path, "Frames") if "Frames" in s else None
    stamp = _mat_string(s.get("Timestamp")) if "Timestamp" in s else None
    types = np.asarray(lab.get("Type")) if "Type" in lab else None
    return _qtm_result(path, labels, lab.get("Data"), rate, start, stamp, types, frames)


# ---- MATLAB v7.3 (HDF5) ---------------------------------------------------

def _h5_class(obj) -> str:
    c = obj.attrs.get("MATLAB_class", b"")
    return c.decode() if isinstance(c, bytes) else str(c)


def _h5_value(f, obj):
    """A MATLAB v7.3 object as Python: dict (struct), list (cell), str (char), ndarray."""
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
        count = _mat_whole(lab["Count"], path, "Trajectories.Labeled.Count") if "Count" in lab else None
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
    start = _mat_whole(val["StartFrame"], path, "StartFrame") if "StartFrame" in val else 1
    frames = _mat_whole(val["Frames"], path, "Frames") if "Frames" in val else None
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
        docs/qualisys.md, "QTM MATLAB export".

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
    path = regular_file(path)
    if _is_hdf5(path):
        return _read_qtm_mat_v73(path)
    return _read_qtm_mat_v5(path)


def mat_variable_name(path) -> str:
    """The struct name QTM gives an export: the file stem, made a valid MATLAB identifier.

    Characters other than letters, digits and ``_`` become ``_``; a name not
    starting with an English letter gets the prefix ``qtm_`` (docs/qualisys.md,
    "QTM MATLAB export"); at most 63 characters (MATLAB's limit).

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
        The trajectories (mm, shape (n_markers, n_frames, 3)), written as they are.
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
        "Timestamp": (format_qtm_timestamp(markers.timestamp, millis=True)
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
