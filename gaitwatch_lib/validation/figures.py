"""Figures of the validation chapter: the manual's figures 5.3-5.22, errors, Bland-Altman.

Every function takes a :class:`~gaitwatch_lib.validation.trial.TrialValidation` (or
arrays) and returns a Figure in the project style (:mod:`gaitwatch_lib.figures`).
Angles in degrees, time in seconds on the GaitWatch clock.

Whole-trial traces are drawn decimated to the axes' pixel columns
(:func:`gaitwatch_lib.figures.plot_trace`: min and max per column, so peaks
and gaps are drawn exactly); :func:`plot_segment` adds a few strides at full
rate (:func:`zoom_window`). Numbers in titles come from the full signals.
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

from gaitwatch_lib import _checks
from gaitwatch_lib.figures import COLORS, SEGMENT_TITLES, new_figure, plot_trace
from gaitwatch_lib.validation.metrics import agreement
from gaitwatch_lib.io.marker_sets import LAB_MARKER_SET
from gaitwatch_lib.validation.marker_pitch import fill_gaps, plane_difference_deg, segment_pitch

METHOD_COLORS = {"acc": COLORS["acc"], "gyro": COLORS["gyro"], "lab-kf": "#17becf", "kf": COLORS["kf"],
                 "gated-kf": COLORS["gated"], "smoother": COLORS["smoother"], "inertial": "#bcbd22", "mekf": "#e377c2",
                 "vqf": COLORS["vqf"]}
SEGMENT_ORDER = ("left_shank", "left_thigh", "right_shank", "right_thigh")  # the manual's figure order
#: Shade of the zoomed window on the overview of :func:`plot_segment`.
ZOOM_SHADE = dict(color="#ffb000", alpha=0.18, lw=0)


def _nothing(text: str, width: float = 7.0, height: float = 1.2):
    """A small figure that says why there is nothing to draw (a trial that was not validated)."""
    fig, axes = new_figure(1, 1, width, height)
    ax = axes[0, 0]
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=8, wrap=True)
    ax.set_axis_off()
    return fig


def _not_validated(tv):
    return _nothing(f"{tv.trial_id}: nothing to compare ({tv.status()[:140]})")


def _not_compared(tv, segment: str):
    why = tv.skipped.get(segment) or tv.status()
    return _nothing(f"{SEGMENT_TITLES.get(segment, segment)}: not compared ({why})"[:180])


def _limit_to_reference(ax, ref, margin: float = 0.35, min_span: float = 10.0):
    """Y limits from the reference's range (accelerometer spikes would otherwise flatten the plot)."""
    ref = ref[np.isfinite(ref)]
    if ref.size:
        lo, hi = np.percentile(ref, [0.5, 99.5])
        span = max(hi - lo, min_span)
        ax.set_ylim(lo - margin * span, hi + margin * span)


def _selection(t, window_s):
    return slice(None) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])


