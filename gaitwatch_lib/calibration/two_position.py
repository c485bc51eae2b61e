"""Two-position calibration of the leg units' biaxial accelerometers (manual section 3.0.4).

:func:`calibrate_two_position`: one axis from its +1 g and -1 g static
modes, ``k = 2 / (p - a)``, ``b = -(p + a) / (p - a)`` (eq. 3.9-3.10), so
that ``a[g] = k raw + b``; :func:`calibrate_biaxial_unit` does both axes of
a leg unit and checks them together (``|a| = 1 g`` at every position).

Units: raw ADC counts in, g out; the gravity-positive convention of
:mod:`gaitwatch_lib.conventions` (an axis pointing down reads +1 g).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gaitwatch_lib.calibration.common import (AUTO_CAP_G, MAX_SCALE_CHANGE, check_channel_kind,
    resolve_tolerance, saturated_counts)
from gaitwatch_lib.calibration.quasi_static import QuasiStaticPositions, detect_quasi_static, positions_from_ranges
from gaitwatch_lib.device.profile import DeviceProfile, LinearCal, default_profile
from gaitwatch_lib.errors import CalibrationError
from gaitwatch_lib.io.recording import GaitWatchRecording


@dataclass(frozen=True, eq=False)
class TwoPositionCalibration:
    """``a[g] = k raw + b`` for one axis, from its +1 g and -1 g positions.

    Attributes
    ----------
    k : float
        Scale, g per count.
    b : float
        Offset, g.
    plus_counts, minus_counts : float
        Values (mean, or the lab's mode) of the +1 g (largest) and -1 g
        (smallest) positions, counts.
    positions : QuasiStaticPositions
        Every distinct position found on the channel.
    plus_index, minus_index : int
        Which of ``positions`` gave ``plus_counts`` and ``minus_counts``.
    residual_before_g, residual_after_g : float
        RMS of ``|a(p)| - 1`` and ``|a(a)| - 1`` over the two positions with
        the base profile's constants and with the new ones (0 by construction
        after; see :func:`calibrate_biaxial_unit` for a check on both axes).
    n_saturated : int
    channel : int or None
    flags : tuple of str
    """

    k: float
    b: float
    plus_counts: float
    minus_counts: float
    positions: QuasiStaticPositions
    plus_index: int
    minus_index: int
    residual_before_g: float
    residual_after_g: float
    n_saturated: int
    channel: int | None = None
    flags: tuple[str, ...] = ()

    def as_linear(self) -> LinearCal:
        return LinearCal(k=float(self.k), b=float(self.b))

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``gaitwatch calibrate acc2 --json`` prints)."""
        return {"kind": "acc2", "channel": self.channel, "k": self.k, "b": self.b,
                "plus_counts": self.plus_counts, "minus_counts": self.minus_counts,
                "positions": [{"start": a, "stop": b, "mode": float(m), "mean": float(mu)}
                              for (a, b), m, mu in zip(self.positions.intervals, self.positions.modes[:, 0],
                                                       self.positions.means[:, 0])],
                "plus_index": self.plus_index, "minus_index": self.minus_index,
                "residual_before_g": self.residual_before_g, "residual_after_g": self.residual_after_g,
                "n_saturated": self.n_saturated, "flags": list(self.flags)}


def two_position_constants(plus_counts: float, minus_counts: float) -> tuple[float, float]:
    """``k, b`` from the raw +1 g and -1 g values (eq. 3.10).

    Parameters
    ----------
    plus_counts, minus_counts : float
        Raw values with the axis parallel (+1 g) and anti-parallel (-1 g) to
        gravity, counts.

    Returns
    -------
    k : float
        g per count, ``2 / (p - a)``.
    b : float
        g, ``-(p + a) / (p - a)``.

    Examples
    --------
    >>> from gaitwatch_lib.calibration.two_position import two_position_constants
    >>> k, b = two_position_constants(14809.0, 10315.0)
    >>> print(f"{k:.3e} {b:.2f}")
    4.450e-04 -5.59
    """
    p, a = float(plus_counts), float(minus_counts)
    if not p > a:
        raise CalibrationError(f"plus_counts={p} must exceed minus_counts={a}")
    return 2.0 / (p - a), -(p + a) / (p - a)


