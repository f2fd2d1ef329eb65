"""Fixtures of the memory tests: both back-ends, a registered toy model.

``db_url`` is parametrised over SQLite (a file in ``tmp_path``) and
PostgreSQL (a fresh database on a throw-away server on loopback, one server
per xdist worker, started from Debian's binaries by
:func:`memory_db.testing.start_postgres` and stopped at session end).
Where no server can be started the PostgreSQL half is skipped loudly: a
warning at start and the reason on every skipped test.
"""
from __future__ import annotations

import warnings
from typing import Any, Iterator

import numpy as np
import pytest

from cogskills import Demonstration, ModelData, register_model
from cogskills._serial import check_schema
from memory_db.testing import PostgresServer, PostgresUnavailable, start_postgres

BACKENDS = ("sqlite", "postgres")


@register_model("memtest-toy")
class ToyModel:
    """A tiny storable model for the memory tests (weights + a label)."""

    def __init__(self, weights: Any = (0.0,), label: str = "") -> None:
        self.weights = np.asarray(weights, dtype=float)
        self.label = label

    def to_data(self) -> ModelData:
        return ModelData("memtest-toy", 1, {"label": self.label}, {"weights": self.weights})

    @classmethod
    def from_data(cls, data: ModelData) -> "ToyModel":
        check_schema(data, "memtest-toy", 1)
        return cls(data.arrays["weights"], data.params["label"])


@register_model("memtest-pdmp")
class ToyParametric(ToyModel):
    """A toy parametric model: inverse-distance influences over group regimes."""

    def influences(self, q: np.ndarray) -> np.ndarray:
        regimes = self.weights.reshape(-1, np.asarray(q).size)
        d = np.linalg.norm(regimes - q, axis=1)
        if np.any(d == 0):
            return (d == 0) / np.sum(d == 0)
        w = 1 / d
        return w / w.sum()

    def to_data(self) -> ModelData:
        return ModelData("memtest-pdmp", 1, {"label": self.label}, {"weights": self.weights})

    @classmethod
    def from_data(cls, data: ModelData) -> "ToyParametric":
        return cls(data.arrays["weights"], data.params["label"])


_PG: dict[str, Any] = {}


@pytest.fixture(scope="session")
def pg_server() -> Iterator[PostgresServer | None]:
    """One throw-away server for this worker, or None (with a loud warning)."""
    try:
        srv = start_postgres()
    except PostgresUnavailable as exc:
        msg = f"PostgreSQL half of the memory tests SKIPPED: {exc}"
        warnings.warn(msg, RuntimeWarning, stacklevel=1)
        _PG["reason"] = msg
        yield None
        return
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture(params=BACKENDS)
def db_url(request: pytest.FixtureRequest, tmp_path: Any) -> Iterator[str]:
    """A fresh, empty database URL on each back-end."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'memory.db'}"
        return
    srv = request.getfixturevalue("pg_server")
    if srv is None:
        pytest.skip(_PG.get("reason", "PostgreSQL unavailable"))
    url = srv.create_database()
    try:
        yield url
    finally:
        srv.drop_database(url)


def make_demo(seed: int, *, n: int = 20, d: int = 3, action: str = "push", object: str = "box",
              grasp: str = "front", regime: Any = None, **kw: Any) -> Demonstration:
    """A small, seeded demonstration with per-sample phases and a feature."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.05, 0.15, n))
    x = np.cumsum(rng.normal(size=(n, d)), axis=0)
    phase = ["approach"] * (n // 3) + ["reach"] * (n // 3) + ["manipulation"] * (n - 2 * (n // 3))
    return Demonstration(
        t, x, action=action, object=object, grasp=grasp, dof_names=[f"j{i}" for i in range(d)],
        angular=[i == d - 1 for i in range(d)], phase=phase, regime=regime,
        features={"distance": np.linspace(1, 0, n)}, source=f"seed{seed}", **kw,
    )
