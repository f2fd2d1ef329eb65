"""The ``--json`` output every command that prints results shares.

:func:`print_json` writes one strict JSON object on one line, so a script
reads the last line of stdout with ``json.loads`` whatever the command
printed before it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from os import PathLike
from typing import Any

__all__ = ["JSON_HELP", "json_value", "print_json"]

#: help text of the ``--json`` option
JSON_HELP = "print the result as one JSON object on the last line of stdout"


def json_value(data: Any) -> Any:
    """``data`` with only JSON's types: NumPy values as Python ones, paths as text, NaN and infinities as None."""
    if isinstance(data, Mapping):
        return {str(k): json_value(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_value(v) for v in data]
    if isinstance(data, PathLike):
        return str(data)
    if hasattr(data, "tolist"):  # a NumPy scalar or array
        return json_value(data.tolist())
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def print_json(data: Any) -> None:
    """Print ``data`` as strict JSON on one line (``null`` for a value that is not a finite number)."""
    print(json.dumps(json_value(data), allow_nan=False))