def calibrate_two_position(raw, fs_hz: float, *, channel: int | None = None,
                           profile: DeviceProfile | None = None, check_kind: bool = True,
                           tolerance_counts="auto", min_duration_s: float = 1.0,
                           min_separation_counts: float | None = None, statistic: str = "mean",
                           position_ranges: Sequence[tuple[int, int]] | None = None,
                           min_span_fraction: float = 0.75,
                           max_level_error_g: float = 0.3) -> TwoPositionCalibration:
    """Two-position calibration of one biaxial accelerometer axis.

    Parameters
    ----------
    raw : array_like, shape (n,)
        Raw counts of the axis while the unit is put with it parallel and
        anti-parallel to gravity (and the other axis, figure 3.4).
    fs_hz : float
        Sampling rate, Hz.
    channel : int, optional
        1-based channel, to check its kind and compare with the profile.
    profile : DeviceProfile, optional
        Base profile (default: the manual's when ``channel`` is given).
    check_kind : bool, default True
        Refuse a channel the profile maps to another sensor, positions that
        span less than ``min_span_fraction`` of the base profile's 2 g (as a
        gyroscope's rests would), and positions that the base profile does
        not read as +1 g and -1 g within ``max_level_error_g`` (an axis
        that was never turned over, e.g. 0 g and +1 g, would give twice the
        true ``k``).
    tolerance_counts : float or "auto", default "auto"
        Detector tolerance, counts; ``"auto"``: ``max(30, 8 sigma)`` from the
        channel's noise (:func:`~gaitwatch_lib.calibration.common.resolve_tolerance`; a hand-held unit's tremor
        is far beyond the lab's 30 counts).
    min_duration_s : float, default 1.0
        Shortest position, seconds.
    min_separation_counts : float, optional
        Distinct positions differ by more than this, counts; default the
        tolerance.
    statistic : {"mean", "mode"}, default "mean"
        Value of a position: its mean, or the lab's mode (which, under
        tremor of tens of counts, is off by several counts and moves ``k``
        by tenths of a percent).
    position_ranges : sequence of (int, int), optional
        Manual override: sample ranges of the static positions.
    min_span_fraction : float, default 0.75
        See ``check_kind``.
    max_level_error_g : float, default 0.3
        See ``check_kind``, g.

    Returns
    -------
    TwoPositionCalibration

    Raises
    ------
    CalibrationError
        Fewer than 2 distinct positions (says how many were found), the
        channel is not an accelerometer, or (``check_kind``) its positions
        are not +1 g and -1 g by the base profile.

    Notes
    -----
    With ``p`` the largest and ``a`` the smallest position value
    (eq. 3.9-3.10): ``k = 2 / (p - a)``, ``b = -(p + a) / (p - a)``.
    The gravity-positive convention of :mod:`gaitwatch_lib.conventions`
    makes the larger reading the axis pointing down (+1 g).
    """
    u = np.asarray(raw, dtype=float).reshape(-1)
    if profile is None and channel is not None:
        profile = default_profile()
    spec = check_channel_kind(profile, channel, "acc", "calibrate_two_position") if check_kind else None
    where = f"channel {channel}" if channel is not None else "raw"
    flags = []
    sat = saturated_counts(u)
    base = profile.acc.get(spec.unit, {}).get(spec.axis) if spec is not None else None
    if base is not None and spec is not None:
        rng = profile.range_of(spec.unit, "acc")
        if math.isfinite(rng):
            sat |= np.abs(base.k * u + base.b) >= 0.99 * rng
    n_sat = int(sat.sum())
    if n_sat:
        flags.append(f"{n_sat} saturated samples excluded")
    cap = AUTO_CAP_G / abs(base.k) if base is not None else None
    tol = float(resolve_tolerance(tolerance_counts, u[~sat], fs_hz, cap=cap)[0])
    if position_ranges is not None:
        pos = positions_from_ranges(u, position_ranges, valid=~sat, name="position_ranges (--positions)")
    else:
        pos = detect_quasi_static(u, fs_hz, tolerance=tol, min_duration_s=min_duration_s,
                                  min_separation=min_separation_counts, valid=~sat)
    vals = pos.values(statistic)[:, 0] if pos.n_positions else np.zeros(0)
    if pos.n_positions < 2:
        raise CalibrationError(
            f"{where}: found {pos.n_positions} distinct static position(s); the two-position calibration "
            f"needs 2 (axis parallel and anti-parallel to gravity, each held {min_duration_s:g} s within "
            f"{tol:.0f} counts), or pass position_ranges (--positions A:B,...)")
    ip, ia = int(np.argmax(vals)), int(np.argmin(vals))
    p, a = vals[ip], vals[ia]
    if check_kind and base is not None:
        expect = 2.0 / abs(base.k)
        if (p - a) < min_span_fraction * expect:
            raise CalibrationError(
                f"{where}: its static positions span only {p - a:.0f} counts; a flip from +1 g to -1 g on "
                f"this {spec.unit} accelerometer {spec.axis} axis should span about {expect:.0f} counts "
                f"(base profile); is it a gyroscope, or were both positions recorded? "
                "(pass check_kind=False, or --no-check-kind, to calibrate anyway)")
        lv_p, lv_a = base.k * p + base.b, base.k * a + base.b
        if abs(lv_p - 1.0) > max_level_error_g or abs(lv_a + 1.0) > max_level_error_g:
            raise CalibrationError(
                f"{where}: the base profile reads its two static positions as {lv_p:+.2f} g and {lv_a:+.2f} g; "
                f"a two-position calibration needs the axis parallel (+1 g) and anti-parallel (-1 g) to "
                f"gravity (within {max_level_error_g:g} g): was the axis turned over? "
                "(pass check_kind=False, or --no-check-kind, to calibrate anyway)")
    k, b = two_position_constants(p, a)
    after = float(np.sqrt(np.mean([(k * p + b - 1.0) ** 2, (k * a + b + 1.0) ** 2])))
    before = float("nan")
    if base is not None:
        before = float(np.sqrt(np.mean([(base.k * p + base.b - 1.0) ** 2, (base.k * a + base.b + 1.0) ** 2])))
        if abs(k / base.k - 1.0) > MAX_SCALE_CHANGE:
            flags.append(f"k = {k:.4g} g per count is {100 * (k / base.k - 1):+.0f} % from the base profile's "
                         f"{base.k:.4g}")
    return TwoPositionCalibration(k=k, b=b, plus_counts=float(p), minus_counts=float(a), positions=pos,
                                  plus_index=ip, minus_index=ia, residual_before_g=before,
                                  residual_after_g=after, n_saturated=n_sat, channel=channel,
                                  flags=tuple(flags))


