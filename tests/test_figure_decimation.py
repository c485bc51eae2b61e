"""Long traces drawn decimated to the screen (figures.decimate_for_screen) and plot_segment's zoomed window.

The decimation keeps, per pixel column, the first, smallest, largest and
last sample (so peaks, the envelope and gaps are drawn as at full rate), is
the identity on short traces and refuses bad input naming the argument. The
report figures draw at most ~4 points per pixel column of a long trace, and
plot_segment shows a few strides at full rate, also for trials that could
not be compared (the "nothing to compare" figures).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

from gaitwatch_lib.figures import (POINTS_PER_COLUMN, decimate_for_screen, new_figure, plot_channels, plot_trace,
                                   screen_columns)
from gaitwatch_lib.orientation.figures import plot_against_reference
from gaitwatch_lib.validation import figures as vf
from gaitwatch_lib.validation.trial import SegmentValidation, TrialValidation

FS_HZ = 200.0


def _trace(n=12_000, seed=3):
    """n samples at 200 Hz (default 60 s): a stride-like pitch with noise and one spike of 95 deg."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS_HZ
    v = 30.0 * np.sin(2 * np.pi * 0.9 * t) + rng.normal(0.0, 2.0, n)
    v[(5 * n) // 12] = 95.0
    return t, v


def _bins(t, n_columns):
    span = t[-1] - t[0]
    return np.minimum(((t - t[0]) * (n_columns / span)).astype(int), n_columns - 1)


# ---------------------------------------------------------------------------- decimate_for_screen


def test_every_column_keeps_its_exact_min_max_first_and_last_sample():
    t, v = _trace()
    n_columns = 300
    td, vd = decimate_for_screen(t, v, n_columns)
    assert td.size <= POINTS_PER_COLUMN * n_columns < t.size
    assert np.all(np.diff(td) > 0), "in time order, no sample twice"
    kept = np.searchsorted(t, td)
    assert np.array_equal(t[kept], td) and np.array_equal(v[kept], vd), "only input samples"
    col, col_d = _bins(t, n_columns), _bins(t, n_columns)[kept]
    for c in range(n_columns):
        full, dec = v[col == c], vd[col_d == c]
        assert dec.max() == full.max() and dec.min() == full.min()
        assert dec[0] == full[0] and dec[-1] == full[-1]
    assert td[0] == t[0] and td[-1] == t[-1] and vd.max() == 95.0


def test_nan_gaps_stay_gaps():
    t, v = _trace()
    v[3000:3100] = np.nan  # a 0.5 s gap
    v[7777] = np.nan  # a single missing sample inside a column
    td, vd = decimate_for_screen(t, v, 200)
    finite = np.isfinite(v)
    kept = np.searchsorted(t, td)
    # each gap is still there (at least one NaN sample of it), at its place
    for a, b in ((3000, 3100), (7777, 7778)):
        assert np.any((kept >= a) & (kept < b) & np.isnan(vd))
    # a line through the result connects two samples only where the full trace does (no gap bridged)
    for i, j in zip(kept[:-1], kept[1:]):
        if np.isfinite(v[i]) and np.isfinite(v[j]):
            assert finite[i:j + 1].all(), f"samples {i} and {j} are joined across a gap"
    assert np.nanmax(vd) == np.nanmax(v) and np.nanmin(vd) == np.nanmin(v)


def test_short_traces_are_returned_unchanged_and_inputs_are_never_modified():
    t, v = _trace(n=800)
    t0, v0 = t.copy(), v.copy()
    td, vd = decimate_for_screen(t, v, 200)  # 800 <= 4 * 200
    assert np.array_equal(td, t) and np.array_equal(vd, v)
    decimate_for_screen(*_trace(), 100)
    assert np.array_equal(t, t0) and np.array_equal(v, v0)
    ti, vi = decimate_for_screen(np.arange(5000) / FS_HZ, np.arange(5000) % 7, 100)  # integer counts
    assert vi.dtype == np.arange(1).dtype and ti.size <= 400


def test_decimation_is_deterministic_and_handles_irregular_and_constant_times():
    t, v = _trace()
    a, b = decimate_for_screen(t, v, 321), decimate_for_screen(t, v, 321)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    rng = np.random.default_rng(0)
    t_irr = np.sort(rng.uniform(0.0, 60.0, t.size))
    td, vd = decimate_for_screen(t_irr, v, 150)
    assert td.size <= 600 and vd.max() == v.max() and vd.min() == v.min()
    td, vd = decimate_for_screen(np.zeros(1000), v[:1000], 10)  # all at one time: one column
    assert td.size <= 4 and vd.max() == v[:1000].max()


@pytest.mark.parametrize("time_s, values, n_columns, message", [
    (np.arange(10.0), np.arange(9.0), 2, "time_s has 10, values has 9"),
    (np.arange(10.0), np.zeros((10, 2)), 2, "values must be one-dimensional"),
    (np.zeros((10, 2)), np.arange(10.0), 2, "time_s must be one-dimensional"),
    (np.arange(10.0), np.arange(10.0), 0, "n_columns must be an integer >= 1, got 0"),
    (np.arange(10.0), np.arange(10.0), 2.5, "n_columns must be an integer >= 1, got 2.5"),
    (np.array([0.0, 2.0, 1.0]), np.arange(3.0), 2, r"time_s must be non-decreasing, got time_s\[2\]"),
    (np.array([0.0, np.nan, 1.0]), np.arange(3.0), 2, r"time_s must be finite, got time_s\[1\]"),
])
def test_bad_input_is_refused_naming_the_argument(time_s, values, n_columns, message):
    with pytest.raises(ValueError, match=message):
        decimate_for_screen(time_s, values, n_columns)


# ---------------------------------------------------------------------------- figures of long traces


def _max_points_per_line(fig):
    return max(len(line.get_xdata()) for ax in fig.axes for line in ax.lines)


def test_a_long_trace_is_drawn_with_at_most_four_points_per_pixel_column():
    t, v = _trace(n=60_000)  # 5 min at 200 Hz
    fig = plot_channels(t, {"a": v, "b": -v})
    n_columns = screen_columns(fig.axes[0])
    assert n_columns == 700  # 7 in at the inline figures' 100 dpi
    assert _max_points_per_line(fig) <= POINTS_PER_COLUMN * n_columns
    fig = plot_against_reference(t, v, {"est": v + 1.0, "other": v - 1.0})
    assert _max_points_per_line(fig) <= POINTS_PER_COLUMN * 700
    fig, axes = new_figure(1, 1)
    (line,) = plot_trace(axes[0, 0], t, v, n_columns=50)
    assert len(line.get_xdata()) <= 200 and max(line.get_ydata()) == 95.0


def _png(fig, **kw):
    buf = io.BytesIO()
    fig.savefig(buf, format="png", **kw)
    return Image.open(buf)


def test_report_png_is_opaque_rgb_with_the_pixels_of_matplotlibs_agg_png():
    t, v = _trace(n=2000)
    ours = _png(plot_channels(t, {"a": v}), bbox_inches="tight")
    stock_fig = plot_channels(t, {"a": v})
    FigureCanvasAgg(stock_fig)  # matplotlib's own canvas
    stock = _png(stock_fig, bbox_inches="tight")
    assert ours.mode == "RGB" and stock.mode == "RGBA"
    assert np.array_equal(np.asarray(ours), np.asarray(stock)[..., :3])
    assert np.all(np.asarray(stock)[..., 3] == 255)
    assert _png(plot_channels(t, {"a": v}), transparent=True).mode == "RGBA"


def test_the_reports_palette_png_is_smaller_and_close_to_the_lossless_pixels():
    from gaitwatch_lib.figures import PALETTE_KEY, _palette_image

    t, v = _trace(n=2000)
    fig = plot_channels(t, {"a": v, "b": -0.5 * v, "c": 0.3 * v + 5})
    lossless, buf = io.BytesIO(), io.BytesIO()
    fig.savefig(lossless, format="png")
    fig.savefig(buf, format="png", pil_kwargs={PALETTE_KEY: 256})
    palette = Image.open(buf)
    assert palette.mode == "P" and len(palette.getcolors()) <= 256
    assert buf.tell() < 0.7 * lossless.tell()
    diff = np.abs(np.asarray(palette.convert("RGB"), float) - np.asarray(Image.open(lossless), float))
    assert np.percentile(diff, 99) <= 16  # antialiasing shades merged; lines, text and background exact
    assert np.mean(diff.max(axis=2) == 0) > 0.95
    # an image of at most 256 colours keeps every pixel (palette entries are their pixels' means)
    rng = np.random.default_rng(3)
    colours = rng.integers(0, 256, (200, 3), dtype=np.uint8)
    few = colours[rng.integers(0, 200, (60, 80))]
    assert np.array_equal(np.asarray(_palette_image(Image.fromarray(few, "RGB"), 256).convert("RGB")), few)


# ---------------------------------------------------------------------------- plot_segment


def _trial(n=int(40 * FS_HZ), validated=True):
    """A TrialValidation of four segments: standing, then 'walking' from 10 s to 30 s."""
    t = np.arange(n) / FS_HZ
    walking = (t > 10.0) & (t < 30.0)
    segments = {}
    for k, seg in enumerate(vf.SEGMENT_ORDER):
        ref = np.where(walking, 35.0 * np.sin(2 * np.pi * 0.9 * t + k) * (1 + 0.3 * (t > 22) * (t < 26)), 2.0)
        ref[:int(2 * FS_HZ)] = np.nan  # outside the capture
        est = {"kf": ref + 1.0, "inertial": ref - 1.5, "acc": ref + 10.0 * np.sin(40.0 * t)}
        segments[seg] = SegmentValidation(seg, ref, est, {m: 0.0 for m in est}, ref + 0.2, 0.0, 0.0, [])
    return TrialValidation("S01_normal_gait_1", "normal_gait", FS_HZ, t, object() if validated else None,
                           slice(0, 200), segments if validated else {}, {} if validated else
                           {"left_shank": "markers missing in 80% of the frames"})


def test_zoom_window_is_where_the_reference_moves_most():
    tv = _trial()
    sv = tv.segments["left_shank"]
    t0, t1 = vf.zoom_window(tv.time_s, sv.reference_deg, 4.0)
    assert t1 - t0 == pytest.approx(4.0)
    inside = (tv.time_s >= t0) & (tv.time_s <= t1)
    assert np.ptp(sv.reference_deg[inside]) > 2 * 35.0 * 1.25  # it holds strides of the larger swing, 22-26 s
    assert vf.zoom_window(tv.time_s, sv.reference_deg, 4.0) == (t0, t1)  # deterministic
    assert vf.zoom_window(tv.time_s[:400], sv.reference_deg[:400], 4.0) is None  # 2 s: nothing to zoom into
    with pytest.raises(ValueError, match="length_s must be a finite positive number"):
        vf.zoom_window(tv.time_s, sv.reference_deg, 0.0)


def test_plot_segment_shows_the_overview_decimated_and_a_zoom_at_full_rate():
    tv = _trial()
    inputs = {m: v.copy() for m, v in tv.segments["left_shank"].estimates_deg.items()}
    fig = vf.plot_segment(tv, "left_shank", ["acc", "kf", "inertial"], show_truth=True)
    ax, ax_e, ax_z = fig.axes
    t0, t1 = vf.zoom_window(tv.time_s, tv.segments["left_shank"].reference_deg, 4.0)
    assert ax_z.get_xlim() == pytest.approx((t0, t1))
    assert "zoom" in ax_z.get_title()
    assert len(ax_z.lines) == 5  # Qualisys, truth and three methods
    n_zoom = int(np.count_nonzero((tv.time_s >= t0) & (tv.time_s <= t1)))
    assert {len(line.get_xdata()) for line in ax_z.lines} == {n_zoom}, "every sample of the window"
    assert max(len(line.get_xdata()) for line in ax.lines + ax_e.lines) <= POINTS_PER_COLUMN * 700 < tv.time_s.size
    # the window is shaded on the overview and the error panel
    for a in (ax, ax_e):
        spans = [p for p in a.patches if p.get_facecolor()[:3] == pytest.approx((1.0, 176 / 255, 0.0))]
        assert len(spans) == 1
        assert spans[0].get_x() == pytest.approx(t0) and spans[0].get_width() == pytest.approx(t1 - t0)
    for m, v in inputs.items():
        assert np.array_equal(tv.segments["left_shank"].estimates_deg[m], v, equal_nan=True)


def test_plot_segment_keeps_its_old_arguments_and_can_leave_the_zoom_out():
    tv = _trial()
    fig = vf.plot_segment(tv, "right_thigh", ("kf",), False, (12.0, 20.0), "my title")
    assert len(fig.axes) == 3 and fig.axes[0].get_title() == "my title"
    assert fig.axes[2].get_xlim()[0] >= 12.0 and fig.axes[2].get_xlim()[1] <= 20.0
    fig = vf.plot_segment(tv, "right_thigh", ("kf",), zoom_s=None)
    assert len(fig.axes) == 2
    fig = vf.plot_segment(tv, "right_thigh", ("kf",), window_s=(12.0, 15.0))  # 3 s shown: nothing to zoom into
    assert len(fig.axes) == 2


def test_plot_segment_of_a_trial_that_was_not_compared_says_why():
    tv = _trial(validated=False)
    fig = vf.plot_segment(tv, "left_shank", ["kf"])
    (ax,) = fig.axes
    assert "not compared" in ax.texts[0].get_text() and "markers missing" in ax.texts[0].get_text()
    assert "nothing to compare" in vf.plot_all_segments(tv).axes[0].texts[0].get_text()
    assert "nothing to compare" in vf.plot_bland_altman(tv).axes[0].texts[0].get_text()


def test_plot_all_segments_can_add_a_zoom_column():
    tv = _trial()
    fig = vf.plot_all_segments(tv, ("kf", "inertial"), show_truth=True)
    assert len(fig.axes) == 4 and _max_points_per_line(fig) <= POINTS_PER_COLUMN * 700
    fig = vf.plot_all_segments(tv, ("kf", "inertial"), zoom_s=3.0)
    assert len(fig.axes) == 8
    zooms = fig.axes[1::2]
    assert len({a.get_xlim() for a in zooms}) == 1, "the same window in every row"


def test_bland_altman_draws_at_most_max_points_and_titles_from_every_sample():
    tv = _trial()
    fig = vf.plot_bland_altman(tv, "kf", max_points=1000)
    for ax in fig.axes:
        assert 500 < len(ax.lines[0].get_xdata()) <= 1000
        assert "bias 1.00" in ax.get_title()
    with pytest.raises(ValueError, match="max_points must be an integer >= 1"):
        vf.plot_bland_altman(tv, "kf", max_points=0)


def test_rmse_bars_label_the_log_axis_with_plain_numbers():
    import pandas as pd

    rows = [{"reference": "qualisys", "segment": s, "method": m, "rmse_deg": r}
            for s in vf.SEGMENT_ORDER for m, r in (("acc", 30.0), ("kf", 2.5), ("inertial", 0.9))]
    fig = vf.plot_rmse_bars(pd.DataFrame(rows), "qualisys", title="t")
    ax = fig.axes[0]
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
    assert {"1", "2", "5", "10", "20"} <= set(labels) and not any("$" in s for s in labels)
    assert [p.get_height() for p in ax.patches[:4]] == [30.0] * 4
