"""Quaternion orientation estimators of manual section 4.2 (eq. 4.37-4.80), and the MEKF.

- :mod:`~gaitwatch_lib.orientation.quaternion.filters`: gyro integration, gradient-descent
  observation, Madgwick's filter, the quaternion EKF and the velocity-aided MEKF
"""
