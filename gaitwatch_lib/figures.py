"""Figures shared by the chapters: one style, raw and calibrated signal plots.

Every function returns a :class:`matplotlib.figure.Figure` and never calls
``plt.show()``; notebooks display it, :func:`save_figure` writes it for a
paper (PDF with embedded TrueType fonts and SVG with text as paths).
Angles in degrees, time in seconds (see :mod:`gaitwatch_lib.conventions`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gaitwatch_lib.atomic import atomic_path  # noqa: E402

#: The project's one figure style (reports and paper figures).
STYLE = {
    "figure.dpi": 100,
    "savefig.dpi": 300,
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.0,
    "pdf.fonttype": 42,  # embed TrueType fonts in PDF
    "ps.fonttype": 42,
    "svg.fonttype": "path",  # SVG text as paths: displays identically everywhere
    "font.family": "DejaVu Sans",
    "svg.hashsalt": "gaitwatch",  # deterministic SVG ids
}

#: Colours of the methods and the reference, used in every comparison figure.
COLORS = {
    "qualisys": "#222222",
    "truth": "#999999",
    "acc": "#1f77b4",
    "gyro": "#ff7f0e",
    "kf": "#2ca02c",
    "gated": "#d62728",
    "smoother": "#9467bd",
    "vqf": "#8c564b",
}

SEGMENT_TITLES = {"left_shank": "Left shank", "left_thigh": "Left thigh",
                  "right_shank": "Right shank", "right_thigh": "Right thigh"}


def use_style() -> None:
    """Apply :data:`STYLE` to matplotlib's global rcParams."""
    matplotlib.rcParams.update(STYLE)


def new_figure(nrows=1, ncols=1, width_in=7.0, height_in=None, **kw):
    """A figure in the project style (not registered with pyplot's state machine twice)."""
    use_style()
    height_in = height_in or 2.2 * nrows + 0.4
    fig, axes = plt.subplots(nrows, ncols, figsize=(width_in, height_in), squeeze=False,
                             layout="constrained", **kw)
    plt.close(fig)  # displayed explicitly by notebooks; avoids duplicate inline output
    return fig, axes


def save_figure(fig, path_stem, formats=("pdf", "svg"), overwrite: bool = False) -> list[Path]:
    """Save ``fig`` as ``<path_stem>.pdf`` and ``.svg`` (atomically)."""
    out = []
    stem = Path(path_stem)
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        with atomic_path(path, overwrite) as tmp:
            fig.savefig(tmp, format=fmt, metadata={"Creator": "gaitwatch_lib", "CreationDate": None}
                        if fmt == "pdf" else {"Creator": "gaitwatch_lib", "Date": None})
        out.append(path)
    return out


def plot_channels(time_s, series: dict, title: str = "", ylabel: str = "counts", marks=None,
                  spans=None, width_in: float = 7.0, height_in: float = 2.4):
    """Plot named series against time on one axes.

    Parameters
    ----------
    time_s : ndarray (n,)
    series : dict label -> ndarray (n,)
    marks : list of (t_s, label), optional
        Vertical lines (e.g. detected turns).
    spans : list of (t0_s, t1_s, label), optional
        Shaded intervals (e.g. detected quasi-static positions).
    """
    fig, ax = new_figure(1, 1, width_in, height_in)
    ax = ax[0, 0]
    for label, y in series.items():
        ax.plot(time_s, y, label=label)
    for t0, t1, lab in spans or []:
        ax.axvspan(t0, t1, color="#2ca02c", alpha=0.15, lw=0)
        if lab:
            ax.text(0.5 * (t0 + t1), 1.0, lab, transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=7)
    for t, lab in marks or []:
        ax.axvline(t, color="k", lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if len(series) > 1:
        ax.legend(loc="upper right", ncol=min(len(series), 4))
    return fig


def plot_recording_channels(rec, channels, title: str = "", profile=None):
    """Raw counts of some channels of a GaitWatch recording (1-based channel numbers)."""
    names = rec.channel_names
    series = {}
    for ch in channels:
        if ch == 23:
            mag = rec.magnetometer_counts()
            for k, ax in enumerate("xyz"):
                series[f"ch23 mag {ax}"] = mag[:, k]
        else:
            series[f"ch{ch} {names[ch - 1]}"] = rec.channel(ch)
    return plot_channels(rec.time_s, series, title=title, ylabel="raw (counts)")


def plot_calibrated_unit(signals, unit: str, title: str = ""):
    """Calibrated accelerometer (g) and gyroscope (deg/s) of one unit, two panels."""
    fig, axes = new_figure(2, 1, 7.0, 4.2, sharex=True)
    t = signals.time_s
    for sensor, ax, ylabel in (("acc_g", axes[0, 0], "acceleration (g)"), ("gyro_dps", axes[1, 0], "rate (deg/s)")):
        data = getattr(signals, sensor).get(unit)
        if data is None:
            ax.text(0.5, 0.5, f"{unit} has no {sensor.split('_')[0]}", transform=ax.transAxes, ha="center")
            continue
        for k, name in enumerate("xyz"):
            if np.all(np.isnan(data[:, k])):
                continue
            ax.plot(t, data[:, k], label=name)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", ncol=3)
    axes[1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(title or unit.replace("_", " "))
    return fig
