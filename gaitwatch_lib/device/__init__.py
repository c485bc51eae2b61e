"""Stage 2, the device: channel map and calibration constants, and applying them (manual ch. 1, eq. 3.22-3.25).

- :mod:`~gaitwatch_lib.device.profile`: the device profile (TOML), raw counts to g, deg/s and gauss
"""
