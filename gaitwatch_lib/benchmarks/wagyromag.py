"""``gaitwatch bench wagyromag DIR [--tune] [--train 01,...]``: pitch RMSE on the lab's Wagyromag rig.

Loads every ``pitch_fast_slow_*.CSV`` of ``DIR`` (calibration files from the
same folder, see :mod:`gaitwatch_lib.datasets.wagyromag`) and prints one JSON line per
trial and method::

    {"trial": "01", "method": "kf", "rmse_deg": 2.9}

then one line per method with ``"trial": "mean"``, its ``sd_deg`` (sample
SD over trials) and ``n_trials``. RMSE from sample 300 on, against the
absolute reference, no offset removed, as the lab scored.

Methods and their parameters:

- every method of :data:`gaitwatch_lib.datasets.wagyromag.METHODS` (our estimators and
  vqf offline, ``vqf-...``) with the parameters FROZEN in
  :data:`gaitwatch_lib.datasets.wagyromag.FROZEN_PARAMS` (tuned on trials 01-08 only);
- the lab's filters (``lab-...-optimised-per-trial``) with their
  ``(alpha, beta)`` optimised on each scored trial itself
  (:func:`gaitwatch_lib.tuning.search.optimise_per_trial`), as the lab's paper did:
  an optimistic figure, not a validation.

``--tune`` re-runs :func:`gaitwatch_lib.tuning.search.tune_parameters` for every
method with parameters on the trials named by ``--train`` (default 01-08)
and prints one JSON line per method with the parameters: that is the
command that produced ``FROZEN_PARAMS``.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from gaitwatch_lib.benchmarks import emit


def _parse(argv):
    p = argparse.ArgumentParser(prog="gaitwatch bench wagyromag", description=__doc__.splitlines()[0])
    p.add_argument("dir", help="folder with pitch_fast_slow_*.CSV and the calibration files")
    p.add_argument("--tune", action="store_true",
                   help="tune every method's parameters on the --train trials and print them")
    p.add_argument("--train", default="01,02,03,04,05,06,07,08",
                   help="comma-separated trial names used by --tune (default 01-08)")
    p.add_argument("--methods", default=None,
                   help="comma-separated subset of methods (default: all)")
    p.add_argument("--no-lab", action="store_true", help="skip the lab's per-trial optimised filters")
    return p.parse_args(argv)


def tune_all(trials, methods=None):
    """Tune every method with parameters on ``trials``; yield ``(name, TuningResult)``."""
    from gaitwatch_lib.tuning.search import tune_parameters
    from gaitwatch_lib.datasets.wagyromag import METHODS, score_rmse_deg

    for name, (fn, initial, linear) in METHODS.items():
        if not initial or (methods and name not in methods):
            continue
        res = tune_parameters(lambda t, p, fn=fn: score_rmse_deg(fn(t, p), t), trials, initial,
                              log_params=[k for k in initial if k not in linear])
        yield name, res


def main(argv) -> int:
    from gaitwatch_lib.tuning.search import optimise_per_trial
    from gaitwatch_lib.datasets.wagyromag import (FROZEN_PARAMS, LAB_METHODS, METHODS, load_wagyromag_trials,
        score_rmse_deg)

    args = _parse(argv)
    trials = load_wagyromag_trials(args.dir)
    wanted = set(args.methods.split(",")) if args.methods else None
    if wanted:
        unknown = wanted - set(METHODS) - set(LAB_METHODS)
        if unknown:
            raise ValueError(f"--methods: unknown {sorted(unknown)}; known: "
                             f"{sorted(METHODS) + sorted(LAB_METHODS)}")
    if args.tune:
        names = [s.strip() for s in args.train.split(",") if s.strip()]
        train = [t for t in trials if t.name in names]
        missing = set(names) - {t.name for t in train}
        if missing:
            raise ValueError(f"--train: trials {sorted(missing)} not found in {args.dir}")
        for name, res in tune_all(train, wanted):
            print(json.dumps({"method": name, "params": res.params, "mean_rmse_deg": res.mean,
                              "per_trial_rmse_deg": dict(zip((t.name for t in train), res.per_trial)),
                              "train_trials": names, "n_evaluations": res.n_evaluations,
                              "converged": res.converged}), flush=True)
        return 0
    scores: dict[str, list[float]] = {}
    for name, (fn, initial, _lin) in METHODS.items():
        if wanted and name not in wanted:
            continue
        params = FROZEN_PARAMS.get(name, {}) if initial else {}
        if initial and not params:
            print(f"gaitwatch bench wagyromag: no frozen parameters for {name}; skipped "
                  f"(run with --tune)", file=sys.stderr)
            continue
        for t in trials:
            r = score_rmse_deg(fn(t, params), t)
            scores.setdefault(name, []).append(r)
            emit({"trial": t.name, "method": name, "rmse_deg": r})
    if not args.no_lab:
        for name, (fn, initial, _lin) in LAB_METHODS.items():
            if wanted and name not in wanted:
                continue
            for t in trials:
                res = optimise_per_trial(lambda tr, p, fn=fn: score_rmse_deg(fn(tr, p), tr), t, initial)
                scores.setdefault(name, []).append(res.mean)
                emit({"trial": t.name, "method": name, "rmse_deg": res.mean})
    for name, s in scores.items():
        a = np.asarray(s)
        emit({"trial": "mean", "method": name, "rmse_deg": float(a.mean()),
              "sd_deg": float(a.std(ddof=1)) if a.size > 1 else 0.0, "n_trials": int(a.size)})
    return 0
