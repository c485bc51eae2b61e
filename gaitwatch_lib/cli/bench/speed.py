"""``gaitwatch bench speed [--samples N] [--repeats R]``: throughput and memory of every estimator beside vqf.

One JSON line per estimator: samples_per_s (best of the repeats),
bytes_per_sample (tracemalloc peak), x_vqf_batch (the ratio to vqf's batch
filter in the same run), n_samples, two_state
(:mod:`~gaitwatch_lib.benchmarks.speed`).
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.speed import run
from gaitwatch_lib.cli._help import plain


def _parse(argv):
    p = argparse.ArgumentParser(prog="gaitwatch bench speed", description=plain(__doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--samples", type=int, default=1_000_000, help="recording length (default 10^6)")
    p.add_argument("--repeats", type=int, default=3, help="timed repeats, best kept (default 3)")
    p.add_argument("--seed", type=int, default=42)
    p.add_argument("--budget-s", type=float, default=5.0,
                   help="time allowed per repeat; slower estimators run on a prefix (default 5 s)")
    p.add_argument("--only", default=None,
                   help="comma-separated subset of methods (vqf-batch is always run)")
    a = p.parse_args(argv)
    if a.samples < 1000:
        p.error(f"--samples must be at least 1000, got {a.samples}")
    if a.repeats < 1:
        p.error(f"--repeats must be at least 1, got {a.repeats}")
    return a


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    a = _parse(argv)
    run(a.samples, a.repeats, a.seed, a.budget_s, a.only.split(",") if a.only else None)
    return 0
