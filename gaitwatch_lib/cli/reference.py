"""``gaitwatch reference check|update``: the reports' reference outputs (see :mod:`gaitwatch_lib.reports.reference`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gaitwatch_lib.paths import reports_dir
from gaitwatch_lib.reports.reference import (REFERENCE_DIR, built_outputs, diff_outputs, reference_outputs,
                                             update_reference)


def main(argv=None) -> int:
    """``gaitwatch reference check|update [--reports DIR]``."""
    parser = argparse.ArgumentParser(
        prog="gaitwatch reference",
        description="Compare a built default study with the reports' reference outputs in tests/reference/ "
                    "(check), or make the built outputs the new reference (update).")
    parser.add_argument("action", choices=("check", "update"))
    parser.add_argument("--reports", default=None,
                        help="a folder built by 'gaitwatch reports' (default: reports/)")
    parser.add_argument("--partial", action="store_true",
                        help="check: compare only the reports that were built (gaitwatch reports --only ...)")
    args = parser.parse_args(argv)
    built = built_outputs(Path(args.reports) if args.reports else reports_dir())
    reference = reference_outputs()
    if args.partial:
        if args.action == "update":
            parser.error("--partial goes with check: update writes a whole study's reference")
        reference = {k: v for k, v in reference.items() if k in built}
    diffs = diff_outputs(built, reference)
    for d in diffs:
        sys.stdout.write(d if d.endswith("\n") else d + "\n")
    if args.action == "update":
        update_reference(built)
        print(f"reference updated: {len(diffs)} file(s) changed in {REFERENCE_DIR}", file=sys.stderr)
        return 0
    print(f"{len(built)} file(s) compared with {REFERENCE_DIR}: "
          + (f"{len(diffs)} differ" if diffs else "all equal"), file=sys.stderr)
    return 1 if diffs else 0
