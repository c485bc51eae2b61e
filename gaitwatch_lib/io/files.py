"""Opening input files safely: only regular files, of a bounded size.

Every reader of the library (:mod:`gaitwatch_lib.io`, the study manifest,
the device profile) checks its path here before it opens it, so that no
input can block or exhaust the memory: a FIFO would block the first
``read`` until something writes to it, ``/dev/zero`` and ``/dev/urandom``
never end, and a directory cannot be read at all. They are refused at once,
by :func:`os.stat` (which does not open the file), with a
:class:`~gaitwatch_lib.errors.FileFormatError` naming the path and what it
is. A regular file larger than :data:`MAX_INPUT_BYTES` is refused too.

Examples
--------
>>> from gaitwatch_lib.errors import FileFormatError
>>> try:
...     regular_file("/dev/zero")
... except FileFormatError as exc:
...     print(exc)
/dev/zero: is a character device, not a regular file: only regular files are read
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from gaitwatch_lib.errors import FileFormatError

#: Largest input file read (bytes): 2 GiB, several times the longest recording a study holds
#: (a GaitWatch day at 400 Hz is 23 channels x 2 bytes x 400 Hz x 86400 s = 1.6 GB).
MAX_INPUT_BYTES = 2 * 1024 ** 3

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def regular_file(path, max_bytes: int = MAX_INPUT_BYTES) -> Path:
    """``path`` as a Path if it is a regular file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path : str or Path
        The input file (a symbolic link is followed).
    max_bytes : int, default :data:`MAX_INPUT_BYTES`
        Largest size accepted, bytes.

    Returns
    -------
    Path

    Raises
    ------
    FileNotFoundError
        Nothing at ``path`` (the message names it).
    FileFormatError
        A directory, FIFO, device or socket, a file larger than
        ``max_bytes``, or a path that cannot be examined (permissions).

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> try:
    ...     regular_file(d)
    ... except FileFormatError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    is a directory, not a regular file: only regular files are read
    """
    path = Path(path)
    _size(path, max_bytes)
    return path


def _size(path: Path, max_bytes: int) -> int:
    """The size of the regular file ``path`` (see :func:`regular_file`), bytes."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except OSError as exc:
        raise FileFormatError(path, f"cannot be examined ({exc.strerror or exc})") from None
    for test, what in _KINDS:
        if test(st.st_mode):
            raise FileFormatError(path, f"is {what}, not a regular file: only regular files are read")
    if not stat.S_ISREG(st.st_mode):
        raise FileFormatError(path, "is not a regular file: only regular files are read")
    if st.st_size > max_bytes:
        raise FileFormatError(path, f"is {st.st_size} bytes; the largest input read is {max_bytes} bytes")
    return st.st_size


def read_bytes(path, max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path`` (:func:`regular_file`), at most ``max_bytes`` of them.

    Parameters
    ----------
    path : str or Path
    max_bytes : int, default :data:`MAX_INPUT_BYTES`

    Returns
    -------
    bytes

    Raises
    ------
    FileNotFoundError, FileFormatError
        As :func:`regular_file`; FileFormatError too when the file cannot be
        read (permissions) or grew while it was read. At most the size the
        file had when it was examined is read.

    Examples
    --------
    >>> import tempfile, os
    >>> p = os.path.join(tempfile.mkdtemp(), "a.bin")
    >>> _ = open(p, "wb").write(b"GaitWatch")
    >>> read_bytes(p)
    b'GaitWatch'
    """
    path = Path(path)
    size = _size(path, max_bytes)
    try:
        with open(path, "rb") as fh:
            raw = fh.read(size + 1)  # not read(max_bytes + 1): that would reserve max_bytes of memory
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror or exc})") from None
    if len(raw) > size:
        raise FileFormatError(path, f"grew while it was read (more than the {size} bytes it had): a file "
                                    "still being written?")
    return raw


def read_head(path, n_bytes: int) -> bytes:
    """The first ``n_bytes`` bytes of the regular file ``path`` (fewer if it is shorter).

    Raises
    ------
    FileNotFoundError, FileFormatError
        As :func:`regular_file` and :func:`read_bytes`.
    """
    path = regular_file(path)
    try:
        with open(path, "rb") as fh:
            return fh.read(n_bytes)
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror or exc})") from None
