"""Checks of array and number arguments, shared by every estimator.

One place for the library's argument validation, so that every function
refuses bad input with the same kind of message: the argument's name, the
value (or shape) received and what is allowed, as ``scipy.signal`` does.
Every check takes ``(name, value, ...)`` in that order and returns the
validated value (a float, or a C-contiguous float64 array).

Examples
--------
>>> from gaitwatch_lib import _checks
>>> _checks.sampling_rate("fs_hz", 200)
200.0
>>> _checks.array_n3("gyro_rps", [[0.0, 0.0, 1.0]]).shape
(1, 3)
>>> _checks.positive("window_s", -1.0)
Traceback (most recent call last):
...
ValueError: window_s must be a finite positive number, got -1.0
"""

from __future__ import annotations

import dataclasses
import math
import reprlib

import numpy as np


def _as_float(name: str, value, what: str) -> float:
    """``float(value)``; ValueError for what is not a number.

    Strings and bytes (``"2.0"``) and booleans (``True``, ``np.True_``) are
    refused although ``float`` would convert them: a number given as text
    must be converted by whoever read it (a file reader, a command line),
    and a boolean is not a quantity.
    """
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None
    return v


def positive(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is finite and > 0."""
    v = _as_float(name, value, "a finite positive number")
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return v


def nonnegative(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is finite and >= 0."""
    v = _as_float(name, value, "a finite number >= 0")
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def finite(name: str, value) -> float:
    """``value`` as a float; ValueError unless it is finite."""
    v = _as_float(name, value, "a finite number")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def sampling_rate(name: str, value) -> float:
    """A sampling rate in Hz as a float; ValueError unless finite and > 0.

    Examples
    --------
    >>> from gaitwatch_lib import _checks
    >>> _checks.sampling_rate("rate_hz", 100)
    100.0
    >>> _checks.sampling_rate("fs_hz", 0.0)
    Traceback (most recent call last):
    ...
    ValueError: fs_hz must be a positive finite sampling rate in Hz, got 0.0
    """
    v = _as_float(name, value, "a positive finite sampling rate in Hz")
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite sampling rate in Hz, got {value!r}")
    return v


def integer(name: str, value, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int; ValueError unless it is a whole number within ``[minimum, maximum]``.

    An integral float (``256.0``) is accepted, a fractional one (``2.5``),
    a string or a boolean is not. ``minimum`` and ``maximum`` are inclusive;
    None leaves that side open.

    Examples
    --------
    >>> from gaitwatch_lib import _checks
    >>> _checks.integer("step", 3.0, minimum=1)
    3
    >>> _checks.integer("step", 0, minimum=1)
    Traceback (most recent call last):
    ...
    ValueError: step must be an integer >= 1, got 0
    >>> _checks.integer("frame_samples", 600, 2, 512)
    Traceback (most recent call last):
    ...
    ValueError: frame_samples must be an integer in 2 ... 512, got 600
    """
    if minimum is not None and maximum is not None:
        what = f"an integer in {minimum} ... {maximum}"
    elif minimum is not None:
        what = f"an integer >= {minimum}"
    elif maximum is not None:
        what = f"an integer <= {maximum}"
    else:
        what = "an integer"
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        i = int(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None
    if i != value or (minimum is not None and i < minimum) or (maximum is not None and i > maximum):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return i


def nonnegative_per_axis(name: str, value, m: int) -> np.ndarray:
    """One number, or one per axis, as a float64 array of shape (m,); ValueError unless all finite and >= 0.

    For per-axis tolerances: a scalar is repeated on every axis.

    Examples
    --------
    >>> from gaitwatch_lib import _checks
    >>> print(_checks.nonnegative_per_axis("tolerance", 30, 3))
    [30. 30. 30.]
    >>> _checks.nonnegative_per_axis("tolerance", [1.0, -1.0], 2)
    Traceback (most recent call last):
    ...
    ValueError: tolerance must be finite values >= 0 (one, or one per axis: 2), got [1.0, -1.0]
    """
    what = f"finite values >= 0 (one, or one per axis: {m})"
    a = np.asarray(value)
    if a.dtype.kind not in "iuf" or a.ndim > 1 or a.size not in (1, m):
        raise ValueError(f"{name} must be {what}, got {reprlib.repr(value)}")
    a = np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), (m,)))
    if not np.all(np.isfinite(a)) or not np.all(a >= 0):
        raise ValueError(f"{name} must be {what}, got {reprlib.repr(value)}")
    return a


def array_1d(name: str, x, min_samples: int = 0) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n,), n >= ``min_samples``."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional (n,), got shape {a.shape}")
    if a.shape[0] < min_samples:
        raise ValueError(f"{name} has {a.shape[0]} sample(s); at least {min_samples} are needed")
    return a


def array_nm(name: str, x, min_samples: int = 0) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n, m), n >= ``min_samples``; (n,) becomes (n, 1).

    For a signal of one or more axes (columns), any number of them.

    Examples
    --------
    >>> from gaitwatch_lib import _checks
    >>> _checks.array_nm("signal", [1.0, 2.0]).shape
    (2, 1)
    >>> _checks.array_nm("signal", [[[1.0]]])
    Traceback (most recent call last):
    ...
    ValueError: signal must have shape (n,) or (n, m), got shape (1, 1, 1)
    """
    a = np.asarray(x, dtype=np.float64)  # not ascontiguousarray yet: it would make a scalar (1,)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (n,) or (n, m), got shape {a.shape}")
    if a.shape[0] < min_samples:
        raise ValueError(f"{name} has {a.shape[0]} sample(s); at least {min_samples} are needed")
    return np.ascontiguousarray(a)


def array_nk(name: str, x, k: int, columns: str = "") -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n, k); ``columns`` names them in the message."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != k:
        cols = f" (columns {columns})" if columns else ""
        raise ValueError(f"{name} must have shape (n, {k}){cols}, got shape {a.shape}")
    return a


def array_n3(name: str, x) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n, 3) (columns x, y, z)."""
    return array_nk(name, x, 3)


def array_shape(name: str, x, shape: tuple) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of exactly ``shape`` (e.g. (n, 3, 3), one matrix per sample).

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib import _checks
    >>> _checks.array_shape("rigid_body", np.zeros((4, 3, 3)), (4, 3, 3)).shape
    (4, 3, 3)
    >>> _checks.array_shape("rigid_body", np.zeros((4, 3)), (4, 3, 3))
    Traceback (most recent call last):
    ...
    ValueError: rigid_body must have shape (4, 3, 3), got shape (4, 3)
    """
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got shape {a.shape}")
    return a


