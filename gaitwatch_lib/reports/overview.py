"""The device-and-study overview (the first report): tables of a study, manoeuvre plots.

Each manoeuvre recording of chapters 2 and 3 can be plotted the way the
manual's figures 2.4-2.9 and 3.1-3.10 show it (:func:`plot_manoeuvre`): the
raw counts of the channels the manoeuvre exercises against time, and, for
the random-orientation recordings of the trunk accelerometer and
magnetometer, the 3-D point cloud; :func:`plot_manoeuvre_grid` shows a
chapter's recordings at a glance, one small panel each, and
:func:`plot_calibrated_units` a recording's calibrated units in one grid.

Grids of many small panels are laid out with fixed margins
(:func:`~gaitwatch_lib.figures.fixed_layout`) instead of the constrained layout of
:func:`~gaitwatch_lib.figures.new_figure`: its solver measures every tick
label of every panel, about a third of such a figure's drawing time, while
the notebook's inline PNG is cropped to what is drawn anyway.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D

from gaitwatch_lib.figures import fixed_layout
from gaitwatch_lib.figures import new_figure, plot_channels, plot_trace
from gaitwatch_lib.io.recording import read_recording

#: Which of the manual's figures a manoeuvre corresponds to, by (chapter, sensor).
MANUAL_FIGURES = {
    ("axes", "acc"): "figures 2.4-2.6 (accelerometer axis identification)",
    ("axes", "gyro"): "figures 2.7-2.8 (gyroscope sense of rotation)",
    ("axes", "mag"): "figure 2.9 (magnetometer axis identification)",
    ("calibration", "acc"): "figures 3.1-3.4 (quasi-static positions)",
    ("calibration", "mag"): "figures 3.5-3.7 (random magnetometer motion)",
    ("calibration", "gyro"): "figures 3.9-3.10 (gyroscope calibration device)",
}


def study_table(study):
    """One row per recording and trial of a study: what it is, its file, rate and duration."""
    import pandas as pd

    rows = []
    for r in study.recordings:
        rec = read_recording(r.gaitwatch)
        rows.append({"id": r.id, "kind": f"ch. {'2' if r.chapter == 'axes' else '3'} {r.chapter}",
                     "what": f"{r.unit} {r.sensor} {r.axis}", "file": r.gaitwatch.name,
                     "rate (Hz)": rec.fs_hz, "duration (s)": round(rec.duration_s, 2),
                     "start": rec.header.start.isoformat(sep=" ") if rec.header.start else "-"})
    for t in study.trials:
        rec = read_recording(t.gaitwatch)
        rows.append({"id": t.id, "kind": "ch. 5 trial", "what": t.experiment.replace("_", " "),
                     "file": t.gaitwatch.name, "rate (Hz)": rec.fs_hz,
                     "duration (s)": round(rec.duration_s, 2),
                     "start": rec.header.start.isoformat(sep=" ") if rec.header.start else "-"})
    return pd.DataFrame(rows).set_index("id")


def manoeuvre_channels(profile, unit: str, sensor: str) -> list[int]:
    """Raw channels of a unit's sensor in the profile (sorted)."""
    units = [u.strip() for u in unit.replace(";", ",").split(",")]
    return sorted({c.channel for c in profile.channels if c.unit in units and c.sensor == sensor})


def plot_manoeuvre(entry, profile, rec=None):
    """Plot one manoeuvre recording like the manual's figure for it.

    Parameters
    ----------
    entry : study_manifest.ManoeuvreRecording
    profile : DeviceProfile
        Gives the channels of ``entry.unit`` / ``entry.sensor``.
    rec : GaitWatchRecording, optional
        Already-read recording of ``entry.gaitwatch``.

    Returns
    -------
    list of Figure
        The signals against time; for calibration recordings of the trunk
        accelerometer or the magnetometer also the 3-D cloud (figures 3.2, 3.5).
    """
    rec = rec or read_recording(entry.gaitwatch)
    chans = manoeuvre_channels(profile, entry.unit, entry.sensor)
    ref = MANUAL_FIGURES.get((entry.chapter, entry.sensor), "")
    title = f"{entry.id}: {entry.unit} {entry.sensor} {entry.axis}" + (f" - cf. manual {ref}" if ref else "")
    series = {}
    if entry.sensor == "mag":
        mag = rec.magnetometer_counts()
        series = {f"mag {ax} (ch23)": mag[:, k] for k, ax in enumerate("xyz")}
    else:
        names = rec.channel_names
        series = {f"ch{c} {names[c - 1]}": rec.channel(c) for c in chans}
    figs = [plot_channels(rec.time_s, series, title=title, ylabel="raw (counts)")]
    if entry.chapter == "calibration" and (entry.sensor == "mag" or (entry.unit == "trunk" and entry.sensor == "acc")):
        xyz = np.column_stack(list(series.values())[:3]) if entry.sensor == "mag" else np.column_stack(
            [rec.channel(profile.channel_of("trunk", "acc", ax)) for ax in "xyz"])
        figs.append(plot_cloud(xyz, f"{entry.id}: raw 3-D cloud (cf. manual figure "
                                    f"{'3.5' if entry.sensor == 'mag' else '3.2'})"))
    return figs


