"""Input handling common to the quaternion filters (rows to skip, saturation, start quaternion).

The argument checks themselves are those of :mod:`gaitwatch_lib._checks`;
this module adds what is specific to the quaternion filters (see the package
docstring): a gyro row with a NaN is zero rate, an accelerometer row with a
NaN, all zero or flagged in ``saturated`` is not used, and the kernels get
copies with those rows zeroed only when that changes something (they never
write to their inputs).

Examples
--------
>>> import numpy as np
>>> gyr, acc, fs, mag, gyr_ok, acc_ok, mag_ok = prepare(
...     np.zeros((3, 3)), [[0, 0, 1.0], [np.nan, 0, 1], [0, 0, 0]], 100)
>>> print(acc_ok.tolist(), acc[1].tolist())
[True, False, False] [0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math

import numba
import numpy as np

from gaitwatch_lib import _checks

#: Samples a filter needs: one to start from, one to propagate.
MIN_SAMPLES = 2


def valid_rows(x):
    """Rows of ``x`` (n, 3) that are finite and not all zero, as a boolean (n,)."""
    return np.isfinite(x).all(axis=1) & (np.abs(x).sum(axis=1) > 0.0)


def saturation_mask(saturated, n):
    """``saturated`` as a C-contiguous boolean (n,); ValueError naming it if its shape differs."""
    sat = np.asarray(saturated)
    if sat.shape != (n,):
        raise ValueError(f"saturated must be a boolean mask of shape ({n},), got shape {sat.shape}")
    return np.ascontiguousarray(sat.astype(bool))


def unit_quaternion_arg(name, q):
    """``q`` (4,) divided by its norm; ValueError naming it unless finite and non-zero."""
    a = np.asarray(q, dtype=float)
    if a.shape != (4,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
        raise ValueError(f"{name} must be a finite non-zero quaternion of shape (4,), got {q!r}")
    return a / np.linalg.norm(a)


def magnetometer(mag, **reference):
    """``mag`` (n, 3) with its invalid rows zeroed, and their mask (n,).

    ``reference``: one array by name (``gyro_rps=...``) whose length ``mag`` must have.
    """
    mag = _checks.array_n3("mag", mag)
    _checks.same_length(**reference, mag=mag)
    mag_ok = valid_rows(mag)
    return np.ascontiguousarray(np.where(mag_ok[:, None], mag, 0.0)), mag_ok


@numba.njit(cache=True)
def _pos_zero(v):
    return v == 0.0 and math.copysign(1.0, v) > 0.0


@numba.njit(cache=True)
def _k_masks(gyr, acc, sat, use_sat, gyr_ok, acc_ok):
    """Validity masks: a gyro row is valid when finite, an acc row when finite, not all zero
    and (``use_sat``) not flagged in ``sat``. Returns whether zeroing the invalid rows would
    change ``gyr``, ``acc`` (an invalid row other than +0.0 on every axis)."""
    change_g = False
    change_a = False
    for k in range(gyr.shape[0]):
        g0, g1, g2 = gyr[k, 0], gyr[k, 1], gyr[k, 2]
        ok = math.isfinite(g0) and math.isfinite(g1) and math.isfinite(g2)
        gyr_ok[k] = ok
        if not ok:
            change_g = True
        a0, a1, a2 = acc[k, 0], acc[k, 1], acc[k, 2]
        ok = (math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2)
              and (a0 != 0.0 or a1 != 0.0 or a2 != 0.0))
        if use_sat and sat[k]:
            ok = False
        acc_ok[k] = ok
        if not ok and not (_pos_zero(a0) and _pos_zero(a1) and _pos_zero(a2)):
            change_a = True
    return change_g, change_a


@numba.njit(cache=True)
def _k_zero_invalid(x, ok, out):
    """``out = np.where(ok[:, None], x, 0.0)`` for x (n, 3)."""
    for k in range(x.shape[0]):
        if ok[k]:
            out[k, 0], out[k, 1], out[k, 2] = x[k, 0], x[k, 1], x[k, 2]
        else:
            out[k, 0], out[k, 1], out[k, 2] = 0.0, 0.0, 0.0


def prepare(gyro_rps, acc_g, fs_hz, mag=None, saturated=None):
    """Validate the inputs of a filter; return them with the unusable rows zeroed, and masks.

    Parameters
    ----------
    gyro_rps, acc_g : array_like, shape (n, 3)
        Rate (rad/s) and gravity-positive accelerometer (g), n >= 2.
    fs_hz : float
        Sampling rate in Hz (> 0).
    mag : array_like, shape (n, 3), optional
        Magnetometer, any unit.
    saturated : array_like of bool, shape (n,), optional
        True where the accelerometer must not be used.

    Returns
    -------
    tuple
        ``(gyr, acc, fs, mag, gyr_ok, acc_ok, mag_ok)``: C-contiguous float arrays with the
        invalid rows zeroed, ``fs`` a float, the boolean (n,) masks of the valid rows
        (``mag`` and ``mag_ok`` None without a magnetometer).
    """
    gyr = _checks.array_n3("gyro_rps", gyro_rps)
    acc = _checks.array_n3("acc_g", acc_g)
    n = _checks.same_length(gyro_rps=gyr, acc_g=acc)
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    if n < MIN_SAMPLES:
        raise ValueError(f"gyro_rps has {n} sample(s): at least {MIN_SAMPLES} samples are needed")
    if saturated is not None:
        sat = saturation_mask(saturated, n)
    else:
        sat = np.zeros(1, dtype=bool)
    # the masks isfinite(gyr).all(1) and valid_rows(acc) & ~saturated in one numba pass;
    # the invalid rows are zeroed in a copy, made only when that changes something (the
    # kernels never write to their inputs)
    gyr_ok, acc_ok = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    change_g, change_a = _k_masks(gyr, acc, sat, saturated is not None, gyr_ok, acc_ok)
    if change_g:
        gyr_c = np.empty((n, 3))
        _k_zero_invalid(gyr, gyr_ok, gyr_c)
        gyr = gyr_c
    if change_a:
        acc_c = np.empty((n, 3))
        _k_zero_invalid(acc, acc_ok, acc_c)
        acc = acc_c
    mag_ok = None
    if mag is not None:
        mag, mag_ok = magnetometer(mag, gyro_rps=gyr)
    return (np.ascontiguousarray(gyr), np.ascontiguousarray(acc), fs, mag,
            np.ascontiguousarray(gyr_ok), np.ascontiguousarray(acc_ok), mag_ok)


# ---------------------------------------------------------------------------
# the parameter dataclasses' checks (in their __post_init__)
# ---------------------------------------------------------------------------

def positive_integer(name, value) -> int:
    """``value`` as an int; ValueError unless it is an integer >= 1."""
    try:
        ok = int(value) == value and value >= 1
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def propagation_method(name, value) -> str:
    """``value`` if it is ``'exact'`` or ``'euler'``; ValueError otherwise."""
    if value not in ("exact", "euler"):
        raise ValueError(f"{name} must be 'exact' or 'euler', got {value!r}")
    return value