def same_length(**arrays) -> int:
    """The common length of the arrays given by name; ValueError naming them if they differ."""
    lengths = {name: len(a) for name, a in arrays.items() if a is not None}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{name} has {n}" for name, n in lengths.items())
        raise ValueError(f"lengths must match: {desc} samples")
    return next(iter(lengths.values()), 0)


def bool_mask(name: str, x, shape: tuple) -> np.ndarray:
    """``x`` as a C-contiguous boolean array of exactly ``shape``."""
    m = np.ascontiguousarray(x)
    if m.dtype != np.bool_:
        raise ValueError(f"{name} must be a boolean array, got dtype {m.dtype}")
    if m.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {m.shape}")
    return m


def instance(name: str, value, cls: type):
    """``value`` itself if it is a ``cls`` (e.g. a parameter dataclass); ValueError otherwise.

    ValueError, not TypeError, like every check here, so that a caller
    catches one exception type; the message names the argument, the class
    wanted and the type and value received.
    """
    if not isinstance(value, cls):
        raise ValueError(f"{name} must be a {cls.__name__}, got {type(value).__name__} {reprlib.repr(value)}")
    return value


def min_samples(name: str, x, min_samples: int):
    """``x`` itself if it has at least ``min_samples`` rows (samples); ValueError otherwise.

    For arrays whose shape another check has already fixed (e.g. :func:`array_n3`);
    :func:`array_1d` takes ``min_samples`` itself.
    """
    n = len(x)
    if n < min_samples:
        raise ValueError(f"{name} has {n} sample(s); at least {min_samples} are needed")
    return x


def store_checked(params, check, *names) -> None:
    """Replace fields of the frozen dataclass ``params`` by ``check(name, value)`` (from its ``__post_init__``).

    The one way a ``...Params`` class validates its fields and keeps the
    checked values (ints become floats, a bad value is refused when the
    object is made). ``check`` is one of this module's checks; the name in
    its message is ``ClassName.field``; no ``names``: every field.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class P:
    ...     tau_s: float
    ...     def __post_init__(self):
    ...         store_checked(self, positive)
    >>> P(2).tau_s
    2.0
    >>> P(0)
    Traceback (most recent call last):
    ...
    ValueError: P.tau_s must be a finite positive number, got 0
    """
    for name in names or [f.name for f in dataclasses.fields(params)]:
        object.__setattr__(params, name, check(f"{type(params).__name__}.{name}", getattr(params, name)))
