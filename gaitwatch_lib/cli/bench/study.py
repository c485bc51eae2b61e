"""``gaitwatch bench study [--trials default,5,10,20,40] [--workers 2] [--against REV]``: a study run's scaling.

Simulates a lab-realism study of each size (seed 5 by default; ``default``:
the default study) and times ``gaitwatch study run --force`` on it in a fresh
process with ``--workers`` and, side by side in the same run, with one worker
and (``--against REV``) with the library and notebooks of an older git
revision, whose ``summary.csv`` is compared byte for byte: seconds, trials per
minute and the peak memory of the process tree (Linux), then how the time
grows with the number of trials (:mod:`~gaitwatch_lib.benchmarks.study_scale`).
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.study_scale import bench_study, format_table
from gaitwatch_lib.cli._help import plain


def _sizes(text: str) -> list:
    try:
        sizes = [x.strip() if x.strip() == "default" else int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--trials {text!r}: comma-separated whole numbers or 'default', "
                                         "e.g. default,5,10,20,40") from None
    if not sizes or any(n != "default" and (n < 5 or n % 5) for n in sizes):
        raise argparse.ArgumentTypeError(f"--trials {text!r}: each size must be a multiple of 5 (5 experiments)")
    return sizes


def main(argv=None) -> int:
    """Print the scaling table; returns the exit status (1 if a run failed)."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench study", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=_sizes, default=[5, 10, 20, 40], help="study sizes (default 5,10,20,40)")
    parser.add_argument("--workers", type=int, default=2, help="workers of the timed runs (default 2)")
    parser.add_argument("--baseline-workers", type=int, default=1,
                        help="workers of the comparison column (default 1; 0: none)")
    parser.add_argument("--seed", type=int, default=5, help="seed of the simulated studies (default 5)")
    parser.add_argument("--against", default=None, metavar="REV",
                        help="also run a git revision's library (e.g. the commit before a change), summary.csv compared")
    parser.add_argument("--no-warm-up", dest="warm", action="store_false",
                        help="skip the untimed run of each library on the 5-trial study (numba cache filled) first")
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers {args.workers}: must be at least 1")
    base = args.baseline_workers or None
    try:
        rows = bench_study(args.trials, args.workers, args.seed, base, against=args.against, warm=args.warm)
    except ValueError as exc:
        parser.error(str(exc))
    print(format_table(rows), end="")
    for r in rows:
        if r["exit"] != 0:
            print(f"study run ({r['run']}) of {r['trials']} trials with {r['workers']} worker(s) exited {r['exit']}: "
                  f"{r['stderr_tail']}")
    return 0 if all(r["exit"] == 0 for r in rows) else 1
