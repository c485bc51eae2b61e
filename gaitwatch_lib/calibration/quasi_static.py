"""Quasi-static position detector (manual section 3.0.4, figure 3.1).

The lab's detector, as read out of its MATLAB code (docs/calibration-constants.md,
"The quasi-static detector"): scan the signal forward; an interval grows while **every** axis
stays within ``tolerance`` of the interval's first sample; intervals shorter
than ``min_samples`` are dropped; each interval is reduced to its per-axis
mode; a later interval is kept only if its mode differs from the last kept
one by more than ``min_separation`` on some axis. The lab used
``dmax = 30`` counts, ``lmin = 200`` samples (1 s at 200 Hz) and
``dmin = 30`` counts.

The lab's defect is not in the detector but in its use: the ellipsoid fit
was then fed the whole raw signal, transitions and all. Here the detector
returns the positions it found (:class:`QuasiStaticPositions`) and the
calibration functions (:mod:`~gaitwatch_lib.calibration.gyro`,
:mod:`~gaitwatch_lib.calibration.two_position`, :mod:`~gaitwatch_lib.calibration.trunk`)
fit those.

One addition, optional (``core_tolerance``): every interval can be trimmed
to its still core (:func:`still_core`), because the lab's tolerance (30
counts, 0.11 g) also admits the slow start and end of the moves on either
side, where a hand lifts or sets down the unit. The accelerometer
calibration uses it by default (3 noise sigma).

Samples can be excluded (``valid`` mask, e.g. saturated samples): an
interval never spans an excluded sample.

The detector works on any units: counts for raw GaitWatch channels
(integer data, where the mode is the lab's statistic) or physical units
such as m/s^2 (then give ``tolerance`` and ``min_separation`` in those
units and a ``mode_resolution`` for the binned mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitwatch_lib import _checks

#: The lab's parameters (counts, samples at 200 Hz, counts).
LAB_TOLERANCE_COUNTS = 30.0
LAB_MIN_SAMPLES = 200
LAB_MIN_SEPARATION_COUNTS = 30.0


@dataclass(frozen=True, eq=False)
class QuasiStaticPositions:
    """Quasi-static intervals found in a signal.

    Attributes
    ----------
    intervals : tuple of (int, int)
        ``(start, stop)`` sample indices of each kept position, ``stop``
        exclusive, in time order.
    modes : ndarray, shape (k, m)
        Per-axis mode of each interval (the lab's statistic), in the
        signal's units.
    means : ndarray, shape (k, m)
        Per-axis mean of each interval.
    stds : ndarray, shape (k, m)
        Per-axis standard deviation of each interval (noise estimate).
    n_candidates : int
        Intervals long enough before the distinctness filter.
    n_excluded_samples : int
        Samples excluded by the ``valid`` mask.
    tolerance : ndarray, shape (m,)
        Tolerance used per axis, signal units.
    min_samples : int
        Shortest interval kept, samples.
    min_separation : ndarray, shape (m,)
        Distinctness threshold used per axis, signal units.
    core_tolerance : ndarray, shape (m,), or None
        Tolerance of the still-core trimming per axis (signal units), None
        when the lab's intervals were kept whole.
    n_trimmed_samples : int
        Samples the trimming removed from the kept intervals' edges.
    """

    intervals: tuple[tuple[int, int], ...]
    modes: np.ndarray
    means: np.ndarray
    stds: np.ndarray
    n_candidates: int
    n_excluded_samples: int
    tolerance: np.ndarray
    min_samples: int
    min_separation: np.ndarray
    core_tolerance: np.ndarray | None = None
    n_trimmed_samples: int = 0

    def __len__(self) -> int:
        return len(self.intervals)

    @property
    def n_positions(self) -> int:
        """Number of kept positions."""
        return len(self.intervals)

    @property
    def lengths(self) -> np.ndarray:
        """Length of each interval in samples, shape (k,)."""
        return np.array([b - a for a, b in self.intervals], dtype=int)

    def values(self, statistic: str = "mode") -> np.ndarray:
        """Per-position values: ``"mode"`` (the lab's) or ``"mean"``, shape (k, m)."""
        if statistic == "mode":
            return self.modes
        if statistic == "mean":
            return self.means
        raise ValueError(f"statistic={statistic!r}: must be 'mode' or 'mean'")

    def mask(self, n_samples: int) -> np.ndarray:
        """Boolean mask (n_samples,) true inside the kept intervals."""
        m = np.zeros(int(n_samples), dtype=bool)
        for a, b in self.intervals:
            m[a:b] = True
        return m


def mode_1d(values, resolution: float | None = None) -> float:
    """Mode of a 1-D sample.

    Parameters
    ----------
    values : array_like, shape (n,)
        Samples; NaN are ignored.
    resolution : float or None, default None
        Bin width, in the values' units. None: the values are used as they
        are (right for integer ADC counts). For float data give a bin width
        (e.g. the sensor's resolution); the result is the centre of the
        fullest bin.

    Returns
    -------
    float
        The most frequent value; ties are resolved by the mean of the tied
        values (so a two-valued quantised signal gives their midpoint).

    Examples
    --------
    >>> from gaitwatch_lib.calibration.quasi_static import mode_1d
    >>> print(mode_1d([3, 4, 4, 5, 4, 3]))
    4.0
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    if resolution is not None:
        _checks.positive("resolution", resolution)
        v = np.round(v / resolution) * resolution
    u, c = np.unique(v, return_counts=True)
    return float(np.mean(u[c == c.max()]))


def noise_sigma(signal, fs_hz: float, *, window_s: float = 0.5, quantile: float = 0.1) -> np.ndarray:
    """Per-axis noise level of the quiet parts of a signal.

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
    fs_hz : float
        Sampling rate, Hz.
    window_s : float, default 0.5
        Length of the non-overlapping windows, seconds.
    quantile : float, default 0.1
        The windows whose standard deviation is at most twice this quantile
        of all windows' are the quiet (static) ones; their median standard
        deviation is the noise.

    Returns
    -------
    ndarray, shape (m,)
        Standard deviation in the signal's units; NaN windows are ignored.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.quasi_static import noise_sigma
    >>> x = np.r_[np.random.default_rng(0).normal(0, 2.0, 2000), np.linspace(0, 5000, 500)]
    >>> print(np.round(noise_sigma(x, 200.0), 1))
    [2.]
    """
    x = _checks.array_nm("signal", signal, 1)
    w = max(int(round(window_s * fs_hz)), 4)
    k = x.shape[0] // w
    if k == 0:
        return np.nanstd(x, axis=0)
    sd = np.nanstd(x[:k * w].reshape(k, w, -1), axis=1)
    q = np.nanquantile(sd, quantile, axis=0)
    # the quiet population: windows within twice the quantile; its median is the noise
    return np.array([np.nanmedian(sd[sd[:, a] <= 2 * q[a], a]) if np.isfinite(q[a]) else np.nan
                     for a in range(sd.shape[1])])


def auto_tolerance(signal, fs_hz: float, *, n_sigma: float = 8.0, floor: float = 0.0,
                   window_s: float = 1.0) -> np.ndarray:
    """Per-axis detector tolerance from the signal's own noise: ``max(floor, n_sigma * sigma)``.

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
    fs_hz : float
    n_sigma : float, default 8
        Multiple of the noise level (:func:`noise_sigma`). The interval is
        anchored on its first sample, which is itself noisy, and low-frequency
        (1/f) noise wanders beyond a 1-s window's standard deviation, so
        several sigma are needed for a still unit to stay within tolerance
        for seconds (5 sigma lost positions of simulated units at twice the
        noise; 8 lost none).
    floor : float, default 0
        Smallest tolerance, signal units (the lab's 30 counts for raw data).
    window_s : float, default 1.0
        Window of the noise estimate, seconds.

    Returns
    -------
    ndarray, shape (m,)
    """
    return np.maximum(float(floor), n_sigma * noise_sigma(signal, fs_hz, window_s=window_s))


def still_core(signal, start: int, stop: int, tolerance, *, smooth_samples: int = 10) -> tuple[int, int]:
    """The still core of an interval: its longest run that stays at the interval's median.

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
    start, stop : int
        The interval ``[start, stop)``.
    tolerance : float or array_like (m,)
        Largest deviation per axis (signal units) of the moving average
        from the interval's per-axis median.
    smooth_samples : int, default 10
        Length of the centred moving average (0.05 s at 200 Hz), so that
        single noisy samples do not break the run.

    Returns
    -------
    (int, int)
        The core ``[start', stop')``, within ``[start, stop)``; empty
        (``start' == stop'``) when no sample is within tolerance.

    Notes
    -----
    The lab's detector anchors an interval on its first sample and lets it
    grow while every axis stays within ``dmax`` (30 counts, 0.11 g): it
    takes in the slow start and end of the moves on either side, where the
    hand lifts and sets down the unit (for the simulated study +0.3 % of
    ``|a|`` on the positions' means). Trimming each interval to the samples
    that stay within a few noise sigma of its median removes them.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.quasi_static import still_core
    >>> x = np.r_[np.linspace(0, 20, 40), np.full(200, 20.0), np.linspace(20, 0, 40)]
    >>> print(still_core(x, 0, x.size, 2.0))
    (36, 245)
    """
    x = _checks.array_nm("signal", signal, 1)[int(start):int(stop)]
    if x.shape[0] == 0:
        return int(start), int(start)
    tol = np.broadcast_to(np.asarray(tolerance, dtype=float), (x.shape[1],))
    k = max(int(smooth_samples), 1)
    med = np.nanmedian(x, axis=0)
    # centred moving average with edge-shrinking windows (no zero padding)
    c = np.vstack([np.zeros((1, x.shape[1])), np.nancumsum(x, axis=0)])
    i = np.arange(x.shape[0])
    lo, hi = np.clip(i - k // 2, 0, x.shape[0]), np.clip(i - k // 2 + k, 0, x.shape[0])
    sm = (c[hi] - c[lo]) / (hi - lo)[:, None]
    ok = np.all(np.abs(sm - med) <= tol, axis=1)
    if not ok.any():
        return int(start), int(start)
    # the longest run of True
    edges = np.diff(np.r_[0, ok.astype(np.int8), 0])
    run_starts, run_stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    j = int(np.argmax(run_stops - run_starts))
    return int(start) + int(run_starts[j]), int(start) + int(run_stops[j])


def detect_quasi_static(signal, fs_hz: float | None = None, *, tolerance: float = LAB_TOLERANCE_COUNTS,
                        min_duration_s: float | None = None, min_samples: int | None = None,
                        min_separation: float | None = None, valid=None,
                        mode_resolution: float | None = None, core_tolerance=None,
                        core_n_mad: float | None = None, smooth_samples: int = 10) -> QuasiStaticPositions:
    """Find quasi-static positions in a one- or multi-axis signal.

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
        Raw counts or physical units; NaN samples are excluded.
    fs_hz : float, optional
        Sampling rate in Hz; needed with ``min_duration_s``.
    tolerance : float or array_like (m,), default 30
        ``dmax``: largest deviation from the interval's first sample on any
        axis, in the signal's units (the lab's 30 counts); one per axis
        allowed (see :func:`auto_tolerance` for one from the noise).
    min_duration_s : float, optional
        Shortest interval kept, in seconds (needs ``fs_hz``). Default: 1 s
        when ``fs_hz`` is given (the lab's 200 samples at 200 Hz).
    min_samples : int, optional
        ``lmin`` in samples; overrides ``min_duration_s``. Default 200 when
        neither it nor ``fs_hz`` is given.
    min_separation : float or array_like (m,), optional
        ``dmin``: a later interval is kept only if its mode differs from the
        last kept interval's by more than this on some axis (signal units).
        Default: ``tolerance``. 0 keeps every interval.
    valid : array_like of bool, shape (n,), optional
        False for samples to exclude (saturated, invalid); no interval spans
        one.
    mode_resolution : float or None, default None
        Bin width of the mode (see :func:`mode_1d`); None for integer counts.
    core_tolerance : float or array_like (m,), optional
        Trim every candidate to its still core (:func:`still_core`) with
        this tolerance (signal units, e.g. 3 noise sigma); a core shorter
        than ``min_samples`` drops the candidate. None (default) keeps the
        lab's intervals whole.
    core_n_mad : float, optional
        With ``core_tolerance``: widen each candidate's trimming tolerance
        to this many robust sigma of its own samples (``1.4826 MAD`` about
        its median, per axis), so that a position held by hand keeps its
        tremor; the slow moves at its edges are a minority of its samples
        and do not raise it.
    smooth_samples : int, default 10
        Moving average of the trimming.

    Returns
    -------
    QuasiStaticPositions

    Raises
    ------
    ValueError
        A signal not of shape (n,) or (n, m) with n > 0; ``fs_hz`` not a
        positive finite rate (or missing with ``min_duration_s``);
        ``tolerance`` or ``core_tolerance`` not finite values >= 0 (one, or
        one per axis); ``min_samples`` not an integer >= 2
        (:mod:`gaitwatch_lib._checks`).

    Notes
    -----
    Interval ``[i, j)`` starts at sample ``i`` and grows while
    ``max_axis |x[j] - x[i]| <= tolerance``; the next interval starts at the
    first sample that broke the tolerance. An interval is a candidate when
    ``j - i >= min_samples`` (after trimming, with ``core_tolerance``);
    candidate ``c`` is kept when
    ``max_axis |mode(c) - mode(last kept)| > min_separation``.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.calibration.quasi_static import detect_quasi_static
    >>> x = np.r_[np.full(300, 100.0), np.linspace(100, 900, 50), np.full(300, 900.0)]
    >>> pos = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0)
    >>> print(pos.n_positions, pos.modes.ravel())
    2 [100. 900.]
    """
    x = _checks.array_nm("signal", signal, 1)
    n, m = x.shape
    tol = _checks.nonnegative_per_axis("tolerance", tolerance, m)
    if min_samples is None:
        if min_duration_s is not None:
            if fs_hz is None:
                raise ValueError(f"min_duration_s={min_duration_s!r} needs fs_hz, the sampling rate in Hz; "
                                 "got fs_hz=None")
            _checks.sampling_rate("fs_hz", fs_hz)
            _checks.positive("min_duration_s", min_duration_s)
            min_samples = int(np.ceil(min_duration_s * fs_hz))
        elif fs_hz is not None:
            _checks.sampling_rate("fs_hz", fs_hz)
            min_samples = int(np.ceil(1.0 * fs_hz))
        else:
            min_samples = LAB_MIN_SAMPLES
    min_samples = _checks.integer("min_samples", min_samples, minimum=2)
    if min_separation is None:
        sep = tol.copy()
    else:
        sep = np.broadcast_to(np.asarray(min_separation, dtype=float), (m,)).copy()
    if not np.all(sep >= 0):
        raise ValueError(f"min_separation={min_separation!r}: must be >= 0")
    ok = np.all(np.isfinite(x), axis=1)
    if valid is not None:
        valid = np.asarray(valid, dtype=bool).reshape(-1)
        if valid.shape != (n,):
            raise ValueError(f"valid: shape {valid.shape}; expected ({n},) like the signal")
        ok &= valid
    n_excluded = int(n - ok.sum())

    # The forward scan, on Python lists (one pass over the samples).
    rows = x.tolist()
    okl = ok.tolist()
    tl = tol.tolist()
    cands = []
    i = 0
    while i < n:
        if not okl[i]:
            i += 1
            continue
        first = rows[i]
        j = i + 1
        while j < n and okl[j]:
            r = rows[j]
            if any(abs(r[a] - first[a]) > tl[a] for a in range(m)):
                break
            j += 1
        if j - i >= min_samples:
            cands.append((i, j))
        i = j

    if core_n_mad is not None and core_tolerance is None:
        raise ValueError(f"core_n_mad={core_n_mad!r} widens the still-core trimming: give core_tolerance too")
    removed = {}  # trimmed interval -> samples taken off its edges
    core_tol = None
    if core_tolerance is not None:
        core_tol = _checks.nonnegative_per_axis("core_tolerance", core_tolerance, m)
        if core_n_mad is not None:
            _checks.positive("core_n_mad", core_n_mad)
        trimmed = []
        for a, b in cands:
            tol_ab = core_tol
            if core_n_mad is not None:
                seg = x[a:b]
                mad = np.nanmedian(np.abs(seg - np.nanmedian(seg, axis=0)), axis=0)
                tol_ab = np.maximum(core_tol, core_n_mad * 1.4826 * mad)
            a2, b2 = still_core(x, a, b, tol_ab, smooth_samples=smooth_samples)
            if b2 - a2 >= min_samples:
                trimmed.append((a2, b2))
                removed[(a2, b2)] = (b - a) - (b2 - a2)
        cands = trimmed

    kept, modes, means, stds = [], [], [], []
    last = None
    for a, b in cands:
        seg = x[a:b]
        mo = np.array([mode_1d(seg[:, k], mode_resolution) for k in range(m)])
        if last is not None and not np.any(np.abs(mo - last) > sep):
            continue
        kept.append((int(a), int(b)))
        modes.append(mo)
        means.append(seg.mean(axis=0))
        stds.append(seg.std(axis=0))
        last = mo
    shape = (len(kept), m)
    return QuasiStaticPositions(
        intervals=tuple(kept),
        modes=np.array(modes, dtype=float).reshape(shape),
        means=np.array(means, dtype=float).reshape(shape),
        stds=np.array(stds, dtype=float).reshape(shape),
        n_candidates=len(cands), n_excluded_samples=n_excluded, tolerance=tol.copy(),
        min_samples=min_samples, min_separation=sep, core_tolerance=core_tol,
        n_trimmed_samples=int(sum(removed.get(iv, 0) for iv in kept)))


def positions_from_ranges(signal, ranges, *, mode_resolution: float | None = None,
                          valid=None, name: str = "ranges") -> QuasiStaticPositions:
    """Manual override: build :class:`QuasiStaticPositions` from given sample ranges.

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
    ranges : sequence of (int, int)
        ``(start, stop)`` sample indices, stop exclusive, 0 <= start < stop <= n.
    mode_resolution : float or None
        See :func:`mode_1d`.
    valid : array_like of bool, shape (n,), optional
        Samples to leave out of each range's statistics.
    name : str, default "ranges"
        What the ranges are called in error messages (e.g. the command
        line's option).

    Returns
    -------
    QuasiStaticPositions
        One position per range, in the order given (no distinctness filter).
    """
    x = _checks.array_nm("signal", signal, 1)
    n, m = x.shape
    ok = np.all(np.isfinite(x), axis=1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool).reshape(-1)
    iv, modes, means, stds = [], [], [], []
    for r in ranges:
        try:
            a, b = (int(v) for v in r)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: {r!r} is not a (start, stop) pair of sample indices") from None
        if not 0 <= a < b <= n:
            raise ValueError(f"{name}: ({a}, {b}) is not within 0 <= start < stop <= {n} samples")
        seg = x[a:b][ok[a:b]]
        if seg.shape[0] == 0:
            raise ValueError(f"{name}: ({a}, {b}) holds no valid sample")
        iv.append((a, b))
        modes.append([mode_1d(seg[:, k], mode_resolution) for k in range(m)])
        means.append(seg.mean(axis=0))
        stds.append(seg.std(axis=0))
    shape = (len(iv), m)
    return QuasiStaticPositions(tuple(iv), np.array(modes, float).reshape(shape),
                                np.array(means, float).reshape(shape), np.array(stds, float).reshape(shape),
                                n_candidates=len(iv), n_excluded_samples=int(n - ok.sum()),
                                tolerance=np.full(m, np.nan), min_samples=0, min_separation=np.zeros(m))
