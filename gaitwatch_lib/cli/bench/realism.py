"""``gaitwatch bench realism [STUDY.toml]``: is the simulation as hard as real data? The lab's fixed KF against the truth.

Prints the accelerometer-only and lab-KF pitch RMSE of every trial and leg
segment of a simulated study against the simulation's truth, then the mean of
the four leg segments per experiment, beside the lab's treadmill results
(:mod:`~gaitwatch_lib.benchmarks.realism`).
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.realism import format_table, realism_table
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.paths import default_study_manifest


def main(argv=None) -> int:
    """Print the realism table; returns the exit status."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench realism", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", nargs="?", default=None, metavar="STUDY.toml",
                        help="a simulated study's manifest (default: the default study)")
    args = parser.parse_args(argv)
    print(format_table(realism_table(args.study or default_study_manifest())), end="")
    return 0
