"""One-angle (pitch) estimators of manual section 4.1.

- :mod:`~gaitwatch_lib.orientation.pitch.integration`: trapezoidal integration of the rate (4.1.1)
- :mod:`~gaitwatch_lib.orientation.pitch.kalman`: the Kalman filter, gated, smoothed, and the lab's (4.1.3)
- :mod:`~gaitwatch_lib.orientation.pitch.intensity`: the lab's motion-intensity detectors FSD and LTSD
"""
