"""``gaitwatch study run STUDY.toml``: every report of a study, its summary and paper figures.

Reports are built in parallel (``--workers``, default 2), with a progress
bar; a report whose notebook, parameters, inputs and library source have not
changed since the last run is skipped. A trial that fails does not stop the
others; the command exits non-zero at the end and lists the failures.
"""

from __future__ import annotations

import argparse

from gaitwatch_lib.reports.jobs import run_study
from gaitwatch_lib.cli._help import plain, end_interrupted as _end


def main(argv) -> int:
    parser = argparse.ArgumentParser(prog="gaitwatch study", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    p = sub.add_parser("run", help="build every report of a study")
    p.add_argument("manifest", help="the study's study.toml")
    p.add_argument("--out", default=None, help="output folder (default: reports/ or reports/<study>/)")
    p.add_argument("--workers", type=int, default=2, help="reports built at once (default 2)")
    p.add_argument("--force", action="store_true", help="rebuild reports even if nothing changed")
    p.add_argument("--only", default=None, help="comma-separated report names (as in the index)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object with every report's status on stdout (strict JSON)")
    args = parser.parse_args(argv)
    code = run_study(args.manifest, args.out, args.workers, args.force,
                       only=args.only.split(",") if args.only else None, as_json=args.json)
    return _end(code)
