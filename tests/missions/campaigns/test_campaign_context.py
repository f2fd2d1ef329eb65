"""Campaign specs and tables of the context modes: inferred (the default) and given (the ablation)."""

from __future__ import annotations

import pytest

from cogskills import ValidationError
from cogskills.reports import context_table
from missions.campaigns import CONTEXT_MODES, PICK_SWAPPED, episode_stem, pick_specs, valve_specs


def test_specs_default_to_the_inferred_context():
    assert CONTEXT_MODES == ("inferred", "given")
    assert {s["context"] for s in pick_specs([0], attempts=1)} == {"inferred"}
    assert {s["context"] for s in valve_specs([0], turns=1)} == {"inferred"}
    given = valve_specs([0], turns=1, context="given")
    assert {s["context"] for s in given} == {"given"}
    # same worlds either way
    assert [s["world_seed"] for s in given] == [s["world_seed"] for s in valve_specs([0], turns=1)]
    with pytest.raises(ValidationError, match="unknown context 'oracle'"):
        pick_specs([0], context="oracle")
    with pytest.raises(ValidationError, match="unknown context"):
        valve_specs([0], context="oracle")


def test_swapped_cells_hold_another_object_than_believed():
    specs = pick_specs([3], cells=[], attempts=2, swapped=PICK_SWAPPED)
    assert len(specs) == 2 * len(PICK_SWAPPED)
    for s in specs:
        assert s["swapped"] and s["believed_object"] != s["object"]
    seeds = [s["world_seed"] for s in specs]
    assert len(set(seeds)) == len(seeds)
    assert not set(seeds) & {s["world_seed"] for s in pick_specs([3], attempts=2)}
    stems = {episode_stem(s) for s in specs} | {episode_stem({**s, "context": "given"}) for s in specs}
    assert len(stems) == 4 * len(PICK_SWAPPED)
    with pytest.raises(ValidationError, match="believes the object it holds"):
        pick_specs([0], cells=[], swapped=[("pick-up", "box", "top", "box")])


def _ep(**kw):
    base = {"task": "pick", "action": "pick-up", "object": "box", "grasp": "top", "success": True}
    return {**base, **kw}


def test_context_table_counts_each_mode_over_its_own_episodes():
    pick = [
        _ep(inferred={"object": "box", "grasp": "top"}, object_right_at_reach=True, reprobes=1),
        _ep(success=False, inferred={"object": "stone", "grasp": "top"}, object_right_at_reach=False, reprobes=3),
        _ep(context="given"),
        _ep(context="given", success=False),
        _ep(context="given", success=False, error="boom"),  # left out
        _ep(swapped=True, inferred={"object": "box", "grasp": "lateral"}, object_right_at_reach=True),
        _ep(swapped=True, context="given", success=False),
        _ep(success=False, reason="ambiguous context: ..."),  # never reached the reach
    ]
    valve = [
        {"task": "valve", "strategy": "pdmp", "level": "none", "success": True, "reprobes": 0},
        {"task": "valve", "strategy": "pdmp", "level": "none", "success": False, "reprobes": 0},
        {"task": "valve", "strategy": "single", "level": "none", "success": False},  # not the p-DMP
        {"task": "valve", "strategy": "pdmp", "level": "high", "success": True, "context": "given"},
    ]
    t = context_table(pick, valve)
    assert t["pick_context"] == {"inferred": pytest.approx(1 / 3), "given": 0.5}
    assert t["swapped_object"] == {"inferred": 1.0, "given": 0.0}
    assert t["valve_context"] == {"inferred": {"none": 0.5}, "given": {"high": 1.0}}
    assert t["object_at_reach"] == pytest.approx(2 / 4)
    assert t["grasp_decisions"] == {"box": {"lateral": 1, "top": 1}, "stone": {"top": 1}}
    # every inferred-context episode that ran: four pick, three valve (both strategies)
    assert t["reprobes_per_episode"] == pytest.approx((1 + 3) / 7)
    empty = context_table([], [])
    assert empty["pick_context"] == {"inferred": None, "given": None} and empty["object_at_reach"] is None


def test_campaign_network_states_and_evidence_per_family():
    """An action or object only another family shows is left out, one no family shows stays;
    the grasps are those the family shows."""
    import dataclasses

    import numpy as np

    from cogskills.testing import demo_set
    from trainers import fit_networks
    from trainers._fit import family_evidence, family_states

    demos = demo_set(0, n=2)
    pick = [d for d in demos if d.action == "pick-up"]
    valve = [d for d in demos if d.action == "valve-turn"]
    st = family_states(pick, valve)
    assert st["action"] == ("pick-up", "push") and st["object"] == ("box", "stone", "vessel")
    assert st["grasp"] == ("top",)  # the grasps the family shows
    assert family_states(valve, pick)["object"] == ("vessel", "valve")  # box and stone are pick objects
    assert set(family_evidence(pick)) == {"theta", "laser", "distance", "current"}
    extra = [dataclasses.replace(d, features={**d.features, "jaw": np.zeros((d.n_samples, 1))}) for d in pick]
    assert family_evidence(extra)["jaw"] == ("object", "action", "phase")
    nets = {f.name: f.model for f in fit_networks(demos, list(range(len(demos))))}
    assert "valve" not in nets["network:pick-up"].states_["object"]
    assert "box" not in nets["network:valve-turn"].states_["object"]


def test_run_command_context_flag(tmp_path, capsys):
    """`cogskills run --context given` probes the memory with the operator's labels (this
    memory's toy 2-DoF skill then fails: an error, exit 1); the default infers them, and a
    memory without a network cannot: the robot looks, then aborts (its failure, exit 0)."""
    import json

    from cogskills.cli import main
    from tests.missions.campaigns.test_campaign_cli import ONE_VALVE_EPISODE, _fake_training

    url = _fake_training(tmp_path / "m.db")
    runs = {}
    for mode, code in (("given", 1), ("inferred", 0)):
        out = tmp_path / f"{mode}.json"
        assert main([*ONE_VALVE_EPISODE, "--db", url, "--context", mode, "--out", str(out)]) == code
        (ep,) = json.loads(out.read_text())["episodes"]
        runs[mode] = ep
    # the given context reached the memory's toy skill (it cannot drive 8 DoF: an error, not a look)
    assert runs["given"]["context"] == "given" and runs["given"]["error"]
    assert not runs["given"]["reason"].startswith("ambiguous context")
    inf = runs["inferred"]
    assert inf["context"] == "inferred" and inf["reason"].startswith("ambiguous context: no interpretation network")
    assert not inf["success"] and not inf.get("error") and inf["answers"] == []
    assert inf["inferred"]["mode"] == "inferred" and inf["inferred"]["looks"] == 1
    with pytest.raises(SystemExit) as exc:
        main([*ONE_VALVE_EPISODE, "--db", url, "--context", "oracle"])
    assert exc.value.code == 2
    capsys.readouterr()
