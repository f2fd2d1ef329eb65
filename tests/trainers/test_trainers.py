"""Trainers: what is stored, its metrics, regime grouping, atomic re-training, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import synthetic

import trainers
from cogskills import ValidationError
from cogskills.data import Context
from cogskills.execution import MANIFEST_NAME, MemoryProbe
from cogskills.memory import SkillMemory
from cogskills.skills import AttractorDMP, GMMSkill, ParametricDMP, gmr_predict
from cogskills.tasks import _fit as tasks_fit
from cogskills.tasks.valve import fit as valve_fit


@pytest.fixture(scope="module")
def trained(demos, tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('tr') / 'm.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        rep = trainers.train(m, n_gaussians=8)
    return url, rep


def test_every_model_the_executor_needs_is_stored(trained):
    url, rep = trained
    with SkillMemory(url, create=False) as m:
        names = {n for n, _, _ in m.named()}
        assert {"network:pick-up", "network:valve-turn", MANIFEST_NAME} <= names
        for obj in ("box", "stone"):
            for ph in ("approach", "reach", "manipulation"):
                q = m.query(Context("pick-up", obj, "top", ph), "gmm")
                assert not q.fallback and isinstance(q.model, GMMSkill)
                assert q.metrics["n_demos"] == 3 and "rmse_per_output" in q.metrics
        for ph in ("approach", "reach"):
            pd = m.query(Context("valve-turn", "valve", "front", ph), trainers.PDMP_KIND)
            assert isinstance(pd.model, ParametricDMP) and list(pd.model.groups_) == ["none", "high"]
            assert set(pd.metrics["groups"]) == {"none", "high"}
            # the regime blend is the same stored model weighting its groups by 1/d^2
            blend = clone_with(pd.model, influence="inverse_square")
            np.testing.assert_allclose(pd.model.influences([0, -8.5, 0]), blend.influences([0, -8.5, 0]), atol=0.02)
            s = m.query(Context("valve-turn", "valve", "front", ph), "dmp")
            assert isinstance(s.model, AttractorDMP) and s.metrics["level"] == "none"
            g = m.query_regime(Context("valve-turn", "valve", "front", ph), [0.0, -8.5, 0.0], kind=trainers.PDMP_KIND)
            assert len(g.groups) == 2 and g.influences.argmax() == 1
        kinds = {x["kind"] for x in m.load_named(MANIFEST_NAME).leaves}
        assert kinds == {"gmm", "pdmp", "dmp"}, "one p-DMP per valve phase, no second blend"
    assert rep.generation == 1 and not rep.skipped


def test_joint_gmm_serves_the_three_relations(trained, demos):
    """d = f(s), theta = f(s) and theta = f(d) are conditionals of one mixture (checked by GMR)."""
    url, _ = trained
    with SkillMemory(url, create=False) as m:
        sk = m.query(Context("pick-up", "box", "top", "reach"), "gmm").model
    cols = list(sk.inputs_ + sk.outputs_)
    # theta[2] = -ee_x in the synthetic demos, d is the distance: conditioning on d must work
    d_idx, th_idx = cols.index("distance"), cols.index("theta[2]")
    y = gmr_predict(sk.priors_, sk.means_, sk.covariances_, [d_idx], [th_idx], np.array([[0.05], [0.12]]))
    assert np.all(np.isfinite(y)) and np.all(np.abs(y + 0.6) < 0.05)
    # d(s) decreases along the reach (it ends on the grasp point)
    ds = sk.predict(np.array([[0.0], [1.0]]))[:, sk.outputs_.index("distance")]
    assert ds[0] > 0.1 > 0.03 > ds[1]


def test_retraining_switches_the_manifest_atomically(demos, tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as m:
        m.register(demos[:3])
        trainers.train(m)
        before = m.load_named(MANIFEST_NAME)
        n_before = m.stats()
        # a failing fit stores nothing (the leaf GMM every task's recipe fits)
        monkeypatch.setattr(tasks_fit, "fit_leaf_skill", _boom)
        with pytest.raises(RuntimeError, match="boom"):
            trainers.train(m)
        assert m.stats() == n_before
        monkeypatch.undo()
        rep = trainers.train(m)
        after = m.load_named(MANIFEST_NAME)
        assert after.generation == before.generation + 1 == rep.generation
        ids_b = {x["id"] for x in before.leaves}
        ids_a = {x["id"] for x in after.leaves}
        assert ids_a.isdisjoint(ids_b) and len(ids_a) == len(ids_b)
        # a model stored outside the training run does not leak into the executor's view
        key = Context("pick-up", "box", "top", "reach")
        stray = m.store(GMMSkill(1).fit([d.phase_slice("reach") for d in demos[:3]]), key)
        probe = MemoryProbe(m)
        ans = probe.query(key, "gmm")
        assert ans.skill_id != stray and ans.skill_id in ids_a


def _boom(*a, **k):
    raise RuntimeError("boom")


def clone_with(model, **params):
    """A shallow copy of a fitted model with other (reproduction-time) parameters."""
    import copy

    return copy.copy(model).set_params(**params)


def test_per_group_metrics_are_those_of_the_p_dmps_own_groups(demos):
    """The valve p-DMP's metrics are measured on its own group DMPs (no second fit)."""
    valve = [d for d in demos if d.action == "valve-turn"]
    fits = trainers.fit_valve_skills(valve, list(range(len(valve))), n_gaussians=8)
    assert [f.kind for f in fits] == ["pdmp", "dmp", "pdmp", "dmp"]
    pd = fits[0]
    for lv, dmp in zip(pd.model.groups_, pd.model.dmps_):
        sl = [trainers._fit.valve_segment(d, "approach") for d in valve if d.meta["regime_level"] == lv]
        assert pd.metrics["groups"][lv] == valve_fit._dmp_metrics(dmp, sl).to_json()
        solo = AttractorDMP(8).fit(sl)
        np.testing.assert_array_equal(solo.mu_, dmp.mu_)  # the same fit as a group DMP of its own
    assert sorted(pd.fitted_from) == sorted(i for _, g in pd.groups for i in g)


