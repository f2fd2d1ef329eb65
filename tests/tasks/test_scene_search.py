"""The survey's search: a goal the first look cannot see is found by turning and moving the
cameras (a kinematic vehicle, a field-of-view detector; no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cogskills.data import Context
from cogskills.execution import Detection, ExecutorConfig, Observation
from cogskills.execution._common import SafetyAbort
from cogskills.execution._log import RunLog
from cogskills.execution._skill import SkillContext
from cogskills.execution._target import TargetFilter
from cogskills.geometry import rot_z, wrap_angle
from cogskills.tasks.scene import ExtentClassifier, SceneConfig, SceneRobot, SceneRuntime, SceneSkill
from cogskills.tasks.scene._search import (
    SceneSearch,
    SeenTrack,
    around_waypoints,
    occluders,
    orbit_waypoints,
    sweep_waypoints,
    view_clear,
)
from cogskills.validation import ValidationError

BOX = np.array([0.08, 0.16])
WALL = np.array([0.6, 1.1])


def _classifier() -> ExtentClassifier:
    return ExtentClassifier({"box": tuple(np.log(BOX))}, {"box": (0.1, 0.1)})


class _Vehicle:
    """A kinematic vehicle (x, y, z, yaw) integrating its body-velocity set-point, with a camera
    that sees the bodies (position, extent and optionally heading) within +-0.8 rad of its
    heading and 4 m, unless a wall's segment is in the way (``walls``: ((x0, y0), (x1, y1)) each)."""

    def __init__(self, pose4, bodies, walls=()):
        self.p = np.asarray(pose4, float)
        self.bodies = [
            (np.asarray(b[0], float), np.asarray(b[1], float), float(b[2]) if len(b) > 2 else 0.0) for b in bodies
        ]
        self.walls = [tuple(np.asarray(w, float) for w in ab) for ab in walls]
        self.v = np.zeros(4)
        self.t = 0.0
        self.sent: list[np.ndarray] = []

    def _hidden(self, q):
        a = self.p[:2]
        for w0, w1 in self.walls:
            d1, d2 = q - a, w1 - w0
            den = d1[0] * d2[1] - d1[1] * d2[0]
            if abs(den) < 1e-12:
                continue
            r = w0 - a
            s = (r[0] * d2[1] - r[1] * d2[0]) / den
            u = (r[0] * d1[1] - r[1] * d1[0]) / den
            if 0.0 < s < 0.95 and 0.0 <= u <= 1.0:
                return True
        return False

    def _obs(self):
        dets = []
        for pos, ext, yaw in self.bodies:
            rel = pos[:2] - self.p[:2]
            bearing = abs(float(wrap_angle(math.atan2(rel[1], rel[0]) - self.p[3])))
            if bearing <= 0.8 and np.linalg.norm(rel) <= 4.0 and not self._hidden(pos[:2]):
                dets.append(Detection(self.t, np.r_[pos, 0.0, 0.0, yaw], ext))
        pose = np.array([self.p[0], self.p[1], self.p[2], 0.0, 0.0, self.p[3]])
        ee = pose.copy()
        z = np.zeros(6)
        return Observation(self.t, pose, z, np.zeros(4), np.zeros(4), ee, z, detections=tuple(dets))

    def sense(self):
        return self._obs()

    def reset(self, seed=None):
        return self._obs()

    def advance(self, dt):
        v = self.v
        self.p[:2] += rot_z(float(self.p[3]))[:2, :2] @ v[:2] * dt
        self.p[2] += v[2] * dt
        self.p[3] = float(wrap_angle(self.p[3] + v[3] * dt))
        self.t += dt
        return self._obs()

    def command_vehicle(self, v):
        self.v = np.asarray(v, float)
        self.sent.append(self.v.copy())

    def command_end_effector(self, v):
        pass


