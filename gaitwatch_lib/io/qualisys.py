"""Qualisys marker files, any format: the front door (manual section 5.1).

:func:`read_markers` reads a QTM MATLAB export, a QTM TSV export or a C3D
file, choosing the reader by the file's content (:func:`marker_file_kind`),
and returns one :class:`~gaitwatch_lib.io.markers.MarkerData`: labelled
marker trajectories in mm in the capture volume's frame (Z up, see
:mod:`gaitwatch_lib.conventions`), shape ``(n_markers, n_frames, 3)``, NaN
where a marker is missing. The formats, the fields each reader checks and
the writers are in their own modules (the layouts are described in
``docs/qualisys.md``):

- ``'qtm-mat'``: :mod:`gaitwatch_lib.io.qtm_mat` (``.mat``, MATLAB v5 or
  v7.3/HDF5; one struct with ``FrameRate`` and ``Trajectories.Labeled``),
- ``'qtm-tsv'``: :mod:`gaitwatch_lib.io.qtm_tsv` (``.tsv``/``.txt``, older
  and newer layout; header lines ``NO_OF_FRAMES``, ``FREQUENCY``,
  ``MARKER_NAMES`` ...),
- ``'c3d'``: :mod:`gaitwatch_lib.io.c3d` (byte 2 is 0x50, processor type
  84, 85 or 86).

Examples
--------
>>> import numpy as np, tempfile, os
>>> from gaitwatch_lib.io.markers import MarkerData
>>> from gaitwatch_lib.io.qtm_tsv import write_qtm_tsv
>>> p = os.path.join(tempfile.mkdtemp(), "walk.txt")
>>> _ = write_qtm_tsv(MarkerData(("knee",), np.full((1, 3, 3), 4.0), 100.0), p)
>>> marker_file_kind(p), read_markers(p).n_frames
('qtm-tsv', 3)
"""

from __future__ import annotations

from pathlib import Path

from gaitwatch_lib.errors import FileFormatError
from gaitwatch_lib.io.c3d import C3D_PROCESSORS, read_c3d
from gaitwatch_lib.io.files import read_head, regular_file
from gaitwatch_lib.io.markers import MarkerData
from gaitwatch_lib.io.qtm_mat import read_qtm_mat
from gaitwatch_lib.io.qtm_tsv import read_qtm_tsv


def marker_file_kind(path) -> str | None:
    """The kind of marker file ``path`` is, by its first 1024 bytes and its extension.

    Parameters
    ----------
    path : str or Path
        An existing file.

    Returns
    -------
    str or None
        ``'qtm-mat'``: the MATLAB text header (v5 or v7.3), or the HDF5
        signature at byte 0 of a ``.mat``; ``'c3d'``: a ``.c3d``, or byte 2
        0x50 with a processor type of :data:`~gaitwatch_lib.io.c3d.C3D_PROCESSORS`
        at the parameter block that byte 1 names; ``'qtm-tsv'``: a ``.tsv``
        or ``.txt``, or text starting with ``NO_OF_FRAMES`` (after a UTF-8
        byte-order mark, if any), without NUL bytes, or a ``.tsv``/``.txt``
        in UTF-16 (which the reader refuses, saying so); None otherwise.

    Raises
    ------
    FileNotFoundError, FileFormatError
        No such file; not a regular file (:func:`~gaitwatch_lib.io.files.regular_file`).

    Notes
    -----
    Only the signature is looked at: the reader
    (:func:`~gaitwatch_lib.io.qtm_mat.read_qtm_mat`,
    :func:`~gaitwatch_lib.io.qtm_tsv.read_qtm_tsv`,
    :func:`~gaitwatch_lib.io.c3d.read_c3d`) checks the content.
    """
    path = Path(path)
    head = read_head(path, 1024)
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
    text = head[3:] if head.startswith(b"\xef\xbb\xbf") else head  # a UTF-8 byte-order mark
    if (ext in (".tsv", ".txt") or text.startswith(b"NO_OF_FRAMES")) and b"\x00" not in head:
        return "qtm-tsv"
    if ext in (".tsv", ".txt") and head[:2] in (b"\xff\xfe", b"\xfe\xff"):
        return "qtm-tsv"  # UTF-16 text: the reader says so
    return None


def read_markers(path) -> MarkerData:
    """Read any supported marker file: QTM ``.mat`` (v5 or v7.3), QTM ``.tsv``/``.txt``, ``.c3d``.

    Parameters
    ----------
    path : str or Path
        The marker file; its kind is :func:`marker_file_kind`.

    Returns
    -------
    MarkerData
        From the reader of that kind, ``kind`` one of
        :data:`~gaitwatch_lib.io.markers.MARKER_KINDS`.

    Raises
    ------
    FileNotFoundError
        No such file.
    FileFormatError
        For what is not a regular file (a directory, FIFO or device, refused
        before it is opened), for any other file, listing the supported
        kinds; or from the reader.
    """
    path = regular_file(path)
    kind = marker_file_kind(path)
    if kind == "qtm-mat":
        return read_qtm_mat(path)
    if kind == "qtm-tsv":
        return read_qtm_tsv(path)
    if kind == "c3d":
        return read_c3d(path)
    raise FileFormatError(path, "not a supported marker file; supported: QTM MAT export "
                                "(.mat, v5 or v7.3), QTM TSV export (.tsv/.txt), C3D (.c3d)")
