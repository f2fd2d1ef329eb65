"""The main job's open scenes and engines on its report: the JSON section, the page, the picture."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cogskills.execution import RunLog
from cogskills.validation import ValidationError
from missions.campaigns import resolve_scale, write_index
from missions.campaigns._scene_figure import plot_scene_run
from missions.campaigns._scene_stages import check_scene_scale, scene_section
from tests._loop import TINY


def _result(seed: int, action: str, obj: str, n: int, ok: bool, **kw: Any) -> dict[str, Any]:
    base = {
        "task": "scene",
        "action": action,
        "seed": seed,
        "world_seed": seed,
        "level": "none",
        "context": "inferred",
        "success": ok,
        "reason": "completed" if ok else "ambiguous context",
        "goal_object": obj,
        "objects": n,
        "wrong_object": None,
        "target_right": True if ok else None,
        "decided_grasp": "top" if ok else None,
        "teacher_grasp": "top",
        "fallback_used": False,
        "track_classes": [[obj, obj], ["obstacle", "box"]],
        "context_mode": "inferred",
    }
    return {**base, **kw}


RESULTS = [
    _result(600, "pick-up", "box", 1, True),
    _result(601, "pick-up", "box", 2, False),
    _result(602, "pick-up", "vessel", 3, True, decided_grasp="front", teacher_grasp="top"),
    _result(600, "push", "box", 1, True, wrong_object="stone"),
    _result(601, "push", "stone", 2, False, error="RuntimeError: x", success=False),
]


def _scene() -> dict[str, Any]:
    return {
        "results": RESULTS,
        "settings": {"demos": {"pick-up": 4, "push": 2}, "track_scenes": 2, "runs": {"pick-up": 3, "push": 2}},
        "demonstrations": {"pick-up": {"scenes": 4, "taught": 3, "successful": 3}},
        "seeds": {"demonstrations": [100, 101, 102, 103], "track_classifier": [200, 201], "runs": [600, 601, 602]},
        "timings_s": {"record": 1.0, "memory": 1.0, "runs": 1.0},
        "runs": [
            {"title": "pick-up box, 1 object, seed 600: success", "png": "scenes/a.png", "html": "replay/a.html"}
            | {"reason": "completed", "success": True}
        ],
    }


def test_the_scene_section_counts_every_rate_over_the_episodes_that_ran() -> None:
    sec = scene_section(_scene())
    assert sec is not None
    c, m = sec["counts"], sec["metrics"]
    assert m["n"] == 4 and m["errors"] == 1, "the error is counted apart"
    assert (c["success"]["successes"], c["success"]["trials"]) == (3, 4)
    assert c["success"]["ci95"][0] < 0.75 < c["success"]["ci95"][1]
    assert {k: (v["successes"], v["trials"]) for k, v in c["by_cell"].items()} == {
        "pick-up/box": (1, 2),
        "pick-up/vessel": (1, 1),
        "push/box": (1, 1),
    }
    assert {k: (v["successes"], v["trials"]) for k, v in c["by_objects"].items()} == {
        "1": (2, 2),
        "2": (0, 1),
        "3": (1, 1),
    }
    assert (c["target_right"]["successes"], c["target_right"]["trials"]) == (3, 3)
    assert (c["wrong_object"]["successes"], c["wrong_object"]["trials"]) == (1, 4)
    assert (c["grasp_agreement"]["successes"], c["grasp_agreement"]["trials"]) == (2, 3)
    assert m["decisions"] == {"top": {"front": 1, "none": 1, "top": 2}}
    assert m["confusion"]["obstacle"] == {"box": 4}
    json.dumps(sec, allow_nan=False)
    assert scene_section(None) is None


def test_the_page_shows_the_open_scenes_and_the_engines(tmp_path: Path) -> None:
    sec = scene_section(_scene())
    assert sec is not None
    summary = {
        "demonstrations": {"registered": 1},
        "training": {"models": 1},
        "episodes": 5,
        "errors": 1,
        "episodes_per_minute": 1.0,
        "valve": {"pdmp": {"none": 1.0}},
        "pick": {"cells": {"pick-up/box/top": 1.0}, "demonstrated": 1.0, "fallback": None},
        "precision": {"object": 0.95},
        "precision_per_frame": {"object": 0.95},
        "precision_filtered": {},
        "abort_reasons": {},
        "replays": [],
        "scene_metrics": sec.pop("metrics"),
        "scene": sec,
        "engines": [
            {"task": "valve", "engine": "mujoco", "learned_in": "pybullet", "what": "valve turn <b>", "ran": True}
            | {"success": True, "reason": "completed", "own_success": False, "log": "logs/v.json"},
            {"task": "pick", "engine": "mujoco", "learned_in": "pybullet", "what": "pick", "ran": False}
            | {"note": "no MuJoCo pick world"},
        ],
    }
    md, page = write_index(tmp_path, summary, [], [])
    html, text = page.read_text(), md.read_text()
    assert 'id="scenes"' in html and 'id="engines"' in html
    assert '75.0 % <span class="n">(3 / 4)</span>' in html, "the scenes' success with its counts"
    assert '50.0 % <span class="n">(1 / 2)</span>' in html and "95 % CI" in html
    assert "<td>pick-up/vessel</td>" in html and "<td>3 objects</td>" in html
    assert '<a href="replay/a.html"><img src="scenes/a.png"' in html, "each picture opens its replay"
    assert "<th>obstacle</th>" in html and "teacher \\ decided" in html
    assert "success (completed)" in html and "not run: no MuJoCo pick world" in html
    assert "failure on PyBullet" in html, "the same world on the engine the skills were learned in"
    assert "skills learned in PyBullet executed on MuJoCo" in html and "executed on MuJoCo." in text
    assert "valve turn &lt;b&gt;" in html, "labels are escaped"
    assert "## Open scenes" in text and "| pick-up/box | 50.0 % (1 / 2;" in text and "## Engines" in text
    assert "![pick-up box, 1 object, seed 600: success](scenes/a.png)" in text


def test_a_page_without_open_scenes_says_so(tmp_path: Path) -> None:
    summary = {
        "demonstrations": {"registered": 1},
        "training": {"models": 1},
        "episodes": 1,
        "errors": 0,
        "episodes_per_minute": 1.0,
        "valve": {},
        "pick": {"cells": {}, "demonstrated": None, "fallback": None},
        "precision": {},
        "precision_per_frame": {},
        "precision_filtered": {},
        "abort_reasons": {},
        "replays": [],
    }
    _, page = write_index(tmp_path, summary, [], [])
    html = page.read_text()
    assert html.count("Not run at this scale.") == 2


def test_the_scale_names_its_scenes_and_a_custom_one_may_leave_them_out() -> None:
    assert resolve_scale("quick")["scenes"]["runs"] and resolve_scale("full")["engines"] is True
    assert "scenes" not in resolve_scale(TINY)
    for bad, field in (
        ({"demos": {"pick-up": 0}, "track_scenes": 1, "runs": {"push": 1}}, "scale.scenes.demos.pick-up"),
        ({"demos": {"swim": 3}, "track_scenes": 1, "runs": {"push": 1}}, "scale.scenes.demos"),
        ({"demos": {"push": 3}, "track_scenes": 401, "runs": {"push": 1}}, "scale.scenes.track_scenes"),
        ({"demos": {"push": 3}, "track_scenes": 1, "runs": {"push": 401}}, "scale.scenes.runs.push"),
        ({"demos": {"push": 3}}, "scale.scenes"),
    ):
        with pytest.raises(ValidationError, match=field):
            check_scene_scale(bad)
    ok = check_scene_scale({"demos": {"push": 100}, "track_scenes": 400, "runs": {"push": 400}})
    assert ok is not None and ok["runs"] == {"push": 400}


def test_the_picture_draws_the_recorded_bodies_and_the_run(tmp_path: Path) -> None:
    log = RunLog({"action": "pick-up"})
    for k in range(40):
        log.tick(t=0.1 * k, phase=0, vehicle_pose=[0.05 * k, 0.02 * k, -1.0, 0.0, 0.0, 0.3])
    log.event(1.0, "scene survey", tracks=[{"id": 3, "pos": [2.0, 0.8, -2.0], "kind": "box"}], goal=3)
    log.event(1.2, "stance", stance=[1.6, 0.8, -1.2, 0.0])
    log.event(3.0, "acted track", track=3, pos=[2.0, 0.81, -2.0], locked=3)
    scene = {
        "schema": 1,
        "frame": "world",
        "shapes": [
            {"body": 1, "link": -1, "name": "box", "type": "box", "size": [0.3, 0.2, 0.2]}
            | {"color": [0.9, 0.5, 0.1, 1.0], "local": [0, 0, 0, 0, 0, 0, 1]},
            {"body": 2, "link": -1, "name": "rock", "type": "sphere", "size": [0.4, 0.4, 0.4]}
            | {"color": [0.4, 0.4, 0.4, 1.0], "local": [0, 0, 0, 0, 0, 0, 1]},
        ],
        "links": [
            {"body": 1, "link": -1, "pose": [2.0, 0.8, -2.1, 0, 0, 0, 1]},
            {"body": 2, "link": -1, "pose": [0.5, 1.5, -2.1, 0, 0, 0, 1]},
        ],
        "t": 0.0,
        "moves": [],
    }
    rec = tmp_path / "run.scene.json"
    rec.write_text(json.dumps(scene))
    with_bodies = plot_scene_run(log, rec, tmp_path / "a.png", title="run", goal_xy=(2.0, 0.8))
    without = plot_scene_run(log, None, tmp_path / "b.png", title="run")
    for p in (with_bodies, without):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    assert with_bodies.read_bytes() != without.read_bytes()
    from matplotlib.image import imread

    a, b = imread(with_bodies), imread(without)
    assert a.shape == b.shape and np.abs(a - b).sum() > 0
