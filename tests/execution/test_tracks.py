"""The open scene's multi-target tracker: assignment oracle, gate, M of N birth, death, features, selection."""

from __future__ import annotations

import copy
import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cogskills.execution import (
    Detection,
    MultiTargetTracker,
    Observation,
    TrackerConfig,
    TrackSelection,
    gated_assignment,
    select_track,
    track_evidence,
    track_features,
)
from cogskills.validation import ValidationError

#: the 0.999 quantile of chi-square with 4 degrees of freedom (tables)
CHI2_4_999 = 18.4668
#: a static world: the estimate of a still object is the mean of its detections
STATIC = TrackerConfig(process_std=0.0, yaw_rate_std=0.0)


def _det(stamp, x, y, z=-5.0, yaw=0.0, extent=None, cov=None, new=True):
    ext = None if extent is None else np.asarray(extent, float)
    return Detection(float(stamp), np.array([x, y, z, 0.0, 0.0, yaw]), ext, cov, new)


def _obs(t, dets=(), vehicle=None, laser=None):
    z = np.zeros(6)
    vp = z if vehicle is None else np.asarray(vehicle, float)
    return Observation(
        time=float(t),
        vehicle_pose=vp,
        vehicle_velocity=z,
        joint_positions=np.zeros(4),
        joint_velocities=np.zeros(4),
        ee_pose=z,
        wrench=z,
        laser=laser,
        detections=tuple(dets),
    )


def _scene(tracker, points, scans, t0=0.0, dt=0.2):
    """``scans`` noiseless scans of static ``points`` (x, y); returns the next time."""
    t = t0
    for _ in range(scans):
        tracker.update(_obs(t + 0.05, [_det(t, x, y) for x, y in points]))
        tracker._check()
        t += dt
    return t


# ------------------------------------------------------------ config
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("position_std", 0.0),
        ("yaw_std", -1.0),
        ("process_std", -0.1),
        ("yaw_rate_std", math.nan),
        ("gate_probability", 1.0),
        ("gate_probability", 0.0),
        ("confirm_hits", 0),
        ("confirm_hits", True),
        ("confirm_scans", 2),  # below confirm_hits 3
        ("max_unseen", 0.0),
        ("extent_window", 0),
    ],
)
def test_config_rejects_bad_fields_naming_them(field, value):
    with pytest.raises(ValidationError, match=field):
        TrackerConfig(**{field: value})


def test_gate_is_the_chi_square_quantile_of_four_dof():
    assert TrackerConfig().gate == pytest.approx(CHI2_4_999, abs=1e-3)
    assert TrackerConfig().merge_gate == pytest.approx(13.2767, abs=1e-3)
    assert TrackerConfig(gate_probability=0.99, merge_probability=0.9).gate == pytest.approx(13.2767, abs=1e-3)
    with pytest.raises(ValidationError, match="merge_probability"):
        TrackerConfig(gate_probability=0.99)  # the merge gate must lie inside the association gate


