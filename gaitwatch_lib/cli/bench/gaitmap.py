"""``gaitwatch bench gaitmap DIR [--shift-s S]``: the command line of :mod:`gaitwatch_lib.benchmarks.gaitmap`."""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks import gaitmap
from gaitwatch_lib.cli._help import plain


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench gaitmap", description=plain(gaitmap.__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("directory", help="folder with imu_sample.csv and mocap_sample.csv")
    parser.add_argument("--shift-s", type=float, default=0.0,
                        help="remove this many seconds from the start of the marker stream (a known offset)")
    args = parser.parse_args(argv)
    gaitmap.run(args.directory, args.shift_s)
    return 0
