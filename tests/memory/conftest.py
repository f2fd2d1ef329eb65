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
from collections.abc import Iterator
from typing import Any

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
    def from_data(cls, data: ModelData) -> ToyModel:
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
    def from_data(cls, data: ModelData) -> ToyParametric:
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


def make_demo(
    seed: int,
    *,
    n: int = 20,
    d: int = 3,
    action: str = "push",
    object: str = "box",
    grasp: str = "front",
    regime: Any = None,
    **kw: Any,
) -> Demonstration:
    """A small, seeded demonstration with per-sample phases and a feature."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.05, 0.15, n))
    x = np.cumsum(rng.normal(size=(n, d)), axis=0)
    phase = ["approach"] * (n // 3) + ["reach"] * (n // 3) + ["manipulation"] * (n - 2 * (n // 3))
    return Demonstration(
        t,
        x,
        action=action,
        object=object,
        grasp=grasp,
        dof_names=[f"j{i}" for i in range(d)],
        angular=[i == d - 1 for i in range(d)],
        phase=phase,
        regime=regime,
        features={"distance": np.linspace(1, 0, n)},
        source=f"seed{seed}",
        **kw,
    )


# ------------------------------------------------------------- real skills
#: the leaves of the real-skill memory (see ``real_memory``)
GMM_KEY = ("pick-up", "vessel", "top", "reach")
DMP_KEY = ("pick-up", "vessel", "top", "approach")
PDMP_KEY = ("pick-up", "vessel", "top", "manipulation")


def real_demos(k: int = 4) -> list[Demonstration]:
    """Seeded pick-up demonstrations over two regimes (calm and 8.5 N lateral current)."""
    rng = np.random.default_rng(3)
    out = []
    for i in range(k):
        bend = 0.4 * (i % 2)
        t = np.linspace(0, 2, 60)
        x = np.column_stack([t + 0.01 * rng.normal(size=60), bend * np.sin(t) + 0.01 * i])
        out.append(
            Demonstration(
                t,
                x,
                action="pick-up",
                object="vessel",
                grasp="top",
                dof_names=["x", "y"],
                regime=[0.0, 8.5 * (i % 2), 0.0],
                source=f"real{i}",
            )
        )
    return out


@pytest.fixture(scope="session")
def real_memory_template(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A closed SQLite memory holding fitted gmm, dmp and pdmp skills (built once)."""
    from cogskills import skills
    from cogskills.memory import SkillMemory

    path = tmp_path_factory.mktemp("real") / "real.db"
    demos = real_demos()
    with SkillMemory(f"sqlite:///{path}") as mem:
        ids = mem.register(demos).ids
        mem.store(skills.GMMSkill(n_components=2, random_state=0).fit(demos), GMM_KEY, fitted_from=ids)
        mem.store(skills.AttractorDMP(n_gaussians=6).fit(demos), DMP_KEY, fitted_from=ids)
        mem.store(skills.ParametricDMP(dmp=skills.AttractorDMP(n_gaussians=6)).fit(demos), PDMP_KEY, fitted_from=ids)
    return path


@pytest.fixture
def real_memory(real_memory_template: Any, tmp_path: Any) -> Any:
    """A private copy of :func:`real_memory_template` (path of the SQLite file)."""
    import shutil

    path = tmp_path / "real.db"
    shutil.copy(real_memory_template, path)
    return path
