"""Machine-readable output of the commands (``--json``): strict JSON (RFC 8259), never ``NaN`` or ``Infinity``."""

from __future__ import annotations

import json
import math


def _strict(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # numpy scalars
        return _strict(value.item())
    return value


def dumps_strict(value) -> str:
    """``value`` as strict JSON: non-finite numbers become ``null``, other objects their ``str``.

    Examples
    --------
    >>> dumps_strict({"rate_hz": float("nan"), "n": 3, "bounds": (1.0, float("inf"))})
    '{"rate_hz": null, "n": 3, "bounds": [1.0, null]}'
    """
    return json.dumps(_strict(value), default=str, allow_nan=False)