def zoom_window(time_s, reference_deg, length_s: float = 4.0, step_s: float = 0.1):
    """The window of ``length_s`` where the reference moves most: the largest standard deviation of pitch.

    For the full-rate detail of :func:`plot_segment`: a few strides of the
    walking part, found from the data alone (deterministic). The standard
    deviation rewards a window full of motion, where the range (max - min)
    would be as large for a window holding one stride and a standing rest.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Sample times (s), non-decreasing, about uniformly sampled.
    reference_deg : array_like, shape (n,)
        The reference pitch (deg); NaN (outside the capture, gaps) is
        left out. Windows with fewer than half of their samples finite are
        not chosen.
    length_s : float, default 4
        Window length (s), > 0.
    step_s : float, default 0.1
        The window starts on this grid (s), > 0.

    Returns
    -------
    tuple (t0_s, t1_s) or None
        The window, ``t1_s - t0_s == length_s``; the earliest of equal
        ones. None when the trace spans no more than ``length_s`` (nothing
        to zoom into). Without a window of enough finite samples: the
        middle of the trace.

    Raises
    ------
    ValueError
        If the lengths differ, or ``length_s`` / ``step_s`` is not positive.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 30, 0.01)                    # 30 s at 100 Hz
    >>> pitch = np.where((t > 20) & (t < 25), 30 * np.sin(2 * np.pi * t), 0.0)
    >>> t0, t1 = zoom_window(t, pitch, 4.0)           # walking from 20 to 25 s
    >>> 20.0 <= t0 and t1 <= 25.0, round(t1 - t0, 6)
    (True, 4.0)
    """
    t = _checks.array_1d("time_s", time_s)
    ref = _checks.array_1d("reference_deg", reference_deg)
    _checks.same_length(time_s=t, reference_deg=ref)
    length_s = _checks.positive("length_s", length_s)
    step_s = _checks.positive("step_s", step_s)
    if t.size < 2 or t[-1] - t[0] <= length_s:
        return None
    dt = (t[-1] - t[0]) / (t.size - 1)
    w = max(2, int(round(length_s / dt)))  # samples in a window
    starts = np.arange(0, max(1, t.size - w + 1), max(1, int(round(step_s / dt))))
    ok = np.isfinite(ref)
    x = np.where(ok, ref, 0.0)
    x = x - (x[ok].mean() if ok.any() else 0.0)  # centred: the sums of squares stay exact enough
    count, s1, s2 = (np.concatenate([[0.0], np.cumsum(a)]) for a in (ok, x, x * x))
    stop = np.minimum(starts + w, t.size)
    n = count[stop] - count[starts]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (s1[stop] - s1[starts]) / n
        var = np.where(n >= 0.5 * w, (s2[stop] - s2[starts]) / n - mean * mean, -1.0)
    if not np.any(var >= 0):
        mid = 0.5 * (t[0] + t[-1])
        return (mid - 0.5 * length_s, mid + 0.5 * length_s)
    t0 = min(float(t[starts[int(np.argmax(var))]]), float(t[-1]) - length_s)
    return (t0, t0 + length_s)


def plot_segment(tv, segment: str, methods=("smoother",), show_truth: bool = False, window_s=None,
                 title: str | None = None, zoom_s: float | None = 4.0):
    """GaitWatch against Qualisys pitch of one segment (one of the manual's figures 5.3-5.22).

    Parameters
    ----------
    tv : TrialValidation
    segment : str
        E.g. ``"left_shank"``; a segment that was not compared gives a
        figure saying why.
    methods : sequence of str
        Estimates drawn (keys of the segment's ``estimates_deg``).
    show_truth : bool
        Also the simulation's truth (dashed), if the trial has one.
    window_s : (t0_s, t1_s), optional
        The part of the trial shown (default all of it).
    title : str, optional
    zoom_s : float or None, default 4
        Length (s) of a detail drawn at full rate below the overview: the
        window where the reference moves most (:func:`zoom_window`),
        shaded on the overview, with y limits from the window's reference
        so that differences of 1-2 deg between the methods show. None (or a
        trial no longer than ``zoom_s``) draws the overview only.

    Returns
    -------
    matplotlib.figure.Figure
        The pitch and the error (method - Qualisys) over the whole trial
        (decimated to the screen: :func:`gaitwatch_lib.figures.plot_trace`),
        and the zoomed window.
    """
    if segment not in tv.segments:
        return _not_compared(tv, segment)
    sv = tv.segments[segment]
    t = tv.time_s
    sel = _selection(t, window_s)
    ts, ref = t[sel], sv.reference_deg[sel]
    truth = sv.truth_deg[sel] if show_truth and sv.truth_deg is not None else None
    zoom = None if zoom_s is None else zoom_window(ts, ref, zoom_s)
    if zoom is None:
        fig, axes = new_figure(2, 1, 7.0, 3.6, sharex=True, gridspec_kw={"height_ratios": [2.4, 1]})
    else:
        fig, axes = new_figure(3, 1, 7.0, 5.6, gridspec_kw={"height_ratios": [2.4, 1, 2.0]})
        axes[1, 0].sharex(axes[0, 0])
        axes[0, 0].tick_params(axis="x", labelbottom=False)
    ax, ax_e = axes[0, 0], axes[1, 0]
    plot_trace(ax, ts, ref, color=COLORS["qualisys"], lw=1.5, label="Qualisys")
    if truth is not None:
        plot_trace(ax, ts, truth, color=COLORS["truth"], lw=1.0, ls="--", label="truth")
    for m in methods:
        c = METHOD_COLORS.get(m)
        plot_trace(ax, ts, sv.estimates_deg[m][sel], lw=0.9, color=c, label=f"GaitWatch {m}")
        plot_trace(ax_e, ts, (sv.estimates_deg[m] - sv.reference_deg)[sel], lw=0.7, color=c)
    ax.set_ylabel("pitch (deg)")
    _limit_to_reference(ax, ref)
    ax.legend(loc="upper right", ncol=len(methods) + 2)
    ax.set_title(title or f"{SEGMENT_TITLES.get(segment, segment)} pitch, {tv.experiment.replace('_', ' ')} "
                          f"(GaitWatch vs. Qualisys)")
    ax_e.axhline(0, color="k", lw=0.5)
    ax_e.set_ylabel("error (deg)")
    ax_e.set_xlabel("time (s)")
    if zoom is not None:
        _draw_zoom(axes[2, 0], (ax, ax_e), ts, ref, truth, {m: sv.estimates_deg[m][sel] for m in methods}, zoom,
                   tv.fs_hz)
    return fig


