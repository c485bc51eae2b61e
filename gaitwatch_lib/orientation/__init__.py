"""Stage 4, angles: orientation from the calibrated signals (manual ch. 4).

- :mod:`~gaitwatch_lib.orientation.pitch`: one-angle methods (integration, Kalman filters and their
  readable reference, the lab's filters, the lever arm, the intensity detectors)
- :mod:`~gaitwatch_lib.orientation.quaternion`: three-dimensional filters (gyro integration, Madgwick,
  quaternion EKF, MEKF), each fast kernel beside its readable reference
- :mod:`~gaitwatch_lib.orientation.peers`: vqf, the peer every comparison runs beside (the one adapter)
- :mod:`~gaitwatch_lib.orientation.params`: every estimator's frozen ``...Params`` and the tuned-parameter files
- :mod:`~gaitwatch_lib.orientation.methods`: the one method registry (name, function, Params class, inputs)
- :mod:`~gaitwatch_lib.orientation.leg_estimators`: the estimators of a thigh or shank unit
- :mod:`~gaitwatch_lib.orientation.leg_pitch`: a leg unit's methods by name, with the frozen parameters
- :mod:`~gaitwatch_lib.orientation.rig_pitch`: the methods on the Wagyromag pitch rig
- :mod:`~gaitwatch_lib.orientation.rig_methods`: the rig's methods by name, with the frozen parameters
- :mod:`~gaitwatch_lib.orientation.trunk`: the trunk box's orientation by every quaternion method
- :mod:`~gaitwatch_lib.orientation.figures`: the chapter's figures
"""
