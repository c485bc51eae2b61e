"""Benchmarks on real data and speed, run as ``gaitwatch bench NAME ...``.

Each benchmark prints one JSON object per line: per trial and method, then
one line per method with ``"trial": "mean"``; peers (vqf, the lab's own
filters) run in the same process so that their figures stand side by side.

- ``wagyromag DIR``: the lab's pitch rig (``wagyromag.py``)
- ``broad DIR``: the BROAD benchmark (``broad.py``)
- ``speed``: samples per second of every estimator (``speed.py``)
- ``gaitmap DIR``: foot IMUs against foot markers (``gaitmap.py``)
- ``realism``: the lab's fixed KF against a simulated study's truth (``realism.py``)
- ``calibration``: recovered against true constants on simulated manoeuvres, the BROAD sphere
  (``calibration.py``: tables, not JSON)
- ``lab``: lab-like trials of an untuned seed: marker pitch, synchronisation, methods (``lab.py``: tables)
- ``events``: gait events of the shank IMUs and of the markers against the simulation's true contacts
  (``events.py``: tables)
- ``study``: a study run's time and memory per size, beside one worker (``study_scale.py``: tables)

The data sets are read by :mod:`gaitwatch_lib.datasets`, the methods come from
the registry (:mod:`gaitwatch_lib.orientation.methods`), every RMSE is
:func:`gaitwatch_lib.validation.metrics.rmse_deg`; the command lines are in
:mod:`gaitwatch_lib.cli.bench`.
"""

from __future__ import annotations

import sys

from gaitwatch_lib.strict_json import dumps_strict


def emit(record: dict, out=None) -> None:
    """Print one benchmark record as a strict JSON line (floats rounded to 6 significant digits, NaN as null)."""
    rec = {k: (float(f"{v:.6g}") if isinstance(v, float) else v) for k, v in record.items()}
    print(dumps_strict(rec), file=out or sys.stdout, flush=True)

