"""The turns' leak into a leg unit's rate, and its removal with the trunk's vertical rate.

gaitwatch_lib.orientation.pitch.turn_crosstalk and the ``vertical_rate_dps``
option of the leg methods (gaitwatch_lib.orientation.leg_pitch.TURN_COMPENSATED).
"""

import numpy as np
import pytest

from gaitwatch_lib.orientation.leg_estimators import prepare_inputs
from gaitwatch_lib.orientation.leg_pitch import METHODS, TURN_COMPENSATED, leg_pitch, leg_pitch_prepared
from gaitwatch_lib.orientation.pitch.turn_crosstalk import crosstalk_gain, heading_deg, vertical_rate_dps

FS = 100.0


def _walk_with_turns(gain=0.15, turn_dps=90.0, seed=0):
    """A leg segment walking 5-s straights and turning 180 deg in 2 s between them; its unit's Y axis tilted.

    Returns the true pitch (deg), the unit's rate (deg/s, with the leak ``gain * vertical rate``),
    the accelerometer X, Z (g, gravity plus a zero-mean motion part) and the vertical rate (deg/s).
    """
    rng = np.random.default_rng(seed)
    n = int(47 * FS)
    t = np.arange(n) / FS
    moving = (t >= 3.0) & (t < 44.0)
    pitch = np.where(moving, 25.0 * np.sin(2 * np.pi * 1.0 * (t - 3.0)), 0.0) + 5.0
    vertical = np.zeros(n)
    for start in (8.0, 15.0, 22.0, 29.0, 36.0):  # turns, alternating direction
        sign = 1.0 if int(start) % 2 == 0 else -1.0
        inside = (t >= start) & (t < start + 2.0)
        vertical[inside] = sign * turn_dps * (1 - np.cos(2 * np.pi * (t[inside] - start) / 2.0))
    rate = np.gradient(pitch, 1 / FS) + gain * vertical + rng.normal(0, 0.3, n)
    th = np.radians(pitch)
    motion = np.where(moving, 0.3 * np.sin(2 * np.pi * 2.0 * t), 0.0)
    acc = np.column_stack([-np.sin(th) + motion, np.cos(th)]) + rng.normal(0, 0.005, (n, 2))
    return pitch, rate, acc, vertical


def _rmse(a, b):
    """RMSE (deg) after the mean error over the first 2 s of standing is removed (the protocol's static alignment)."""
    e = np.asarray(a) - np.asarray(b)
    return float(np.sqrt(np.mean((e - e[: int(2 * FS)].mean()) ** 2)))


def test_inertial_removes_the_leak_of_turns_with_the_vertical_rate():
    pitch, rate, acc, vertical = _walk_with_turns(gain=0.15)
    plain = leg_pitch("inertial", rate, acc, FS)
    turned = leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=vertical)
    # a 180-deg turn with a 0.15 leak is a 27-deg step: the plain method spreads it over seconds
    assert _rmse(plain, pitch) > 8.0
    assert _rmse(turned, pitch) < 0.5


@pytest.mark.parametrize("gain", [-0.2, 0.08])
def test_the_leak_gain_is_found_whatever_its_sign(gain):
    pitch, rate, acc, vertical = _walk_with_turns(gain=gain, seed=1)
    turned = _rmse(leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=vertical), pitch)
    # nearly as good as knowing the gain (within 0.6 deg), and far better than not compensating
    oracle = _rmse(leg_pitch("inertial", rate - gain * vertical, acc, FS), pitch)
    assert turned < oracle + 0.6
    assert _rmse(leg_pitch("inertial", rate, acc, FS), pitch) > 3 * turned


def test_no_turn_no_change():
    pitch, rate, acc, vertical = _walk_with_turns(gain=0.0)
    plain = leg_pitch("inertial", rate, acc, FS)
    # no vertical rate at all, or a heading that never turns 90 deg: bit-identical to the plain method
    assert np.array_equal(leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=np.zeros_like(rate)), plain)
    assert np.array_equal(leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=0.3 * np.ones_like(rate)), plain)
    # turns without a leak: the gain found is near 0 and the pitch stays nearly as good
    turned = leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=vertical)
    assert _rmse(turned, pitch) < _rmse(plain, pitch) + 0.2


def test_methods_without_turn_compensation_ignore_the_vertical_rate():
    pitch, rate, acc, vertical = _walk_with_turns(gain=0.15)
    for m in METHODS:
        if m in TURN_COMPENSATED or m in ("mekf", "vqf"):
            continue  # (mekf and vqf are slow here; they take the same path in leg_pitch)
        assert np.array_equal(leg_pitch(m, rate, acc, FS, vertical_rate_dps=vertical), leg_pitch(m, rate, acc, FS)), m


def test_prepared_inputs_carry_the_vertical_rate_bit_for_bit():
    pitch, rate, acc, vertical = _walk_with_turns(gain=0.15)
    prepared = prepare_inputs(rate, acc, FS, vertical_rate_dps=vertical)
    for m in ("inertial", "kf"):
        assert np.array_equal(leg_pitch_prepared(m, prepared), leg_pitch(m, rate, acc, FS, vertical_rate_dps=vertical))


def test_vertical_rate_of_an_upright_and_of_a_leaning_trunk():
    n = 600
    gyro = np.tile([0.0, 0.0, 60.0], (n, 1))
    acc = np.tile([0.0, 0.0, 1.0], (n, 1))
    assert np.allclose(vertical_rate_dps(gyro, acc, FS), 60.0)
    # leaning 30 deg forward: gravity in the trunk's axes is (-sin, 0, cos); the turn is about gravity
    lean = np.radians(30.0)
    down = np.array([-np.sin(lean), 0.0, np.cos(lean)])
    assert np.allclose(vertical_rate_dps(np.tile(45.0 * down, (n, 1)), np.tile(down, (n, 1)), FS), 45.0)
    # a rate about the trunk's own Y (pitching) is not a turn
    assert np.allclose(vertical_rate_dps(np.tile([0.0, 50.0, 0.0], (n, 1)), np.tile(down, (n, 1)), FS), 0.0)


def test_heading_and_gain_edge_cases():
    assert np.allclose(heading_deg(np.full(101, 10.0), 100.0)[-1], 10.0)
    assert crosstalk_gain(np.zeros(5), np.zeros(5), FS, 5.0) == 0.0  # too short
    assert crosstalk_gain(np.zeros(500), np.linspace(0, 300, 500), FS, 5.0) == 0.0  # a bias ramp is no turn


def test_bad_inputs_are_refused_naming_the_argument():
    with pytest.raises(ValueError, match="acc_g"):
        vertical_rate_dps(np.zeros((100, 3)), np.zeros((100, 2)), FS)
    with pytest.raises(ValueError, match="lengths must match"):
        vertical_rate_dps(np.zeros((100, 3)), np.zeros((90, 3)), FS)
    with pytest.raises(ValueError, match="not gravity"):
        vertical_rate_dps(np.zeros((100, 3)), np.full((100, 3), 0.01), FS)
    with pytest.raises(ValueError, match="gravity_cutoff_hz"):
        vertical_rate_dps(np.zeros((100, 3)), np.tile([0, 0, 1.0], (100, 1)), FS, gravity_cutoff_hz=80.0)
    _, rate, acc, _ = _walk_with_turns()
    with pytest.raises(ValueError, match="vertical_rate_dps"):
        leg_pitch("inertial", rate, acc, FS, vertical_rate_dps=np.zeros(10))
