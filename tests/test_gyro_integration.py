"""Trapezoidal integration of angular rate (manual eq. 4.1/4.2)."""

import numpy as np
import pytest

from gaitwatch_lib.orientation.pitch.integration import integrate_trapezoid


def test_zero_rate_keeps_initial_angle():
    out = integrate_trapezoid(np.zeros(50), 100.0, initial_deg=12.5)
    assert out.shape == (50,)
    np.testing.assert_array_equal(out, 12.5)


def test_constant_rate_gives_ramp():
    out = integrate_trapezoid(np.full(201, 30.0), 100.0)
    np.testing.assert_allclose(out, 30.0 * np.arange(201) / 100.0, atol=1e-12)


def test_matches_recursive_form_eq_4_2():
    rng = np.random.default_rng(3)
    w = rng.normal(0, 50, 300)
    out = integrate_trapezoid(w, 200.0, initial_deg=-4.0)
    ref = [-4.0]
    for k in range(1, w.size):
        ref.append(ref[-1] + 0.5 / 200.0 * (w[k] + w[k - 1]))
    np.testing.assert_allclose(out, ref, atol=1e-10)


def test_sine_rate_integrates_to_cosine():
    fs = 200.0
    t = np.arange(2000) / fs
    out = integrate_trapezoid(np.degrees(np.cos(t)), fs)
    np.testing.assert_allclose(out, np.degrees(np.sin(t)), atol=1e-3)


def test_nan_dropout_holds_angle():
    w = np.array([10.0, 10.0, np.nan, 10.0, 10.0])
    out = integrate_trapezoid(w, 1.0)
    np.testing.assert_allclose(out, [0.0, 10.0, 10.0, 10.0, 20.0])
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("fs", [0.0, -5.0, np.nan, np.inf])
def test_bad_rate_raises(fs):
    with pytest.raises(ValueError, match="fs_hz"):
        integrate_trapezoid(np.zeros(3), fs)


def test_bad_shape_and_initial_raise():
    with pytest.raises(ValueError, match="rate_dps"):
        integrate_trapezoid(np.zeros((3, 2)), 10.0)
    with pytest.raises(ValueError, match="initial_deg"):
        integrate_trapezoid(np.zeros(3), 10.0, initial_deg=np.nan)
