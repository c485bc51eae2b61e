"""Figures shared by the chapters: one style, raw and calibrated signal plots.

Every function returns a :class:`matplotlib.figure.Figure` and never calls
``plt.show()``; notebooks display it, :func:`save_figure` writes it for a
paper (PDF with embedded TrueType fonts and SVG with text as paths).
Angles in degrees, time in seconds (see :mod:`gaitwatch_lib.conventions`).

Long traces are drawn decimated to what a screen shows
(:func:`decimate_for_screen`, through :func:`plot_trace`): per pixel column
the first, smallest, largest and last sample, so that peaks, the envelope
and the gaps of a 60 s trial at 200 Hz look as at full rate, at a fraction
of the points. Only the drawing is decimated; every number computed or
printed comes from the full signals.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.image  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import PIL.Image  # noqa: E402
import PIL.PngImagePlugin  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402

from gaitwatch_lib import _checks  # noqa: E402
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

#: For the 2-D axes of :func:`new_figure`: titles at the top (6 pt above), where matplotlib's automatic
#: placement puts them when no tick label is above an axes (none of the project's 2-D axes has one),
#: without measuring every tick label at every draw (a tenth of a report figure's drawing time).
#: 3-D axes keep the automatic placement (their panes reach above the axes' box).
_TITLE_AT_TOP = {"axes.titley": 1.0}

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


#: ``pil_kwargs`` key of :meth:`OpaquePngCanvas.print_png`: write a palette PNG of at most this many colours.
PALETTE_KEY = "gaitwatch_palette_colours"


class OpaquePngCanvas(FigureCanvasAgg):
    """The Agg canvas of the project's figures: an opaque figure's PNG is written without alpha channel.

    The pixels are those of :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`
    (lossless); an alpha channel that is 255 everywhere only costs bytes
    (about 8 % of a report figure's PNG) and encoding time. A figure with
    any transparency (``savefig(transparent=True)``) keeps it. Notebooks'
    inline figures go through :meth:`print_png` as well.

    ``pil_kwargs={PALETTE_KEY: n}`` writes the PNG with a palette of at most
    ``n`` colours instead (:func:`_palette_image`): the reports' inline
    figures (:func:`gaitwatch_lib.reports.notebook.setup`), 2.5x smaller and
    half the encoding time for a trace figure whose antialiased lines have
    some 35,000 distinct colours, with no visible difference.
    Saved figures (``save_figure``, the paper's) stay lossless.
    """

    def print_png(self, filename_or_obj, *, metadata=None, pil_kwargs=None, **_print_figure_kwargs):
        """Write the figure to a PNG file (RGB when opaque, else RGBA); arguments as FigureCanvasAgg's.

        ``print_figure`` also passes what only other formats use (``dpi``,
        ``orientation`` ...; already applied to the figure): ignored, as
        FigureCanvasAgg does.
        """
        FigureCanvasAgg.draw(self)
        rgba = np.asarray(self.buffer_rgba())
        kw = dict(pil_kwargs or {})
        colours = kw.pop(PALETTE_KEY, None)  # ours, not Pillow's
        if not np.all(rgba[..., 3] == 255):
            matplotlib.image.imsave(filename_or_obj, self.buffer_rgba(), format="png", origin="upper",
                                    dpi=self.figure.dpi, metadata=metadata, pil_kwargs=kw)
            return
        if "pnginfo" not in kw:
            info = PIL.PngImagePlugin.PngInfo()
            software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
            for key, value in {"Software": software, **(metadata or {})}.items():
                if value is not None:
                    info.add_text(key, value)
            kw["pnginfo"] = info
        kw.setdefault("format", "png")
        kw.setdefault("dpi", (self.figure.dpi, self.figure.dpi))
        target = os.fspath(filename_or_obj) if isinstance(filename_or_obj, os.PathLike) else filename_or_obj
        image = PIL.Image.fromarray(np.ascontiguousarray(rgba[..., :3]), mode="RGB")
        if colours is not None:
            image = _palette_image(image, int(colours))
        image.save(target, **kw)


def _palette_image(image, colours: int):
    """``image`` (RGB) with a palette of at most ``colours`` colours, each the mean of the pixels it stands for.

    Pillow's fast octree picks the palette (no dithering); its entries are
    then replaced by the mean colour of their pixels, so that a colour with
    a bin of its own (the white background, a line's core, text) keeps its
    exact value instead of its octree bin's centre (which is off by 1-2
    levels). An image of at most ``colours`` colours keeps every pixel.
    """
    if not 2 <= colours <= 256:
        raise ValueError(f"{PALETTE_KEY}={colours!r}: a PNG palette holds 2 to 256 colours")
    rgb = np.asarray(image).reshape(-1, 3)
    if image.getcolors(colours) is not None:  # few enough colours already: the palette holds them exactly
        palette, index = np.unique(rgb, axis=0, return_inverse=True)
        q = PIL.Image.fromarray(index.reshape(image.height, image.width).astype(np.uint8), mode="P")
        q.putpalette(palette.astype(np.uint8).ravel().tolist())
        return q
    q = image.quantize(colors=colours, method=PIL.Image.Quantize.FASTOCTREE, dither=PIL.Image.Dither.NONE)
    index = np.asarray(q).ravel()
    k = len(q.getpalette()) // 3
    count = np.bincount(index, minlength=k)
    mean = np.stack([np.bincount(index, weights=rgb[:, c], minlength=k) for c in range(3)], axis=1)
    old = np.asarray(q.getpalette()[:3 * k]).reshape(-1, 3)
    palette = np.where(count[:, None] > 0, np.rint(mean / np.maximum(count, 1)[:, None]), old)
    q.putpalette(palette.astype(np.uint8).ravel().tolist())
    return q


def new_figure(nrows=1, ncols=1, width_in=7.0, height_in=None, **kw):
    """A figure in the project style (not registered with pyplot's state machine twice).

    Its canvas is an :class:`OpaquePngCanvas` (PNG without the alpha channel).
    """
    use_style()
    height_in = height_in or 2.2 * nrows + 0.4
    three_d = (kw.get("subplot_kw") or {}).get("projection") == "3d"
    with matplotlib.rc_context({} if three_d else _TITLE_AT_TOP):
        fig, axes = plt.subplots(nrows, ncols, figsize=(width_in, height_in), squeeze=False,
                                 layout="constrained", **kw)
    plt.close(fig)  # displayed explicitly by notebooks; avoids duplicate inline output
    OpaquePngCanvas(fig)
    return fig, axes


def fixed_layout(fig, *, left_in: float = 0.55, right_in: float = 0.1, bottom_in: float = 0.4,
                 top_in: float = 0.35, wspace_in: float = 0.5, hspace_in: float = 0.35):
    """Lay a figure's grid of axes out with fixed margins and gaps, in inches; no layout engine.

    Replaces the constrained layout of :func:`~gaitwatch_lib.figures.new_figure`
    (which measures every tick label at every draw) by the figure's
    subplot parameters, computed once from the figure's size and its grid.
    Text beyond the figure's edge is not lost in a notebook: the inline PNG
    is cropped to everything drawn (``bbox_inches="tight"``). The figures of
    :mod:`gaitwatch_lib.calibration.plots`,
    :mod:`gaitwatch_lib.orientation.figures` and
    :mod:`gaitwatch_lib.reports.overview` use it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        With its axes on one grid (e.g. from ``new_figure(nrows, ncols)``).
    left_in, right_in, bottom_in, top_in : float, default 0.55, 0.1, 0.4, 0.35
        Margins between the figure's edges and the grid (in).
    wspace_in, hspace_in : float, default 0.5, 0.35
        Gaps between the grid's columns and between its rows (in).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, laid out.

    Raises
    ------
    ValueError
        The margins and gaps leave no room for the panels.

    Examples
    --------
    >>> from gaitwatch_lib.figures import new_figure, fixed_layout
    >>> fig, axs = new_figure(2, 2, 7.0, 4.0)
    >>> pos = fixed_layout(fig, left_in=0.7, right_in=0.0).axes[0].get_position()
    >>> print(fig.get_layout_engine(), round(pos.x0 * 7.0, 2))
    None 0.7
    """
    w_in, h_in = fig.get_size_inches()
    specs = [ax.get_subplotspec() for ax in fig.axes if ax.get_subplotspec() is not None]
    nrows, ncols = specs[0].get_gridspec().get_geometry() if specs else (1, 1)
    panel_w = (w_in - left_in - right_in - wspace_in * (ncols - 1)) / ncols
    panel_h = (h_in - bottom_in - top_in - hspace_in * (nrows - 1)) / nrows
    if panel_w <= 0 or panel_h <= 0:
        raise ValueError(f"margins and gaps leave no room for {nrows} x {ncols} panels in a "
                         f"{w_in:g} x {h_in:g} in figure")
    fig.set_layout_engine(None)
    fig.subplots_adjust(left=left_in / w_in, right=1 - right_in / w_in, bottom=bottom_in / h_in,
                        top=1 - top_in / h_in, wspace=wspace_in / panel_w, hspace=hspace_in / panel_h)
    return fig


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


#: Samples kept per pixel column at most: the first, the smallest, the largest and the last.
POINTS_PER_COLUMN = 4


def decimate_for_screen(time_s, values, n_columns: int):
    """The samples of a trace that a screen of ``n_columns`` pixel columns shows: min/max per column.

    The time span of the trace is cut into ``n_columns`` equal bins (one
    per pixel column); of each bin the first, the smallest, the largest and
    the last sample are kept, in time order. A line through them spans, in
    every column, exactly the values the full trace spans (every peak, the
    envelope, the level at both edges of the column) with at most
    ``4 * n_columns`` points instead of thousands; what differs is below a
    column's width.

    Parameters
    ----------
    time_s : array_like, shape (n,)
        Sample times (s), finite and non-decreasing (any uniform or
        irregular sampling).
    values : array_like, shape (n,)
        The trace, in its own unit (deg, g, counts ...). NaN (and +-inf)
        samples are gaps: each gap is kept as its first sample, so a line
        through the result breaks where the full trace breaks.
    n_columns : int
        Pixel columns the trace spans on the screen (>= 1), e.g.
        :func:`screen_columns` of the axes.

    Returns
    -------
    t : ndarray, shape (k,)
        The kept times (s), a subsequence of ``time_s``.
    v : ndarray, shape (k,)
        The kept values, the same samples of ``values`` (same dtype).
        ``k <= 4 * n_columns`` for a trace without gaps; a gap adds its
        first sample and, inside a column, up to 4 samples for each further
        run of finite samples. A trace of at most ``4 * n_columns`` samples
        is returned unchanged (as arrays).

    Raises
    ------
    ValueError
        If ``time_s`` or ``values`` is not one-dimensional, their lengths
        differ, ``time_s`` is not finite and non-decreasing, or
        ``n_columns`` is not an integer >= 1; the message names the argument.

    See Also
    --------
    plot_trace : draws a trace decimated to its axes' width.

    Notes
    -----
    Min/max-per-column decimation ("M4", Jugel et al., *M4: a
    visualization-oriented time series data aggregation*, VLDB 2014) is
    lossless for a line chart rasterised on columns that are the bins:
    within a column a line only adds the vertical extent between its lowest
    and highest sample and joins its first and last to the neighbours. The
    plotting functions use bins no wider than a pixel
    (:func:`screen_columns`), so at most antialiasing shades of a steep
    stroke differ. Nothing is averaged or interpolated: every kept point is
    a sample of the input, so the drawn peaks are the true peaks. The
    result is deterministic, and the inputs are not modified.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(12_000) / 200.0                      # 60 s at 200 Hz
    >>> v = 30.0 * np.sin(2 * np.pi * 0.9 * t)             # pitch (deg)
    >>> v[6000] = 75.0                                     # one peak
    >>> td, vd = decimate_for_screen(t, v, 600)
    >>> td.size <= 4 * 600, float(vd.max()), float(vd.min()) == float(v.min())
    (True, 75.0, True)
    >>> decimate_for_screen(t, v[:10], 600)
    Traceback (most recent call last):
    ...
    ValueError: lengths must match: time_s has 12000, values has 10 samples
    """
    t = np.asarray(time_s)
    v = np.asarray(values)
    n_columns = _checks.integer("n_columns", n_columns, minimum=1)
    if t.ndim != 1:
        raise ValueError(f"time_s must be one-dimensional (n,), got shape {t.shape}")
    if v.ndim != 1:
        raise ValueError(f"values must be one-dimensional (n,), got shape {v.shape}")
    _checks.same_length(time_s=t, values=v)
    if t.size and t.dtype.kind not in "iuf":
        raise ValueError(f"time_s must be numbers (s), got dtype {t.dtype}")
    tf = t.astype(np.float64, copy=False)
    bad = np.flatnonzero(~np.isfinite(tf))
    if bad.size:
        raise ValueError(f"time_s must be finite, got time_s[{bad[0]}] = {tf[bad[0]]!r}")
    back = np.flatnonzero(np.diff(tf) < 0)
    if back.size:
        k = int(back[0])
        raise ValueError(f"time_s must be non-decreasing, got time_s[{k + 1}] = {tf[k + 1]!r} "
                         f"< time_s[{k}] = {tf[k]!r}")
    if t.size <= POINTS_PER_COLUMN * n_columns:
        return t, v
    idx = _screen_indices(tf, v, n_columns)
    return t[idx], v[idx]


def _screen_indices(tf, v, n_columns: int) -> np.ndarray:
    """Indices (sorted) of the samples :func:`decimate_for_screen` keeps; ``tf``: checked float64 times."""
    n = tf.size
    span = tf[-1] - tf[0]
    col = np.zeros(n, dtype=np.int64) if span <= 0 else np.minimum(
        ((tf - tf[0]) * (n_columns / span)).astype(np.int64), n_columns - 1)
    vf = v.astype(np.float64, copy=False)
    ok = np.isfinite(vf)
    # groups: runs of samples in one column and on one side of a gap (all finite, or all not)
    start = np.ones(n, dtype=bool)
    start[1:] = (col[1:] != col[:-1]) | (ok[1:] != ok[:-1])
    first = np.flatnonzero(start)
    last = np.append(first[1:] - 1, n - 1)
    group = np.cumsum(start) - 1
    fin = ok[first]  # which groups hold values (the others are gaps: only their first sample is kept)
    vv = np.where(ok, vf, 0.0)
    lo = np.minimum.reduceat(vv, first)
    hi = np.maximum.reduceat(vv, first)
    keep = [first, last[fin]]
    for extreme in (lo, hi):
        hit = np.flatnonzero(ok & (vv == extreme[group]))
        g, at = np.unique(group[hit], return_index=True)  # the first sample of each group at its extreme
        keep.append(hit[at][fin[g]])
    return np.unique(np.concatenate(keep))


def screen_columns(ax) -> int:
    """Pixel columns the axes ``ax`` spans at most, at the figure's dpi (the inline PNG's resolution).

    The width of the axes' grid cell(s) on a figure without margins, so
    that a trace decimated to it is never coarser than the pixels it is
    drawn on (the layout only makes an axes narrower).

    Parameters
    ----------
    ax : matplotlib.axes.Axes

    Returns
    -------
    int
        Columns, >= 1.
    """
    fig = ax.figure.figure  # the root figure (also of an axes in a subfigure)
    width_px = fig.get_figwidth() * fig.dpi
    spec = ax.get_subplotspec() if hasattr(ax, "get_subplotspec") else None
    if spec is None:
        frac = ax.get_position().width
    else:
        ratios = spec.get_gridspec().get_width_ratios() or [1.0] * spec.get_gridspec().ncols
        frac = sum(ratios[c] for c in spec.colspan) / sum(ratios)
    return max(1, math.ceil(frac * width_px))


def plot_trace(ax, time_s, values, *args, n_columns: int | None = None, **kwargs):
    """``ax.plot(time_s, values, ...)`` of a trace decimated to the axes' width (:func:`decimate_for_screen`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    time_s : array_like, shape (n,)
        Times (s), finite and non-decreasing.
    values : array_like, shape (n,)
        The trace; NaN are gaps.
    *args, **kwargs
        Passed to :meth:`matplotlib.axes.Axes.plot` (format string, colour,
        label, line width ...).
    n_columns : int, optional
        Pixel columns of the trace; default :func:`screen_columns` of ``ax``.

    Returns
    -------
    list of matplotlib.lines.Line2D
        As ``ax.plot``; a trace of at most ``4 * n_columns`` samples is drawn
        as given.
    """
    t, v = decimate_for_screen(time_s, values, screen_columns(ax) if n_columns is None else n_columns)
    return ax.plot(t, v, *args, **kwargs)


def plot_channels(time_s, series: dict, title: str = "", ylabel: str = "counts", marks=None,
                  spans=None, width_in: float = 7.0, height_in: float = 2.4):
    """Plot named series against time on one axes (long series drawn decimated: :func:`plot_trace`).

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
        plot_trace(ax, time_s, y, label=label)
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
            plot_trace(ax, t, data[:, k], label=name)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", ncol=3)
    axes[1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(title or unit.replace("_", " "))
    return fig
