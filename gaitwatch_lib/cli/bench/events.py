"""``gaitwatch bench events [--seed N] [--study STUDY.toml]``: gait events of the IMU and the markers against the truth.

Simulates a ``realism="lab"`` study of a seed the detectors were not tuned on
(their constant lags were chosen on seed 11; turns, freezing, clipped heel
strikes, wand markers) into a temporary folder, or takes a simulated study,
validates every trial and prints per experiment, event (IC, FC) and source
(IMU against truth, markers against truth, IMU against markers): matched,
missed and extra events, median and 95th percentile of |error| and the
median error in ms (:mod:`~gaitwatch_lib.benchmarks.events`). Exits 1 if the
IMU targets fail.
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.events import events_benchmark, format_table, summarise
from gaitwatch_lib.cli._help import plain
from gaitwatch_lib.cli.bench import add_study_options, on_study


def main(argv=None) -> int:
    """Print the events benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench events", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_study_options(parser, seed=29, subjects=2, trials=2, tuned_on="; the detectors' lags were chosen on seed 11")
    rows = on_study(parser.parse_args(argv), events_benchmark, "gaitwatch-bench-events-")
    text = format_table(summarise(rows))
    print(text, end="")
    return 1 if "FAILS" in text else 0
