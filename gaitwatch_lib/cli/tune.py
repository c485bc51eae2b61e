"""``gaitwatch tune legs``: tune the leg methods' parameters on a simulated training study and print them.

Usage::

    gaitwatch tune legs [--seed N] [--trials-per-experiment N] [--max-evaluations N] [--methods A,B]
                        [--write [PATH] [--overwrite]]

A training study of another seed than the default study's is simulated (in a
temporary folder), validated, and each method's parameters are tuned on all
its trials from the frozen ones (:mod:`~gaitwatch_lib.tuning.legs`). One JSON
line per method: the training seed, the number of trials, the mean RMSE with
the frozen and with the tuned parameters, and the tuned parameters (4
significant digits). --write also writes the parameter file (default the
library's gaitwatch_lib/params/legs.toml), atomically, replacing an existing
file only with --overwrite; it needs every tunable method.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.orientation.leg_pitch import FROZEN_PARAMS, LEGS_PARAMS_FILE
from gaitwatch_lib.orientation.params import flatten, write_params_file
from gaitwatch_lib.tuning.legs import TUNABLE, params_file, training_validations, trial_score, tune


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="gaitwatch tune", description=plain(__doc__).replace("::\n", ":\n"),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", metavar="WHAT", required=True)
    legs = sub.add_parser("legs", help="the leg methods, on a simulated training study",
                          description=plain(__doc__.splitlines()[0]))
    legs.add_argument("--seed", type=int, default=1,
                      help="training study seed (default 1; the default study is 20131210)")
    legs.add_argument("--trials-per-experiment", type=int, default=2, help="default 2")
    legs.add_argument("--max-evaluations", type=int, default=400, help="per method (default 400)")
    legs.add_argument("--methods", default=",".join(TUNABLE), help=f"comma-separated, of {', '.join(TUNABLE)}")
    legs.add_argument("--write", nargs="?", const=str(LEGS_PARAMS_FILE), default=None, metavar="PATH",
                      help="write the parameter file (default: the library's legs.toml)")
    legs.add_argument("--overwrite", action="store_true", help="with --write: replace an existing file")
    return ap


def main(argv=None) -> int:
    """Run the command; returns the exit status (0 on success)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    args = parser.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in TUNABLE]
    if unknown:
        parser.error(f"--methods: unknown {unknown}; tunable: {', '.join(TUNABLE)}")
    if args.write is not None and set(TUNABLE) - set(methods):
        parser.error(f"--write needs every tunable method; leave out --methods (tunable: {', '.join(TUNABLE)})")
    if args.write is not None and Path(args.write).exists() and not args.overwrite:
        raise FileExistsError(f"{args.write}: exists; pass --overwrite to replace it")  # before the tuning
    vals = training_validations(args.seed, args.trials_per_experiment)
    tuned, scores = {}, {}
    for method in methods:
        before = float(np.mean([trial_score(v, method, FROZEN_PARAMS[method]) for v in vals]))
        params, res = tune(method, vals, max_evaluations=args.max_evaluations)
        tuned[method], scores[method] = params, float(res.mean)
        print(json.dumps({"method": method, "training_seed": args.seed, "trials": len(vals),
                          "rmse_frozen_deg": round(before, 3), "rmse_tuned_deg": round(float(res.mean), 3),
                          "params": {k: float(f"{v:.4g}") for k, v in flatten(params).items()}}), flush=True)
    if args.write is not None:
        command = "gaitwatch tune " + " ".join(shlex.quote(a) for a in argv)
        path = write_params_file(args.write, params_file(tuned, scores, args.seed, args.trials_per_experiment,
                                                         len(vals), command), overwrite=args.overwrite)
        print(f"gaitwatch tune: wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
