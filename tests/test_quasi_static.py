"""The quasi-static detector (manual 3.0.4; docs/calibration-constants.md, "The quasi-static detector")."""

import numpy as np
import pytest

from gaitwatch_lib.calibration.quasi_static import (QuasiStaticPositions, detect_quasi_static, mode_1d,
    noise_sigma, positions_from_ranges, still_core)


def _steps(levels, hold=500, ramp=40, noise=3.0, seed=0):
    """Piecewise-constant (n, m) counts with ramps between the levels, quantised."""
    rng = np.random.default_rng(seed)
    levels = np.atleast_2d(np.asarray(levels, dtype=float))
    parts, truth = [], []
    for i, lv in enumerate(levels):
        start = sum(p.shape[0] for p in parts)
        parts.append(np.repeat(lv[None], hold, axis=0))
        truth.append((start, start + hold))
        if i + 1 < len(levels):
            t = np.linspace(0, 1, ramp, endpoint=False)[:, None]
            parts.append(lv + t * (levels[i + 1] - lv))
    x = np.concatenate(parts)
    return np.round(x + rng.normal(0, noise, x.shape)), truth


def test_finds_each_position_with_its_mode():
    levels = [[100, 0, 900], [600, 50, 900], [600, -400, 200], [-300, 0, 0]]
    x, truth = _steps(levels)
    pos = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0)
    assert isinstance(pos, QuasiStaticPositions)
    assert pos.n_positions == 4
    np.testing.assert_allclose(pos.modes, levels, atol=3)
    np.testing.assert_allclose(pos.means, levels, atol=1.0)
    for (a, b), (ta, tb) in zip(pos.intervals, truth):
        # inside the true hold (a few ramp samples within tolerance), and most of it
        assert ta - 5 <= a and b <= tb + 5 and (b - a) >= 0.6 * (tb - ta)


def test_short_intervals_dropped_and_minimum_in_seconds():
    x, _ = _steps([[0], [500]], hold=150)  # 0.75 s at 200 Hz
    assert detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0).n_positions == 0
    assert detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=0.5).n_positions == 2
    assert detect_quasi_static(x, tolerance=30, min_samples=100).n_positions == 2


def test_a_repeated_position_is_kept_only_when_distinct_from_the_last():
    x, _ = _steps([[0], [40], [500], [500], [0]])
    pos = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0, min_separation=60)
    # 0 and 40 are two intervals but not distinct (40 <= 60); the final 0 differs from the last kept (500)
    assert pos.n_candidates == 4
    assert pos.n_positions == 3
    np.testing.assert_allclose(pos.modes[:, 0], [0, 500, 0], atol=4)
    every = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0, min_separation=0)
    assert every.n_positions == every.n_candidates


def test_excluded_samples_split_intervals_and_are_counted():
    x, _ = _steps([[0]], hold=1000)
    valid = np.ones(1000, dtype=bool)
    valid[500:505] = False
    pos = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0, valid=valid, min_separation=0)
    assert pos.n_excluded_samples == 5
    assert all(not (a < 505 and b > 500) for a, b in pos.intervals)
    nan = x.astype(float)
    nan[10] = np.nan
    assert detect_quasi_static(nan, 200.0, min_separation=0).n_excluded_samples == 1


def test_float_data_with_a_tolerance_in_its_units():
    rng = np.random.default_rng(3)
    g = 9.81
    x = np.concatenate([np.tile([0, 0, g], (400, 1)), np.tile([g, 0, 0], (400, 1))]) + rng.normal(0, 0.03, (800, 3))
    pos = detect_quasi_static(x, 285.714, tolerance=0.3, min_duration_s=0.5, mode_resolution=0.01)
    assert pos.n_positions == 2
    np.testing.assert_allclose(pos.means, [[0, 0, g], [g, 0, 0]], atol=0.01)
    np.testing.assert_allclose(pos.modes, [[0, 0, g], [g, 0, 0]], atol=0.05)


def test_mode_ties_and_resolution():
    assert mode_1d([1, 1, 2, 2, 5]) == 1.5
    assert mode_1d([0.101, 0.099, 0.5], resolution=0.01) == pytest.approx(0.1)
    assert np.isnan(mode_1d([np.nan]))
    with pytest.raises(ValueError, match=r"resolution must be a finite positive number, got 0$"):
        mode_1d([1, 2], resolution=0)


def test_manual_ranges_override():
    x, truth = _steps([[0], [700]])
    pos = positions_from_ranges(x, truth)
    np.testing.assert_allclose(pos.modes[:, 0], [0, 700], atol=4)
    with pytest.raises(ValueError, match="within 0 <= start < stop"):
        positions_from_ranges(x, [(10, 5)])


