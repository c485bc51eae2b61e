"""Readers of public and lab data sets that are not GaitWatch recordings (used by the benchmarks).

- :mod:`~gaitwatch_lib.datasets.wagyromag`: the lab's Wagyromag pitch rig (CSV, calibration, trials)
"""
