"""Choosing estimator parameters on training data, never on the data they are scored on.

- :mod:`~gaitwatch_lib.tuning.search`: the search (Nelder-Mead in log space) and the lab's per-trial optimisation
- :mod:`~gaitwatch_lib.tuning.legs`: the leg methods' parameters, leave-one-trial-out variants
- :mod:`~gaitwatch_lib.tuning.rig`: the pitch rig methods' parameters, on the Wagyromag's training trials
"""
