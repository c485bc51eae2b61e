"""Checks of array and number arguments, shared by every estimator.

One place for the library's argument validation, so that every function
refuses bad input with the same kind of message: the argument's name, the
value (or shape) received and what is allowed, as ``scipy.signal`` does.
Every check takes ``(name, value, ...)`` in that order and returns the
validated value (a float, or a C-contiguous float64 array).

Examples
--------
>>> from gaitwatch_lib import _checks
>>> _checks.sampling_rate(200)
200.0
>>> _checks.array_n3("gyro_rps", [[0.0, 0.0, 1.0]]).shape
(1, 3)
>>> _checks.positive("window_s", -1.0)
Traceback (most recent call last):
...
ValueError: window_s must be a finite positive number, got -1.0
"""

from __future__ import annotations

import math
import reprlib

import numpy as np


def _as_float(name: str, value, what: str) -> float:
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


def sampling_rate(fs_hz, name: str = "fs_hz") -> float:
    """A sampling rate in Hz as a float; ValueError unless finite and > 0."""
    v = _as_float(name, fs_hz, "a positive finite sampling rate in Hz")
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite sampling rate in Hz, got {fs_hz!r}")
    return v


def array_1d(name: str, x, min_samples: int = 0) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n,), n >= ``min_samples``."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional (n,), got shape {a.shape}")
    if a.shape[0] < min_samples:
        raise ValueError(f"{name} has {a.shape[0]} sample(s); at least {min_samples} are needed")
    return a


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