def test_measurement_covariance_takes_the_tracked_block_or_falls_back():
    cfg = TrackerConfig()
    cov = np.diag([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) * 1e-4
    assert np.allclose(cfg.measurement_cov(_det(0, 0, 0, cov=cov)), np.diag([1.0, 2.0, 3.0, 6.0]) * 1e-4)
    bad = -np.eye(6)  # not positive definite
    assert np.allclose(cfg.measurement_cov(_det(0, 0, 0, cov=bad)), np.diag([0.05**2] * 3 + [0.2**2]))


# ------------------------------------------------------------ the assignment
def _oracle(d2, gate):
    """Least cost over every assignment: rows to distinct columns among the m tracks and n
    'left over' slots (each slot costs the gate), pairs outside the gate forbidden."""
    n, m = d2.shape
    best, best_pairs = math.inf, None
    for perm in itertools.permutations(range(m + n), n):
        if any(j < m and d2[i, j] > gate for i, j in enumerate(perm)):
            continue
        cost = sum(d2[i, j] if j < m else gate for i, j in enumerate(perm))
        if cost < best - 1e-12:
            best, best_pairs = cost, sorted((i, j) for i, j in enumerate(perm) if j < m)
    return best_pairs, best


def test_assignment_matches_the_brute_force_oracle_on_small_cases():
    rng = np.random.default_rng(7)
    gate = 5.0
    for _ in range(150):
        n, m = int(rng.integers(1, 5)), int(rng.integers(0, 5))
        d2 = rng.uniform(0.0, 9.0, size=(n, m))  # about half the pairs gated out
        pairs = gated_assignment(d2, gate)
        want, cost = _oracle(d2, gate)
        got = sum(d2[i, j] for i, j in pairs) + gate * (n - len(pairs))
        assert got == pytest.approx(cost, abs=1e-9)
        assert sorted(pairs) == want
        assert all(d2[i, j] <= gate for i, j in pairs)


def test_assignment_takes_the_global_optimum_not_the_greedy_one():
    # greedy (row 0 takes its nearest column 0) costs 1 + 4.9 = 5.9; the optimum 2 + 2 = 4
    d2 = np.array([[1.0, 2.0], [2.0, 4.9]])
    assert sorted(gated_assignment(d2, gate=5.0)) == [(0, 1), (1, 0)]


@given(seed=st.integers(0, 999), data=st.data())
def test_permuting_the_detections_does_not_change_the_association(seed, data):
    rng = np.random.default_rng(seed)
    objects = rng.uniform(-1.0, 1.0, size=(6, 2))
    base = MultiTargetTracker()
    t = _scene(base, objects, 3)
    # the next scan: a noisy detection of some objects (gates may overlap) and clutter
    seen = objects[rng.random(6) < 0.8]
    pts = np.vstack([seen + rng.normal(0, 0.05, size=seen.shape), rng.uniform(-1.5, 1.5, size=(2, 2))])
    dets = [_det(t, x, y, extent=(0.1, 0.2)) for x, y in pts]
    perm = data.draw(st.permutations(range(len(dets))))
    a, b = copy.deepcopy(base), copy.deepcopy(base)
    a.update(_obs(t + 0.05, dets))
    b.update(_obs(t + 0.05, [dets[k] for k in perm]))
    assert b.assignment == tuple(a.assignment[k] for k in perm)
    assert [tr.id for tr in a.tracks] == [tr.id for tr in b.tracks]
    for ta, tb in zip(a.tracks, b.tracks):
        assert np.allclose(ta.state, tb.state) and np.allclose(ta.covariance, tb.covariance)


@given(seed=st.integers(0, 999), n_clutter=st.integers(1, 8))
def test_no_two_detections_of_one_observation_go_to_one_track(seed, n_clutter):
    rng = np.random.default_rng(seed)
    tracker = MultiTargetTracker()
    t = _scene(tracker, [(0.0, 0.0), (0.3, 0.0)], 3)
    # many detections inside both tracks' gates
    pts = rng.normal([0.15, 0.0], 0.08, size=(n_clutter + 2, 2))
    tracker.update(_obs(t + 0.05, [_det(t, x, y) for x, y in pts]))
    ids = [a for a in tracker.assignment]
    assert None not in ids  # each went to a track or started one
    assert len(set(ids)) == len(ids)
    hits = [tr.hits for tr in tracker.tracks[:2]]
    assert all(h <= 4 for h in hits)  # at most one new hit each
    tracker._check()


# ------------------------------------------------------------ the estimate
@given(
    seed=st.integers(0, 999),
    truth=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-8, -2), st.floats(-3.0, 3.0)),
)
def test_a_track_converges_to_a_static_truth(seed, truth):
    rng = np.random.default_rng(seed)
    # a gate of 1 - 1e-9: a true detection outside the 0.999 gate (one in a thousand) would
    # start a track of its own, which is the gate's test, not this one's
    cfg = TrackerConfig(process_std=0.0, yaw_std=0.05, yaw_rate_std=0.0, gate_probability=1 - 1e-9)
    tracker = MultiTargetTracker(cfg)
    x0, y0, z0, yaw0 = truth
    sd, n = 0.05, 100
    zs = []
    for k in range(n):
        e = rng.normal(0, sd, size=4)
        zs.append(np.array([x0, y0, z0, yaw0]) + e)
        d = zs[-1]
        tracker.update(_obs(0.2 * k + 0.1, [_det(0.2 * k, d[0], d[1], d[2], d[3])]))
    (tr,) = tracker.tracks
    assert tr.confirmed and tr.hits == n
    # with no process noise the Kalman estimate is the mean of the detections
    mean = np.mean(zs, axis=0)
    assert np.allclose(tr.pos, mean[:3], atol=1e-9)
    assert math.remainder(tr.yaw - mean[3], 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    err = np.abs(tr.state[:3] - np.array([x0, y0, z0]))
    assert np.all(err < 4.5 * sd / math.sqrt(n))
    assert np.allclose(np.sqrt(np.diag(tr.covariance)), sd / math.sqrt(n))


def test_yaw_is_fused_across_the_wrap():
    tracker = MultiTargetTracker(STATIC)
    for k, yaw in enumerate([math.pi - 0.02, -math.pi + 0.02] * 5):
        tracker.update(_obs(0.2 * k, [_det(0.2 * k, 1.0, 1.0, yaw=yaw)]))
    (tr,) = tracker.tracks
    assert abs(abs(tr.yaw) - math.pi) < 0.01


def test_the_covariance_grows_from_the_capture_time_not_the_observation_time():
    cfg = TrackerConfig(process_std=0.1)
    tracker = MultiTargetTracker(cfg)
    tracker.update(_obs(0.1, [_det(0.0, 0.0, 0.0)]))
    r = 0.05**2
    z = np.array([[0.2, 0.0, -5.0, 0.0]])
    R = np.array([np.diag([r] * 4)])
    # captured at 1.0 s (reported at 1.5 s): S_xx = P + q * 1.0 + R, P = R after one detection
    d2 = tracker.costs(z, R, np.array([1.0]))
    assert d2[0, 0] == pytest.approx(0.2**2 / (2 * r + 0.1**2 * 1.0))
    tracker.update(_obs(1.5, [_det(1.0, 0.2, 0.0)]))
    assert tracker.tracks[0].last_seen == 1.0


def test_repeated_future_and_broken_detections_are_not_used():
    tracker = MultiTargetTracker()
    dets = [
        _det(0.0, 0.0, 0.0, new=False),  # a repeat
        _det(0.5, 1.0, 0.0),  # captured after the observation
        Detection(0.0, np.array([np.nan, 0, 0, 0, 0, 0])),
        Detection(math.nan, np.zeros(6)),
        _det(0.0, 2.0, 0.0),
    ]
    tracker.update(_obs(0.1, dets))
    assert tracker.assignment == (None, None, None, None, 1)
    assert len(tracker.tracks) == 1


# ------------------------------------------------------------ the gate
def test_the_gate_admits_a_detection_just_inside_and_rejects_one_just_outside():
    # one detection each: S_xx = 2 r, so the gate's edge lies at sqrt(gate * 2 r) = 0.3039 m
    edge = math.sqrt(CHI2_4_999 * 2 * 0.05**2)
    for d, joins in ((edge - 0.005, True), (edge + 0.005, False)):
        tracker = MultiTargetTracker(STATIC)
        tracker.update(_obs(0.1, [_det(0.0, 0.0, 0.0)]))
        tracker.update(_obs(0.3, [_det(0.2, d, 0.0)]))
        assert (tracker.assignment == (1,)) is joins
        assert len(tracker.tracks) == (1 if joins else 2)


def test_a_far_outlier_is_gated_out_and_its_track_dies_unconfirmed():
    tracker = MultiTargetTracker()
    t = _scene(tracker, [(0.0, 0.0)], 4)
    before = tracker.tracks[0].state
    # the object missed, an outlier 1 m away instead
    tracker.update(_obs(t + 0.05, [_det(t, 1.0, 0.0)]))
    tracker._check()
    assert np.allclose(tracker.tracks[0].state, before)
    assert [tr.id for tr in tracker.tracks] == [1, 2] and not tracker.tracks[1].confirmed
    # scans without the outlier: 1 hit in its first 3 scans can still become 3 of 5; not in 4
    alive = []
    for _ in range(3):
        t += 0.2
        tracker.update(_obs(t + 0.05, [_det(t, 0.0, 0.0)]))
        tracker._check()
        alive.append(tracker.get(2) is not None)
    assert alive == [True, True, False]
    assert [tr.id for tr in tracker.tracks] == [1]


# ------------------------------------------------------------ birth and death
def test_a_track_is_confirmed_on_its_third_hit_in_five_scans():
    # object A every scan keeps the scans going; object B seen at scans 1, 3 and 5
    tracker = MultiTargetTracker()
    status = []
    for k in range(5):
        dets = [_det(0.2 * k, 0.0, 0.0)] + ([_det(0.2 * k, 2.0, 0.0)] if k % 2 == 0 else [])
        tracker.update(_obs(0.2 * k + 0.05, dets))
        tracker._check()
        b = tracker.get(2)
        status.append(None if b is None else b.status)
    assert status == ["tentative"] * 4 + ["confirmed"]
    assert tracker.get(1).confirmed


def test_a_tentative_track_dies_as_soon_as_it_cannot_reach_m_of_n():
    tracker = MultiTargetTracker()
    alive = []
    for k in range(5):  # B seen at scans 1 and 4 only: 2 hits after 4 scans, 3 of 5 still possible
        dets = [_det(0.2 * k, 0.0, 0.0)] + ([_det(0.2 * k, 2.0, 0.0)] if k in (0, 3) else [])
        tracker.update(_obs(0.2 * k + 0.05, dets))
        alive.append(tracker.get(2) is not None)
    assert alive == [True, True, True, True, False]


def test_a_confirmed_track_dies_after_max_unseen():
    cfg = TrackerConfig(max_unseen=1.0)
    tracker = MultiTargetTracker(cfg)
    t = _scene(tracker, [(0.0, 0.0)], 3)  # last hit captured at 0.4 s
    last = tracker.tracks[0].last_seen
    assert last == pytest.approx(0.4)
    tracker.update(_obs(last + 1.0, []))  # unseen for exactly max_unseen: kept
    assert [tr.id for tr in tracker.confirmed] == [1]
    tracker.update(_obs(last + 1.01, []))
    assert tracker.tracks == []
    assert t > last


def test_an_observation_without_detections_is_not_a_scan():
    tracker = MultiTargetTracker()
    tracker.update(_obs(0.05, [_det(0.0, 0.0, 0.0)]))
    for k in range(10):
        tracker.update(_obs(0.1 + 0.1 * k, []))  # the detector did not fire (within max_unseen)
    assert tracker.tracks[0].scans == 1


# ------------------------------------------------------------ extent
def test_the_extent_is_a_median_an_outlier_does_not_move():
    tracker = MultiTargetTracker(TrackerConfig(extent_window=5))
    sizes = [(0.20, 0.30), (0.21, 0.31), (0.90, 0.05), (0.19, 0.29), (0.20, 0.30), (0.22, 0.32), (0.20, 0.30)]
    for k, e in enumerate(sizes):
        tracker.update(_obs(0.2 * k + 0.05, [_det(0.2 * k, 0.0, 0.0, extent=e)]))
    tr = tracker.tracks[0]
    assert tr.n_extents == 5
    assert np.allclose(tr.extent, [0.20, 0.30])  # median of the newest five, the outlier among them


# ------------------------------------------------------------ stress
@pytest.mark.parametrize("seed", range(8))
def test_stress_invariants_hold_and_each_object_keeps_one_track(seed):
    rng = np.random.default_rng(100 + seed)
    n_obj = 6
    objects = rng.uniform(-3.0, 3.0, size=(n_obj, 3))
    objects[:, 2] = -5.0
    tracker = MultiTargetTracker()
    t = 0.0
    for _ in range(150):
        dets = []
        for o in objects:
            if rng.random() < 0.85:  # seen
                lag = rng.uniform(0.05, 0.3)
                sd = rng.uniform(0.02, 0.06)
                cov = np.diag([sd**2] * 3 + [0.1**2] * 2 + [0.05**2]) if rng.random() < 0.5 else None
                p = o + rng.normal(0, sd, 3)
                dets.append(_det(t - lag, p[0], p[1], p[2], rng.normal(0, 0.05), extent=(0.2, 0.3), cov=cov))
        for _ in range(rng.poisson(0.7)):  # clutter
            p = rng.uniform(-4, 4, 2)
            dets.append(_det(t - 0.1, p[0], p[1]))
        order = rng.permutation(len(dets))
        tracker.update(_obs(t, [dets[k] for k in order]))
        tracker._check()
        t += 0.2
    confirmed = tracker.confirmed
    for o in objects:
        near = [tr for tr in confirmed if np.linalg.norm(tr.pos - o) < 0.1]
        assert len(near) == 1, (o, confirmed)
    assert len(confirmed) == n_obj  # clutter never confirmed, no duplicate
    assert max(tr.id for tr in confirmed) < 200  # identities kept, not reborn every scan


def test_check_reports_a_broken_invariant():
    tracker = MultiTargetTracker()
    _scene(tracker, [(0.0, 0.0)], 3)
    tracker.tracks[0]._P[0, 1] = 1.0  # not symmetric
    with pytest.raises(ValidationError, match="symmetric"):
        tracker._check()


# ------------------------------------------------------------ features, evidence, selection
def _network():
    from cogskills.interpretation import InterpretationNetwork

    means = np.array([[0.20, 0.30], [0.06, 0.12], [0.25, 0.15]])
    return InterpretationNetwork.from_parameters(
        states={"action": ("pick",), "object": ("box", "stone", "vessel")},
        cpds={"action": ((), [1.0]), "object": (("action",), np.full((3, 1), 1 / 3))},
        likelihoods={
            "extent": (("object",), means, np.tile(np.eye(2) * 0.02**2, (3, 1, 1))),
            "load": (("action",), np.zeros((1, 1)), np.ones((1, 1, 1))),
        },
    )


def test_track_features_are_the_median_extent_the_seabed_height_and_the_scan_per_range():
    tracker = MultiTargetTracker()
    for k in range(3):
        tracker.update(_obs(0.2 * k, [_det(0.2 * k, 3.0, 4.0, -4.85, extent=(0.1 + 0.01 * k, 0.2))]))
    tr = tracker.tracks[0]
    laser = np.array([2.0, 4.0, 5.0])
    vehicle = np.array([0.0, 0.0, -4.85, 0, 0, 0])  # 5 m from the track
    f = track_features(tr, _obs(0.6, vehicle=vehicle, laser=laser), seabed_z=-5.0)
    assert np.allclose(f["extent"], [0.11, 0.2])
    assert np.allclose(f["seabed_height"], [0.15])
    assert np.allclose(f["laser_per_range"], [0.4, 0.8, 1.0])
    g = track_features(tr, _obs(0.6))
    assert set(g) == {"extent", "log_extent"}
    with pytest.raises(ValidationError, match="seabed_z"):
        track_features(tr, _obs(0.6), seabed_z=math.nan)


def test_a_track_without_measured_size_has_a_nan_extent_and_gives_no_evidence():
    tracker = MultiTargetTracker()
    tracker.update(_obs(0.0, [_det(0.0, 1.0, 0.0)]))
    tr = tracker.tracks[0]
    assert np.all(np.isnan(track_features(tr, _obs(0.0))["extent"]))
    assert track_evidence(tr, _network(), _obs(0.0), given={"action": "pick"}) == {"action": "pick"}


def test_the_goal_objects_track_is_selected_by_its_evidence():
    net = _network()
    tracker = MultiTargetTracker()
    sizes = {(0.0, 0.0): (0.06, 0.12), (1.0, 0.0): (0.21, 0.29), (2.0, 0.0): (0.25, 0.16)}  # stone, box, vessel
    for k in range(3):
        dets = [_det(0.2 * k, x, y, extent=e) for (x, y), e in sizes.items()]
        tracker.update(_obs(0.2 * k + 0.05, dets))
    obs = _obs(0.5)
    ev = track_evidence(tracker.tracks[1], net, obs, given={"action": "pick"})
    assert set(ev) == {"action", "extent"}  # "load" is not the object's evidence

    def posterior(tr):
        return net.query(track_evidence(tr, net, obs, given={"action": "pick"})).posteriors["object"]

    assert select_track(tracker.tracks, posterior, "box").pos[0] == pytest.approx(1.0)
    assert select_track(tracker.tracks, posterior, "stone").pos[0] == pytest.approx(0.0)
    assert select_track(tracker.tracks, posterior, "vessel").pos[0] == pytest.approx(2.0)


def test_selection_thresholds_margin_ties_and_tentative_tracks():
    tracker = MultiTargetTracker()
    _scene(tracker, [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)], 3)
    tracker.update(_obs(1.0, [_det(0.9, 5.0, 0.0)]))  # a tentative fourth track
    post = {
        1: {"box": 0.60, "stone": 0.35, "vessel": 0.05},
        2: {"box": 0.55, "stone": 0.05, "vessel": 0.40},
        3: {"box": 0.10, "stone": 0.85, "vessel": 0.05},
        4: {"box": 0.99, "stone": 0.01, "vessel": 0.0},
    }

    def fn(tr):
        return post[tr.id]

    assert select_track(tracker.tracks, fn, "box") is None  # below 0.9
    loose = TrackSelection(min_probability=0.5, margin=0.2)
    assert select_track(tracker.tracks, fn, "box", loose).id == 1  # 0.60 - 0.35 >= 0.2
    assert select_track(tracker.tracks, fn, "box", TrackSelection(min_probability=0.5, margin=0.3)) is None
    assert select_track(tracker.tracks, fn, "box", TrackSelection(confirmed_only=False)).id == 4
    post[2] = dict(post[1])  # a tie: the older track
    assert select_track(tracker.tracks, fn, "box", loose).id == 1
    with pytest.raises(ValidationError, match="margin"):
        TrackSelection(margin=1.0)
    with pytest.raises(ValidationError, match="min_probability"):
        TrackSelection(min_probability=0.0)


