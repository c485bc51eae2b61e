"""Ellipsoid calibrations of the trunk's triaxial accelerometer and magnetometer (manual sections 3.0.4-3.0.5).

- :func:`calibrate_trunk_accelerometer`: the ellipsoid fit
  (:func:`~gaitwatch_lib.calibration.ellipsoid_fit.fit_ellipsoid`) on the
  detected quasi-static positions, each trimmed to its still core (the lab
  fed the whole raw signal to its fit, a defect not copied here); for a
  unit turned by hand the gyroscope lets the fit model the rigid-body
  acceleration (:func:`~gaitwatch_lib.calibration.ellipsoid_fit.rigid_body_matrices`).
- :func:`calibrate_magnetometer`: the fit on every valid de-multiplexed
  sample of the random-motion recording (:func:`magnetometer_saturation`
  leaves out the clipped ones).
- :func:`broad_accelerometer_calibration`: the accelerometer's calibration
  on an already calibrated unit turned by hand, in m/s^2 (the BROAD data set).
- ``*_recording``: the same on the channels a device profile names.

Units: raw ADC counts in, g / Gauss out; body axes as in
:mod:`gaitwatch_lib.conventions`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gaitwatch_lib import _checks
from gaitwatch_lib.calibration.common import AUTO_CAP_G, MAX_SCALE_CHANGE, resolve_tolerance, saturated_counts
from gaitwatch_lib.calibration.ellipsoid_fit import (ELLIPSOID_N_PARAMS, EllipsoidFit, fit_ellipsoid,
    rigid_body_matrices)
from gaitwatch_lib.calibration.quasi_static import (QuasiStaticPositions, detect_quasi_static, noise_sigma,
    positions_from_ranges)
from gaitwatch_lib.conventions import STANDARD_GRAVITY_MS2
from gaitwatch_lib.device.profile import DeviceProfile, EllipsoidCal, apply_ellipsoid, default_profile
from gaitwatch_lib.io.recording import GaitWatchRecording, MAG_CHANNEL, demultiplex_magnetometer

#: Bounds of each de-offset magnetometer axis that channel 23 can carry
#: (table 2.3 ranges; a value at a bound is clipped: saturated).
MAG_AXIS_BOUNDS_COUNTS = ((-12768.0, 9999.0), (-10000.0, 9999.0), (-10000.0, 12763.0))
#: Still-core trimming of the accelerometer's positions, noise sigma (see
#: :func:`calibrate_trunk_accelerometer`).
CORE_N_SIGMA = 3.0
#: Moving average of the still-core trimming, seconds.
CORE_SMOOTH_S = 0.05
#: Correlation length of the magnetometer's residuals for its standard errors, samples (2 s at 200 Hz).
MAG_SE_LAG_SAMPLES = 400


@dataclass(frozen=True, eq=False)
class EllipsoidCalibration:
    """A trunk accelerometer or magnetometer calibration with its diagnostics.

    Attributes
    ----------
    fit : EllipsoidFit
        ``S`` (counts per reference unit) and ``b`` (counts).
    sensor : str
        ``"acc"`` or ``"mag"``.
    radius : float
        Reference magnitude (g or Gauss; any unit the points are fitted against).
    positions : QuasiStaticPositions or None
        The detected quasi-static positions the fit used (accelerometer);
        None when every valid sample was used (magnetometer).
    points : ndarray, shape (n, 3)
        The raw vectors fitted, counts.
    residual_before, residual_after : float
        RMS of ``|v_cal| - radius`` over ``points`` with the base
        calibration and with the new one, reference units (g or Gauss).
    residual_before_pct, residual_after_pct : float
        The same, percent of ``radius``.
    max_residual_after_pct : float
    n_saturated : int
        Saturated samples excluded.
    channels : tuple of int
    flags : tuple of str
    """

    fit: EllipsoidFit
    sensor: str
    radius: float
    positions: QuasiStaticPositions | None
    points: np.ndarray
    residual_before: float
    residual_after: float
    n_saturated: int
    channels: tuple[int, ...] = ()
    flags: tuple[str, ...] = ()

    @property
    def S(self) -> np.ndarray:
        return self.fit.S

    @property
    def b(self) -> np.ndarray:
        return self.fit.b

    @property
    def residual_before_pct(self) -> float:
        return 100 * self.residual_before / self.radius

    @property
    def residual_after_pct(self) -> float:
        return 100 * self.residual_after / self.radius

    @property
    def max_residual_after_pct(self) -> float:
        return 100 * self.fit.residual_max / self.radius

    @property
    def n_positions(self) -> int:
        return self.positions.n_positions if self.positions is not None else 0

    def as_cal(self) -> EllipsoidCal:
        return self.fit.as_cal()

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``gaitwatch calibrate ellipsoid --json`` prints)."""
        d = {"kind": "ellipsoid", "sensor": self.sensor, "channels": list(self.channels),
             "S": self.S.tolist(), "b": self.b.tolist(), "radius": self.radius,
             "n_points": int(self.points.shape[0]),
             "positions": ([{"start": a, "stop": b, "mean": m.tolist()}
                            for (a, b), m in zip(self.positions.intervals, self.positions.means)]
                           if self.positions is not None else None),
             "residual_before": self.residual_before, "residual_after": self.residual_after,
             "residual_before_pct": self.residual_before_pct, "residual_after_pct": self.residual_after_pct,
             "max_residual_after_pct": self.max_residual_after_pct,
             "n_saturated": self.n_saturated, "nfev": self.fit.nfev, "flags": list(self.flags),
             "b_se": self.fit.b_se.tolist(),
             "lever_arm_m": None if self.fit.lever_arm_m is None else self.fit.lever_arm_m.tolist(),
             "lever_arm_se_m": None if self.fit.lever_arm_se_m is None else self.fit.lever_arm_se_m.tolist()}
        return d