def _draw_zoom(ax_z, overview, t, ref, truth, estimates: dict, zoom, fs_hz: float, lw_scale: float = 1.0):
    """The zoomed window at full rate on ``ax_z``, its span shaded on the ``overview`` axes."""
    z = (t >= zoom[0]) & (t <= zoom[1])
    for a in overview:
        a.axvspan(zoom[0], zoom[1], **ZOOM_SHADE)
    ax_z.plot(t[z], ref[z], color=COLORS["qualisys"], lw=1.5 * lw_scale)
    if truth is not None:
        ax_z.plot(t[z], truth[z], color=COLORS["truth"], lw=1.0 * lw_scale, ls="--")
    for m, est in estimates.items():
        ax_z.plot(t[z], est[z], lw=1.0 * lw_scale, color=METHOD_COLORS.get(m))
    ax_z.set_xlim(zoom)
    _limit_to_reference(ax_z, ref[z], margin=0.08)
    ax_z.set_ylabel("pitch (deg)")
    ax_z.set_xlabel("time (s)")
    ax_z.set_title(f"zoom (shaded above): {zoom[0]:.1f}-{zoom[1]:.1f} s, every sample ({fs_hz:g} Hz)", fontsize=8)


def _draw_events(ax, tv, seg: str, t0: float, t1: float) -> None:
    """Tick marks of the leg's initial (IC, up) and final contacts (FC, down) at the bottom of ``ax``."""
    ev = (getattr(tv, "events", None) or {}).get(seg.split("_", 1)[0]) or {}
    tr = ax.get_xaxis_transform()
    for src, y, color in (("imu", 0.03, "k"), ("markers", 0.11, COLORS["qualisys"])):
        e = ev.get(src)
        if e is None:
            continue
        for times, mk in ((e.ic_s, "^"), (e.fc_s, "v")):
            x = np.asarray(times, float)
            x = x[(x >= t0) & (x <= t1)]
            if x.size:
                ax.plot(x, np.full(x.size, y), mk, ms=2.6, color=color, transform=tr, clip_on=False, lw=0,
                        label=f"{src} {'IC' if mk == '^' else 'FC'}" if seg.endswith("shank") else None)


