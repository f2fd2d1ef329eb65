"""Synthetic demonstrations shared with tests/execution (loaded by path: no package clash)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "cogskills_tests_synthetic", Path(__file__).parents[1] / "execution" / "_synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)


@pytest.fixture(scope="module")
def demos():
    return synthetic.demo_set(1, n=3)
