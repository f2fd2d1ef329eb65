"""The full simulated campaign (``@pytest.mark.slow``) runs only when asked.

``pytest -m slow tests/interpretation`` or ``COGSKILLS_SLOW=1`` runs it; the
default run keeps the reduced, unmarked version.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

_HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("COGSKILLS_SLOW") or "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow campaign: run with -m slow or COGSKILLS_SLOW=1")
    for item in items:
        if "slow" in item.keywords and _HERE in Path(str(item.fspath)).resolve().parents:
            item.add_marker(skip)
