"""``gaitwatch reports``: build every report of the default study into ``reports/``."""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitwatch_lib.reports.jobs import run_study
from gaitwatch_lib.cli._help import plain, end_interrupted as _end


def main(argv=None) -> int:
    """``gaitwatch reports``: build every report of the default study into ``reports/``."""
    parser = argparse.ArgumentParser(prog="gaitwatch reports", description=plain(main.__doc__))
    parser.add_argument("--study", default=None, help="study manifest (default: the default study)")
    parser.add_argument("--out", default=None, help="output folder (default: reports/)")
    parser.add_argument("--only", default=None, help="comma-separated report names")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the jobs on a Dask cluster (see `gaitwatch study run --help`)")
    parser.add_argument("--force", action="store_true", help="rebuild even if nothing changed")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object with every report's status on stdout (strict JSON)")
    args = parser.parse_args(argv)
    # a path typed on the command line is relative to the shell's folder (see gaitwatch study run)
    study = Path(args.study).expanduser().resolve() if args.study else None
    code = run_study(study, args.out, args.workers, args.force,
                     only=args.only.split(",") if args.only else None, as_json=args.json, scheduler=args.scheduler)
    return _end(code)
