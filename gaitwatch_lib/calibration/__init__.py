"""Stage 3, finding the device's constants: axis identification and sensor calibration (manual ch. 2-3).

Axis identification lives here rather than in :mod:`gaitwatch_lib.device`
because it is made from the same manoeuvre recordings, with the same
quasi-static detector, as the calibrations.

- :mod:`~gaitwatch_lib.calibration.quasi_static`: the quasi-static position detector (section 3.0.4)
- :mod:`~gaitwatch_lib.calibration.common`: what the calibrations share (clipped mean, saturation,
  detector tolerances, channel-kind checks)
- :mod:`~gaitwatch_lib.calibration.axes`: automatic axis identification (section 2.1)
- :mod:`~gaitwatch_lib.calibration.gyro`: gyroscope bias and scale from rests and turns (section 3.0.6)
- :mod:`~gaitwatch_lib.calibration.two_position`: the leg units' biaxial accelerometers (section 3.0.4)
- :mod:`~gaitwatch_lib.calibration.ellipsoid_fit`: the 9-parameter ellipsoid fit and its standard errors
  (eq. 3.2-3.6)
- :mod:`~gaitwatch_lib.calibration.trunk`: the trunk's accelerometer and magnetometer (sections 3.0.4-3.0.5)
- :mod:`~gaitwatch_lib.calibration.profile_update`: the results as a new dated device profile
- :mod:`~gaitwatch_lib.calibration.study`: chapters 2 and 3 on a whole study, a new dated profile
- :mod:`~gaitwatch_lib.calibration.plots`: the chapter's figures (2.4-2.9, 3.1-3.10)

How well the calibrations recover known constants is measured by
:mod:`gaitwatch_lib.benchmarks.calibration` (``gaitwatch bench calibration``).
"""
