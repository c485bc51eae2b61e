"""The simulated GaitWatch's TRUE calibration constants.

A real device drifts away from its last calibration; the simulated one has
constants that differ from the manual's (2013-12-10, the shipped default
profile) by a seeded 1-3 % in every scale factor and some counts in every
bias, and a small symmetric non-orthogonality in the trunk's ellipsoid
matrices. The simulator quantises through these; the study manifest names
the manual's profile, as the lab would use it, so processing sees a realistic
calibration error unless it recalibrates from the chapter-3 manoeuvres.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from gaitwatch_lib.device.profile import DeviceProfile, EllipsoidCal, LinearCal, default_profile


def _scale_error(rng: np.random.Generator) -> float:
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(0.01, 0.03))


def true_device_profile(seed: int) -> DeviceProfile:
    """The simulated device's true constants for ``seed`` (deterministic).

    Parameters
    ----------
    seed : int
        Device seed (the study's seed).

    Returns
    -------
    DeviceProfile
        The manual's profile with every scale factor ``k`` (and every diagonal
        of ``S``) multiplied by ``1 + e``, ``|e|`` uniform in 1-3 %, random sign;
        biases shifted: leg accelerometers by N(0, 25) counts, gyroscopes by
        N(0, 15) counts, trunk accelerometer by N(0, 3) counts and
        magnetometer by N(0, 20) counts; trunk off-diagonal terms of about
        0.5 % of the diagonal (non-orthogonality). Channel map and ranges as
        the manual's.

    Examples
    --------
    >>> from gaitwatch_lib.simulate import true_device_profile
    >>> from gaitwatch_lib.device.profile import default_profile
    >>> p = true_device_profile(1)
    >>> e = p.gyro["left_shank"]["y"].k / default_profile().gyro["left_shank"]["y"].k - 1
    >>> print(0.01 <= abs(e) <= 0.03)
    True
    """
    rng = np.random.default_rng([int(seed), 0xDE71CE])
    p = default_profile()
    for unit, axes in p.acc.items():
        for ax, c in axes.items():
            k = c.k * (1 + _scale_error(rng))
            # zero-g count moves by d counts: -b'/k' = -b/k + d
            d = rng.normal(0, 25.0)
            p = p.with_linear("acc", unit, ax, LinearCal(k=k, b=k * (c.b / c.k - d)))
    for unit, axes in p.gyro.items():
        for ax, c in axes.items():
            p = p.with_linear("gyro", unit, ax, LinearCal(k=c.k * (1 + _scale_error(rng)),
                                                          b=c.b + rng.normal(0, 15.0)))
    for which, bias_sd in (("trunk_acc", 3.0), ("trunk_mag", 20.0)):
        e = getattr(p, which)
        S = e.S_array.copy()
        d = np.diag(S) * (1 + np.array([_scale_error(rng) for _ in range(3)]))
        off = rng.normal(0, 0.005, 3) * np.mean(d)
        S = np.diag(d)
        S[0, 1] = S[1, 0] = off[0]
        S[0, 2] = S[2, 0] = off[1]
        S[1, 2] = S[2, 1] = off[2]
        b = e.b_array + rng.normal(0, bias_sd, 3)
        p = p.with_ellipsoid(which, EllipsoidCal(tuple(tuple(float(x) for x in r) for r in S),
                                                 tuple(float(x) for x in b)))
    return replace(p, name=f"simulated GaitWatch, true constants (seed {int(seed)})",
                   source="gaitwatch_lib.simulate.device.true_device_profile: the manual's constants "
                          "perturbed (1-3 % scale, bias counts)", path=None)
