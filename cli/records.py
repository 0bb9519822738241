"""The one place the commands turn a record into JSON (``--json``).

Standard JSON has no NaN or Infinity, which :func:`json.dumps` would write
bare and most readers refuse: a number that is not finite (a condition
number not estimated, a diagnostic without a value) is written as ``null``,
as the records write a value that does not apply, and the text is then
checked to hold none (``allow_nan=False``).
"""
from __future__ import annotations

import json
import math


def json_text(record: dict) -> str:
    """``record`` as one line of standard JSON, non-finite numbers as ``null``."""
    return json.dumps(_finite(record), allow_nan=False)


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value
