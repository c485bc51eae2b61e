"""Acceleration of a unit on an arm turning about a fixed axis (orientation.pitch.lever_arm)."""

import numpy as np
import pytest

from gaitwatch_lib.orientation.pitch.lever_arm import lever_arm_acceleration_g

FS = 100.0


def test_lever_arm_centripetal_and_bad_inputs():
    # constant rotation: centripetal only, towards the axis
    a = lever_arm_acceleration_g(np.full(200, 90.0), FS, (0.5, 0.0), 10.0, gravity_ms2=1.0)
    np.testing.assert_allclose(a[100], [-0.5 * (np.pi / 2) ** 2, 0.0, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match="cutoff_hz"):
        lever_arm_acceleration_g(np.zeros(20), FS, (0.0, 0.1), 60.0)
    with pytest.raises(ValueError, match="lever_arm_m"):
        lever_arm_acceleration_g(np.zeros(20), FS, (0.0,), 6.0)


def test_lever_arm_tangential_term_of_a_uniform_angular_acceleration():
    # w = c t (rad/s): tangential c * (p_z, -p_x), centripetal -w^2 (p_x, p_z), formula of the Notes
    c = 2.0
    t = np.arange(400) / FS
    a = lever_arm_acceleration_g(np.degrees(c * t), FS, (0.3, 0.4), 20.0, gravity_ms2=1.0)
    w = c * t[200]
    np.testing.assert_allclose(a[200], [c * 0.4 - w * w * 0.3, 0.0, -c * 0.3 - w * w * 0.4], rtol=1e-6)