def _look(vehicle, cfg: SceneConfig, limit: float = 120.0):
    """The executor's start gate, as it looks: the skill's survey asked, its gate set-point sent
    each tick; returns (the goal track or None, the skill, the time)."""
    rt = SceneRuntime("box", _classifier().posterior, cfg)
    view = SceneRobot(vehicle, rt)
    ecfg = ExecutorConfig(dt=0.1, use_network=False)
    skill = SceneSkill(ecfg, rt, models=None)  # the survey reads no model
    obs = view.sense()
    ctx = SkillContext(obs, Context("pick-up", "box", "", "approach"), TargetFilter(), RunLog(), lambda: False)
    while obs.time < limit:
        ctx.obs = obs
        track = skill._survey(ctx)
        if track is not None:
            return track, skill, obs.time
        skill._search_tick(ctx)
        v = skill.gate_velocity(ctx)  # the executor's set-point while its gate looks
        view.command_vehicle(np.zeros(4) if v is None else v)
        obs = view.advance(ecfg.dt)
    return None, skill, obs.time


def test_the_vehicle_turns_toward_a_goal_out_of_view_and_finds_it():
    # the box lies 1.2 rad to the left of the heading: outside the +-0.8 rad view; nothing else in view
    goal = np.array([2.0 * math.cos(1.2), 2.0 * math.sin(1.2), -1.0])
    veh = _Vehicle((0.0, 0.0, 0.0, 0.0), [(goal, BOX)])
    track, skill, t = _look(veh, SceneConfig())
    yaws = [float(v[3]) for v in veh.sent]
    assert max(yaws) > 0.05, "the vehicle never turned toward the goal's side"
    assert track is not None, "the search never found the goal"
    assert np.linalg.norm(track.pos[:2] - goal[:2]) < 0.1
    assert t < SceneConfig().gate_time
    assert skill.search.visited == [] or skill.search.visited[0]["label"].startswith("sweep")


def test_without_a_search_the_same_goal_stays_unseen():
    goal = np.array([2.0 * math.cos(1.2), 2.0 * math.sin(1.2), -1.0])
    veh = _Vehicle((0.0, 0.0, 0.0, 0.0), [(goal, BOX)])
    rt = SceneRuntime("box", _classifier().posterior, SceneConfig())
    view = SceneRobot(veh, rt)
    for _ in range(200):  # 20 s of holding: the search's set-point never sent
        view.command_vehicle(np.zeros(4))
        view.advance(0.1)
    assert rt.select() is None and not np.any(veh.sent)


def test_a_goal_behind_a_wall_is_found_by_orbiting_the_wall():
    # the wall crosses the line of sight 1.5 m ahead; the box lies 0.3 m behind it
    wall_c = np.array([1.5, 0.0, -1.0])
    goal = np.array([1.8, 0.0, -1.0])
    veh = _Vehicle(
        (0.0, 0.0, 0.0, 0.0), [(wall_c, WALL, math.pi / 2), (goal, BOX)], walls=[((1.5, -0.55), (1.5, 0.55))]
    )
    track, skill, t = _look(veh, SceneConfig())
    assert track is not None, "the search never looked behind the wall"
    assert np.linalg.norm(track.pos[:2] - goal[:2]) < 0.1
    assert skill.search.visited == [] or skill.search.visited[0]["label"].startswith("around")
    assert np.linalg.norm(veh.p[:2]) > 0.5, "the vehicle found it without moving"


def test_a_goal_behind_a_farther_wall_is_found_past_a_small_body_nearer():
    # a stone (too small to hide a box) lies nearer ahead; the wall 2.2 m ahead, across the view,
    # hides the box 0.4 m behind its middle: the search looks behind the wall, not the stone
    stone = np.array([1.2, -0.3, -1.0])
    wall_c = np.array([2.2, 0.4, -1.0])
    goal = np.array([2.6, 0.4, -1.0])
    bodies = [(stone, np.array([0.03, 0.07])), (wall_c, np.array([0.6, 1.2]), math.pi / 2), (goal, BOX)]
    veh = _Vehicle((0.0, 0.0, 0.0, 0.0), bodies, walls=[((2.2, -0.2), (2.2, 1.0))])
    track, skill, t = _look(veh, SceneConfig())
    assert track is not None, "the search never looked behind the wall"
    assert np.linalg.norm(track.pos[:2] - goal[:2]) < 0.1
    assert t < 4.0 + 40.0, "the goal was found late: a way-point about the stone came first"


def test_a_goal_nowhere_ends_the_search_with_a_reason():
    veh = _Vehicle((0.0, 0.0, 0.0, 0.0), [(np.array([2.0, 0.0, -1.0]), WALL)])
    cfg = SceneConfig(search_time=20.0, search_leg_time=8.0)
    with pytest.raises(SafetyAbort, match="goal not found"):
        _look(veh, cfg)


