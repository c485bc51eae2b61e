"""Segment pitch from markers and gap filling."""

import numpy as np
import pytest

from gaitwatch_lib.io.markers import MarkerData, MarkerNotFoundError
from gaitwatch_lib.validation.marker_pitch import (fill_gaps, line_pitch_deg, segment_marker_labels,
    segment_pitch, triangle_pitch_deg)


def _segment(pitch_deg, length_mm=400.0, forward=np.array([1.0, 0, 0]), hip=(0.0, 0.0, 900.0)):
    th = np.radians(pitch_deg)
    up = np.array(hip, dtype=float) + np.zeros((th.size, 3))
    axis = np.stack([np.sin(th), np.zeros_like(th), -np.cos(th)], axis=1)  # distal direction, Z up
    axis = axis[:, [0, 1, 2]] if forward[0] else axis[:, [1, 0, 2]]
    lower = up + length_mm * axis
    normal = np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=1)  # forward-pointing side
    back = up + 0.5 * length_mm * axis - 60.0 * normal
    return lower, up, back


def test_sign_convention_matches_the_imu():
    # lower marker forward of the upper: positive, as the leg unit's pitch (conventions module)
    lower, upper, _ = _segment(np.array([0.0, 30.0, -20.0, 120.0]))
    assert line_pitch_deg(lower, upper) == pytest.approx([0.0, 30.0, -20.0, 120.0])
    # walking along -X flips the sign unless the forward axis says so
    assert line_pitch_deg(lower, upper, forward_axis="-x") == pytest.approx([0.0, -30.0, 20.0, -120.0])


def test_forward_axis_validation():
    lower, upper, _ = _segment(np.zeros(2))
    with pytest.raises(ValueError, match="forward_axis"):
        line_pitch_deg(lower, upper, forward_axis="+w")
    with pytest.raises(ValueError, match="parallel"):
        line_pitch_deg(lower, upper, forward_axis="+z")


def test_triangle_equals_line_without_noise_and_averages_noise():
    rng = np.random.default_rng(3)
    truth = 25 * np.sin(np.linspace(0, 12, 1500))
    truth[:200] = 0.0
    lower, upper, back = _segment(truth)
    static = slice(0, 200)
    assert triangle_pitch_deg(lower, upper, back, static) == pytest.approx(truth, abs=1e-9)
    noisy = [m + rng.normal(0, 2.0, m.shape) for m in (lower, upper, back)]
    err_line = line_pitch_deg(noisy[0], noisy[1]) - truth
    err_tri = triangle_pitch_deg(*noisy, static) - truth
    assert np.std(err_tri) < np.std(err_line)


def test_fill_gaps_short_filled_long_left():
    x = np.stack([np.sin(np.linspace(0, 6, 400))] * 3, axis=1)
    y = x.copy()
    y[50:55] = np.nan  # 5 frames = 0.05 s at 100 Hz: filled
    y[200:260] = np.nan  # 0.6 s: left
    y[:3] = np.nan  # leading: never extrapolated
    filled, rep = fill_gaps(y, 100.0, max_gap_s=0.1)
    assert np.allclose(filled[50:55], x[50:55], atol=1e-3)
    assert np.isnan(filled[200:260]).all() and np.isnan(filled[:3]).all()
    assert rep.missing_fraction == pytest.approx(68 / 400)
    assert rep.filled_fraction == pytest.approx(5 / 400)
    assert rep.remaining_fraction == pytest.approx(63 / 400)
    assert rep.longest_gap_s == pytest.approx(0.6)
    with pytest.raises(ValueError, match=r"rate_hz must be a positive finite sampling rate in Hz, got 0\.0"):
        fill_gaps(y, 0.0)


def test_marker_arguments_checked_by_name():
    lower, upper, _ = _segment(np.zeros(4))
    with pytest.raises(ValueError, match=r"upper_mm must have shape \(n, 3\), got shape \(3,\)"):
        line_pitch_deg(lower, upper[0])  # one position is not a trajectory (it used to broadcast)
    with pytest.raises(ValueError, match=r"lower_mm must have shape \(n, 3\), got shape \(4, 2\)"):
        line_pitch_deg(lower[:, :2], upper)
    with pytest.raises(ValueError, match=r"lengths must match: lower_mm has 4, upper_mm has 3 samples"):
        line_pitch_deg(lower, upper[:3])
    with pytest.raises(ValueError, match=r"max_gap_s must be a finite number >= 0, got -0\.1"):
        fill_gaps(lower, 100.0, max_gap_s=-0.1)
    with pytest.raises(ValueError, match=r"rate_hz must be a positive finite sampling rate in Hz, got '100'"):
        fill_gaps(lower, "100")


def _capture(truth, rate=100.0):
    labels, pos = [], []
    for seg in ("left_thigh", "left_shank"):
        for lab, p in zip(segment_marker_labels(seg), _segment(truth)):
            labels.append(lab)
            pos.append(p)
    return MarkerData(labels=tuple(labels), positions_mm=np.array(pos), rate_hz=rate)


def test_segment_pitch_from_a_capture():
    truth = np.concatenate([np.zeros(300), 30 * np.sin(np.linspace(0, 20, 1000))])
    cap = _capture(truth)
    mp = segment_pitch(cap, "left_shank")
    assert mp.pitch_deg == pytest.approx(truth, abs=1e-6)
    assert mp.time_s[1] == pytest.approx(0.01)
    assert set(mp.gaps) == set(segment_marker_labels("left_shank"))
    with pytest.raises(MarkerNotFoundError, match="right_lo_shank"):
        segment_pitch(cap, "right_shank")
