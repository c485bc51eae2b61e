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
    return Agreement(n, excluded, float(np.sqrt(np.mean(d * d))), bias, sd, float(np.abs(d).max()), corr,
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