def test_the_orbit_turns_about_the_track_and_faces_it_the_clearer_side_first():
    pose = np.array([0.0, 0.0, -0.5, 0.0])
    centre = np.array([2.0, 0.0])
    wps = orbit_waypoints(pose, centre, [np.array([1.0, 1.2])], 1.0, 1.6)
    assert [w.label for w in wps] == ["orbit right", "orbit back", "orbit left"]  # a track on the left way
    for w in (wps[0], wps[2]):
        p = np.asarray(w.pose)
        assert np.linalg.norm(p[:2] - centre) == pytest.approx(2.0)
        assert abs(wrap_angle(math.atan2(*(centre - p[:2])[::-1]) - p[3])) < 1e-9  # facing the track
        assert p[2] == -0.5
    sweep = sweep_waypoints(pose, 0.8)
    assert [w.pose[3] for w in sweep] == pytest.approx([0.8, -0.8, 0.0])


def _seg_dist(p, a, b):
    d = b - a
    s = min(1.0, max(0.0, float((p - a) @ d) / float(d @ d)))
    return float(np.linalg.norm(p - (a + s * d)))


def test_the_vantages_look_past_the_walls_ends_at_the_point_behind_it():
    # a 1.2 m wall 2 m ahead, turned 0.5 rad off the line of sight's normal
    cfg = SceneConfig()
    pose = np.array([0.0, 0.0, -0.5, 0.0])
    wall = SeenTrack((2.0, 0.0, -1.0), math.pi / 2 + 0.5, (0.6, 1.2))
    wps = around_waypoints(pose, wall, [], cfg)
    looks = [w for w in wps if w.look]
    assert sorted(w.label for w in looks) == ["around left", "around right"]
    axis = np.array([math.cos(wall.yaw), math.sin(wall.yaw)])
    normal = np.array([-axis[1], axis[0]])
    normal = normal if normal[0] > 0 else -normal  # away from the vehicle
    q = wall.xy + cfg.search_behind * normal
    ends = [wall.xy + 0.6 * axis, wall.xy - 0.6 * axis]
    for w in looks:
        v = np.asarray(w.pose[:2])
        assert np.linalg.norm(v - q) == pytest.approx(cfg.search_standoff)
        assert abs(wrap_angle(math.atan2(*(q - v)[::-1]) - w.pose[3])) < 1e-9  # facing the hidden point
        assert w.pose[2] == -0.5
        # the line of sight clears the nearer end by the margin and never crosses the wall
        assert min(_seg_dist(e, v, q) for e in ends) >= cfg.search_margin - 1e-9
        assert _seg_dist(q, *ends) > 0.3
    # the two ends are taken one each: the vantages lie on both sides of the line of sight
    assert looks[0].pose[1] * looks[1].pose[1] < 0
    # the nearer vantage first; the way between passes in front of the wall (not across it)
    d = [np.linalg.norm(np.asarray(w.pose[:2])) for w in looks]
    assert d[0] <= d[1]
    passing = [w for w in wps if not w.look]
    assert len(passing) == 1 and passing[0].pose[0] < wall.pos[0] - 1.0


def test_a_vantage_blocked_by_another_track_is_turned_farther():
    cfg = SceneConfig()
    pose = np.array([0.0, 0.0, -0.5, 0.0])
    wall = SeenTrack((2.0, 0.0, -1.0), math.pi / 2, (0.6, 1.2))
    free = {w.label: np.asarray(w.pose[:2]) for w in around_waypoints(pose, wall, [], cfg) if w.look}
    rock = SeenTrack((float(free["around left"][0]), float(free["around left"][1]), -1.0), 0.0, (0.3, 0.4))
    moved = {w.label: np.asarray(w.pose[:2]) for w in around_waypoints(pose, wall, [rock], cfg) if w.look}
    assert np.linalg.norm(moved["around left"] - rock.xy) >= cfg.search_clearance
    assert np.linalg.norm(moved["around right"] - free["around right"]) < 1e-9


