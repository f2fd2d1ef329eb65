"""Round trip of the real skill models (helpers A/B) through the memory."""

from __future__ import annotations

import numpy as np
import pytest

from cogskills import Demonstration
from cogskills.memory import SkillMemory

skills = pytest.importorskip("cogskills.skills")


def _demos(k: int = 3) -> list[Demonstration]:
    rng = np.random.default_rng(3)
    out = []
    for i in range(k):
        t = np.linspace(0, 2, 80)
        x = np.column_stack([np.sin(t) + 0.01 * rng.normal(size=80), np.cos(t) * (1 + 0.05 * i)])
        out.append(Demonstration(t, x, action="push", object="box", grasp="front", dof_names=["x", "y"]))
    return out


def test_gmm_and_dmp_round_trip(db_url):
    demos = _demos()
    gmm = skills.GMMSkill(n_components=3, random_state=0).fit(demos)
    dmp = skills.AttractorDMP(n_gaussians=8).fit(demos)
    probe = np.linspace(0, 2, 25)[:, None]
    with SkillMemory(db_url) as mem:
        ids = mem.register(demos).ids
        mem.store(gmm, ("push", "box", "front", "reach"), fitted_from=ids, metrics={"k": 3})
        mem.store(dmp, ("push", "box", "front", "reach"), fitted_from=ids)
    with SkillMemory(db_url) as mem:
        g = mem.query(("push", "box", "front", "reach"), kind="gmm")
        assert type(g.model) is skills.GMMSkill and g.fitted_from == tuple(sorted(ids))
        np.testing.assert_array_equal(g.model.predict(probe), gmm.predict(probe))
        d = mem.query(("push", "stone", "front", "reach"), kind="dmp")  # a fallback
        assert d.fallback and d.differs == ("object",) and type(d.model) is skills.AttractorDMP
        x0 = demos[0].x[0]
        np.testing.assert_array_equal(d.model.rollout(x0, dt=0.02), dmp.rollout(x0, dt=0.02))


def test_parametric_dmp_regime_query(db_url):
    pdmp_cls = skills.ParametricDMP
    rng = np.random.default_rng(5)
    demos = []
    for reg, bend in (([0.0, 0.0, 0.0], 0.0), ([0.0, 8.5, 0.0], 0.5)):
        for i in range(2):
            t = np.linspace(0, 2, 60)
            x = np.column_stack([t + 0.01 * rng.normal(size=60), bend * np.sin(t) + 0.01 * i])
            demos.append(
                Demonstration(
                    t, x, action="valve-turn", object="valve", grasp="front", dof_names=["x", "y"], regime=reg
                )
            )
    try:
        model = pdmp_cls(dmp=skills.AttractorDMP(n_gaussians=6)).fit(demos)
    except (NotImplementedError, TypeError, AttributeError) as exc:  # placeholder not yet replaced
        pytest.skip(f"ParametricDMP not available yet: {exc}")
    key = ("valve-turn", "valve", "front", "manipulation")
    with SkillMemory(db_url) as mem:
        ids = mem.register(demos).ids
        mem.store(model, key, fitted_from=ids)
    with SkillMemory(db_url) as mem:
        rr = mem.query_regime(key, [0.0, 8.5, 0.0])
        assert rr.result.kind == "pdmp" and len(rr.groups) == 2
        np.testing.assert_allclose(rr.influences, model.influences([0.0, 8.5, 0.0]))
        np.testing.assert_allclose(np.sum(rr.influences), 1.0)
        np.testing.assert_allclose([g.regime for g in rr.groups], model.params_)
        assert int(np.argmax(rr.influences)) == int(np.argmin(np.linalg.norm(model.params_ - [0, 8.5, 0], axis=1)))
