"""The inferred context: hysteresis, the grasp decision, the filter's joint, and the executor
driven by the mission goal only (object from the network, grasp decided, re-probe on change,
confidence gating)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cogskills import ValidationError
from cogskills.execution import (
    Detection,
    Executor,
    ExecutorConfig,
    Hysteresis,
    MemoryProbe,
    Observation,
    decide_grasp,
    sensed_features,
)
from cogskills.interpretation import PhaseFilter, synthetic_model, synthetic_streams
from cogskills.testing import KinematicRobot

PICK_TARGET = (0.6, 0.0, -0.4)
#: the synthetic demonstrations' laser level per object (cogskills.testing.pick_demo)
LEVEL = {"box": 1.0, "stone": 2.0, "vessel": 3.0}


class LaserRobot(KinematicRobot):
    """The kinematic robot with the synthetic laser: ``levels(t)`` says which object it sees."""

    def __init__(self, levels, noise=0.05, **kw):
        self.levels = levels
        self.noise = noise
        self.rng = np.random.default_rng(0)
        super().__init__(target=PICK_TARGET, vehicle=(0.0, 0.0, 0.0, 0.0), **kw)

    def sense(self) -> Observation:
        obs = super().sense()
        laser = self.levels(self._t) + self.rng.normal(0, self.noise, 8)
        return Observation(**{**obs.__dict__, "laser": laser})


def _run(memory, levels, noise=0.05, **cfg):
    robot = LaserRobot(levels, noise)
    ex = Executor(robot, memory, action="pick-up", config=ExecutorConfig(**cfg))
    return robot, ex, ex.run()


# --------------------------------------------------------------------------- hysteresis
def test_hysteresis_switches_on_a_lasting_lead_only():
    h = Hysteresis(margin=0.2, dwell=0.5)
    assert h.update(0.0, {"box": 0.9, "stone": 0.1}) and h.value == "box"
    assert not h.update(0.1, {"box": 0.45, "stone": 0.55})  # lead 0.1 < margin
    assert not h.update(0.2, {"box": 0.1, "stone": 0.9})  # the lead starts
    assert not h.update(0.3, {"box": 0.9, "stone": 0.1})  # and breaks: the dwell restarts
    assert not h.update(0.4, {"box": 0.1, "stone": 0.9})
    assert not h.update(0.8, {"box": 0.1, "stone": 0.9})
    assert h.update(0.9, {"box": 0.1, "stone": 0.9}) and h.value == "stone" and h.since == 0.9


@given(
    flicker=st.lists(st.booleans(), min_size=1, max_size=60),
    margin=st.floats(0.0, 0.9),
    dwell_ticks=st.integers(1, 10),
)
@settings(max_examples=60, deadline=None)
def test_hysteresis_never_switches_on_a_run_shorter_than_the_dwell(flicker, margin, dwell_ticks):
    """Property: the estimate switches iff a rival led by the margin for dwell ticks in a row."""
    dt = 0.1
    h = Hysteresis(margin=margin, dwell=dwell_ticks * dt - 1e-9)
    h.update(0.0, {"a": 1.0, "b": 0.0})
    run = 0
    for i, rival in enumerate(flicker, start=1):
        post = {"a": 0.0, "b": 1.0} if rival else {"a": 1.0, "b": 0.0}
        run = run + 1 if rival else 0
        changed = h.update(i * dt, post)
        if h.value == "b":
            assert changed and run == dwell_ticks + 1
            break
        assert run <= dwell_ticks


def test_hysteresis_validation():
    with pytest.raises(ValidationError, match="margin must be in"):
        Hysteresis(1.0, 0.5)
    with pytest.raises(ValidationError, match="dwell"):
        Hysteresis(0.2, -1.0)
    with pytest.raises(ValidationError, match="posterior is empty"):
        Hysteresis(0.2, 0.5).update(0.0, {})


# --------------------------------------------------------------------------- grasp decision
@given(st.lists(st.floats(-50, 0), min_size=6, max_size=6), st.integers(0, 1))
def test_decide_grasp_is_the_conditional_argmax(logs, row):
    """Oracle: p(g | o) = p(o, g) / sum_g p(o, g), computed directly."""
    lj = np.array(logs).reshape(2, 3)
    objects, grasps = ("box", "stone"), ("top", "lateral", "front")
    g, post = decide_grasp(lj, objects, grasps, objects[row])
    p = np.exp(lj[row] - lj[row].max())
    p /= p.sum()
    np.testing.assert_allclose([post[k] for k in grasps], p, rtol=1e-9, atol=1e-12)
    assert post[g] == max(post.values())
    assert math.isclose(sum(post.values()), 1.0)


def test_decide_grasp_far_below_the_best_stays_finite():
    """A row thousands of nats below the best (an object all but ruled out) still decides."""
    lj = np.array([[0.0, -1.0, -2.0], [-3000.0, -2999.0, -3005.0]])
    g, post = decide_grasp(lj, ("box", "stone"), ("top", "lateral", "front"), "stone")
    assert g == "lateral" and post["lateral"] > 0.7


def test_decide_grasp_allowed_and_validation():
    lj = np.log(np.array([[0.5, 0.3, 0.2]]))
    g, post = decide_grasp(lj, ("box",), ("top", "lateral", "front"), "box", allowed=("lateral", "front"))
    assert g == "lateral" and post["top"] == 0.0
    with pytest.raises(ValidationError, match="shape"):
        decide_grasp(lj, ("box", "stone"), ("top", "lateral", "front"), "box")
    with pytest.raises(ValidationError, match="not a state"):
        decide_grasp(lj, ("box",), ("top", "lateral", "front"), "vessel")


# --------------------------------------------------------------------------- the filter's joint
def test_filter_joint_marginalises_to_the_posteriors():
    net = synthetic_model(0)
    demo = synthetic_streams(1, 1, model=net)[0]
    f = PhaseFilter(net, given={"action": demo.action})
    for t in range(0, demo.n_samples, 7):
        res = f.update({"distance": demo.features["distance"][t], "theta": demo.features["theta"][t]})
    j = f.joint(("grasp", "object"))
    assert j.shape == (len(net.states_["grasp"]), len(net.states_["object"]))
    np.testing.assert_allclose(j.sum(), 1.0)
    np.testing.assert_allclose(j.sum(axis=1), [res.posteriors["grasp"][g] for g in net.states_["grasp"]], atol=1e-9)
    np.testing.assert_allclose(j.sum(axis=0), [res.posteriors["object"][o] for o in net.states_["object"]], atol=1e-9)
    # the axes follow the order asked
    np.testing.assert_allclose(f.joint(("object", "grasp")), j.T, atol=1e-12)
    with pytest.raises(ValidationError, match="distinct"):
        f.joint(("grasp", "grasp"))


# --------------------------------------------------------------------------- sensed features
def test_sensed_features_in_the_vehicle_frame():
    yaw = 0.7
    obs = Observation(
        time=0.0,
        vehicle_pose=np.array([1.0, 2.0, -3.0, 0.0, 0.0, yaw]),
        vehicle_velocity=np.zeros(6),
        joint_positions=np.array([0.1, 0.2, 0.3, 0.4, 0.06]),
        joint_velocities=np.zeros(5),
        ee_pose=np.zeros(6),
        wrench=np.array([3.0, 0.0, -4.0, 1.0, 1.0, 1.0]),
        laser=None,
        target_pose=np.array([1.0 + math.cos(yaw), 2.0 + math.sin(yaw), -3.5, 0.0, 0.0, 0.0]),
        distance=1.0,
    )
    f = sensed_features(obs)
    np.testing.assert_allclose(f["target"], [1.0, 0.0], atol=1e-12)  # straight ahead (0.5 m below: not a layout's)
    assert f["jaw"].tolist() == [0.06] and f["load"].tolist() == [5.0]
    # an object 0.7 m to port or to starboard lies in one layout (the vehicle's mirror symmetry)
    side = np.array([-math.sin(yaw), math.cos(yaw), 0.0, 0.0, 0.0, 0.0]) * 0.7
    port = sensed_features(Observation(**{**obs.__dict__, "target_pose": obs.target_pose + side}))
    star = sensed_features(Observation(**{**obs.__dict__, "target_pose": obs.target_pose - side}))
    np.testing.assert_allclose(port["target"], [1.0, 0.7], atol=1e-12)
    np.testing.assert_allclose(star["target"], [1.0, 0.7], atol=1e-12)
    no = sensed_features(Observation(**{**obs.__dict__, "target_pose": None, "joint_positions": np.zeros(4)}))
    assert np.all(np.isnan(no["target"])) and "jaw" not in no
    # the object's size: the detection's own, the fused one when given, NaN without a detection
    assert np.all(np.isnan(f["extent"]))  # the robot reported none
    det = Detection(0.0, obs.target_pose, np.array([0.09, 0.18]))
    seen = Observation(**{**obs.__dict__, "detections": (det,)})
    assert sensed_features(seen)["extent"].tolist() == [0.09, 0.18]
    assert sensed_features(seen, extent=np.array([0.1, 0.2]))["extent"].tolist() == [0.1, 0.2]
    gone = Observation(**{**seen.__dict__, "target_pose": None})
    assert np.all(np.isnan(sensed_features(gone)["extent"]))


# --------------------------------------------------------------------------- the executor
def test_inferred_context_drives_the_chain(memory):
    robot, ex, res = _run(memory, lambda t: LEVEL["stone"])
    assert res.completed and robot.held
    assert ex.context_mode == "inferred"
    assert [tuple(a["requested"]) for a in res.answers] == [
        ("pick-up", "stone", "top", p) for p in ("approach", "reach", "manipulation")
    ]
    for a in res.answers:
        assert a["context"] == "inferred" and a["trigger"] == "phase"
        assert a["posterior"]["object"]["stone"] > 0.9 and a["posterior"]["grasp_decision"]["top"] > 0.8
    ctx = res.log.outcome["context"]
    assert ctx["object"] == "stone" and ctx["grasp"] == "top" and ctx["object_at_reach"] == "stone"
    assert ctx["reprobes"] == 0
    ev = [e for e in res.log.events if e["event"] == "context"]
    assert len(ev) == 1 and ev[0]["inferred"] == ["object", "grasp"]


def test_given_context_keeps_the_operators_labels(memory):
    robot = LaserRobot(lambda t: LEVEL["stone"])
    res = Executor(robot, memory, action="pick-up", object="box", grasp="top").run()
    assert res.completed
    assert all(a["requested"][1] == "box" and a["context"] == "given" for a in res.answers)
    assert res.log.outcome["context"]["mode"] == "given"


def test_a_swapped_object_is_noticed_and_the_memory_probed_again(memory):
    """The world shows a box until 1 s, a stone after: one re-probe, to the stone's leaf, with the
    shipped defaults (a static object model, ``object_change=0``, named the vessel here instead:
    the box's early frames and the stone's later ones pooled)."""
    assert ExecutorConfig().object_change > 0
    robot, ex, res = _run(memory, lambda t: LEVEL["box"] if t < 1.0 else LEVEL["stone"])
    assert res.completed
    triggered = [a for a in res.answers if a["trigger"] == "object"]
    assert triggered and triggered[0]["requested"][1] == "stone" and triggered[0]["key"][1] == "stone"
    assert ex.reprobes >= 1 and res.log.outcome["context"]["object_at_reach"] == "stone"
    assert any(e["event"] == "context change" for e in res.log.events)


def test_a_flicker_does_not_thrash_the_memory(memory):
    """A stone seen for 0.2 s (shorter than the dwell) changes nothing."""
    _, ex, res = _run(memory, lambda t: LEVEL["stone"] if 1.0 <= t < 1.2 else LEVEL["box"], reprobe_dwell=0.5)
    assert res.completed and ex.reprobes == 0
    assert all(a["requested"][1] == "box" for a in res.answers)


def test_ambiguous_context_holds_looks_and_aborts(memory):
    """A box and a stone seen in turns, tick by tick (a filter that lets the object change
    follows each frame): the object never holds for the dwell."""
    robot, ex, res = _run(
        memory, lambda t: LEVEL["box" if int(t / 0.1 + 0.5) % 2 else "stone"], look_time=2.0, object_change=1e-3
    )
    assert not res.completed and res.reason.startswith("ambiguous context: object")
    assert "look_time" in res.reason and ex.looks == 1
    assert res.answers == []  # nothing was probed on a context it was not sure of
    assert all(np.allclose(c, 0.0) for _, c in robot.commands), "it held station while looking"


def test_no_network_means_no_inferred_context(memory):
    _, _, res = _run(memory, lambda t: LEVEL["box"], use_network=False, look_time=0.5)
    assert not res.completed and "no interpretation network" in res.reason


def test_context_config_validation():
    for kw, match in (
        ({"object_confidence": 1.5}, "object_confidence must be a probability"),
        ({"reprobe_margin": 1.0}, "reprobe_margin must be in"),
        ({"look_time": 0.0}, "look_time"),
    ):
        with pytest.raises(ValidationError, match=match):
            ExecutorConfig(**kw).check()


def test_probe_network_is_the_pick_family(memory):
    net = MemoryProbe(memory).network_for("pick-up")
    # the valve is the valve family's; the vessel no family shows, so the robot could name it
    assert net is not None and set(net.states_["object"]) == {"box", "stone", "vessel"}


def test_the_replay_shows_the_inferred_context_and_every_answer(memory):
    from cogskills.reports import run_markdown, run_summary

    _, _, res = _run(memory, lambda t: LEVEL["box"] if t < 1.0 else LEVEL["stone"])
    s = run_summary(res.log)
    assert s["context"]["mode"] == "inferred" and s["context"]["object_at_reach"] == "stone"
    assert len(s["memory"]) == len(res.answers)
    assert [m["trigger"] for m in s["memory"]] == [a["trigger"] for a in res.answers]
    assert all("object" in m["posterior"] for m in s["memory"])
    md = run_markdown(s)
    assert "Context inferred: object stone, grasp top (p = " in md
    assert "| trigger | p(object) |" in md and "| object |" in md


@pytest.fixture(scope="module")
def push_memory(tmp_path_factory):
    """The synthetic memory plus box pushes (grasp front): the pick family shows the top and the
    front grasps, and a push is only ever made front."""
    import trainers
    from cogskills.memory import SkillMemory
    from cogskills.testing import demo_set, pick_demo

    rng = np.random.default_rng(5)
    demos = demo_set(0) + [pick_demo(rng, obj="box", grasp="front", action="push") for _ in range(4)]
    url = f"sqlite:///{tmp_path_factory.mktemp('push') / 'm.db'}"
    with SkillMemory(url) as m:
        m.register(demos)
        trainers.train(m, n_gaussians=10)
    with SkillMemory(url, create=False) as m:
        yield m


def test_only_grasps_the_memory_has_a_skill_for_compete(push_memory):
    """A vessel to push, never shown: the network's P(G | push, vessel) keeps a quarter on the top
    grasp (no push was ever made top, so the vessel's pseudo count is not diluted there), below
    the gate's grasp_confidence; the memory has no top push, so the decision is front, answered
    by the box push's leaf."""
    cfg = ExecutorConfig()
    net = MemoryProbe(push_memory).network_for("push")
    prior = net.query({"action": "push", "object": "vessel"}).posteriors["grasp"]
    assert prior["top"] > 0.2 and prior["front"] < cfg.grasp_confidence  # the network alone: held
    robot = LaserRobot(lambda t: LEVEL["vessel"])
    # the object given (the synthetic laser has no push of a stone or a vessel to tell them by),
    # the grasp left to the robot
    ex = Executor(robot, push_memory, action="push", object="vessel", config=cfg)
    res = ex.run(max_time=4.0)
    assert ex.grasp_posterior["front"] == 1.0 and ex.grasp_posterior["top"] == 0.0
    first = res.answers[0]
    assert first["requested"][:3] == ["push", "vessel", "front"]
    assert first["key"][:3] == ["push", "box", "front"] and first["fallback"]


def _revising_skill(config, revise_to):
    """The pick skill, deciding its own context (a box's top grasp, as an open scene's survey
    would) and revising the grasp to ``revise_to`` once, 0.5 s into the approach."""
    from cogskills.execution import skill_for

    base = type(skill_for("pick-up", config))

    class Revising(base):
        revised = False

        def decide_context(self, ctx):
            return "box", ctx.task.grasp or "top", {"top": 0.7, "lateral": 0.3}

        def command(self, phase, ctx, tp):
            cmd = super().command(phase, ctx, tp)
            if phase == "approach" and tp >= 0.5 and not self.revised:
                self.revised = True
                return dataclasses.replace(cmd, regrasp=revise_to)
            return cmd

    return Revising(config)


def test_a_grasp_the_skill_revises_becomes_the_tasks_and_the_memory_is_probed_for_it(memory):
    cfg = ExecutorConfig()
    robot = LaserRobot(lambda t: LEVEL["box"])
    ex = Executor(robot, memory, action="pick-up", config=cfg, skill=_revising_skill(cfg, "lateral"))
    res = ex.run()
    assert res.completed, res.reason
    change = [e for e in res.log.events if e["event"] == "context change"]
    assert len(change) == 1 and change[0]["changed"] == ["grasp"] and change[0]["phase"] == "approach"
    assert change[0]["old"][2] == "top" and change[0]["new"][2] == "lateral"
    assert ex.reprobes == 1 and res.log.outcome["context"]["reprobes"] == 1
    revised = [a for a in res.answers if a["trigger"] == "grasp"]
    assert len(revised) == 1 and tuple(revised[0]["requested"]) == ("pick-up", "box", "lateral", "approach")
    # the reach and the manipulation ask for the revised cell
    assert [tuple(a["requested"])[2:] for a in res.answers if a["trigger"] == "phase"][1:] == [
        ("lateral", "reach"),
        ("lateral", "manipulation"),
    ]


def test_a_grasp_revised_against_the_operators_grasp_stops_the_run(memory):
    cfg = ExecutorConfig()
    robot = LaserRobot(lambda t: LEVEL["box"])
    ex = Executor(robot, memory, action="pick-up", grasp="top", config=cfg, skill=_revising_skill(cfg, "lateral"))
    res = ex.run()
    assert not res.completed and "against a given grasp" in res.reason
    assert not [e for e in res.log.events if e["event"] == "context change"]
    assert ex.task.grasp == "top" and ex.reprobes == 0