def test_bad_arguments_named():
    x = np.zeros(100)
    with pytest.raises(ValueError, match=r"min_duration_s=1\.0 needs fs_hz, the sampling rate in Hz; got fs_hz=None"):
        detect_quasi_static(x, None, min_duration_s=1.0)
    with pytest.raises(ValueError, match=r"tolerance must be finite values >= 0 \(one, or one per axis: 1\), got -1$"):
        detect_quasi_static(x, 200.0, tolerance=-1)
    with pytest.raises(ValueError, match="valid"):
        detect_quasi_static(x, 200.0, valid=np.ones(5, bool))
    with pytest.raises(ValueError, match=r"signal has 0 sample\(s\); at least 1 are needed"):
        detect_quasi_static(np.zeros((0, 3)), 200.0)


def test_number_arguments_checked_with_their_value():
    x = np.zeros((100, 3))
    with pytest.raises(ValueError, match=r"fs_hz must be a positive finite sampling rate in Hz, got 0\.0"):
        detect_quasi_static(x, 0.0)
    with pytest.raises(ValueError, match=r"fs_hz must be a positive finite sampling rate in Hz, got -200\.0"):
        detect_quasi_static(x, -200.0, min_duration_s=1.0)
    with pytest.raises(ValueError, match=r"min_duration_s must be a finite positive number, got 0\.0"):
        detect_quasi_static(x, 200.0, min_duration_s=0.0)
    with pytest.raises(ValueError, match=r"min_samples must be an integer >= 2, got 1$"):
        detect_quasi_static(x, min_samples=1)
    with pytest.raises(ValueError, match=r"min_samples must be an integer >= 2, got 20\.5"):
        detect_quasi_static(x, min_samples=20.5)
    with pytest.raises(ValueError, match=r"tolerance must be finite values >= 0 \(one, or one per axis: 3\), "
                                         r"got \[1\.0, 2\.0\]"):
        detect_quasi_static(x, 200.0, tolerance=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"tolerance must be finite values >= 0 \(one, or one per axis: 3\), "
                                         r"got '30'"):
        detect_quasi_static(x, 200.0, tolerance="30")
    with pytest.raises(ValueError, match=r"core_n_mad must be a finite positive number, got 0\.0"):
        detect_quasi_static(x, 200.0, core_tolerance=1.0, core_n_mad=0.0)
    with pytest.raises(ValueError, match=r"signal must have shape \(n,\) or \(n, m\), got shape \(2, 2, 2\)"):
        still_core(np.zeros((2, 2, 2)), 0, 2, 1.0)
    # one tolerance per axis, or one for all: the same positions
    steps = np.r_[np.zeros((300, 2)), np.full((300, 2), 500.0)]
    assert (detect_quasi_static(steps, 200.0, tolerance=30).intervals
            == detect_quasi_static(steps, 200.0, tolerance=[30, 30]).intervals == ((0, 300), (300, 600)))


def test_still_core_trims_the_slow_start_and_end_of_the_moves():
    # slow ramps (200 samples over 60 counts): the lab's 30-count tolerance takes in half of each
    levels = [[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    x, truth = _steps(levels, hold=400, ramp=200, noise=1.0, seed=3)
    lab = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0)
    sigma = noise_sigma(x, 200.0)
    trimmed = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0, core_tolerance=3 * sigma)
    assert lab.n_positions == trimmed.n_positions == 3
    (a, b), (ta, tb) = lab.intervals[1], truth[1]
    assert a < ta - 50 and b > tb + 50                       # the lab's interval reaches into both ramps
    for (ca, cb), (ta, tb) in zip(trimmed.intervals, truth):
        assert ta - 15 <= ca and cb <= tb + 15                # the core: the hold and a few ramp samples
        assert cb - ca >= (tb - ta) * 0.8 or ca == 0
    lab_err = np.abs(lab.means[1, 0] - 60.0)
    core_err = np.abs(trimmed.means[1, 0] - 60.0)
    assert core_err < 0.5 < lab_err
    assert trimmed.n_trimmed_samples > 100 and lab.n_trimmed_samples == 0
    assert lab.core_tolerance is None and np.allclose(trimmed.core_tolerance, 3 * sigma)
    # an interval with nothing still in it has an empty core
    ramp = np.linspace(0, 100, 200)
    assert still_core(ramp, 0, 200, 0.5)[1] - still_core(ramp, 0, 200, 0.5)[0] < 5
    with pytest.raises(ValueError, match=r"core_tolerance must be finite values >= 0 \(one, or one per axis: 3\), "
                                         r"got -1\.0$"):
        detect_quasi_static(x, 200.0, tolerance=30, core_tolerance=-1.0)
    with pytest.raises(ValueError, match="core_n_mad=3.0 widens the still-core trimming: give core_tolerance"):
        detect_quasi_static(x, 200.0, tolerance=30, core_n_mad=3.0)


def test_a_candidate_whose_core_is_too_short_is_dropped():
    # a "position" that is really a slow drift passes the lab's tolerance but has no still core
    x = np.r_[np.full(400, 0.0), np.linspace(100, 125, 400), np.full(400, 300.0)]
    lab = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0)
    core = detect_quasi_static(x, 200.0, tolerance=30, min_duration_s=1.0, core_tolerance=1.0)
    assert lab.intervals == ((0, 400), (400, 800), (800, 1200))
    assert core.intervals == ((0, 400), (800, 1200))
