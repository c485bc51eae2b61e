"""Stage 5, comparison with the reference: the Qualisys validation protocol (manual ch. 5).

- :mod:`~gaitwatch_lib.validation.marker_pitch`: segment pitch from markers, marker gaps (5.1.1)
- :mod:`~gaitwatch_lib.validation.synchronisation`: both systems on one time axis, from the signals
- :mod:`~gaitwatch_lib.validation.metrics`: agreement (RMSE, bias, limits of agreement), cycles
- :mod:`~gaitwatch_lib.validation.trial`: the protocol on one trial, every method and segment
- :mod:`~gaitwatch_lib.validation.figures`: the chapter's figures (5.3-5.22), errors, Bland-Altman
"""