def test_only_bodies_that_can_hide_one_are_occluders_the_nearer_wider_first():
    pose = np.zeros(4)
    stone = SeenTrack((1.0, 0.0, 0.0), 0.0, (0.03, 0.07))
    near_wall = SeenTrack((1.5, 0.3, 0.0), math.pi / 2, (0.6, 1.0))
    far_wall = SeenTrack((3.0, -0.5, 0.0), math.pi / 2, (0.6, 1.0))
    behind = SeenTrack((-2.0, 0.0, 0.0), math.pi / 2, (0.6, 1.0))
    got = occluders(pose, [stone, far_wall, behind, near_wall], 1.6, 4.0)
    assert got == [near_wall, far_wall]
    assert SeenTrack.of(np.array([1.0, 2.0])).extent is None and not SeenTrack.of(np.array([1.0, 2.0])).hides


def test_a_body_glimpsed_past_a_walls_end_is_not_in_clear_view():
    here = np.array([0.0, 0.0, 0.0, 0.0])
    wall = SeenTrack((2.0, 0.0, -1.0), math.pi / 2, (0.6, 1.2))  # x = 2, y from -0.6 to 0.6
    box = (0.08, 0.16)
    grazing = SeenTrack((3.0, 0.95, -1.0), 0.0, box)  # its line of sight passes 0.05 m from the end
    past = SeenTrack((3.0, 1.6, -1.0), 0.0, box)
    before = SeenTrack((1.6, 0.0, -1.0), 0.0, box)  # in front of the wall, the wall behind it
    assert not view_clear(here, grazing, [wall, grazing])
    assert view_clear(here, past, [wall, past])
    assert view_clear(here, before, [wall, before])
    stone = SeenTrack((1.0, 0.0, -1.0), 0.0, (0.03, 0.07))  # too small to hide a box: no occluder
    assert view_clear(here, SeenTrack((3.0, 0.0, -1.0), 0.0, box), [stone])


class _Track:
    def __init__(self, tid, pos, ext):
        self.id, self.pos, self.yaw, self.extent = tid, np.asarray(pos, float), 0.0, np.asarray(ext, float)


def test_a_goal_found_while_searching_is_taken_after_a_clear_look_only():
    cfg = SceneConfig()
    s = SceneSearch(cfg)
    wall = _Track(1, (2.0, 0.0, -1.0), (0.6, 1.2))
    wall.yaw = math.pi / 2
    goal = _Track(2, (3.0, 0.95, -1.0), (0.08, 0.16))
    here = np.zeros(4)
    tracks = [wall, goal]
    s.start(0.0, here, tracks)
    assert not s.confirm(5.0, here, goal, tracks)  # glimpsed past the wall's end
    assert not s.confirm(9.0, here, goal, tracks)
    aside = np.array([0.0, 1.0, 0.0, 0.0])  # from 1 m to the left the view is clear
    assert not s.confirm(10.0, aside, goal, tracks)
    assert not s.confirm(10.0 + 0.5 * cfg.search_dwell, aside, goal, tracks)
    assert s.confirm(10.0 + cfg.search_dwell, aside, goal, tracks)
    assert not s.confirm(12.0, here, goal, tracks)  # the clear look must last on end
    assert not s.confirm(12.5, aside, goal, tracks)


def test_a_goal_track_out_of_sight_is_looked_at_from_the_standoff_once():
    cfg = SceneConfig()
    s = SceneSearch(cfg)
    here = np.array([0.5, 0.0, -0.4, 1.0])
    goal = _Track(2, (1.5, 0.0, -1.6), (0.18, 0.07))  # 1 m ahead, 1.2 m below: under the view
    rock = _Track(3, (0.0, 0.9, -1.5), (0.2, 0.3))
    s.start(0.0, here, [goal])
    nxt = s.plan[0]
    assert s.look_at(5.0, here, goal, [goal])
    wp = s.plan[s.k]
    assert wp.label == "look at goal" and s.plan[s.k + 1] is nxt  # ahead of the plan's next
    p = np.asarray(wp.pose)
    assert np.linalg.norm(p[:2] - goal.pos[:2]) == pytest.approx(cfg.search_standoff)
    assert p[:2] == pytest.approx([1.5 - cfg.search_standoff, 0.0])  # on its line to the vehicle
    assert p[3] == pytest.approx(0.0) and p[2] == pytest.approx(-0.4)  # facing it, the first look's height
    assert not s.look_at(6.0, here, goal, [goal])  # once per track
    assert s.target(6.0, here, [goal]) == pytest.approx(p)
    # a track where the hull would stand turns the spot about the goal, clear of it
    s2 = SceneSearch(cfg)
    s2.start(0.0, here, [goal, rock])
    assert s2.look_at(5.0, here, goal, [goal, rock])
    q = np.asarray(s2.plan[s2.k].pose)
    assert np.linalg.norm(q[:2] - goal.pos[:2]) == pytest.approx(cfg.search_standoff)
    assert np.linalg.norm(q[:2] - rock.pos[:2]) >= cfg.search_clearance
    assert abs(wrap_angle(math.atan2(goal.pos[1] - q[1], goal.pos[0] - q[0]) - q[3])) < 1e-9


