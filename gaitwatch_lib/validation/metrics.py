"""Agreement between an IMU angle and its reference: RMSE, bias, Bland-Altman, cycles.

All angles in degrees (:mod:`gaitwatch_lib.conventions`). Samples where either
series is NaN (marker gaps longer than the filler's limit, outside the
overlap of the two recordings) are excluded and counted.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.signal


@dataclass(frozen=True)
class Agreement:
    """Agreement of ``estimate`` with ``reference`` over their common valid samples.

    Attributes
    ----------
    n : int
        Samples compared.
    excluded_fraction : float
        Fraction of samples excluded (NaN in either).
    rmse_deg, bias_deg, sd_deg, max_abs_deg : float
        Of the difference ``estimate - reference``.
    corr : float
        Pearson correlation.
    loa_low_deg, loa_high_deg : float
        Bland-Altman 95 % limits of agreement, ``bias -+ 1.96 sd``.
    rom_estimate_deg, rom_reference_deg : float
        Range of motion (5th to 95th percentile span, robust to spikes).
    """

    n: int
    excluded_fraction: float
    rmse_deg: float
    bias_deg: float
    sd_deg: float
    max_abs_deg: float
    corr: float
    loa_low_deg: float
    loa_high_deg: float
    rom_estimate_deg: float
    rom_reference_deg: float

    def as_dict(self) -> dict:
        return asdict(self)


def _index(name, index, shape):
    """A slice as is; anything else a boolean mask of ``shape``."""
    if isinstance(index, slice):
        return index
    m = np.asarray(index, dtype=bool)
    if m.shape != shape:
        raise ValueError(f"{name} has shape {m.shape}; expected {shape} (a boolean mask) or a slice")
    return m


def rmse_deg(estimate_deg, reference_deg, *, select=None, offset_from=None, finite_only: bool = True,
             return_n: bool = False):
    r"""Root-mean-square difference of two angle series (deg): THE RMSE of the project.

    Parameters
    ----------
    estimate_deg, reference_deg : array_like, shape (n,)
        Angles in degrees on the same time axis.
    select : slice or bool array (n,), optional
        Samples scored (default all), e.g. ``slice(300, None)`` after a
        filter settles or BROAD's ``movement`` flags.
    offset_from : slice or bool array (n,), optional
        Samples whose mean difference (a static offset, e.g. over the quiet
        standing) is removed before scoring; default none. If none of them
        is valid, nothing is removed.
    finite_only : bool, default True
        Leave out samples whose difference is NaN or infinite (both in
        ``offset_from`` and in ``select``). False: NaN propagates (a diverged
        estimate scores NaN, which a tuning treats as no score).
    return_n : bool, default False
        Also return the number of samples scored.

    Returns
    -------
    float, or (float, int) with ``return_n``

    Raises
    ------
    ValueError
        Shapes that differ, or no sample left to score.

    Notes
    -----
    With :math:`d_k = e_k - r_k`, :math:`S` the scored samples and :math:`Q`
    those of ``offset_from``:

    .. math:: \mathrm{RMSE} = \sqrt{\tfrac{1}{|S|}\sum_{k \in S} (d_k - \bar d_Q)^2},
              \quad \bar d_Q = \tfrac{1}{|Q|}\sum_{k \in Q} d_k

    computed in that order: difference, offset, selection, square, mean,
    root (every RMSE of the validation and the benchmarks is this function).

    Examples
    --------
    >>> from gaitwatch_lib.validation.metrics import rmse_deg
    >>> print(rmse_deg([1.0, 3.0, 5.0], [0.0, 0.0, float("nan")]))
    2.23606797749979
    >>> print(rmse_deg([2.0, 2.0, 5.0, 3.0], [0.0, 0.0, 0.0, 0.0], select=slice(2, None), offset_from=slice(0, 2)))
    2.23606797749979
    """
    e = np.asarray(estimate_deg, dtype=float)
    r = np.asarray(reference_deg, dtype=float)
    if e.shape != r.shape:
        raise ValueError(f"estimate_deg and reference_deg must have the same shape; got {e.shape} and {r.shape}")
    d = e - r
    offset = None
    if offset_from is not None:
        q = d[_index("offset_from", offset_from, d.shape)]
        if finite_only:
            q = q[np.isfinite(q)]
        offset = q.mean() if q.size else None
    s = d if select is None else d[_index("select", select, d.shape)]
    if finite_only:
        s = s[np.isfinite(s)]
    if s.size == 0:
        raise ValueError("no sample to score: the selection holds no sample with a finite difference")
    if offset is not None:
        s = s - offset
    rmse = float(np.sqrt(np.mean(s * s)))
    return (rmse, int(s.size)) if return_n else rmse


def agreement(estimate_deg, reference_deg, mask=None) -> Agreement:
    """Agreement metrics of two angle series (see :class:`Agreement`).

    Parameters
    ----------
    estimate_deg, reference_deg : array_like, shape (n,)
    mask : bool array (n,), optional
        Samples to score (e.g. after the filters settle); NaN samples are
        always excluded.

    Examples
    --------
    >>> import numpy as np
    >>> from gaitwatch_lib.validation.metrics import agreement
    >>> ref = np.array([0.0, 10.0, 20.0, 10.0])
    >>> print(round(agreement(ref + 1.0, ref).rmse_deg, 3))
    1.0
    """
    e = np.asarray(estimate_deg, dtype=float)
    r = np.asarray(reference_deg, dtype=float)
    if e.shape != r.shape or e.ndim != 1:
        raise ValueError(f"estimate_deg and reference_deg must be 1-D of equal length; got {e.shape} and {r.shape}")
    ok = np.isfinite(e) & np.isfinite(r)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != e.shape:
            raise ValueError(f"mask has shape {mask.shape}; expected {e.shape}")
        ok &= mask
        base = mask.sum()
    else:
        base = e.size
    n = int(ok.sum())
    excluded = float(1.0 - n / base) if base else 1.0
    if n < 2:
        nan = float("nan")
        return Agreement(n, excluded, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    d = e[ok] - r[ok]
    bias = float(d.mean())
    sd = float(d.std(ddof=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = float(np.corrcoef(e[ok], r[ok])[0, 1]) if np.std(e[ok]) > 0 and np.std(r[ok]) > 0 else float("nan")
    pe, pr = np.percentile(e[ok], [5, 95]), np.percentile(r[ok], [5, 95])
    return Agreement(n, excluded, rmse_deg(e[ok], r[ok], finite_only=False), bias, sd, float(np.abs(d).max()), corr,
                     bias - 1.96 * sd, bias + 1.96 * sd, float(pe[1] - pe[0]), float(pr[1] - pr[0]))


def quiet_period(rates_dps, fs_hz: float, threshold_dps: float = 15.0, min_s: float = 1.0,
                 smooth_s: float = 0.25) -> slice:
    """The first quiet-standing period: every rate below ``threshold_dps`` for at least ``min_s``.

    Parameters
    ----------
    rates_dps : sequence of array_like (n,)
        Angular rates (deg/s) that must all be quiet (e.g. the four leg gyroscopes).
    fs_hz : float
    threshold_dps : float, default 15
        Moving RMS limit.
    min_s : float, default 1.0
    smooth_s : float, default 0.25
        Moving RMS window.

    Returns
    -------
    slice
        Samples of the first quiet interval (at most its first ``5 * min_s``).

    Raises
    ------
    ValueError
        No quiet interval of ``min_s`` exists (the protocol starts with quiet standing).
    """
    rates = np.vstack([np.nan_to_num(np.asarray(r, dtype=float), nan=1e3) for r in rates_dps])
    win = max(1, int(round(smooth_s * fs_hz)))
    kernel = np.ones(win) / win
    rms = np.sqrt(np.max([np.convolve(r * r, kernel, mode="same") for r in rates], axis=0))
    quiet = rms < threshold_dps
    need = int(round(min_s * fs_hz))
    edges = np.diff(np.concatenate([[0], quiet.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for a, b in zip(starts, stops):
        if b - a >= need:
            return slice(int(a), int(min(b, a + 5 * need)))
    raise ValueError(f"no quiet period of {min_s} s with all rates below {threshold_dps} deg/s "
                     "(the protocol starts with the subject standing still)")


def static_offset_deg(estimate_deg, reference_deg, quiet: slice) -> float:
    """Mean difference ``estimate - reference`` over the quiet-standing samples (static alignment)."""
    d = np.asarray(estimate_deg, dtype=float)[quiet] - np.asarray(reference_deg, dtype=float)[quiet]
    d = d[np.isfinite(d)]
    if d.size == 0:
        raise ValueError("static_offset_deg: no valid sample in the quiet period")
    return float(d.mean())


def detect_cycles(rate_dps, fs_hz: float, min_period_s: float = 0.4, prominence_dps: float | None = None):
    """Cycles (strides, jumps, swings) as the intervals between successive rate peaks.

    A leg segment's angular rate peaks once per cycle (mid-swing for gait,
    take-off for jumps, the forward swing for leg swings); consecutive peaks
    delimit a cycle.

    Parameters
    ----------
    rate_dps : array_like (n,)
        Angular rate of the segment (deg/s).
    fs_hz : float
    min_period_s : float, default 0.4
        Shortest cycle.
    prominence_dps : float, optional
        Peak prominence; default half the 99th percentile of |rate|.

    Returns
    -------
    list of (start, stop)
        Sample indices, ``stop`` exclusive.
    """
    r = np.nan_to_num(np.asarray(rate_dps, dtype=float))
    if prominence_dps is None:
        prominence_dps = 0.5 * np.percentile(np.abs(r), 99)
    if prominence_dps <= 0:
        return []
    peaks, _ = scipy.signal.find_peaks(r, distance=max(1, int(min_period_s * fs_hz)), prominence=prominence_dps)
    return [(int(a), int(b)) for a, b in zip(peaks[:-1], peaks[1:])]


def per_cycle(estimate_deg, reference_deg, cycles) -> list[dict]:
    """RMSE, bias and range of motion of each cycle (list of dicts, one per cycle)."""
    out = []
    for i, (a, b) in enumerate(cycles):
        m = agreement(np.asarray(estimate_deg)[a:b], np.asarray(reference_deg)[a:b])
        out.append({"cycle": i, "start": a, "stop": b, "rmse_deg": m.rmse_deg, "bias_deg": m.bias_deg,
                    "rom_estimate_deg": m.rom_estimate_deg, "rom_reference_deg": m.rom_reference_deg,
                    "corr": m.corr})
    return out
