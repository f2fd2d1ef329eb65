"""Shared test settings: fixed seeds, a hypothesis profile for CI."""

from __future__ import annotations

import os

import matplotlib
import numpy as np
import pytest
from hypothesis import HealthCheck, settings

# the built-in tasks register their skills with the executor, as an application's import does
import cogskills.tasks  # noqa: F401

matplotlib.use("Agg")

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile("dev", deadline=None, max_examples=100)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator for each test."""
    return np.random.default_rng(12345)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip ``@pytest.mark.slow`` campaigns unless asked for.

    ``pytest -m slow`` or ``COGSKILLS_SLOW=1`` runs them; the default run keeps
    each campaign's reduced, unmarked version.
    """
    if "slow" in (config.getoption("-m") or "") or os.environ.get("COGSKILLS_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow campaign: run with -m slow or COGSKILLS_SLOW=1")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
