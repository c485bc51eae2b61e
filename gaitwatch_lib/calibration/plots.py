"""Figures of axis identification and calibration (manual figures 2.4-2.9 and 3.1-3.10).

Each function takes the results of :mod:`gaitwatch_lib.calibration.axes` or
of the calibrations (:mod:`~gaitwatch_lib.calibration.gyro`,
:mod:`~gaitwatch_lib.calibration.trunk`; and the raw signal they came from) and
returns a :class:`matplotlib.figure.Figure` showing what the automatic step
found; none calls ``plt.show()``. Style: :mod:`gaitwatch_lib.figures`.
Time in seconds, raw signals in counts, calibrated ones in g or Gauss
(frames and signs: :mod:`gaitwatch_lib.conventions`). Long signals are drawn
decimated to the axes' pixel columns (min and max per column:
:func:`gaitwatch_lib.figures.plot_trace`); point clouds every k-th sample.
Every figure is laid out with fixed margins
(:func:`gaitwatch_lib.figures.fixed_layout`), not by the constrained
layout's solver at every draw (about a third of a figure's drawing time).

============================  ===========================================
manual figure                 function
============================  ===========================================
2.4, 2.5, 2.6                 :func:`plot_accelerometer_identification`
2.8                           :func:`plot_gyro_identification`
2.9                           :func:`plot_magnetometer_identification`
3.1, 3.4                      :func:`plot_quasi_static_positions`
3.2, 3.3, 3.5, 3.6            :func:`plot_point_cloud`
3.7                           :func:`plot_calibrated_vs_raw`
3.9, 3.10                     :func:`plot_gyro_calibration`
3.9, 3.10 for every axis      :func:`plot_gyro_calibration_grid`
(per-turn integrals)          :func:`plot_turn_scales`, :func:`plot_turn_scales_grid`
============================  ===========================================
"""

from __future__ import annotations

import numpy as np

from gaitwatch_lib.calibration.axes import gyro_first_turn, identification_positions
from gaitwatch_lib.calibration.gyro import GyroCalibration
from gaitwatch_lib.calibration.quasi_static import QuasiStaticPositions
from gaitwatch_lib.calibration.trunk import EllipsoidCalibration
from gaitwatch_lib.device.profile import apply_ellipsoid, default_profile
from gaitwatch_lib.figures import fixed_layout, new_figure, plot_trace
from gaitwatch_lib.io.recording import MAG_CHANNEL, GaitWatchRecording, demultiplex_magnetometer

_SHADE = dict(color="#2ca02c", alpha=0.15, lw=0)
_AXIS_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c")


def _shade(ax, intervals, fs_hz, label=None, **kw):
    style = {**_SHADE, **kw}
    for i, (a, b) in enumerate(intervals):
        ax.axvspan(a / fs_hz, b / fs_hz, label=label if i == 0 else None, **style)


def plot_quasi_static_positions(signal, fs_hz: float, positions: QuasiStaticPositions, *,
                                labels=("x", "y", "z"), title: str = "", ylabel: str = "counts",
                                statistic: str = "mean"):
    """Signal with the detected quasi-static positions and their values (figures 3.1, 3.4).

    Parameters
    ----------
    signal : array_like, shape (n,) or (n, m)
        Raw signal (counts), one column per axis.
    fs_hz : float
    positions : QuasiStaticPositions
        From :func:`~gaitwatch_lib.calibration.quasi_static.detect_quasi_static` (or a
        calibration result's ``positions``).
    labels : sequence of str
        Axis names for the legend.
    title, ylabel : str
    statistic : {"mean", "mode"}
        Which per-position value is drawn as a horizontal bar.

    Returns
    -------
    matplotlib.figure.Figure
    """
    x = np.asarray(signal, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    t = np.arange(x.shape[0]) / fs_hz
    fig, axs = new_figure(1, 1, height_in=3.2)
    ax = axs[0, 0]
    for k in range(x.shape[1]):
        plot_trace(ax, t, x[:, k], color=_AXIS_COLORS[k % 3], lw=0.7, label=labels[k] if k < len(labels) else None)
    _shade(ax, positions.intervals, fs_hz, label=f"{positions.n_positions} positions")
    vals = positions.values(statistic)
    for (a, b), v in zip(positions.intervals, vals):
        for k in range(x.shape[1]):
            ax.hlines(v[k], a / fs_hz, b / fs_hz, color="k", lw=1.5)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title or f"Quasi-static positions ({positions.n_candidates} intervals, "
                          f"{positions.n_positions} distinct)")
    ax.legend(loc="upper right", ncol=4)
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5)