def plot_all_segments(tv, methods=("smoother",), show_truth: bool = False, window_s=None,
                      zoom_s: float | None = None, events: bool = False):
    """The four segments of a trial, in the manual's order (left shank, left thigh, right shank, right thigh).

    Parameters
    ----------
    tv : TrialValidation
    methods : sequence of str
    show_truth : bool
    window_s : (t0_s, t1_s), optional
        The part of the trial shown.
    zoom_s : float, optional
        If given, a narrow column on the right shows, for every segment, the
        same ``zoom_s`` seconds at full rate: where the first segment's
        reference moves most (:func:`zoom_window`), shaded on the left.
    events : bool, default False
        Mark each leg's gait events (``tv.events``) on its segments: initial
        contacts as upward and final contacts as downward triangles at the
        bottom, from the GaitWatch shank gyroscope (black) and the markers
        (the Qualisys colour).

    Returns
    -------
    matplotlib.figure.Figure
        Long traces drawn decimated to the screen
        (:func:`gaitwatch_lib.figures.plot_trace`).
    """
    segs = [s for s in SEGMENT_ORDER if s in tv.segments]
    if not segs:
        return _not_validated(tv)
    t = tv.time_s
    sel = _selection(t, window_s)
    ts = t[sel]
    zoom = None if zoom_s is None else zoom_window(ts, tv.segments[segs[0]].reference_deg[sel], zoom_s)
    if zoom is None:
        fig, axes = new_figure(len(segs), 1, 7.0, 1.9 * len(segs) + 0.5, sharex=True)
    else:
        fig, axes = new_figure(len(segs), 2, 7.0, 1.9 * len(segs) + 0.5, sharex="col",
                               gridspec_kw={"width_ratios": [2.6, 1]})
    for row, seg in enumerate(segs):
        ax = axes[row, 0]
        sv = tv.segments[seg]
        ref = sv.reference_deg[sel]
        truth = sv.truth_deg[sel] if show_truth and sv.truth_deg is not None else None
        plot_trace(ax, ts, ref, color=COLORS["qualisys"], lw=1.4, label="Qualisys")
        if truth is not None:
            plot_trace(ax, ts, truth, color=COLORS["truth"], lw=0.9, ls="--", label="truth")
        for m in methods:
            plot_trace(ax, ts, sv.estimates_deg[m][sel], lw=0.9, color=METHOD_COLORS.get(m), label=m)
        _limit_to_reference(ax, ref)
        ax.set_ylabel(f"{SEGMENT_TITLES.get(seg, seg)}\npitch (deg)")
        if events and ts.size:
            _draw_events(ax, tv, seg, float(ts[0]), float(ts[-1]))
        if zoom is not None:
            _draw_zoom(axes[row, 1], (ax,), ts, ref, truth, {m: sv.estimates_deg[m][sel] for m in methods}, zoom,
                       tv.fs_hz, lw_scale=0.9)
            if events:
                _draw_events(axes[row, 1], tv, seg, zoom[0], zoom[1])
            axes[row, 1].set_ylabel("")
            axes[row, 1].set_title("")
            if row < len(segs) - 1:
                axes[row, 1].set_xlabel("")
    axes[0, 0].legend(loc="upper right", ncol=len(methods) + 2)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(f"{tv.trial_id}: GaitWatch vs. Qualisys")
    if zoom is not None:
        axes[0, 1].set_title(f"zoom {zoom[0]:.1f}-{zoom[1]:.1f} s (shaded)", fontsize=8)
    return fig


