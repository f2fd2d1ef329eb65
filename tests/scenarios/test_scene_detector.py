"""The open scene's detector casts every body's rays in one batch and reads static bodies once:
the same detections, bit for bit, as one ray batch per body with every pose read each capture."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios import _scene_detector as sd
from scenarios._detector import TargetDetector
from scenarios.expert_scene import teach_scene
from scenarios.iauv import IAUV
from scenarios.pick_scene import PickScene

pytest.importorskip("pybullet")


# ------------------------------------------------------------- the straightforward model
def _reference_capture(self, t, truth, estimate):
    """Body by body: its pose read from the simulator, its rays cast on their own."""
    n = 0
    for w, det in zip(self.bodies, self._detectors):
        if not det.due(t):
            continue
        pos, orn = self.pb.getBasePositionAndOrientation(w.body)
        rot = np.asarray(self.pb.getMatrixFromQuaternion(orn), float).reshape(3, 3)
        n += det.capture(t, truth, estimate, (np.asarray(pos, float), rot)) is not None
    return n


def _reference_line_of_sight(self, origin, pts):
    """One ray per sample point, each hit read on its own."""
    d = pts - origin
    dist = np.linalg.norm(d, axis=1)
    ends = origin + d * ((dist + 0.05) / np.maximum(dist, 1e-9))[:, None]
    hits = self.pb.rayTestBatch([origin.tolist()] * len(pts), ends.tolist())
    tol = 0.5 * self.size + 0.02
    n_seen = n_occ = 0
    seen = []
    for h, di in zip(hits, dist):
        if h[0] < 0:
            continue
        hit_d = h[2] * (di + 0.05)
        if h[0] == self.body:
            seen.append(np.asarray(h[3], float))
            if hit_d >= di - tol:
                n_seen += 1
        elif hit_d < di + 0.01:
            n_occ += 1
    visible = n_seen >= 1 and n_seen >= self.noise.min_visible * (n_seen + n_occ)
    if visible:
        self._hits.extend(seen)
    return visible


def _reference_fuse(self, t, seen, true_ext):
    ext = sd.visible_extent(np.array(self._hits).reshape(-1, 3))
    return TargetDetector._fuse(self, t, seen, true_ext if ext is None else np.maximum(ext, sd._MIN_EXTENT))


def _reference(monkeypatch):
    monkeypatch.setattr(sd.SceneDetector, "capture", _reference_capture)
    monkeypatch.setattr(sd._BodyDetector, "_line_of_sight", _reference_line_of_sight)
    monkeypatch.setattr(sd._BodyDetector, "_fuse", _reference_fuse)
    monkeypatch.setattr(sd._BodyDetector, "true_extent", TargetDetector.true_extent)


def _attempt(monkeypatch, seed, action):
    """Every detection the robot reads over the teacher's whole attempt, and the demonstration."""
    reads = []
    sense = IAUV.sense

    def recording(robot):
        obs = sense(robot)
        reads.append([(d.stamp, tuple(d.pose), tuple(d.extent), d.new) for d in obs.detections])
        return obs

    with monkeypatch.context() as m:
        m.setattr(IAUV, "sense", recording)
        with PickScene(seed, action=action) as scene:
            n_static = sum(d.static for d in scene.robot.scene_detector._detectors)
            demo = teach_scene(scene)
    assert demo is not None
    return reads, demo, n_static


@pytest.mark.parametrize(("seed", "action"), [(5, "pick-up")])  # three objects, four obstacles
def test_batched_rays_and_static_bodies_detect_as_body_by_body(monkeypatch, seed, action):
    fast, demo, n_static = _attempt(monkeypatch, seed, action)
    with monkeypatch.context() as m:
        _reference(m)
        slow, ref, _ = _attempt(m, seed, action)
    assert n_static >= 1  # the scene has obstacles, read once
    assert sum(len(r) for r in fast) > 100  # many detections over the attempt, several bodies at once
    assert max(len(r) for r in fast) >= 3
    assert fast == slow
    assert np.array_equal(demo.x, ref.x) and np.array_equal(demo.t, ref.t)
    for name, a in demo.features.items():
        assert np.array_equal(a, ref.features[name], equal_nan=True), name
    assert demo.meta == ref.meta


def test_a_body_captured_alone_casts_its_own_rays(monkeypatch):
    with PickScene(1, action="push") as scene:
        robot = scene.robot
        robot.advance(1.0)
        truth, est = robot._frames()

        def capture(body):
            det = sd._BodyDetector(robot.pb, robot.noise, np.random.default_rng(5), robot.cameras)
            det.watch(body)
            pos, rot, _ = det.target_pose()
            return det.capture(robot.time, truth, est, (pos, rot)), len(det._hits)

        # no batch handed in: each body casts its own rays
        alone = [capture(body) for body in robot.scene_detector.bodies]
        with monkeypatch.context() as m:
            m.setattr(sd._BodyDetector, "_line_of_sight", _reference_line_of_sight)
            m.setattr(sd._BodyDetector, "_fuse", _reference_fuse)
            ref = [capture(body) for body in robot.scene_detector.bodies]
    seen = [k for k, (cd, _) in enumerate(alone) if cd is not None]
    assert 1 <= len(seen) < len(alone)  # a body in sight, others not
    assert [k for k, (cd, _) in enumerate(ref) if cd is not None] == seen
    for k in seen:
        (a, n_runs), (b, n_points) = alone[k], ref[k]
        assert n_runs == 1 and n_points > 5  # one camera's run of surface points
        assert np.array_equal(a.pose, b.pose) and np.array_equal(a.extent, b.extent)