@dataclass(frozen=True, eq=False)
class BiaxialCalibration:
    """Both axes of a leg unit's biaxial accelerometer, with a joint check.

    Attributes
    ----------
    unit : str
    x, z : TwoPositionCalibration
    positions : QuasiStaticPositions
        Positions detected on both channels together (columns x, z).
    norm_residual_before_g, norm_residual_after_g : float
        RMS over those positions of ``hypot(a_x, a_z) - 1`` g with the base
        profile's constants and with the new ones: a check that is not zero
        by construction (in the positions where one axis is at +-1 g the
        other must read 0 g).
    """

    unit: str
    x: TwoPositionCalibration
    z: TwoPositionCalibration
    positions: QuasiStaticPositions
    norm_residual_before_g: float
    norm_residual_after_g: float


def calibrate_biaxial_unit(rec: GaitWatchRecording, unit: str, profile: DeviceProfile | None = None,
                           **kwargs) -> BiaxialCalibration:
    """Two-position calibration of a leg unit's X and Z accelerometer axes.

    Parameters
    ----------
    rec : GaitWatchRecording
        The four-position recording of the unit (figure 3.4).
    unit : str
        ``"left_shank"``, ``"left_thigh"``, ``"right_shank"`` or ``"right_thigh"``.
    profile : DeviceProfile, optional
        Channel map and base constants (default: the manual's).
    **kwargs
        Passed to :func:`calibrate_two_position`.

    Returns
    -------
    BiaxialCalibration
    """
    p = profile or default_profile()
    chx, chz = p.channel_of(unit, "acc", "x"), p.channel_of(unit, "acc", "z")
    cx = calibrate_two_position(rec.channel(chx), rec.fs_hz, channel=chx, profile=p, **kwargs)
    cz = calibrate_two_position(rec.channel(chz), rec.fs_hz, channel=chz, profile=p, **kwargs)
    both = np.stack([rec.channel(chx), rec.channel(chz)], axis=1).astype(float)
    valid = ~saturated_counts(both)
    tol = resolve_tolerance(kwargs.get("tolerance_counts", "auto"), both[valid], rec.fs_hz,
                            cap=[AUTO_CAP_G / abs(cx.k), AUTO_CAP_G / abs(cz.k)])
    pos = detect_quasi_static(both, rec.fs_hz, tolerance=tol, min_duration_s=kwargs.get("min_duration_s", 1.0),
                              min_separation=kwargs.get("min_separation_counts"), valid=valid)
    m = pos.values(kwargs.get("statistic", "mean"))

    def rms_norm(calx, calz):
        if m.shape[0] == 0:
            return float("nan")
        return float(np.sqrt(np.mean((np.hypot(calx.k * m[:, 0] + calx.b, calz.k * m[:, 1] + calz.b) - 1) ** 2)))

    bx, bz = p.acc.get(unit, {}).get("x"), p.acc.get(unit, {}).get("z")
    before = rms_norm(bx, bz) if bx is not None and bz is not None else float("nan")
    return BiaxialCalibration(unit=unit, x=cx, z=cz, positions=pos, norm_residual_before_g=before,
                              norm_residual_after_g=rms_norm(cx, cz))