def plot_bland_altman(tv, method: str = "inertial", max_points: int = 4000):
    """Bland-Altman plots (difference against mean) of one method against Qualisys, per segment.

    Parameters
    ----------
    tv : TrialValidation
    method : str
    max_points : int, default 4000
        Points drawn per segment at most: every k-th sample, k the smallest
        step that keeps them under ``max_points`` (deterministic). The bias
        and limits of agreement in the titles and lines come from every
        sample.

    Returns
    -------
    matplotlib.figure.Figure
    """
    max_points = _checks.integer("max_points", max_points, minimum=1)
    segs = [s for s in SEGMENT_ORDER if s in tv.segments]
    if not segs:
        return _not_validated(tv)
    fig, axes = new_figure(1, len(segs), 7.0, 2.4, sharey=True)
    for ax, seg in zip(axes[0], segs):
        sv = tv.segments[seg]
        e, r = sv.estimates_deg[method], sv.reference_deg
        ok = np.isfinite(e) & np.isfinite(r)
        step = max(1, -(-int(ok.sum()) // max_points))
        mean, diff = (0.5 * (e + r))[ok][::step], (e - r)[ok][::step]
        # the markers of one Line2D: drawn as scatter(s=1) draws them, a little cheaper
        ax.plot(mean, diff, "o", ls="none", ms=1.0, mew=1.0, alpha=0.3, color=METHOD_COLORS.get(method))
        m = agreement(e, r)
        for y, ls in ((m.bias_deg, "-"), (m.loa_low_deg, "--"), (m.loa_high_deg, "--")):
            ax.axhline(y, color="k", lw=0.7, ls=ls)
        ax.set_title(f"{SEGMENT_TITLES.get(seg, seg)}\nbias {m.bias_deg:.2f}, LoA [{m.loa_low_deg:.1f}, "
                     f"{m.loa_high_deg:.1f}]", fontsize=7)
        ax.set_xlabel("mean (deg)")
    axes[0, 0].set_ylabel(f"{method} - Qualisys (deg)")
    return fig


def _plain_number(v, _pos=None) -> str:
    """A tick label without mathtext: 0.5, 1, 20, 100."""
    return f"{v:g}"


def plot_rmse_bars(table, reference: str = "qualisys", title: str = ""):
    """RMSE per segment and method (a DataFrame from ``TrialValidation.metrics()``).

    Bars on a log axis (a drifting gyroscope's 90 deg beside a filter's
    1 deg) with labelled grid lines at 1, 2, 5, 10, 20 ... deg in plain
    numbers; the legend sits right of the bars, so it never hides one.
    (The default log axis's mathtext labels, its two dozen minor ticks and
    a "best" legend placement over 36 bars made this figure slow.)
    """
    d = table[table["reference"] == reference]
    methods = list(dict.fromkeys(d["method"]))
    segs = [s for s in SEGMENT_ORDER if s in set(d["segment"])]
    if not segs:
        return _nothing(f"{title + ': ' if title else ''}no segment was compared with {reference}")
    fig, axes = new_figure(1, 1, 7.0, 2.6)
    ax = axes[0, 0]
    width = 0.8 / max(1, len(methods))
    rmse = d.groupby(["segment", "method"], sort=False)["rmse_deg"].mean()
    x = np.arange(len(segs))
    for i, m in enumerate(methods):
        vals = [float(rmse.get((s, m), np.nan)) for s in segs]
        ax.bar(x + i * width, vals, width, label=m, color=METHOD_COLORS.get(m))
    ax.set_xticks(x + 0.4 - width / 2, [SEGMENT_TITLES.get(s, s) for s in segs])
    ax.set_ylabel(f"RMSE vs {reference} (deg)")
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(_plain_number))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0.0)
    if title:
        ax.set_title(title)
    return fig


def plot_sync_evidence(tv):
    """Offsets found in windows along the trial against the fitted clock model."""
    s = tv.sync
    if s is None:
        return plot_xcorr(tv)
    fig, axes = new_figure(1, 1, 5.0, 2.4)
    ax = axes[0, 0]
    tw = np.array([w[0] for w in s.window_offsets])
    ow = np.array([w[1] for w in s.window_offsets])
    ax.plot(tw, (ow - s.offset_s) * 1e3, "o", label="window offset")
    ax.axhline(0.0, color="k", lw=0.7, label=f"fit: {s.offset_s:.4f} s, {s.drift_ppm:+.1f} ppm")
    if tv.truth_sync is not None:
        ax.axhline((tv.truth_sync["offset_s"] - s.offset_s) * 1e3, color=COLORS["truth"], ls="--",
                   label="true offset")
    ax.set_xlabel("GaitWatch time (s)")
    ax.set_ylabel("offset - fit (ms)")
    ax.legend(fontsize=7)
    return fig