def plot_calibrated_units(signals, units, *, title: str = ""):
    """Calibrated accelerometer (g) and gyroscope (deg/s) of several units, one row each, in one figure.

    What :func:`~gaitwatch_lib.figures.plot_calibrated_unit` shows for one
    unit (x, y and z against time; each trace drawn at the panel's
    resolution), for every unit in one grid: one figure's fixed costs
    instead of one per unit.

    Parameters
    ----------
    signals : CalibratedSignals
        From :func:`~gaitwatch_lib.device.profile.calibrate_recording`.
    units : sequence of str
        Unit names, one row each (e.g. ``"left_shank"``, ``"trunk"``).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Rows: the units; columns: acceleration (g), rate (deg/s); x, y and z
        in the same colours in every panel (one legend); an axis that is
        all NaN is left out, a sensor the unit lacks is said in its panel.

    Raises
    ------
    ValueError
        No units.
    """
    units = list(units)
    if not units:
        raise ValueError("units: no unit to draw")
    fig, axes = new_figure(len(units), 2, 7.0, 1.45 * len(units) + 0.7, sharex=True)
    fixed_layout(fig, left_in=0.6, bottom_in=0.45, top_in=0.55, wspace_in=0.6, hspace_in=0.3)
    t = signals.time_s
    for row, unit in enumerate(units):
        for col, (sensor, ylabel) in enumerate((("acc_g", "g"), ("gyro_dps", "deg/s"))):
            ax = axes[row, col]
            data = getattr(signals, sensor).get(unit)
            if data is None:
                ax.text(0.5, 0.5, f"{unit} has no {sensor.split('_')[0]}", transform=ax.transAxes, ha="center")
            else:
                for k, name in enumerate("xyz"):
                    if not np.all(np.isnan(data[:, k])):
                        plot_trace(ax, t, data[:, k], color=f"C{k}", label=name)
            ax.set_ylabel(f"{unit.replace('_', ' ')}\n({ylabel})", fontsize=7)
            ax.tick_params(labelsize=7)
    axes[0, 0].set_title("acceleration (g)", fontsize=9)
    axes[0, 1].set_title("rate (deg/s)", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.legend([Line2D([], [], color=f"C{k}") for k in range(3)], list("xyz"), loc="upper right", ncol=3,
               fontsize=8, bbox_to_anchor=(1.0, 1.0))  # every panel colours x, y and z alike
    if title:
        fig.suptitle(title, fontsize=10, x=0.02, ha="left")
    return fig


def plot_manoeuvre_grid(recordings, profile, chapter: str, ncols: int = 4, title: str = ""):
    """Every manoeuvre recording of one chapter as a small panel of its raw channels, in one figure.

    The overview of what a study's lab made (one panel per recording, the
    channels the manoeuvre exercises, raw counts against time, each trace
    drawn at the panel's resolution); the chapter's own report draws each
    recording in full with what it finds in it.

    Parameters
    ----------
    recordings : sequence of study_manifest.ManoeuvreRecording
        A study's ``recordings`` (those of other chapters are left out).
    profile : DeviceProfile
        Gives each recording's channels.
    chapter : {"axes", "calibration"}
    ncols : int, default 4
        Panels per row.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure or None
        None when the study has no recording of ``chapter``.

    Raises
    ------
    ValueError
        ``chapter`` is not one of the two, or ``ncols`` < 1.
    """
    if chapter not in ("axes", "calibration"):
        raise ValueError(f"chapter={chapter!r}: must be 'axes' or 'calibration'")
    if int(ncols) < 1:
        raise ValueError(f"ncols={ncols!r}: must be at least 1")
    entries = [e for e in recordings if e.chapter == chapter]
    if not entries:
        return None
    nrows = -(-len(entries) // ncols)
    fig, axes = new_figure(nrows, ncols, 7.0, 1.15 * nrows + 0.5)
    fixed_layout(fig, left_in=0.6, bottom_in=0.35, top_in=0.4, wspace_in=0.4, hspace_in=0.3)
    for ax in axes.flat[len(entries):]:
        ax.set_axis_off()
    for ax, entry in zip(axes.flat, entries):
        rec = read_recording(entry.gaitwatch)
        if entry.sensor == "mag":
            mag = rec.magnetometer_counts()
            traces = [mag[:, k] for k in range(3)]
        else:
            traces = [rec.channel(c) for c in manoeuvre_channels(profile, entry.unit, entry.sensor)]
        for k, y in enumerate(traces):
            plot_trace(ax, rec.time_s, y, lw=0.6, color=f"C{k}")
        ax.set_title(f"{entry.id}", fontsize=6, pad=2)
        ax.tick_params(labelsize=5, length=2, pad=1)
    fig.supxlabel("time (s)", fontsize=7)
    fig.supylabel("raw (counts)", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=8)
    return fig


def plot_cloud(xyz, title: str = "", max_points: int = 4000):
    """3-D scatter of raw triaxial samples (every k-th sample, at most ``max_points``).

    The time series of :func:`plot_manoeuvre` are drawn decimated to the
    screen (:func:`gaitwatch_lib.figures.plot_channels`).
    """
    xyz = np.asarray(xyz, dtype=float)
    step = max(1, -(-len(xyz) // max_points))  # ceil: never more than max_points
    fig, _ = new_figure(1, 1, 4.5, 4.2)
    fig.clear()
    ax = fig.add_subplot(projection="3d")
    p = xyz[::step]
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=2, c=np.arange(len(p)), cmap="viridis")
    ax.set_xlabel("x (counts)")
    ax.set_ylabel("y (counts)")
    ax.set_zlabel("z (counts)")
    ax.set_title(title, fontsize=8)
    return fig
