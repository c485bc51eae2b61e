"""Figures of the orientation chapter (manual ch. 4): drift, KF internals, gating, quaternions.

Each function takes arrays on one time axis (seconds) and returns a Figure
(:mod:`gaitwatch_lib.figures` style). Angles in degrees, rates in deg/s, the
project's convention (:mod:`gaitwatch_lib.conventions`). Long traces are
drawn decimated to the axes' pixel columns (min and max per column:
:func:`gaitwatch_lib.figures.plot_trace`); the inputs are not modified.
Every figure is laid out with fixed margins
(:func:`gaitwatch_lib.figures.fixed_layout`), not by the constrained
layout's solver at every draw.
"""

from __future__ import annotations

import numpy as np

from matplotlib.collections import PolyCollection

from gaitwatch_lib.figures import COLORS, new_figure, plot_trace
from gaitwatch_lib.figures import fixed_layout

#: Margins (in) of the figures of stacked panels sharing their time axis.
_STACKED = dict(left_in=0.75, bottom_in=0.5, top_in=0.35, hspace_in=0.12)


def plot_against_reference(time_s, reference_deg, estimates: dict, title: str = "", reference_label="Qualisys",
                           ylabel: str = "pitch (deg)", window_s=None):
    """Estimates against a reference, error panel below."""
    t = np.asarray(time_s)
    sel = slice(None) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
    fig, axes = new_figure(2, 1, 7.0, 3.6, sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    ax, ax_e = axes[0, 0], axes[1, 0]
    plot_trace(ax, t[sel], np.asarray(reference_deg)[sel], color=COLORS["qualisys"], lw=1.4, label=reference_label)
    for label, est in estimates.items():
        plot_trace(ax, t[sel], np.asarray(est)[sel], lw=0.9, label=label)
        plot_trace(ax_e, t[sel], (np.asarray(est) - np.asarray(reference_deg))[sel], lw=0.7)
    ref = np.asarray(reference_deg)[sel]
    ref = ref[np.isfinite(ref)]
    if ref.size:
        lo, hi = np.percentile(ref, [0.5, 99.5])
        span = max(hi - lo, 10.0)
        ax.set_ylim(lo - 0.4 * span, hi + 0.4 * span)
    ax.set_ylabel(ylabel)
    ax.legend(loc="upper right", ncol=min(4, len(estimates) + 1), fontsize=7)
    ax_e.axhline(0, color="k", lw=0.5)
    ax_e.set_ylabel("error (deg)")
    ax_e.set_xlabel("time (s)")
    if title:
        ax.set_title(title)
    return fixed_layout(fig, **_STACKED)


def plot_kf_internals(time_s, estimate, true_bias_dps=None, title: str = ""):
    """The KF's internals: bias estimate (and the true bias, if given), gain, innovation, angle SD.

    ``true_bias_dps`` is ``(time_s, bias_dps)`` or None (a real trial has no truth).
    """
    t = np.asarray(time_s)
    fig, axes = new_figure(4, 1, 7.0, 6.0, sharex=True)
    plot_trace(axes[0, 0], t, estimate.bias_dps, color=COLORS["kf"], label="estimated bias")
    if true_bias_dps is not None:
        tb, b = true_bias_dps
        plot_trace(axes[0, 0], tb, b, color=COLORS["truth"], ls="--", label="true bias")
    axes[0, 0].set_ylabel("gyro bias (deg/s)")
    axes[0, 0].legend(loc="upper right", fontsize=7)
    plot_trace(axes[1, 0], t, estimate.gain[:, 0], label="K angle")
    plot_trace(axes[1, 0], t, estimate.gain[:, 1], label="K bias (1/s)")
    axes[1, 0].set_ylabel("Kalman gain")
    axes[1, 0].legend(loc="upper right", fontsize=7)
    plot_trace(axes[2, 0], t, estimate.innovation_deg, lw=0.6)
    axes[2, 0].set_ylabel("innovation (deg)")
    plot_trace(axes[3, 0], t, np.sqrt(estimate.variance_deg2))
    axes[3, 0].set_ylabel("angle SD (deg)")
    axes[3, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title)
    return fixed_layout(fig, **_STACKED)


def _shade_mask(ax, time_s, mask, **kw):
    """Shade (full height) the runs of True of ``mask``, each from its first to its last sample's time.

    What ``fill_between(t, 0, 1, where=mask)`` draws, as one rectangle per
    run instead of a polygon over every sample.
    """
    m = np.asarray(mask, dtype=bool)
    t = np.asarray(time_s, dtype=float)
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    first, stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    verts = [[(t[a], 0.0), (t[b - 1], 0.0), (t[b - 1], 1.0), (t[a], 1.0)] for a, b in zip(first, stop)]
    ax.add_collection(PolyCollection(verts, transform=ax.get_xaxis_transform(), **kw), autolim=False)


def plot_intensity(time_s, signal_g, intensity, fs_hz: float, title: str = ""):
    """The FSD detector: its input, the frame statistic T (dB) against the threshold, the mask."""
    t = np.asarray(time_s)
    fig, axes = new_figure(2, 1, 7.0, 3.6, sharex=True)
    plot_trace(axes[0, 0], t, signal_g, lw=0.6)
    _shade_mask(axes[0, 0], t, intensity.mask, color=COLORS["gated"], alpha=0.15, lw=0, label="intense")
    axes[0, 0].set_ylabel("|a| in the X-Z plane (g)")
    axes[0, 0].legend(loc="upper right", fontsize=7)
    tf = (intensity.frame_start + 10) / fs_hz
    plot_trace(axes[1, 0], tf, np.where(np.isfinite(intensity.t_db), intensity.t_db, np.nan), lw=0.8)
    axes[1, 0].axhline(intensity.threshold_db, color="k", ls="--", lw=0.8, label="threshold")
    axes[1, 0].set_ylabel("T (dB)")
    axes[1, 0].set_xlabel("time (s)")
    axes[1, 0].legend(loc="upper right", fontsize=7)
    if title:
        axes[0, 0].set_title(title)
    return fixed_layout(fig, **_STACKED)


def plot_angle_set(time_s, angles: dict, reference: dict | None = None, title: str = ""):
    """Several angles (e.g. trunk pitch and roll) for several methods, one panel per angle.

    Parameters
    ----------
    angles : dict angle name -> dict method -> ndarray
    reference : dict angle name -> ndarray, optional
    """
    t = np.asarray(time_s)
    names = list(angles)
    fig, axes = new_figure(len(names), 1, 7.0, 2.0 * len(names) + 0.5, sharex=True)
    for ax, name in zip(axes[:, 0], names):
        if reference and name in reference:
            plot_trace(ax, t, reference[name], color=COLORS["truth"], lw=1.6, label="truth")
        for method, v in angles[name].items():
            plot_trace(ax, t, v, lw=0.8, label=method)
        ax.set_ylabel(f"{name} (deg)")
    axes[0, 0].legend(loc="upper right", ncol=3, fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title)
    return fixed_layout(fig, **_STACKED)