class _Schedule:
    """A robot still at the origin whose camera reports the box at 2 m ahead at the times ``seen``
    says (a detection every 0.2 s captured then), and nothing else."""

    def __init__(self, seen):
        self.t, self.seen, self.sent = 0.0, seen, []

    def _obs(self):
        k = round(self.t / 0.1)
        dets = (
            (Detection(self.t, np.array([2.0, 0.0, -1.0, 0.0, 0.0, 0.0]), BOX),)
            if k % 2 == 0 and self.seen(self.t)
            else ()
        )
        z = np.zeros(6)
        return Observation(self.t, z, z, np.zeros(4), np.zeros(4), z, z, detections=dets)

    def sense(self):
        return self._obs()

    def reset(self, seed=None):
        return self._obs()

    def advance(self, dt):
        self.t += dt
        return self._obs()

    def command_vehicle(self, v):
        self.sent.append(np.asarray(v, float))

    def command_end_effector(self, v):
        pass


def test_a_goal_track_is_taken_only_while_in_sight_and_looked_at_when_out_of_it():
    # the box is seen for 1 s, then out of the cameras' sight until 9 s, its track kept: the
    # survey's lock waits and the search plans a look at it; seen again, it is taken
    robot = _Schedule(lambda t: t < 1.0 or t >= 9.0)
    cfg = SceneConfig()
    rt = SceneRuntime("box", _classifier().posterior, cfg)
    view = SceneRobot(robot, rt)
    ecfg = ExecutorConfig(dt=0.1, use_network=False)
    skill = SceneSkill(ecfg, rt, models=None)
    obs = view.sense()
    log = RunLog()
    ctx = SkillContext(obs, Context("pick-up", "box", "", "approach"), TargetFilter(), log, lambda: False)
    taken = None
    while obs.time < 15.0 and taken is None:
        ctx.obs = obs
        taken = skill._survey(ctx)
        if taken is None:
            skill._search_tick(ctx)
            if 2.0 < obs.time < 9.0:
                assert rt.select() is not None  # the old rule would have taken it here, unseen
        view.command_vehicle(np.zeros(4))
        obs = view.advance(ecfg.dt)
    assert taken is not None and 9.0 + cfg.search_dwell - 0.05 <= ctx.obs.time < 11.0
    looks = [e for e in log.events if e["event"] == "scene look at goal"]
    assert len(looks) == 1 and looks[0]["waypoint"]["label"] == "look at goal"
    assert looks[0]["waypoint"]["pose"][:2] == pytest.approx([0.0, 0.0], abs=1e-9)  # 2 m back from it: here
    assert cfg.search_after <= looks[0]["t"] < 9.0


def test_the_search_starts_with_the_orbit_when_a_track_is_ahead():
    s = SceneSearch(SceneConfig())
    s.start(0.0, np.zeros(4), [np.array([2.0, 0.3, 0.0])])
    assert s.plan[0].label.startswith("orbit")
    s = SceneSearch(SceneConfig())
    s.start(0.0, np.zeros(4), [np.array([-2.0, 0.3, 0.0])])  # behind: not ahead
    assert s.plan[0].label.startswith("sweep")


def test_the_search_settings_are_validated():
    with pytest.raises(ValidationError, match="search_after"):
        SceneConfig(survey_time=5.0, search_after=3.0)
    with pytest.raises(ValidationError, match="search_time"):
        SceneConfig(search_time=0.0)