def _scale_change_flags(S, base: EllipsoidCal | None) -> list[str]:
    if base is None:
        return []
    ratio = np.diag(S) / np.diag(base.S_array)
    off = np.abs(ratio - 1.0) > MAX_SCALE_CHANGE
    if not off.any():
        return []
    return [f"scales {np.round(np.diag(S), 2).tolist()} differ from the base profile's "
            f"{np.round(np.diag(base.S_array), 2).tolist()} by up to {100 * np.max(np.abs(ratio - 1)):.0f} %: "
            "the right channels and radius (1 g, or the local field in Gauss)?"]


def _norm_rms(points, cal: EllipsoidCal | None, radius: float) -> float:
    if cal is None:
        return float("nan")
    r = np.linalg.norm(apply_ellipsoid(points, cal), axis=1) - radius
    return float(np.sqrt(np.mean(r ** 2)))


def calibrate_trunk_accelerometer(counts, fs_hz: float, *, radius: float = 1.0,
                                  base: EllipsoidCal | None = None, tolerance="auto",
                                  min_duration_s: float = 1.0, min_separation: float | None = None,
                                  statistic: str = "mean", mode_resolution: float | None = None,
                                  position_ranges: Sequence[tuple[int, int]] | None = None,
                                  saturated=None, channels: tuple[int, ...] = (),
                                  min_positions: int = ELLIPSOID_N_PARAMS, gyro_rps=None,
                                  reading: str = "gravity-positive",
                                  unit_ms2: float | None = None,
                                  core_n_sigma: float | None = CORE_N_SIGMA) -> EllipsoidCalibration:
    """Ellipsoid calibration of a triaxial accelerometer on its quasi-static positions.

    Parameters
    ----------
    counts : array_like, shape (n, 3)
        Raw x, y, z (counts; any units work, e.g. m/s^2 for real data,
        given matching ``tolerance`` and ``min_separation``).
    fs_hz : float
        Sampling rate, Hz.
    radius : float, default 1.0
        Reference magnitude: 1 g (or 9.81 for data in m/s^2 fitted against
        m/s^2).
    base : EllipsoidCal, optional
        Calibration for ``residual_before`` (e.g. the profile's); None gives NaN.
    tolerance : float, array_like (3,) or "auto", default "auto"
        Detector tolerance ``dmax`` in the data's units (counts);
        ``"auto"``: ``max(30, 8 sigma)`` per axis from the noise of the quiet
        parts (:func:`~gaitwatch_lib.calibration.common.resolve_tolerance`). Give a number for data in
        physical units (e.g. 1.0 for m/s^2).
    min_duration_s : float, default 1.0
        Shortest position, seconds.
    min_separation : float, optional
        ``dmin`` in the data's units; default ``tolerance``.
    statistic : {"mean", "mode"}, default "mean"
        Value of a position fed to the fit: its per-axis mean (more precise
        than the mode of quantised noise) or the lab's mode.
    mode_resolution : float, optional
        Bin width of the mode for float data (see :func:`~gaitwatch_lib.calibration.quasi_static.mode_1d`).
    position_ranges : sequence of (int, int), optional
        Manual override: sample ranges of the positions.
    saturated : array_like of bool, shape (n,), optional
        Samples to exclude; default: samples at the int16 rails.
    channels : tuple of int
        For the record.
    min_positions : int, default 9
        Fewest positions accepted (at least 12 with ``gyro_rps``).
    gyro_rps : array_like, shape (n, 3), optional
        Angular rate (rad/s) sample for sample, in the same right-handed
        axes as the calibrated reading: for a unit turned **by hand**, whose
        positions are never still. The fit then models the rigid-body
        acceleration about the hand's centre of rotation and fits its lever
        arm (:func:`~gaitwatch_lib.calibration.ellipsoid_fit.rigid_body_matrices`; ``fit.lever_arm_m``). Leave it out
        for positions on a table.
    reading : {"gravity-positive", "specific-force"}, default "gravity-positive"
        Sign convention of the reading, with ``gyro_rps`` (see
        :func:`~gaitwatch_lib.calibration.ellipsoid_fit.rigid_body_matrices`).
    unit_ms2 : float, optional
        m/s^2 per unit of the reference magnitude, with ``gyro_rps``;
        default ``9.80665 / radius`` (the reference is 1 g: ``radius`` 1
        fits in g, 9.80665 in m/s^2).
    core_n_sigma : float or None, default 3
        Trim every detected position to its still core: the samples whose
        0.05-s moving average stays within ``core_n_sigma`` noise sigma
        (:func:`~gaitwatch_lib.calibration.quasi_static.noise_sigma`, per axis, or as
        many robust sigma of the position's own samples when larger: a
        position held by hand keeps its tremor) of the position's median
        (:func:`~gaitwatch_lib.calibration.quasi_static.still_core`).
        The lab's 30-count tolerance takes in the start and end of the
        moves, where the hand lifts the unit; on the simulated study the
        trimming halves the calibrated ``|a|`` error. None keeps the lab's
        intervals whole (and a unit that never rests has no still core).

    Returns
    -------
    EllipsoidCalibration

    Raises
    ------
    CalibrationError
        Fewer distinct positions than ``min_positions`` (says how many were
        found), or positions that do not span an ellipsoid.

    Notes
    -----
    One point per detected position, so every orientation weighs the same
    and no transition sample (linear acceleration) reaches the fit: the
    lab's defect of fitting the whole raw signal is not copied.
    """
    v = _checks.array_n3("counts", counts)
    sat = saturated_counts(v) if saturated is None else np.asarray(saturated, dtype=bool)
    n_sat = int(sat.sum())
    flags = [f"{n_sat} saturated samples excluded"] if n_sat else []
    if position_ranges is not None:
        pos = positions_from_ranges(v, position_ranges, valid=~sat, mode_resolution=mode_resolution,
                                    name="position_ranges (--positions)")
    else:
        cap = None if base is None else AUTO_CAP_G * np.abs(np.diag(base.S_array))
        tol = resolve_tolerance(tolerance, v[~sat], fs_hz, cap=cap)
        core = None
        if core_n_sigma is not None:
            _checks.positive("core_n_sigma", core_n_sigma)
            core = core_n_sigma * np.nan_to_num(noise_sigma(v[~sat], fs_hz))
        pos = detect_quasi_static(v, fs_hz, tolerance=tol, min_duration_s=min_duration_s,
                                  min_separation=min_separation, valid=~sat, mode_resolution=mode_resolution,
                                  core_tolerance=core, core_n_mad=core_n_sigma,
                                  smooth_samples=max(1, int(round(CORE_SMOOTH_S * fs_hz))))
    pts = pos.values(statistic)
    K = None
    if gyro_rps is not None:
        gyro = np.asarray(gyro_rps, dtype=float)
        if gyro.shape != v.shape:
            raise ValueError(f"gyro_rps: shape {gyro.shape}; expected {v.shape}, sample for sample with counts")
        if statistic != "mean":
            raise ValueError(f"statistic={statistic!r} with gyro_rps: the rigid-body terms are the positions' "
                             "means, so the positions' values must be means too (statistic='mean')")
        K = rigid_body_matrices(gyro, fs_hz, pos.intervals, reading=reading,
                                unit_ms2=STANDARD_GRAVITY_MS2 / radius if unit_ms2 is None else unit_ms2)
    fit = fit_ellipsoid(pts, radius, min_points=min_positions, rigid_body=K,
                        what=f"distinct quasi-static positions ({pos.n_candidates} intervals before the "
                             "distinctness filter)")
    n_params = ELLIPSOID_N_PARAMS + (3 if K is not None else 0)
    if pos.n_positions < n_params + 3:
        flags.append(f"only {pos.n_positions} positions for {n_params} parameters: little redundancy, see the "
                     "offsets' standard errors (b_se)")
    flags += _scale_change_flags(fit.S, base)
    return EllipsoidCalibration(fit=fit, sensor="acc", radius=float(radius), positions=pos, points=pts,
                                residual_before=_norm_rms(pts, base, radius),
                                residual_after=fit.residual_rms, n_saturated=n_sat,
                                channels=tuple(channels), flags=tuple(flags))