def plot_marker_trajectories(markers, segment: str, window_s=None, marker_set=None):
    """Horizontal (X, Y) and vertical (Z) coordinates of a segment's markers against time.

    ``marker_set`` (default the lab's) names the markers; those not in the capture are left out.
    """
    ms = marker_set or LAB_MARKER_SET
    labels = [lab for lab in ms.segment(segment).labels if lab in markers.labels]
    fig, axes = new_figure(3, 1, 7.0, 4.6, sharex=True)
    t = np.arange(markers.n_frames) / markers.rate_hz
    sel = _selection(t, window_s)
    for lab in labels:
        p = markers.marker(lab)
        for k in range(3):
            plot_trace(axes[k, 0], t[sel], p[sel, k], label=lab)
    for k, name in enumerate(("X (mm)", "Y (mm)", "Z up (mm)")):
        axes[k, 0].set_ylabel(name)
    axes[2, 0].set_xlabel("Qualisys time (s)")
    axes[0, 0].legend(loc="upper left", ncol=3)
    axes[0, 0].set_title(f"{SEGMENT_TITLES.get(segment, segment)} markers ({ms.name} set)")
    return fig


def plot_marker_pitch_methods(markers, segment: str, truth_t=None, truth_deg=None, sync=None, window_s=None,
                              marker_set=None):
    """Two-marker line against three-marker triangle pitch of one segment (and the truth, if given).

    Both in the segment's own sagittal plane (:func:`~gaitwatch_lib.validation.marker_pitch.segment_pitch`).
    """
    line = segment_pitch(markers, segment, method="line", marker_set=marker_set)
    tri = segment_pitch(markers, segment, method="triangle", marker_set=marker_set)
    return _two_pitches(line.time_s, line.pitch_deg, tri.pitch_deg, ("two markers (line)", "triangle"), segment,
                        truth_t, truth_deg, sync, window_s, "pitch from the markers")


def plot_marker_planes(markers, segment: str, truth_t=None, truth_deg=None, sync=None, window_s=None,
                       marker_set=None):
    """The segment's pitch in its own sagittal plane against the manual's projection on the lab's fixed plane.

    The two agree while the subject walks along the lab's +X; after a turn,
    or facing another way, only the segment plane is the angle the leg unit
    measures (:mod:`gaitwatch_lib.conventions`).
    """
    cmp = plane_difference_deg(markers, segment, marker_set=marker_set)
    return _two_pitches(cmp.time_s, cmp.lab_plane_pitch_deg, cmp.segment_plane_pitch_deg,
                        ("lab's fixed plane (eq. 5.1-5.3)", "own sagittal plane"), segment, truth_t, truth_deg,
                        sync, window_s, "the two planes")