def _sphere_wire(ax, radius, color="#999999"):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    ax.plot_wireframe(radius * np.cos(u) * np.sin(v), radius * np.sin(u) * np.sin(v), radius * np.cos(v),
                      color=color, lw=0.3, alpha=0.6)


def ellipsoid_surface(S, b, radius: float = 1.0, *, n_lon: int = 25, n_lat: int = 13):
    """Grid of raw vectors on the fitted ellipsoid ``v = S m + b``, ``|m| = radius`` (eq. 3.2).

    Parameters
    ----------
    S : array_like, shape (3, 3)
        Scale / non-orthogonality matrix, counts per reference unit.
    b : array_like, shape (3,)
        Centre, counts.
    radius : float, default 1
        Reference magnitude (1 g, or the local field in Gauss).
    n_lon, n_lat : int, default 25, 13
        Grid lines in longitude (0 to 360 deg) and latitude (pole to pole).

    Returns
    -------
    x, y, z : ndarray, shape (n_lat, n_lon)
        Counts, for ``plot_wireframe``.

    Examples
    --------
    >>> import numpy as np
    >>> x, y, z = ellipsoid_surface(np.diag([2.0, 3.0, 4.0]), [1.0, 0.0, 0.0], 1.0)
    >>> float(np.max(x)), float(np.max(z))
    (3.0, 4.0)
    """
    S = np.asarray(S, dtype=float)
    b = np.asarray(b, dtype=float)
    if S.shape != (3, 3) or b.shape != (3,):
        raise ValueError(f"S must be (3, 3) and b (3,); got {S.shape} and {b.shape}")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius={radius!r}: a positive magnitude (g or Gauss)")
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n_lon), np.linspace(0, np.pi, n_lat))
    m = radius * np.stack([np.cos(u) * np.sin(w), np.sin(u) * np.sin(w), np.cos(w)], axis=-1)
    v = m @ S.T + b
    return v[..., 0], v[..., 1], v[..., 2]


