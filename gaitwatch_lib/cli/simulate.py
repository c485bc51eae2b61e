"""``gaitwatch simulate OUT_DIR``: write a simulated study (see :mod:`gaitwatch_lib.simulate`).

Usage::

    gaitwatch simulate OUT_DIR [--seed N] [--subjects N] [--trials-per-experiment N]
                               [--noise-scale X] [--overwrite]

The default study (``data/default_study``) is ``gaitwatch simulate
data/default_study`` with the default seed 20131210.
"""

from __future__ import annotations

import argparse
import time

from gaitwatch_lib.simulate.study import DEFAULT_SEED, simulate_study
from gaitwatch_lib.cli._help import plain


def main(argv=None) -> int:
    """Run the command; returns the exit status (0 on success)."""
    ap = argparse.ArgumentParser(prog="gaitwatch simulate", description=plain(__doc__.splitlines()[0]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out_dir", metavar="OUT_DIR", help="study folder to write (study.toml and data)")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED, help=f"seed (default {DEFAULT_SEED})")
    ap.add_argument("--subjects", type=int, default=1, help="number of subjects (default 1)")
    ap.add_argument("--trials-per-experiment", type=int, default=1,
                    help="trials of each chapter-5 experiment per subject (default 1)")
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="multiplies every sensor noise and bias level (default 1)")
    ap.add_argument("--overwrite", action="store_true", help="replace existing files")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    study = simulate_study(args.out_dir, seed=args.seed, n_subjects=args.subjects,
                           trials_per_experiment=args.trials_per_experiment,
                           noise_scale=args.noise_scale, overwrite=args.overwrite)
    dt = time.perf_counter() - t0
    print(f"wrote {study.path}: {len(study.recordings)} manoeuvre recordings, {len(study.trials)} trials "
          f"of {len(study.subjects)} subject(s), seed {args.seed}, in {dt:.1f} s")
    return 0
