"""Labelled track recordings of the open scenes and the kind classifier fitted on them (dev seeds)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cogskills.execution import TRACK_KINDS, TrackClassifier, track_confusion
from cogskills.validation import ValidationError
from scenarios._scene_layout import draw_layout
from scenarios._scene_tracks import (
    HOVER_TIME,
    TrackRecording,
    fit_track_classifier,
    record_scene_tracks,
    record_tracks,
    track_predictions,
)

#: development scenes with every kind among them: 23 to fit on (the partly hidden views' share and
#: shrinkage are learned too: three scenes hold too few of them), two held out
FIT_SEEDS, HELD_OUT_SEEDS = tuple(s for s in range(10, 34) if s != 20), (20, 52)
#: seconds recorded per scene (the first 12 s of the teacher's flight: the test stays cheap)
DURATION = 12.0


@pytest.fixture(scope="module")
def recordings() -> tuple[TrackRecording, TrackRecording]:
    return record_tracks(FIT_SEEDS, duration=DURATION), record_tracks(HELD_OUT_SEEDS, duration=DURATION)


def test_each_row_is_a_confirmed_track_labelled_with_a_body_of_its_scene(recordings):
    fit, held = recordings
    rec = TrackRecording.concatenate([fit, held])
    assert len(rec) == len(fit) + len(held) > 1000
    assert rec.time.max() <= DURATION + 0.5
    assert set(rec.seed.tolist()) == {*FIT_SEEDS, *HELD_OUT_SEEDS}
    for seed in (*FIT_SEEDS, *HELD_OUT_SEEDS):
        lay = draw_layout(seed)
        kinds = {o.kind for o in lay.objects} | {ob.kind for ob in lay.obstacles}
        labels = {lab for lab, s in zip(rec.labels, rec.seed) if s == seed}
        assert labels <= kinds | {"none"}
        assert len(labels & kinds) >= (2 if seed in (14, 28, 44, *HELD_OUT_SEEDS) else 1)
    # the features are the track's own: the log of its median measured extent, from a few metres
    assert rec.features["extent"].shape == rec.features["log_extent"].shape == (len(rec), 2)
    assert np.allclose(np.exp(rec.features["log_extent"]), np.maximum(rec.features["extent"], 1e-3))
    assert np.all((rec.range > 1.0) & (rec.range < 5.0))  # the cameras see 4 m from their mounts
    assert np.all((rec.n_extents >= 1) & (rec.n_extents <= 15))
    for rows in rec.histories().values():
        assert np.all(np.diff(rec.time[rows]) > 0)
    assert rec.kinds.count("obstacle") == sum(v in ("rock", "wall") for v in rec.labels)


def test_a_scene_without_a_grasp_is_recorded_keeping_station_at_the_start():
    rec = record_scene_tracks(4)  # its rule admits no grasp
    assert len(rec) > 0
    assert rec.time.max() <= HOVER_TIME + 0.5
    assert {"box", "wall", "rock"} >= set(rec.labels) - {"none"}


def test_held_out_tracks_are_classified_by_kind(recordings):
    fit, held = recordings
    clf = fit_track_classifier(fit)
    assert isinstance(clf, TrackClassifier) and clf.labels_ == ("box", "stone", "vessel", "rock", "wall")
    assert clf.hidden == "fit" and np.all((clf.hidden_ > 0) & (clf.hidden_ < 0.5))
    plain = fit_track_classifier(fit, hidden=0.0)
    rows = held.select(np.array([v != "none" for v in held.labels]))
    for model in (clf, plain):
        true, pred = track_predictions(model, held)
        per_track = track_confusion(true, pred)
        assert sum(sum(r.values()) for r in per_track.counts.values()) == len(true) >= 8
        assert all(per_track.counts[k][k] >= 1 for k in model.kinds)  # every kind held out
        # measured, both models: 10 of 10 held-out tracks right (1 box, 1 stone, 2 vessels, 6 obstacles)
        assert per_track.accuracy >= 0.8
    # every tick's posterior of the track's features as they were then; measured recall per kind,
    # plain Gaussians: 1.000 each (227 box, 65 stone, 450 vessel, 810 obstacle ticks); with the
    # partly hidden views: box, obstacle 1.000, vessel 0.991, stone 0.877 (8 of its first ticks,
    # 3-4 extents of a side 0.13-0.14 m, longer than the fitted stones: taken for a partly hidden
    # rock until more views came; its fused history is a stone's, above)
    floor = {"plain": dict.fromkeys(TRACK_KINDS, 0.95), "hidden": {**dict.fromkeys(TRACK_KINDS, 0.95), "stone": 0.85}}
    for name, model in (("hidden", clf), ("plain", plain)):
        ll = model.kind_log_likelihoods(rows.matrix(model.features))
        per_tick = track_confusion(rows.kinds, [model.kinds[i] for i in np.argmax(ll, axis=1)])
        for kind in model.kinds:
            assert per_tick.recall[kind] >= floor[name][kind], (name, per_tick.markdown())
    back = TrackClassifier.from_json(json.loads(json.dumps(clf.to_json())))
    assert track_predictions(back, held) == track_predictions(clf, held)


def test_fit_track_classifier_validates_its_recording():
    empty = TrackRecording.concatenate([])
    with pytest.raises(ValidationError, match="seeds"):
        fit_track_classifier(empty)
    with pytest.raises(ValidationError, match="hover"):
        record_scene_tracks(4, hover=0.0)
    with pytest.raises(ValidationError, match="names"):
        empty.matrix(["seabed_height"])