def plot_point_cloud(cal: EllipsoidCalibration, raw_samples=None, *, title: str = "", max_points: int = 3000):
    """3-D point cloud before and after calibration, against the sphere (figures 3.2, 3.3, 3.5, 3.6).

    Parameters
    ----------
    cal : EllipsoidCalibration
        Its ``points`` (raw counts) are drawn raw (left, with the fitted
        ellipsoid, ``v = S m + b`` over ``|m| = cal.radius`` (eq. 3.2), and its
        centre) and calibrated (right, with the sphere of radius
        ``cal.radius``).
    raw_samples : array_like, shape (n, 3), optional
        Every raw sample (e.g. the whole accelerometer recording), drawn
        faintly behind the fitted points, to show what the detector left out.
    title : str
    max_points : int, default 3000
        Points drawn at most (evenly subsampled).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(1, 2, height_in=3.6, subplot_kw={"projection": "3d"})[0]
    ax0, ax1 = fig.axes
    pts = np.asarray(cal.points, dtype=float)
    step = max(1, -(-pts.shape[0] // max_points))  # ceil: never more than max_points
    unit = "g" if cal.sensor == "acc" else "Gauss"
    if raw_samples is not None:
        r = np.asarray(raw_samples, dtype=float)
        r = r[np.all(np.isfinite(r), axis=1)]
        rs = max(1, -(-r.shape[0] // max_points))
        ax0.scatter(*r[::rs].T, s=1, color="#bbbbbb", alpha=0.4, label="all samples")
    ax0.scatter(*pts[::step].T, s=14 if cal.positions is not None else 1, color="#1f77b4", label="fitted",
                depthshade=False)
    ax0.plot_wireframe(*ellipsoid_surface(cal.S, cal.b, cal.radius), color="#d62728", lw=0.3, alpha=0.5)
    ax0.scatter(*cal.b, s=30, color="#d62728", marker="+", label="fitted ellipsoid, centre b")
    ax0.set_title("raw (counts)")
    ax0.legend(loc="upper left", fontsize=7)
    calib = apply_ellipsoid(pts, cal.as_cal())
    _sphere_wire(ax1, cal.radius)
    ax1.scatter(*calib[::step].T, s=14 if cal.positions is not None else 1, color="#2ca02c", depthshade=False)
    ax1.set_title(f"calibrated ({unit}): |v| - R RMS {cal.residual_after_pct:.2f} %")
    for ax in (ax0, ax1):
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("z")
        try:
            ax.set_box_aspect((1, 1, 1))
        except AttributeError:  # pragma: no cover - old matplotlib
            pass
    fig.suptitle(title or f"{'Trunk accelerometer' if cal.sensor == 'acc' else 'Magnetometer'}: "
                          f"{cal.points.shape[0]} {'positions' if cal.positions is not None else 'samples'}, "
                          f"sphere of radius {cal.radius:g} {unit}")
    return fixed_layout(fig, left_in=0.2, right_in=0.3, bottom_in=0.25, top_in=0.55, wspace_in=0.6)


def plot_calibrated_vs_raw(raw_counts, cal: EllipsoidCalibration, fs_hz: float, *, title: str = ""):
    """Raw and calibrated signals of the three axes (figure 3.7).

    Parameters
    ----------
    raw_counts : array_like, shape (n, 3)
        Raw x, y, z counts (e.g. de-multiplexed channel 23).
    cal : EllipsoidCalibration
    fs_hz : float
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    raw = np.asarray(raw_counts, dtype=float)
    t = np.arange(raw.shape[0]) / fs_hz
    calib = apply_ellipsoid(raw, cal.as_cal())
    fig, axes = new_figure(3, 2, height_in=5.0, sharex=True)
    unit = "g" if cal.sensor == "acc" else "Gauss"
    for k, name in enumerate("xyz"):
        plot_trace(axes[k, 0], t, raw[:, k], color=_AXIS_COLORS[k], lw=0.6)
        axes[k, 0].set_ylabel(f"{name} (counts)")
        plot_trace(axes[k, 1], t, calib[:, k], color=_AXIS_COLORS[k], lw=0.6)
        axes[k, 1].set_ylabel(f"{name} ({unit})")
    axes[0, 0].set_title("raw")
    axes[0, 1].set_title("calibrated")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title or f"{'Trunk accelerometer' if cal.sensor == 'acc' else 'Magnetometer'}: raw vs calibrated")
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5, top_in=0.6, wspace_in=0.85, hspace_in=0.15)


