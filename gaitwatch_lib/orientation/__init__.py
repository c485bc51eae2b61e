"""Stage 3, angles: orientation from the calibrated signals (manual ch. 4).

- :mod:`~gaitwatch_lib.orientation.pitch`: one-angle methods (integration, Kalman filters, intensity)
- :mod:`~gaitwatch_lib.orientation.quaternion`: three-dimensional filters (Madgwick, quaternion EKF, MEKF)
- :mod:`~gaitwatch_lib.orientation.peers`: vqf, the peer every comparison runs beside
- :mod:`~gaitwatch_lib.orientation.leg_pitch`: every method on a thigh or shank unit, by name
- :mod:`~gaitwatch_lib.orientation.trunk`: the trunk box's orientation by every quaternion method
- :mod:`~gaitwatch_lib.orientation.figures`: the chapter's figures
"""
