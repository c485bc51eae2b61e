"""GaitWatch validation workflow: read, calibrate, estimate and validate against Qualisys.

One package per stage of the pipeline, in the direction data flows (each
imports only from the stages before it):

- :mod:`~gaitwatch_lib.conventions`: frames, signs, units, angles (read first).
- :mod:`gaitwatch_lib.io`: GaitWatch recordings and Qualisys marker files (manual ch. 1, 5.1).
- :mod:`gaitwatch_lib.device`: the channel map and calibration constants, applied (ch. 1, eq. 3.22-3.25).
- :mod:`gaitwatch_lib.calibration`: axis identification and sensor calibration (ch. 2-3).
- :mod:`gaitwatch_lib.orientation`: angles from the calibrated signals (ch. 4).
- :mod:`gaitwatch_lib.validation`: against Qualisys, the protocol of ch. 5.
- :mod:`gaitwatch_lib.reports`: the notebooks executed into reports, summary and paper outputs.

On top: :mod:`gaitwatch_lib.simulate` (the virtual lab), :mod:`gaitwatch_lib.datasets`,
:mod:`gaitwatch_lib.tuning`, :mod:`gaitwatch_lib.benchmarks` and :mod:`gaitwatch_lib.cli`
(the ``gaitwatch`` command).
"""

__version__ = "0.1.0"
