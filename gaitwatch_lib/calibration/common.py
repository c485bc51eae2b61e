"""What the calibrations share: robust means, saturation, detector tolerances, channel checks (manual ch. 3).

- :func:`clipped_mean`: the robust mean of a rest or a position.
- :func:`saturated_counts`: samples at the ADC's rails.
- :func:`resolve_tolerance`: the quasi-static detector's tolerance, given or
  ``"auto"`` from the signal's noise (capped by :data:`AUTO_CAP_G` and
  :data:`AUTO_CAP_DPS` through the profile's scale).
- :func:`check_channel_kind`: refuse a channel the device profile maps to
  another kind of sensor.

Units: raw ADC counts; body axes and signs as in :mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.calibration.quasi_static import LAB_TOLERANCE_COUNTS, auto_tolerance
from gaitwatch_lib.device.profile import DeviceProfile
from gaitwatch_lib.errors import CalibrationError

INT16_MIN = -32768
INT16_MAX = 32767
#: Largest automatic detector tolerance of an accelerometer, g (tremor of a hand-held unit is ~0.03 g).
AUTO_CAP_G = 0.25
#: Largest automatic detector tolerance of a gyroscope, deg/s.
AUTO_CAP_DPS = 10.0
#: A recovered scale further than this from the base profile's is flagged (the wrong recording or
#: axis gives a plausible-looking wrong answer; real units differ from the manual's by a few percent).
MAX_SCALE_CHANGE = 0.15
SENSOR_NAMES = {"acc": "accelerometer", "gyro": "gyroscope", "mag": "magnetometer"}
_A_SENSOR = {"acc": "an accelerometer", "gyro": "a gyroscope", "mag": "a magnetometer"}


def clipped_mean(values, n_sigma: float = 3.5, n_iter: int = 3) -> float:
    """Mean of the samples within ``n_sigma`` robust standard deviations of the median.

    Parameters
    ----------
    values : array_like, shape (n,)
        Samples (e.g. raw counts of a rest); NaN are ignored.
    n_sigma : float, default 3.5
        Half-width of the kept band in robust standard deviations
        (``1.4826 * MAD``, floored at 0.5 to stay meaningful for integer
        counts with little noise).
    n_iter : int, default 3
        Passes: each recentres the band on the mean of the kept samples.

    Returns
    -------
    float
        NaN when no sample is finite.

    Notes
    -----
    A rest of a gyroscope is ``bias + noise``; a few samples at its edges
    may belong to the tail of the turn before or after it. The mean of the
    samples inside ``|u - c| <= n_sigma * sigma`` keeps the mean's
    precision (not limited to whole counts like the mode of quantised data,
    and using every sample rather than the fullest bin) and drops the
    tails; for Gaussian noise 3.5 sigma keeps 99.95 % of the rest.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.common import clipped_mean
    >>> x = np.r_[np.random.default_rng(0).normal(100.3, 2.0, 1000), np.full(20, 160.0)]
    >>> print(round(clipped_mean(x), 1), round(float(np.mean(x)), 1))
    100.2 101.4
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    c = float(np.median(v))
    sd = max(1.4826 * float(np.median(np.abs(v - c))), 0.5)
    for _ in range(int(n_iter)):
        kept = v[np.abs(v - c) <= n_sigma * sd]
        if kept.size == 0:
            break
        c = float(np.mean(kept))
    return c


def saturated_counts(raw, low: float = INT16_MIN, high: float = INT16_MAX) -> np.ndarray:
    """Samples at or beyond the ADC's rails.

    Parameters
    ----------
    raw : array_like, shape (n,) or (n, m)
        Raw counts.
    low, high : float, default -32768, 32767
        Rails in counts (int16 by default).

    Returns
    -------
    ndarray of bool, shape (n,)
        True where any axis is at a rail.
    """
    r = np.asarray(raw, dtype=float)
    s = (r <= low) | (r >= high)
    return s if s.ndim == 1 else np.any(s, axis=1)


def check_channel_kind(profile: DeviceProfile | None, channel: int | None, want: str, what: str):
    """Raise CalibrationError when the profile maps ``channel`` to another kind of sensor.

    Parameters
    ----------
    profile : DeviceProfile or None
        Channel map; None skips the check.
    channel : int or None
        1-based channel; None skips the check.
    want : {"acc", "gyro", "mag"}
    what : str
        The calling calibration, for the message.

    Returns
    -------
    ChannelSpec or None
        The profile's row for ``channel``.
    """
    if profile is None or channel is None:
        return None
    try:
        spec = profile.spec(int(channel))
    except KeyError:
        raise CalibrationError(f"channel {channel}: not in the channel map of profile {profile.name!r}; "
                               f"cannot check that it is a {want} (pass check_kind=False to skip)") from None
    if spec.sensor != want:
        raise CalibrationError(
            f"channel {channel}: profile {profile.name!r} maps it to the {spec.unit} {SENSOR_NAMES[spec.sensor]} "
            f"{spec.axis} axis, not {_A_SENSOR[want]}; {what} needs {_A_SENSOR[want]} channel "
            f"(pass check_kind=False, or --no-check-kind, if the channel map is wrong)")
    return spec


def resolve_tolerance(tolerance, signal, fs_hz: float, *, floor: float = LAB_TOLERANCE_COUNTS,
                      n_sigma: float = 8.0, cap=None) -> np.ndarray:
    """The detector tolerance per axis: as given, or ``"auto"`` from the signal's noise.

    Parameters
    ----------
    tolerance : float, array_like (m,) or "auto"
        Counts (or the signal's units). ``"auto"``: ``max(floor, n_sigma *
        sigma)`` per axis with ``sigma`` the noise of the quiet parts
        (:func:`~gaitwatch_lib.calibration.quasi_static.auto_tolerance`), so a hand-held
        unit's tremor does not break its static positions.
    signal : array_like, shape (n,) or (n, m)
    fs_hz : float
    floor : float, default 30
        The lab's ``dmax`` in counts: the smallest automatic tolerance.
    n_sigma : float, default 8
    cap : float or array_like (m,), optional
        The largest automatic tolerance, counts (default ``20 * floor``): a
        signal with no quiet part (always moving) must not get a tolerance
        so wide that motion counts as rest. The calibrations set it from
        the profile's scale (:data:`AUTO_CAP_G`, :data:`AUTO_CAP_DPS`).

    Returns
    -------
    ndarray, shape (m,)
    """
    x = np.asarray(signal, dtype=float)
    m = 1 if x.ndim == 1 else x.shape[1]
    if isinstance(tolerance, str):
        if tolerance != "auto":
            raise ValueError(f"tolerance={tolerance!r}: a number (counts) or 'auto'")
        hi = 20.0 * floor if cap is None else cap
        return np.minimum(auto_tolerance(x, fs_hz, n_sigma=n_sigma, floor=floor), np.maximum(hi, floor))
    return np.broadcast_to(np.asarray(tolerance, dtype=float), (m,)).copy()