def plot_gyro_calibration(raw, cal: GyroCalibration, *, title: str = ""):
    """Raw angular rate with the detected static period and positive turns (figures 3.9, 3.10).

    Parameters
    ----------
    raw : array_like, shape (n,)
        The channel's raw counts.
    cal : GyroCalibration
        Its static intervals, used turns (each labelled with its ``k``) and
        rejected turns are marked; the bias is a horizontal line.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    u = np.asarray(raw, dtype=float)
    fs = cal.fs_hz
    t = np.arange(u.size) / fs
    fig, axs = new_figure(1, 1, height_in=3.2)
    ax = axs[0, 0]
    plot_trace(ax, t, u, color="#ff7f0e", lw=0.7, label="raw")
    _shade(ax, cal.static_intervals, fs, label="static (bias)", color="#1f77b4")
    _shade(ax, cal.turns, fs, label="positive turns", color="#2ca02c", alpha=0.25)
    _shade(ax, cal.rejected_turns, fs, label="rejected turns", color="#d62728", alpha=0.25)
    ax.axhline(cal.bias, color="k", lw=0.8, ls="--", label=f"bias {cal.bias:.0f}")
    top = np.nanmax(u)
    for (a, b), k in zip(cal.turns, cal.turn_scales):
        ax.text(0.5 * (a + b) / fs, top, f"{k:.3f}", ha="center", va="bottom", fontsize=7)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("counts")
    ax.set_title(title or (f"Gyroscope{' channel ' + str(cal.channel) if cal.channel else ''}: "
                           f"k = {cal.scale:.4f} counts per deg/s (sense {cal.sense:+d}), b = {cal.bias:.0f}"))
    ax.legend(loc="best", ncol=3, framealpha=0.9)
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5)


def plot_turn_scales(cal: GyroCalibration, *, reference_k: float | None = None, title: str = ""):
    """Per-turn scale factors (trapezoid integrals over 180 deg) with their mean and spread.

    Parameters
    ----------
    cal : GyroCalibration
    reference_k : float, optional
        A value to compare with (e.g. table 3.2 or the simulated truth).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axs = new_figure(1, 1, height_in=2.8)
    ax = axs[0, 0]
    k = np.asarray(cal.turn_scales, dtype=float)
    ax.plot(np.arange(1, k.size + 1), k, "o", color="#2ca02c", label="per turn")
    ax.axhline(cal.scale, color="k", lw=1, label=f"mean {cal.scale:.4f}")
    if k.size > 1:
        sd = np.std(k)
        ax.axhspan(cal.scale - sd, cal.scale + sd, color="k", alpha=0.08,
                   label=f"+-1 SD ({cal.scale_spread_pct:.2f} %)")
    if reference_k is not None:
        ax.axhline(reference_k, color="#d62728", ls="--", lw=1, label=f"reference {reference_k:.4f}")
    ax.set_xlabel("turn")
    ax.set_ylabel("k (counts per deg/s)")
    ax.set_title(title or f"Scale factor of each of the {k.size} positive {cal.turn_angle_deg:g}-degree turns")
    ax.legend(loc="best")
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5)