def test_group_by_regime_uses_level_or_estimate(demos):
    g = trainers.group_by_regime(demos)
    assert set(g) == {"none", "high"}
    d = demos[-1]
    from cogskills.data import Demonstration

    bare = Demonstration(d.t, d.x, action=d.action, object=d.object, grasp=d.grasp, regime=[0.0, 8.4, 1.0])
    assert trainers.group_by_regime([bare]) == {"high": [0]}


def test_empty_memory_is_refused(tmp_path):
    with SkillMemory(f"sqlite:///{tmp_path / 'e.db'}") as m:
        with pytest.raises(ValidationError, match="holds no demonstrations"):
            trainers.train(m)


def test_leaf_without_phase_samples_is_refused(demos):
    with pytest.raises(ValidationError, match="phase 'grasp'"):
        trainers.fit_leaf_skill(demos[:2], "grasp")


def test_failed_demonstrations_are_not_learnt(tmp_path):
    rng = np.random.default_rng(3)
    good = [synthetic.pick_demo(rng) for _ in range(2)]
    bad = synthetic.pick_demo(rng)
    from cogskills.data import Demonstration

    bad = Demonstration(
        bad.t,
        bad.x + 5.0,
        action=bad.action,
        object=bad.object,
        grasp=bad.grasp,
        dof_names=bad.dof_names,
        angular=bad.angular,
        phase=bad.phase,
        features=bad.features,
        meta={**bad.meta, "success": False},
    )
    with SkillMemory(f"sqlite:///{tmp_path / 'f.db'}") as m:
        ids = m.register([*good, bad]).ids
        trainers.train(m)
        q = m.query(Context("pick-up", "box", "top", "approach"), "gmm")
        assert set(q.fitted_from) == set(ids[:2])


