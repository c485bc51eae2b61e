"""GaitWatch validation workflow: read, calibrate, estimate and validate against Qualisys.

The modules follow the manual and the direction data flows:

- :mod:`~gaitwatch_lib.conventions`: frames, signs, units, angles (read first).
- :mod:`~gaitwatch_lib.io.recording`: GaitWatch ``.mat`` files and SD-card dumps.
- :mod:`~gaitwatch_lib.device.profile`: channel map and calibration constants.
- :mod:`~gaitwatch_lib.io.qualisys`: QTM MAT / TSV and C3D marker files.
"""

__version__ = "0.1.0"
