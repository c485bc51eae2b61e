"""Stage 2, finding the device's constants: axis identification and sensor calibration (manual ch. 2-3).

Axis identification lives here rather than in :mod:`gaitwatch_lib.device`
because it is made from the same manoeuvre recordings, with the same
quasi-static detector, as the calibrations.

- :mod:`~gaitwatch_lib.calibration.quasi_static`: the quasi-static position detector (section 3.0.4)
- :mod:`~gaitwatch_lib.calibration.axes`: automatic axis identification (section 2.1)
- :mod:`~gaitwatch_lib.calibration.sensors`: gyroscope, two-position and ellipsoid calibrations
- :mod:`~gaitwatch_lib.calibration.study`: chapters 2 and 3 on a whole study, a new dated profile
- :mod:`~gaitwatch_lib.calibration.plots`: the chapter's figures (2.4-2.9, 3.1-3.10)
"""