def _two_pitches(t_qs, a_deg, b_deg, names, segment, truth_t, truth_deg, sync, window_s, what):
    fig, axes = new_figure(2, 1, 7.0, 3.6, sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    t = t_qs if sync is None else sync.to_gaitwatch_time(t_qs)
    sel = _selection(t, window_s)
    plot_trace(axes[0, 0], t[sel], a_deg[sel], label=names[0])
    plot_trace(axes[0, 0], t[sel], b_deg[sel], label=names[1])
    if truth_deg is not None:
        tr = np.interp(t, truth_t, truth_deg)
        plot_trace(axes[0, 0], t[sel], tr[sel], color=COLORS["truth"], ls="--", label="truth (marker axis)")
        for v, name in ((a_deg, names[0]), (b_deg, names[1])):
            plot_trace(axes[1, 0], t[sel], (v - tr)[sel], lw=0.7, label=f"{name} - truth")
        axes[1, 0].set_ylabel("error (deg)")
        axes[1, 0].legend(loc="upper right", ncol=2, fontsize=7)
    else:
        plot_trace(axes[1, 0], t[sel], (b_deg - a_deg)[sel], lw=0.7)
        axes[1, 0].set_ylabel("difference (deg)")
    axes[0, 0].set_ylabel("pitch (deg)")
    axes[0, 0].legend(loc="upper right", ncol=3, fontsize=7)
    axes[1, 0].set_xlabel("GaitWatch time (s)" if sync is not None else "Qualisys time (s)")
    axes[0, 0].set_title(f"{SEGMENT_TITLES.get(segment, segment)}: {what}")
    return fig


def plot_gap_filling(markers, label: str, max_gap_s: float = 0.1, pad_s: float = 0.5):
    """The longest gap of a marker and its neighbourhood: raw, filled (if short enough), left missing."""
    raw = markers.marker(label)[:, 2]
    filled, rep = fill_gaps(markers.marker(label), markers.rate_hz, max_gap_s)
    t = np.arange(markers.n_frames) / markers.rate_hz
    fig, axes = new_figure(1, 1, 7.0, 2.4)
    ax = axes[0, 0]
    miss = ~np.isfinite(raw)
    if miss.any():
        edges = np.diff(np.concatenate([[0], miss.astype(np.int8), [0]]))
        a, b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        k = int(np.argmax(b - a))
        lo, hi = max(0, a[k] - int(pad_s * markers.rate_hz)), min(t.size, b[k] + int(pad_s * markers.rate_hz))
        sel = slice(lo, hi)
    else:
        sel = slice(0, min(t.size, int(2 * markers.rate_hz)))
    plot_trace(ax, t[sel], filled[sel, 2], color=COLORS["kf"], lw=2.0, alpha=0.5, label="after gap filling")
    plot_trace(ax, t[sel], raw[sel], color="k", lw=0.9, label="as exported (gaps NaN)")
    ax.set_xlabel("Qualisys time (s)")
    ax.set_ylabel(f"{label} Z (mm)")
    ax.set_title(f"{label}: longest gap {rep.longest_gap_s:.2f} s (gaps up to {max_gap_s} s are filled)")
    ax.legend(loc="upper right", fontsize=7)
    return fig


def plot_xcorr(tv):
    """The pooled cross-correlation of GaitWatch rate and marker rate against the offset.

    ``tv`` is a :class:`~gaitwatch_lib.validation.trial.TrialValidation` (or a
    SyncResult). For a refused synchronisation the curve comes from the
    error's evidence, and the title says what failed.
    """
    sync = getattr(tv, "sync", tv)
    if sync is not None:
        lag, xc, mark = sync.xcorr_lag_s, sync.xcorr, sync.offset_s
        title = (f"coarse search: peak at {sync.coarse_offset_s:.3f} s, margin over the next peak "
                 f"{sync.peak_margin:.1%}")
    else:
        err = getattr(tv, "sync_error", None)
        ev = getattr(err, "evidence", None) or {}
        lag, xc, mark = ev.get("lag_s"), ev.get("xcorr"), ev.get("best_offset_s")
        reason = str(err) if err is not None else tv.status()
        title = "synchronisation refused: " + (reason if len(reason) < 150 else reason[:147] + "...")
        if lag is None or xc is None:
            return _nothing(title)
    fig, axes = new_figure(1, 1, 7.0, 2.4)
    ax = axes[0, 0]
    plot_trace(ax, lag, xc, lw=0.8)
    if mark is not None and np.isfinite(mark):
        ax.axvline(mark, color="k", ls=":", lw=0.8)
    ax.set_xlabel("offset: GaitWatch time of the first Qualisys frame (s)")
    ax.set_ylabel("correlation")
    ax.set_title(title, fontsize=7 if sync is None else None, wrap=True)
    return fig


def plot_alignment(tv, segment: str, window_s=(0.0, 12.0)):
    """Marker pitch on the GaitWatch time axis, before (raw clock) and after synchronisation."""
    if segment not in tv.segments:
        return _not_compared(tv, segment)
    sv = tv.segments[segment]
    fig, axes = new_figure(1, 1, 7.0, 2.6)
    ax = axes[0, 0]
    t = tv.time_s
    sel = (t >= window_s[0]) & (t <= window_s[1])
    m = "inertial" if "inertial" in sv.estimates_deg else next(iter(sv.estimates_deg))
    plot_trace(ax, t[sel], sv.estimates_deg[m][sel], color=METHOD_COLORS.get(m), label=f"GaitWatch ({m})")
    plot_trace(ax, t[sel], sv.reference_deg[sel], color=COLORS["qualisys"], label="Qualisys, synchronised")
    ax.set_xlabel("GaitWatch time (s)")
    ax.set_ylabel("pitch (deg)")
    ax.set_title(f"{SEGMENT_TITLES.get(segment, segment)}: the capture starts {tv.sync.offset_s:.3f} s "
                 "after the GaitWatch")
    ax.legend(loc="upper left", fontsize=7)
    return fig
