"""The one place the commands turn a record into JSON (``--json``).

Standard JSON has no NaN or Infinity, which :func:`json.dumps` would write
bare and most readers refuse: a number that is not finite (a condition
number not estimated, a diagnostic without a value) is written as ``null``,
as the records write a value that does not apply
(:func:`bem.results.json_safe`), and the text is then checked to hold none
(``allow_nan=False``).
"""
from __future__ import annotations

import json


def json_text(record: dict) -> str:
    """``record`` as one line of standard JSON, non-finite numbers as ``null``."""
    from bem.results import json_safe  # the solver's modules load with the work, not with ``bem --help``
    return json.dumps(json_safe(record), allow_nan=False)
