"""``gaitwatch bench wagyromag DIR``: pitch RMSE on the lab's Wagyromag rig (every rig method, vqf, the lab's KF).

Usage::

    gaitwatch bench wagyromag DIR [--methods A,B] [--no-lab]

DIR holds pitch_fast_slow_*.CSV and the two calibration files. One JSON line
per trial and method, then one per method with "trial": "mean" (its sd_deg
and n_trials); RMSE from sample 300 on against the rig's absolute angle
(:mod:`~gaitwatch_lib.benchmarks.wagyromag`). The methods run with the
parameters frozen in gaitwatch_lib/params/wagyromag.toml (tuned by
gaitwatch tune wagyromag DIR); the lab's filters (lab-...-optimised-per-trial)
are optimised on each scored trial.
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.wagyromag import run, select
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.datasets.wagyromag import load_wagyromag_trials


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gaitwatch bench wagyromag", description=plain(__doc__).replace("::\n", ":\n"),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", help="folder with pitch_fast_slow_*.CSV and the calibration files")
    p.add_argument("--methods", default=None, help="comma-separated subset of methods (default: all)")
    p.add_argument("--no-lab", action="store_true", help="skip the lab's per-trial optimised filters")
    return p


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    args = _parser().parse_args(argv)
    wanted = set(args.methods.split(",")) if args.methods else None
    select(wanted)  # unknown names are refused before anything is loaded
    run(load_wagyromag_trials(args.dir), wanted, lab=not args.no_lab)
    return 0
