"""One-angle (pitch) estimators of manual section 4.1.

- :mod:`~gaitwatch_lib.orientation.pitch.integration`: trapezoidal integration of the rate (4.1.1)
- :mod:`~gaitwatch_lib.orientation.pitch.kalman`: the Kalman filter, gated and smoothed (4.1.3), fast
- :mod:`~gaitwatch_lib.orientation.pitch.kalman_reference`: the same filter as a readable loop, with
  the equation numbers of 4.1.3.2 (to test the fast one against)
- :mod:`~gaitwatch_lib.orientation.pitch.lab`: the lab's ``(alpha, beta)`` filters, kept for comparison
- :mod:`~gaitwatch_lib.orientation.pitch.lever_arm`: the acceleration of a unit on a rotating arm,
  to remove from the accelerometer before its angle (4.1.2) is taken
- :mod:`~gaitwatch_lib.orientation.pitch.intensity`: the lab's motion-intensity detectors FSD and LTSD
"""
