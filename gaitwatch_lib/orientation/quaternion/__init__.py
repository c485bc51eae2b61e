"""Quaternion orientation estimators of manual section 4.2 (eq. 4.37-4.80), and the MEKF.

Every function here follows :mod:`gaitwatch_lib.conventions`: quaternions are
Hamilton, scalar first ``[w, x, y, z]``, body -> navigation
(``v_n = q * v_b * conj(q)``); the navigation frame has z **down**; the
accelerometer is gravity-positive in g (an axis pointing down reads +1 g);
the gyroscope is in rad/s in the body frame. How the manual's equations
translate into that convention is in the docstring of
:mod:`~gaitwatch_lib.orientation.quaternion.madgwick`.

Modules, one per estimator, each with its parameter dataclass (units in the
field names, checked when it is made) and a readable reference beside it
(plain NumPy, one sample at a time, the manual's equation numbers in
comments; the tests hold the pairs together):

- :mod:`~gaitwatch_lib.orientation.quaternion.gyro` (reference ``gyro_reference``):
  gyro integration (eq. 4.37-4.39), the start tilt;
- :mod:`~gaitwatch_lib.orientation.quaternion.madgwick` (``madgwick_reference``):
  the gradient-descent acc (+mag) observation (eq. 4.40-4.57) and
  Madgwick's filter;
- :mod:`~gaitwatch_lib.orientation.quaternion.qekf` (``qekf_reference``):
  the manual's EKF (eq. 4.58-4.80), state ``q``, ``H = I``, the
  gradient-descent quaternion as observation;
- :mod:`~gaitwatch_lib.orientation.quaternion.mekf` (``mekf_reference``,
  kernels in ``_mekf_kernels``): the project's best filter, a velocity-aided
  multiplicative EKF with gyro-bias estimation and an optional smoother;
- :mod:`~gaitwatch_lib.orientation.quaternion.registry`:
  :data:`QUATERNION_FILTERS` (method name -> filter, its parameter class)
  and :data:`QUATERNION_FILTER_REFERENCES`.

Input handling, common to all (``_inputs``): ``gyro_rps`` and ``acc_g`` of
shape (n, 3) with equal n; ``fs_hz > 0``; a gyro sample with a NaN is treated
as zero rate (the orientation is held, the uncertainty still grows); an
accelerometer sample with a NaN, an all-zero one, or one flagged in
``saturated`` is not used (prediction only; with ``clipped_excess_g`` the
MEKF integrates a saturated, i.e. clipped, reading into its velocity).
Output never contains NaN.

Examples
--------
>>> import numpy as np
>>> from gaitwatch_lib.conventions import quat_pitch_deg
>>> acc = np.tile([-0.5, 0.0, np.sqrt(0.75)], (300, 1))   # nose up 30 deg, at rest
>>> q = QUATERNION_FILTERS["mekf"](np.zeros((300, 3)), acc, 100.0)
>>> print(round(float(quat_pitch_deg(q[-1])), 4))
30.0
"""

from gaitwatch_lib.orientation.quaternion.gyro import (GyroIntegrationParams, gyro_integration_orientation,
                                                       integrate_gyro_quat, tilt_quat_from_acc)
from gaitwatch_lib.orientation.quaternion.gyro_reference import (gyro_integration_orientation_reference,
                                                                 integrate_gyro_quat_reference)
from gaitwatch_lib.orientation.quaternion.madgwick import (GradientDescentParams, MadgwickParams,
                                                           gradient_descent_observation, madgwick_orientation)
from gaitwatch_lib.orientation.quaternion.madgwick_reference import (gradient_descent_observation_reference,
                                                                     madgwick_orientation_reference)
from gaitwatch_lib.orientation.quaternion.mekf import MekfParams, mekf_orientation
from gaitwatch_lib.orientation.quaternion.mekf_reference import mekf_orientation_reference
from gaitwatch_lib.orientation.quaternion.qekf import QuaternionEkfParams, quaternion_ekf
from gaitwatch_lib.orientation.quaternion.qekf_reference import quaternion_ekf_reference
from gaitwatch_lib.orientation.quaternion.registry import (QUATERNION_FILTER_REFERENCES, QUATERNION_FILTERS,
                                                           QuaternionFilter)

__all__ = [
    "GyroIntegrationParams", "integrate_gyro_quat", "gyro_integration_orientation", "tilt_quat_from_acc",
    "integrate_gyro_quat_reference", "gyro_integration_orientation_reference",
    "GradientDescentParams", "MadgwickParams", "gradient_descent_observation", "madgwick_orientation",
    "gradient_descent_observation_reference", "madgwick_orientation_reference",
    "QuaternionEkfParams", "quaternion_ekf", "quaternion_ekf_reference",
    "MekfParams", "mekf_orientation", "mekf_orientation_reference",
    "QuaternionFilter", "QUATERNION_FILTERS", "QUATERNION_FILTER_REFERENCES",
]
