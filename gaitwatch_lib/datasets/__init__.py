"""Readers of public and lab data sets that are not GaitWatch recordings (used by the benchmarks).

- :mod:`~gaitwatch_lib.datasets.wagyromag`: the lab's Wagyromag pitch rig (CSV, calibration, trials)
- :mod:`~gaitwatch_lib.datasets.broad`: the BROAD benchmark's trials (HDF5), in the project's convention
- :mod:`~gaitwatch_lib.datasets.gaitmap`: the gaitmap example (foot IMUs and markers, CSV)
"""
