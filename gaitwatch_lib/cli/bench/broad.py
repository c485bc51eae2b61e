"""``gaitwatch bench broad DIR``: pitch RMSE of every quaternion filter and vqf on the BROAD trials of DIR.

One JSON line per trial and method (rmse_deg, n_scored), then one per method
with "trial": "mean" (:mod:`~gaitwatch_lib.benchmarks.broad`).
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.benchmarks.broad import run
from gaitwatch_lib.cli._help import plain


def main(argv=None) -> int:
    """Run the benchmark; returns the exit status."""
    parser = argparse.ArgumentParser(prog="gaitwatch bench broad", description=plain(__doc__.split("\n")[0]))
    parser.add_argument("dir", help="folder with BROAD trial .hdf5 files")
    args = parser.parse_args(argv)
    run(args.dir)
    return 0