def magnetometer_saturation(mag_counts) -> np.ndarray:
    """Samples whose de-multiplexed value sits at a bound channel 23 can carry (clipped).

    Parameters
    ----------
    mag_counts : array_like, shape (n, 3)
        De-offset magnetometer counts (:func:`~gaitwatch_lib.io.recording.demultiplex_magnetometer`).

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    m = np.asarray(mag_counts, dtype=float)
    s = np.zeros(m.shape[0], dtype=bool)
    for k, (lo, hi) in enumerate(MAG_AXIS_BOUNDS_COUNTS):
        s |= (m[:, k] <= lo + 0.5) | (m[:, k] >= hi - 0.5)
    return s


def calibrate_magnetometer(mag_counts, *, radius: float = 0.482352, base: EllipsoidCal | None = None,
                           sample_ranges: Sequence[tuple[int, int]] | None = None, step: int = 1,
                           saturated=None, channels: tuple[int, ...] = (MAG_CHANNEL,),
                           se_lag_samples: int = MAG_SE_LAG_SAMPLES) -> EllipsoidCalibration:
    """Ellipsoid calibration of the trunk magnetometer on every valid sample.

    Parameters
    ----------
    mag_counts : array_like, shape (n, 3)
        De-multiplexed x, y, z counts of the random-motion recording
        (:meth:`~gaitwatch_lib.io.recording.GaitWatchRecording.magnetometer_counts`).
    radius : float, default 0.482352
        Local field magnitude, Gauss (Munich; the profile's ``local_field_gauss``).
    base : EllipsoidCal, optional
        Calibration for ``residual_before``.
    sample_ranges : sequence of (int, int), optional
        Manual override: use only these sample ranges.
    step : int, default 1
        Use every ``step``-th valid sample (the de-multiplexed series carry
        one new value per axis every 3 samples).
    saturated : array_like of bool, shape (n,), optional
        Default :func:`magnetometer_saturation`.
    channels : tuple of int
    se_lag_samples : int, default 400
        Correlation length of the residuals, samples, for the centre's
        standard errors (Newey-West, :func:`~gaitwatch_lib.calibration.ellipsoid_fit.fit_ellipsoid`): the
        de-multiplexing and the sensor's slow (1/f) noise correlate
        neighbouring samples; 400 (2 s at 200 Hz) gives standard errors
        that match the spread of the centre about what the recording holds
        over simulated seeds (about 3 times the independent-sample value;
        ``gaitwatch bench calibration --seeds 1-20``). Noise slower
        than the recording is an offset to any fit and no standard error
        can show it.

    Returns
    -------
    EllipsoidCalibration
        ``positions`` is None.

    Notes
    -----
    The magnetometer does not feel linear acceleration, so no quasi-static
    selection is needed (manual 3.0.5): the fit of :func:`~gaitwatch_lib.calibration.ellipsoid_fit.fit_ellipsoid`
    runs on all valid samples.
    """
    m = _checks.array_n3("mag_counts", mag_counts)
    _checks.integer("step", step, minimum=1)
    sat = magnetometer_saturation(m) if saturated is None else np.asarray(saturated, dtype=bool)
    keep = ~sat & np.all(np.isfinite(m), axis=1)
    if sample_ranges is not None:
        sel = np.zeros(m.shape[0], dtype=bool)
        for a, b in sample_ranges:
            if not 0 <= int(a) < int(b) <= m.shape[0]:
                raise ValueError(f"sample_ranges (--positions): ({a}, {b}) is not within 0 <= start < stop <= "
                                 f"{m.shape[0]}")
            sel[int(a):int(b)] = True
        keep &= sel
    n_sat = int(sat.sum())
    flags = [f"{n_sat} saturated samples excluded"] if n_sat else []
    pts = m[keep][::int(step)]
    fit = fit_ellipsoid(pts, radius, what="valid magnetometer samples",
                        se_lags=max(int(se_lag_samples) // int(step), 0))
    flags += _scale_change_flags(fit.S, base)
    return EllipsoidCalibration(fit=fit, sensor="mag", radius=float(radius), positions=None, points=pts,
                                residual_before=_norm_rms(pts, base, radius), residual_after=fit.residual_rms,
                                n_saturated=n_sat, channels=tuple(channels), flags=tuple(flags))


def trunk_acc_counts(rec: GaitWatchRecording, profile: DeviceProfile | None = None) -> tuple[np.ndarray, tuple]:
    """Raw trunk accelerometer (n, 3) counts in x, y, z order, and its channels."""
    p = profile or default_profile()
    chans = tuple(p.channel_of("trunk", "acc", ax) for ax in "xyz")
    return np.stack([rec.channel(c) for c in chans], axis=1).astype(float), chans


def calibrate_trunk_acc_recording(rec: GaitWatchRecording, profile: DeviceProfile | None = None,
                                  **kwargs) -> EllipsoidCalibration:
    """:func:`calibrate_trunk_accelerometer` on the profile's trunk channels (radius 1 g)."""
    p = profile or default_profile()
    v, chans = trunk_acc_counts(rec, p)
    kwargs.setdefault("base", p.trunk_acc)
    return calibrate_trunk_accelerometer(v, rec.fs_hz, channels=chans, **kwargs)


def calibrate_magnetometer_recording(rec: GaitWatchRecording, profile: DeviceProfile | None = None,
                                     **kwargs) -> EllipsoidCalibration:
    """:func:`calibrate_magnetometer` on channel 23 (radius: the profile's local field)."""
    p = profile or default_profile()
    kwargs.setdefault("base", p.trunk_mag)
    kwargs.setdefault("radius", p.local_field_gauss)
    return calibrate_magnetometer(demultiplex_magnetometer(rec.channel(MAG_CHANNEL)), **kwargs)


# --------------------------------------------------------------------------
# A unit turned by hand, in m/s^2 (the BROAD data set)
# --------------------------------------------------------------------------

#: Detector settings for BROAD's calibrated float data (m/s^2). The trial is
#: turned by hand continuously (median 72 deg/s while moving, no pauses), so
#: its positions are short: the lab's tolerance, 30 counts at the manual's
#: trunk scale (about 261 counts per g, eq. 3.7), is 0.115 g = 1.13 m/s^2,
#: and positions last at least 0.035 s (10 samples at 285.7 Hz).
#:
#: The hand turns the unit about a centre about 9 cm away along its x axis,
#: so every position carries the rigid-body acceleration
#: ``dw/dt x r + w x (w x r)``, whose centripetal part always points at the
#: centre and shifts the fitted offset along x (-0.13 m/s^2 at these
#: settings; -0.02 ... -0.72 over those of
#: :func:`~gaitwatch_lib.benchmarks.calibration.broad_sensitivity`). With
#: the file's gyroscope the fit models it and fits the lever arm ``r``
#: (:func:`~gaitwatch_lib.calibration.ellipsoid_fit.rigid_body_matrices`):
#: it finds 8-12 cm along x, nearly halves the residual and, at these settings, brings the radius to within 0.1 %
#: of 9.81 and the offsets to a few cm/s^2 (over the grid: offsets under
#: 0.05 m/s^2 in 12 of 20 settings, radius within 0.5 % in 18). The x offset stays the least determined
#: (standard error about 0.04 m/s^2): the hand never turned the unit's -x
#: axis up, so the fit sees that side of the sphere only near its equator.
BROAD_TOLERANCE_MS2 = 1.13
BROAD_MIN_DURATION_S = 0.035


def broad_accelerometer_calibration(acc_ms2, gyro_rps, fs_hz: float, *,
                                    tolerance_ms2: float = BROAD_TOLERANCE_MS2,
                                    min_duration_s: float = BROAD_MIN_DURATION_S,
                                    lever_arm: bool = True) -> EllipsoidCalibration:
    """Quasi-static detector and ellipsoid fit on a hand-held unit's accelerometer in m/s^2.

    Parameters
    ----------
    acc_ms2 : array_like, shape (n, 3)
        Specific force, m/s^2 (BROAD's ``imu_acc``).
    gyro_rps : array_like, shape (n, 3)
        Angular rate, rad/s, same axes (BROAD's ``imu_gyr``).
    fs_hz : float
        Sampling rate, Hz.
    tolerance_ms2 : float, default 1.13
        Detector tolerance, m/s^2.
    min_duration_s : float, default 0.035
        Shortest position, seconds.
    lever_arm : bool, default True
        Model the rigid-body acceleration of the hand's rotation (fits the
        lever arm); False fits the 9 parameters alone.

    Returns
    -------
    EllipsoidCalibration
        Reference radius 1 (g): ``S`` in m/s^2 per g, so its cube-root
        determinant is the sphere's radius in m/s^2.
    """
    acc = np.asarray(acc_ms2, dtype=float)
    return calibrate_trunk_accelerometer(acc, fs_hz, radius=1.0, tolerance=tolerance_ms2,
                                         min_duration_s=min_duration_s,
                                         saturated=~np.all(np.isfinite(acc), axis=1),
                                         gyro_rps=gyro_rps if lever_arm else None, reading="specific-force",
                                         unit_ms2=STANDARD_GRAVITY_MS2, core_n_sigma=None)
