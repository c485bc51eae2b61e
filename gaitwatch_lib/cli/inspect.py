"""``gaitwatch inspect FILE [--json]``: describe a GaitWatch or Qualisys file.

A file that is not one of the supported kinds, or is malformed, is refused
with exit status 2 and a message naming the file and what is wrong (a
directory, FIFO or device before it is opened); ``--json`` prints strict
JSON (a NaN is ``null``).
"""

from __future__ import annotations

import sys

from gaitwatch_lib.strict_json import dumps_strict
from gaitwatch_lib.io.inspect_file import describe_file


def _cmd_inspect(args) -> int:
    try:
        info = describe_file(args.path)
    except OSError as exc:  # an unreadable file (a FileNotFoundError is reported by the caller, as before)
        if isinstance(exc, FileNotFoundError):
            raise
        print(f"gaitwatch inspect: error: {args.path}: cannot be read ({exc})", file=sys.stderr)
        return 2
    if args.json:
        print(dumps_strict(info))
    else:
        for k, v in info.items():
            if isinstance(v, (list, tuple)) and len(v) > 8:
                v = ", ".join(map(str, v[:8])) + f", ... ({len(v)} in all)"
            print(f"{k:>10}: {v}")
    return 0
