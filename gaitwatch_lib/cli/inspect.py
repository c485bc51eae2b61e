"""``gaitwatch inspect FILE [--json]``: describe a GaitWatch or Qualisys file."""

from __future__ import annotations

from gaitwatch_lib.strict_json import dumps_strict
from gaitwatch_lib.io.inspect_file import describe_file


def _cmd_inspect(args) -> int:
    info = describe_file(args.path)
    if args.json:
        print(dumps_strict(info))
    else:
        for k, v in info.items():
            if isinstance(v, (list, tuple)) and len(v) > 8:
                v = ", ".join(map(str, v[:8])) + f", ... ({len(v)} in all)"
            print(f"{k:>10}: {v}")
    return 0
