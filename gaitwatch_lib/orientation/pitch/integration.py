"""Angle from angular rate by trapezoidal integration (manual section 4.1.1).

Angles and rates follow :mod:`gaitwatch_lib.conventions` (degrees, deg/s,
right-hand rule about the gyro axis).
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib import _checks


def integrate_trapezoid(rate_dps, fs_hz, initial_deg=0.0):
    """Integrate an angular rate with the trapezoidal rule (manual eq. 4.1/4.2).

    Parameters
    ----------
    rate_dps : array_like, shape (n,)
        Angular rate in deg/s, uniformly sampled (see
        :mod:`gaitwatch_lib.conventions` for the sign).
    fs_hz : float
        Sampling rate in Hz, > 0.
    initial_deg : float, default 0.0
        Angle at the first sample, :math:`\\alpha_0` (degrees).

    Returns
    -------
    ndarray, shape (n,)
        Angle in degrees; ``out[0] == initial_deg``.

    Raises
    ------
    ValueError
        If ``rate_dps`` is not one-dimensional, ``fs_hz`` is not a finite
        positive number or ``initial_deg`` is not finite.

    Notes
    -----
    .. math:: \\alpha(n) = \\alpha(n-1) + \\frac{T}{2}[\\omega(n) + \\omega(n-1)],
              \\quad \\alpha(0) = \\alpha_0

    with :math:`T = 1/f_s`. NaN handling: a trapezoid with a NaN end point
    contributes nothing (the angle is held across a dropout, i.e. the rate
    is taken as zero over it), so one missing sample does not make every
    later angle NaN; the result is NaN-free whenever ``initial_deg`` is
    finite. Interpolate the rate first if a dropout is known to hide motion.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid
    >>> print(round(float(integrate_trapezoid(np.full(101, 10.0), 100.0)[-1]), 6))
    10.0
    """
    w = _checks.array_1d("rate_dps", rate_dps)
    fs = _checks.sampling_rate("fs_hz", fs_hz)
    a0 = _checks.finite("initial_deg", initial_deg)
    out = np.empty(w.shape[0])
    if w.shape[0] == 0:
        return out
    steps = 0.5 / fs * (w[1:] + w[:-1])
    steps[~np.isfinite(steps)] = 0.0
    out[0] = a0
    np.cumsum(steps, out=out[1:])
    out[1:] += a0
    return out
