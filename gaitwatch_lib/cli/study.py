"""``gaitwatch study run STUDY.toml``: every report of a study, its summary and paper figures.

Reports are built in parallel (``--workers``, default 2), with a progress
bar; a report whose notebook, parameters, inputs and library source have not
changed since the last run is skipped. A trial that fails does not stop the
others; the command exits non-zero at the end and lists the failures.

``gaitwatch study init FOLDER [--out study.toml] [--name NAME]`` starts a
study from a folder of GaitWatch recordings and Qualisys exports: it pairs
them by the number in their names (else by start time), proposes each
trial's experiment and subject from the names and the marker set from the
labels, writes the manifest (never over an existing one) and prints what it
paired, how, and what it could not pair or recognise
(:mod:`gaitwatch_lib.study_init`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from gaitwatch_lib.reports.jobs import run_study
from gaitwatch_lib.cli._help import plain, end_interrupted as _end


def _init(args) -> int:
    from gaitwatch_lib.study_init import NothingPairedError, format_plan, init_study
    try:
        plan = init_study(args.folder, args.out, args.name)
    except NothingPairedError as exc:
        print(format_plan(exc.plan, written=False))
        print(f"gaitwatch study init: error: {exc}", file=sys.stderr)
        return 2
    print(format_plan(plan))
    return 0


def main(argv) -> int:
    parser = argparse.ArgumentParser(prog="gaitwatch study", description=plain(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    p = sub.add_parser("run", help="build every report of a study")
    p.add_argument("manifest", help="the study's study.toml")
    p.add_argument("--out", default=None, help="output folder (default: reports/ or reports/<study>/)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the jobs on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://10.0.0.5:8786); "
                        "its workers must see the study and --out at the same paths (README: 'On a cluster')")
    p.add_argument("--force", action="store_true", help="rebuild reports even if nothing changed")
    p.add_argument("--only", default=None, help="comma-separated report names (as in the index)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object with every report's status on stdout (strict JSON)")
    p = sub.add_parser("init", help="write a study.toml for a folder of GaitWatch and Qualisys files")
    p.add_argument("folder", help="the folder of recordings (searched recursively)")
    p.add_argument("--out", default=None, help="the manifest to write (default: FOLDER/study.toml; "
                                                "an existing one is never overwritten)")
    p.add_argument("--name", default=None, help="the study's name (default: the folder's name)")
    args = parser.parse_args(argv)
    if args.action == "init":
        return _init(args)
    # a path typed on the command line is relative to the shell's folder (the library resolves relative
    # paths against the repository, for notebooks started from elsewhere)
    code = run_study(Path(args.manifest).expanduser().resolve(), args.out, args.workers, args.force,
                     only=args.only.split(",") if args.only else None, as_json=args.json, scheduler=args.scheduler)
    return _end(code)