# ------------------------------------------------------------ merging
#: narrow gates, so that one object's detections split and merge within a few scans
NARROW = TrackerConfig(process_std=0.0, yaw_rate_std=0.0, gate_probability=0.5, merge_probability=0.4)


def test_two_tracks_of_one_object_are_merged_into_the_older_one():
    tracker = MultiTargetTracker(NARROW)
    r = 0.05**2
    xs = [0.0, 0.14, 0.08, 0.06]  # the second is gated out: 0.14^2 / (2 r) = 3.92 > 3.36
    assert xs[1] ** 2 / (2 * r) > NARROW.gate
    counts = []
    for k, x in enumerate(xs):
        tracker.update(_obs(0.2 * k + 0.05, [_det(0.2 * k, x, 0.0)]))
        tracker._check()
        counts.append(len(tracker.tracks))
    # the third and fourth go to the second track (nearer), which then agrees with the first
    assert counts == [1, 2, 2, 1]
    (tr,) = tracker.tracks
    assert tr.id == 1 and tr.hits == 4 and tracker.assignment == (1,)
    # disjoint detections of one still object: the merged estimate is the mean of all four
    assert tr.pos[0] == pytest.approx(np.mean(xs), abs=1e-12)
    assert np.allclose(np.diag(tr.covariance)[:3], r / 4)


def test_tracks_hit_in_one_scan_are_never_merged():
    tracker = MultiTargetTracker(NARROW)
    for k in range(8):  # two objects 10 cm apart, both seen every scan: 0.1^2 / (2 r) = 2 < merge gate
        tracker.update(_obs(0.2 * k + 0.05, [_det(0.2 * k, 0.0, 0.0), _det(0.2 * k, 0.1, 0.0)]))
        tracker._check()
        assert [tr.id for tr in tracker.tracks] == [1, 2]
    assert [tr.pos[0] for tr in tracker.tracks] == pytest.approx([0.0, 0.1])