def test_interpretation_precision_per_frame_and_filtered(trained, demos):
    """The campaign's precision equals counting hits by hand, per network, pooled by frames."""
    from missions.campaigns import interpretation_precision

    url, _ = trained
    with SkillMemory(url, create=False) as m:
        out = interpretation_precision(m, demos)
        probe = MemoryProbe(m)
        hits = {"per_frame": {}, "filtered": {}}
        for d in demos:
            net = probe.network_for(d.action)
            r = net.interpret(d)
            truth = {"action": d.action, "object": d.object, "grasp": d.grasp, "phase": np.asarray(d.phase)}
            for mode, res in (("per_frame", r.per_frame), ("filtered", r.filtered)):
                for var, val in truth.items():
                    hits[mode].setdefault(var, []).append(np.asarray(res.map[var]) == val)
    assert set(out) == {
        "precision",
        "precision_per_frame",
        "precision_filtered",
        "precision_counts",
        "per_family",
        "precision_per_family",
        "reports",
    }
    for mode in ("per_frame", "filtered"):
        for var, h in hits[mode].items():
            assert out[f"precision_{mode}"][var] == pytest.approx(np.concatenate(h).mean(), abs=1e-12)
        assert "regime" in out[f"precision_{mode}"]
        for var, c in out["precision_counts"][mode].items():  # the counts behind each rate
            assert c["successes"] / c["trials"] == pytest.approx(out[f"precision_{mode}"][var], abs=1e-12)
            assert c["trials"] == sum(d.n_samples for d in demos) and c["ci95"] is None
    # the headline: action, object, grasp per frame; the phase filtered
    assert out["precision"] == {
        "action": out["precision_per_frame"]["action"],
        "object": out["precision_per_frame"]["object"],
        "grasp": out["precision_per_frame"]["grasp"],
        "phase": out["precision_filtered"]["phase"],
    }
    fam = out["per_family"]
    assert set(fam) == {"network:pick-up", "network:valve-turn"}
    assert sum(f["frames"] for f in fam.values()) == sum(d.n_samples for d in demos)
    assert set(out["reports"]) == set(fam)
    # per task family: interpreted with the action given, single-state variables left out
    by_action = out["precision_per_family"]
    assert set(by_action) == {d.action for d in demos}
    with SkillMemory(url, create=False) as m:
        probe = MemoryProbe(m)
        for action, res in by_action.items():
            ds = [d for d in demos if d.action == action]
            net = probe.network_for(action)
            assert res["frames"] == sum(d.n_samples for d in ds)
            hits, truths = {"per_frame": {}, "filtered": {}}, {}
            for d in ds:
                r = net.interpret(d, given={"action": action})
                truth = {"object": d.object, "grasp": d.grasp, "phase": np.asarray(d.phase)}
                for var, val in truth.items():
                    truths.setdefault(var, set()).update(np.atleast_1d(val).tolist())
                    for mode, rr in (("per_frame", r.per_frame), ("filtered", r.filtered)):
                        hits[mode].setdefault(var, []).append(np.asarray(rr.map[var]) == val)
            assert "action" in res["left_out"]
            for var, seen in truths.items():
                if len(seen) < 2:
                    assert var in res["left_out"] and var not in res["per_frame"]
                    continue
                for mode in ("per_frame", "filtered"):
                    assert res[mode][var] == pytest.approx(np.concatenate(hits[mode][var]).mean(), abs=1e-12)
    assert {"object", "grasp"} <= set(by_action["valve-turn"]["left_out"])  # one state each


def test_fit_networks_uses_the_campaign_options_unless_told(demos):
    ids = list(range(len(demos)))
    fits = {f.name: f for f in trainers.fit_networks(demos, ids)}
    assert set(fits) == {"network:pick-up", "network:valve-turn"}
    lib = {f.name: f for f in trainers.fit_networks(demos, ids, options={})}  # the library defaults
    for name, fm in fits.items():
        laser = fm.model.likelihoods_["laser"]
        assert np.all(laser.n_components == 1) and laser.transform.shape[1] == 6
        assert fm.model.likelihoods["theta"]["reg_covar"] == 0.1
        assert lib[name].model.likelihoods is None  # the library's DEFAULT_LIKELIHOODS
        assert fm.metrics["evidence"] == {e: list(g.parents) for e, g in lib[name].model.likelihoods_.items()}