def _grid(n: int, ncols: int, height_per_row_in: float, **kw):
    nrows = max(1, -(-n // ncols))
    fig, axs = new_figure(nrows, ncols, height_in=height_per_row_in * nrows + 0.5, **kw)
    fixed_layout(fig, left_in=0.55, bottom_in=0.4, top_in=0.45, wspace_in=0.5, hspace_in=0.35)
    flat = list(axs.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def plot_gyro_calibration_grid(raws, cals, *, ncols: int = 3, title: str = ""):
    """Every gyroscope axis's raw signal with its static period and turns marked, one small panel each.

    The compact form of :func:`plot_gyro_calibration` (figures 3.9, 3.10)
    for a whole study.

    Parameters
    ----------
    raws : mapping key -> array_like, shape (n,)
        Raw counts of each axis's channel, keyed like ``cals``.
    cals : mapping key -> GyroCalibration
        E.g. :attr:`~gaitwatch_lib.calibration.study.StudyCalibration.gyro`
        (keys ``(unit, axis)``; a key's text is the panel title).
    ncols : int, default 3
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        One panel per axis: the signal, the static samples (blue), the used
        positive turns (green), the rejected turns (red), the bias (dashed).
    """
    keys = list(cals)
    missing = [k for k in keys if k not in raws]
    if missing:
        raise KeyError(f"raws: no signal for {missing}; it has {list(raws)}")
    if not keys:
        raise ValueError("cals: no gyroscope calibration to draw")
    fig, axs = _grid(len(keys), ncols, 1.55)
    for ax, key in zip(axs, keys):
        c = cals[key]
        u = np.asarray(raws[key], dtype=float)
        fs = c.fs_hz
        plot_trace(ax, np.arange(u.size) / fs, u, color="#ff7f0e", lw=0.5)
        _shade(ax, c.static_intervals, fs, color="#1f77b4")
        _shade(ax, c.turns, fs, color="#2ca02c", alpha=0.3)
        _shade(ax, c.rejected_turns, fs, color="#d62728", alpha=0.3)
        ax.axhline(c.bias, color="k", lw=0.6, ls="--")
        name = " ".join(key).replace("_", " ") if isinstance(key, tuple) else str(key)
        ax.set_title(f"{name}: {c.n_turns} turns, k {c.scale:.3f}", fontsize=8)
        ax.tick_params(labelsize=6)
    for ax in axs[-ncols:]:
        ax.set_xlabel("time (s)", fontsize=7)
    fig.suptitle(title or "Gyroscopes: static samples (blue), positive turns used (green), rejected (red), "
                          "bias (dashed)", fontsize=9)
    return fig


def plot_turn_scales_grid(cals, *, reference_k=None, ncols: int = 4, title: str = ""):
    """Per-turn scale factors of every gyroscope axis, one small panel each.

    The compact form of :func:`plot_turn_scales`: each turn's
    ``k = (1 / 180 deg) * integral (u_raw - b) dt`` (eq. 3.13-3.20), the mean
    (black) with +-1 SD (grey band) and a reference (red, dashed).

    Parameters
    ----------
    cals : mapping key -> GyroCalibration
    reference_k : mapping key -> float, optional
        Values to compare with, e.g. table 3.2's or the simulated truth's
        ``k`` (counts per deg/s), keyed like ``cals``; keys left out get no
        line.
    ncols : int, default 4
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    keys = list(cals)
    if not keys:
        raise ValueError("cals: no gyroscope calibration to draw")
    ref = dict(reference_k or {})
    fig, axs = _grid(len(keys), ncols, 1.45)
    for ax, key in zip(axs, keys):
        c = cals[key]
        k = np.asarray(c.turn_scales, dtype=float)
        ax.plot(np.arange(1, k.size + 1), k, "o", ms=3, color="#2ca02c")
        ax.axhline(c.scale, color="k", lw=0.8)
        if k.size > 1:
            sd = np.std(k)
            ax.axhspan(c.scale - sd, c.scale + sd, color="k", alpha=0.08, lw=0)
        if key in ref and ref[key] is not None:
            ax.axhline(ref[key], color="#d62728", ls="--", lw=0.8)
        name = " ".join(key).replace("_", " ") if isinstance(key, tuple) else str(key)
        ax.set_title(f"{name} (SD {c.scale_spread_pct:.2f} %)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.ticklabel_format(axis="y", useOffset=False)
    for ax in axs[-ncols:]:
        ax.set_xlabel("turn", fontsize=7)
    fig.suptitle(title or "k of each positive 180-degree turn (counts per deg/s): mean (black), +-1 SD (grey), "
                          "reference (red)", fontsize=9)
    return fig


def _down_up_pair(positions, chans, evidence):
    """Index of the consecutive pair (i, i + 1) whose change (down minus up) is the evidence's, or None."""
    want = np.array([evidence.per_channel.get(c, np.nan) for c in chans], dtype=float)
    for i in range(positions.n_positions - 1):
        if np.allclose(positions.modes[i] - positions.modes[i + 1], want, rtol=1e-9, atol=1e-6):
            return i
    return None


def plot_accelerometer_identification(rec: GaitWatchRecording, evidence, *, channels=None, profile=None,
                                      title: str = ""):
    """Accelerometer channels of an identification recording with the down and up positions (figures 2.4-2.6).

    Parameters
    ----------
    rec : GaitWatchRecording
    evidence : AxisEvidence or sequence of AxisEvidence
        From :func:`~gaitwatch_lib.calibration.axes.identify_axes` (``result.evidence``),
        of one unit's accelerometer.
    channels : sequence of int, optional
        Channels to draw (default: every accelerometer channel of the
        evidence's unit in ``profile``, as figure 2.4 shows the three
        trunk axes, plus any channel whose change is larger than 5 % of the
        winner's).
    profile : DeviceProfile, optional
        The identification's reference (default: the shipped profile): its
        channel map names the unit's channels, its scales cap the
        detector's tolerance (:func:`~gaitwatch_lib.calibration.axes.identification_positions`).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Every detected static position is shaded grey; for each identified
        axis the pair that identified it is shaded green (down, the larger
        reading: ``+1 g`` with the gravity-positive convention of
        :mod:`gaitwatch_lib.conventions`) and red (up), labelled with the
        axis; the identified channel is drawn thick.
    """
    ev = list(evidence) if isinstance(evidence, (list, tuple)) else [evidence]
    ref = profile or default_profile()
    if channels is None:
        chans = set()
        for e in ev:
            top = max(abs(v) for v in e.per_channel.values()) or 1.0
            chans |= {c for c, v in e.per_channel.items() if abs(v) > 0.05 * top}
            chans |= {c.channel for c in ref.channels if c.sensor == "acc" and c.unit == e.unit}
        channels = sorted(chans)
    t = rec.time_s
    fs = rec.fs_hz
    fig, axs = new_figure(1, 1, height_in=3.4)
    ax = axs[0, 0]
    cand, pos = identification_positions(rec, ref)
    if pos is not None and pos.n_positions:
        _shade(ax, pos.intervals, fs, label=f"{pos.n_positions} static positions", color="#999999", alpha=0.12)
    winners = {e.channel: e for e in ev}
    for c in channels:
        e = winners.get(c)
        lab = (f"ch {c} = {e.unit} {e.axis.upper()} ({'+1' if e.sense > 0 else '-1'})" if e else f"ch {c}")
        plot_trace(ax, t, rec.channel(c), lw=1.4 if e else 0.7, alpha=1 if e else 0.7, label=lab)
    first = True
    for e in ev:
        i = _down_up_pair(pos, cand, e) if pos is not None else None
        if i is None:
            continue
        (a0, b0), (a1, b1) = pos.intervals[i], pos.intervals[i + 1]
        ax.axvspan(a0 / fs, b0 / fs, color="#2ca02c", alpha=0.25, lw=0, label="down" if first else None)
        ax.axvspan(a1 / fs, b1 / fs, color="#d62728", alpha=0.25, lw=0, label="up" if first else None)
        first = False
        for a, b, word in ((a0, b0, "down"), (a1, b1, "up")):
            ax.text(0.5 * (a + b) / fs, 1.0, f"{e.axis.upper()} {word}", transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=7)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("counts")
    ax.set_title(title or "Accelerometer identification: axis pointed down, then up", pad=12)
    ax.legend(loc="best", fontsize=7)
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5, top_in=0.5)


def plot_gyro_identification(rec: GaitWatchRecording, evidence, *, n_others: int = 2, title: str = ""):
    """The identified gyroscope channel and its first turn (figure 2.8).

    Parameters
    ----------
    rec : GaitWatchRecording
    evidence : AxisEvidence
        Of a gyroscope axis.
    n_others : int, default 2
        Runner-up channels drawn for comparison.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Signals about their resting level; the threshold (+-30 % of the
        largest excursion) dashed and the first turn shaded (green:
        positive, sense +1; red: negative, -1): each found by
        :func:`~gaitwatch_lib.calibration.axes.gyro_first_turn`, the function
        :func:`~gaitwatch_lib.calibration.axes.identify_gyro_axis` runs on
        every channel (with its default settings).
    """
    t = rec.time_s
    fs = rec.fs_hz
    fig, axs = new_figure(1, 1, height_in=3.0)
    ax = axs[0, 0]
    order = sorted(evidence.per_channel, key=lambda c: -abs(evidence.per_channel[c]))
    for c in order[1:1 + n_others]:
        rest_c = gyro_first_turn(rec.channel(c), fs).rest
        plot_trace(ax, t, rec.channel(c).astype(float) - rest_c, lw=0.6, alpha=0.6, label=f"ch {c}")
    u = rec.channel(evidence.channel).astype(float)
    first = gyro_first_turn(u, fs)
    rest, thr, turn = first.rest, first.threshold, first.first_turn
    plot_trace(ax, t, u - rest, lw=1.2, color="#ff7f0e",
            label=f"ch {evidence.channel} = {evidence.unit} {evidence.axis.upper()}, first turn "
                  f"{'positive (+1)' if evidence.sense > 0 else 'negative: sense -1'}")
    for sgn in (1, -1):
        ax.axhline(sgn * thr, color="k", lw=0.6, ls="--", label="30 % of the largest excursion" if sgn > 0 else None)
    if turn is not None:
        a, b = turn
        ax.axvspan(a / fs, b / fs, color="#2ca02c" if evidence.sense > 0 else "#d62728", alpha=0.25, lw=0,
                   label="first turn")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("counts about the resting level")
    ax.set_title(title or "Gyroscope identification: turned right, then left")
    ax.legend(loc="lower right", fontsize=6, ncol=2, framealpha=0.9)
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5)


def plot_magnetometer_identification(rec: GaitWatchRecording, evidence=None, *, title: str = ""):
    """The three de-multiplexed channel-23 series while turning about one axis (figure 2.9).

    Parameters
    ----------
    rec : GaitWatchRecording
    evidence : AxisEvidence, optional
        Of a magnetometer axis: the least varying series is named.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = demultiplex_magnetometer(rec.channel(MAG_CHANNEL))
    t = rec.time_s
    fig, axs = new_figure(1, 1, height_in=3.0)
    ax = axs[0, 0]
    offsets = (-20000, 0, 20000)
    for k, off in enumerate(offsets):
        sd = np.nanstd(m[:, k])
        win = evidence is not None and evidence.series_offset == off
        plot_trace(ax, t, m[:, k], lw=1.4 if win else 0.7, color=_AXIS_COLORS[k],
                label=f"offset {off:+d}: SD {sd:.0f}" + (f"  -> axis {evidence.axis.upper()}" if win else ""))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("counts (offset removed)")
    ax.set_title(title or "Magnetometer identification: the least varying series is the vertical axis")
    ax.legend(loc="best", fontsize=7)
    return fixed_layout(fig, left_in=0.75, bottom_in=0.5)


def plot_identification(trial, identification, reference=None):
    """The evidence figure of one identification trial (accelerometer, gyroscope or magnetometer).

    Parameters
    ----------
    trial : gaitwatch_lib.calibration.axes.IdentificationTrial
    identification : gaitwatch_lib.calibration.axes.AxisIdentification
        Its ``evidence`` is matched to the trial by name.
    reference : DeviceProfile, optional
        The profile the identification was run with (its channel map gives
        the detector's candidates and caps); default ``identification.profile``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ev = [e for e in identification.evidence if e.name == trial.name]
    title = f"{trial.name}: {trial.unit.replace('_', ' ')} {trial.sensor} {trial.axis.upper()}"
    if trial.sensor == "acc":
        return plot_accelerometer_identification(trial.recording, ev, profile=reference or identification.profile,
                                                 title=title + " (cf. figures 2.4-2.6)")
    if trial.sensor == "gyro":
        return plot_gyro_identification(trial.recording, ev[0], title=title + " (cf. figure 2.8)")
    return plot_magnetometer_identification(trial.recording, ev[0] if ev else None,
                                            title=title + " (cf. figure 2.9)")
