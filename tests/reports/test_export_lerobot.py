"""Demonstrations as LeRobot datasets (format v3.0), written and read back by the installed commands.

Two readers load the export.  LeRobot's own (``LeRobotDataset`` of the
``lerobot`` package, which needs torch; ``pip install
'cogskills[lerobot-reader]'``) loads it offline in
:func:`test_lerobot_loads_the_export` (skipped without it; CI installs it
in its last step).  Without torch, the other tests load the datasets the
way that reader does, with Hugging Face ``datasets``
(``Dataset.from_parquet`` over ``data/*/*.parquet`` with the features of
``meta/info.json``), and check every rule of the format that reader relies
on against LeRobot's definitions written out below (its
``DEFAULT_FEATURES``, path patterns and timestamp tolerance).  The oracle
of the round trip is the demonstrations themselves: equal content hashes
(labels and arrays), arrays compared exactly.
"""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("pyarrow", reason="the lerobot extra is not installed (pip install 'cogskills[lerobot]')")
# before huggingface_hub's first import (datasets imports it): LeRobot's reader must find every
# file in the export's folder; with the hub offline, a file it lacks fails at once, never a download
os.environ["HF_HUB_OFFLINE"] = "1"
datasets = pytest.importorskip("datasets", reason="the lerobot extra is not installed")

import pandas as pd  # noqa: E402  (after the skip: pandas comes with the extra's datasets too)
import pyarrow.parquet as pq  # noqa: E402

from cogskills import Demonstration, ValidationError  # noqa: E402
from cogskills.io import save_npz  # noqa: E402
from cogskills.memory import SkillMemory  # noqa: E402
from cogskills.reports import LEROBOT_VERSION, export_lerobot, read_lerobot, task_text  # noqa: E402
from cogskills.testing import pick_demo, valve_demo  # noqa: E402


def _cli_helpers() -> Any:
    """``tests/memory/_cli.py``, loaded by its path.

    LeRobot's dependency draccus installs a top-level ``tests`` package into
    site-packages, which wins over this folder's (a namespace package)
    wherever LeRobot is installed, so ``tests.memory`` is not importable there.
    """
    path = Path(__file__).resolve().parents[1] / "memory" / "_cli.py"
    spec = importlib.util.spec_from_file_location("_cogskills_test_cli", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_helpers = _cli_helpers()
cli, refused = _helpers.cli, _helpers.refused

# LeRobot 0.4.4's definitions (lerobot/datasets/utils.py, lerobot_dataset.py), written out as the oracle
LEROBOT_DEFAULT_FEATURES = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
LEROBOT_INFO_KEYS = {
    "codebase_version",
    "robot_type",
    "total_episodes",
    "total_frames",
    "total_tasks",
    "chunks_size",
    "data_files_size_in_mb",
    "video_files_size_in_mb",
    "fps",
    "splits",
    "data_path",
    "video_path",
    "features",
}
LEROBOT_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
LEROBOT_TOLERANCE_S = 1e-4
STATS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}


def hf_features(info: dict[str, Any]) -> Any:
    """LeRobot's ``get_hf_features_from_features`` for the dtypes and shapes a demonstration has."""
    out = {}
    for key, ft in info["features"].items():
        value = datasets.Value(ft["dtype"])
        out[key] = value if ft["shape"] == [1] else datasets.List(value, length=ft["shape"][0])
    return datasets.Features(out)


def load_like_lerobot(root: Path, cache: Path) -> Any:
    """The frames as LeRobot's ``load_nested_dataset`` loads them."""
    info = json.loads((root / "meta/info.json").read_text())
    paths = sorted((root / "data").glob("*/*.parquet"))
    return datasets.Dataset.from_parquet([str(p) for p in paths], features=hf_features(info), cache_dir=str(cache))


@pytest.fixture
def demos() -> list[Demonstration]:
    rng = np.random.default_rng(7)
    return [pick_demo(rng), valve_demo(rng, "high"), pick_demo(rng, obj="stone", grasp="lateral")]


def check_format(root: Path, demos: list[Demonstration], cache: Path) -> None:
    """Every rule of LeRobot's v3.0 layout a reader relies on, for ``root`` holding ``demos``."""
    info = json.loads((root / "meta/info.json").read_text())
    assert set(info) == LEROBOT_INFO_KEYS and info["codebase_version"] == "v3.0" == LEROBOT_VERSION
    assert info["data_path"] == LEROBOT_DATA_PATH and info["video_path"] is None
    assert (info["total_episodes"], info["total_frames"]) == (len(demos), sum(d.n_samples for d in demos))
    assert info["splits"] == {"train": f"0:{len(demos)}"} and info["fps"] == 20
    feats = info["features"]
    assert {k: feats[k] for k in LEROBOT_DEFAULT_FEATURES} == LEROBOT_DEFAULT_FEATURES
    assert not [k for k in feats if "/" in k]  # LeRobot refuses '/' in a feature's name
    d0 = demos[0]
    assert feats["observation.state"] == {"dtype": "float64", "shape": [d0.n_dofs], "names": list(d0.dof_names)}
    assert feats["observation.laser"]["shape"] == [d0.features["laser"].shape[1]]
    assert ("regime" in feats) == (d0.regime is not None)
    # the frames: HF datasets loads them with the features of info.json, as LeRobot does
    ds = load_like_lerobot(root, cache)
    frames = ds.to_pandas()
    assert ds.features == hf_features(info) and len(ds) == info["total_frames"]
    assert frames["index"].tolist() == list(range(len(ds)))
    tasks = pd.read_parquet(root / "meta/tasks.parquet")
    assert info["total_tasks"] == len(tasks) and tasks["task_index"].tolist() == list(range(len(tasks)))
    episodes = pd.read_parquet(sorted((root / "meta/episodes").glob("*/*.parquet"))[0])
    start = 0
    for e, demo in enumerate(demos):
        ep = frames[frames["episode_index"] == e]
        row = episodes.iloc[e]
        assert (row["episode_index"], row["length"]) == (e, demo.n_samples)
        assert (row["dataset_from_index"], row["dataset_to_index"]) == (start, start + demo.n_samples)
        assert (
            list(row["tasks"]) == [task_text(demo)]
            and tasks.loc[task_text(demo), "task_index"] == ep["task_index"].iloc[0]
        )
        assert ep["frame_index"].tolist() == list(range(demo.n_samples))
        ts = ep["timestamp"].to_numpy()
        assert ts.dtype == np.float32 and np.abs(ts - np.arange(len(ts)) / info["fps"]).max() <= LEROBOT_TOLERANCE_S
        np.testing.assert_array_equal(np.stack(ep["observation.state"].to_numpy()), demo.x)
        np.testing.assert_array_equal(np.stack(ep["action"].to_numpy()), np.vstack([demo.x[1:], demo.x[-1:]]))
        assert ep["phase"].tolist() == demo.phase.tolist()
        assert json.loads(ep["labels"].iloc[0])["content_hash"] == demo.content_hash()
        np.testing.assert_array_equal(row["stats/observation.state/max"], demo.x.max(axis=0))
        start += demo.n_samples
    stats = json.loads((root / "meta/stats.json").read_text())
    numeric = {k for k, ft in feats.items() if ft["dtype"] != "string"}
    assert set(stats) == numeric and all(set(stats[k]) == STATS for k in numeric)
    allx = np.vstack([d.x for d in demos])
    np.testing.assert_allclose(stats["observation.state"]["mean"], allx.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(stats["observation.state"]["std"], allx.std(axis=0), rtol=1e-9)
    assert stats["observation.state"]["min"] == allx.min(axis=0).tolist() and stats["index"]["count"] == [len(allx)]


def test_export_then_register_gives_the_same_demonstrations(tmp_path, demos):
    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as mem:
        mem.register(demos)
    out = tmp_path / "lerobot"
    p = cli("export", "--demos", url, "--format", "lerobot", str(out))
    assert p.returncode == 0, p.stderr
    assert p.stderr.splitlines()[-1] == f"wrote 2 LeRobot datasets to {out}"
    assert sorted(x.name for x in out.iterdir()) == ["pick-up", "valve-turn"]
    check_format(out / "pick-up", [demos[0], demos[2]], tmp_path / "cache")
    check_format(out / "valve-turn", [demos[1]], tmp_path / "cache")
    # the same with HF's generic loader: the Parquet files carry their features themselves
    loaded = datasets.load_dataset(
        "parquet", data_files=str(out / "valve-turn/data/*/*.parquet"), split="train", cache_dir=str(tmp_path / "c2")
    )
    assert loaded.features == hf_features(json.loads((out / "valve-turn/meta/info.json").read_text()))
    # the round trip: register both datasets into a new memory
    back_url = f"sqlite:///{tmp_path / 'back.db'}"
    p = cli("register", str(out / "pick-up"), str(out / "valve-turn"), "--db", back_url, "--json")
    assert p.returncode == 0, p.stderr
    assert len(json.loads(p.stdout)["new"]) == 3
    with SkillMemory(back_url, readonly=True, create=False) as mem:
        back = list(mem.iter_demonstrations())
    by_hash = {d.content_hash(): d for d in back}
    assert set(by_hash) == {d.content_hash() for d in demos}
    for demo in demos:
        got = by_hash[demo.content_hash()]
        np.testing.assert_array_equal(got.t, demo.t)
        np.testing.assert_array_equal(got.x, demo.x)
        assert (got.action, got.object, got.grasp, got.dof_names) == (
            demo.action,
            demo.object,
            demo.grasp,
            demo.dof_names,
        )
        assert got.angular.tolist() == demo.angular.tolist() and got.phase.tolist() == demo.phase.tolist()
        assert sorted(got.features) == sorted(demo.features)
        for k in demo.features:
            np.testing.assert_array_equal(got.features[k], demo.features[k])
        assert (got.regime is None) == (demo.regime is None)
        if demo.regime is not None:
            np.testing.assert_array_equal(got.regime, demo.regime)


def test_flags_map_the_labels_and_a_foreign_dataset_needs_them(tmp_path, demos):
    save_npz(tmp_path / "v.npz", demos[1])
    (res,) = export_lerobot(tmp_path / "v.npz", tmp_path / "out")
    assert (res.episodes, res.frames, res.fps, res.tasks) == (
        1,
        demos[1].n_samples,
        20,
        ("valve-turn the valve, front grasp",),
    )
    (renamed,) = read_lerobot(res.path, object="vessel", grasp="lateral")
    assert (renamed.action, renamed.object, renamed.grasp) == ("valve-turn", "vessel", "lateral")
    np.testing.assert_array_equal(renamed.x, demos[1].x)
    # a dataset without our columns (labels, time, phase): the flags give the labels, timestamp the time
    data = res.path / "data/chunk-000/file-000.parquet"
    table = pq.read_table(data)
    pq.write_table(table.drop(["labels", "time", "phase"]), data)
    info = json.loads((res.path / "meta/info.json").read_text())
    for k in ("labels", "time", "phase"):
        del info["features"][k]
    (res.path / "meta/info.json").write_text(json.dumps(info))
    with pytest.raises(ValidationError, match="no action label; pass --action"):
        read_lerobot(res.path)
    (foreign,) = read_lerobot(res.path, action="valve-turn", object="valve", grasp="front", angular=["ee_roll"])
    assert foreign.dof_names == demos[1].dof_names and foreign.phase is None
    assert foreign.angular.tolist() == [n == "ee_roll" for n in demos[1].dof_names]
    np.testing.assert_allclose(foreign.t, demos[1].t, atol=1e-5)  # float32 timestamps


def test_refusals_exit_2_and_leave_nothing(tmp_path, demos):
    save_npz(tmp_path / "v.npz", demos[1])
    out = tmp_path / "out"
    export_lerobot(tmp_path / "v.npz", out)
    refused(cli("export", "--demos", str(tmp_path / "v.npz"), "--format", "lerobot", str(out)), "OUT", "exists")
    assert [r.path for r in export_lerobot(tmp_path / "v.npz", out, overwrite=True)] == [out / "valve-turn"]
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("x")
    with pytest.raises(ValidationError, match="not a folder of LeRobot datasets cogskills wrote"):
        export_lerobot(tmp_path / "v.npz", tmp_path / "mine", overwrite=True)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "x"
    d = demos[0]
    t = d.t.copy()
    t[5:] += 0.01  # one gap of 10 ms: off LeRobot's 20 fps grid
    uneven = Demonstration(t, d.x, action=d.action, object=d.object, grasp=d.grasp, dof_names=d.dof_names)
    save_npz(tmp_path / "u.npz", uneven)
    with pytest.raises(ValidationError, match=r"not sampled at 20 frames per second.*sample 5"):
        export_lerobot(tmp_path / "u.npz", tmp_path / "u")
    assert not (tmp_path / "u").exists()
    refused(cli("register", "--format", "lerobot", str(tmp_path / "mine")), "not a LeRobot dataset")
    info = out / "valve-turn/meta/info.json"
    info.write_text(info.read_text().replace('"v3.0"', '"v2.1"'))
    with pytest.raises(ValidationError, match="LeRobot format 'v2.1'; this reads v3.0"):
        read_lerobot(out / "valve-turn")


def lerobot_dataset(root: Path, monkeypatch: pytest.MonkeyPatch, cache: Path, **kw: Any) -> Any:
    """``root`` loaded by LeRobot's own ``LeRobotDataset``, offline, its frames cached under ``cache``."""
    import huggingface_hub
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    # offline whatever imported huggingface_hub first; HF datasets caches the Arrow files it maps under cache
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(datasets.config, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", cache)
    return LeRobotDataset(repo_id=f"cogskills/{root.name}", root=root, **kw)


def check_lerobot_reads(root: Path, demos: list[Demonstration], monkeypatch: pytest.MonkeyPatch, cache: Path) -> None:
    """LeRobot's reader on ``root``: its counts, features, frames, tasks and episode boundaries are ``demos``'."""
    import torch

    ds = lerobot_dataset(root, monkeypatch, cache)
    d0, n = demos[0], [d.n_samples for d in demos]
    fps = round(1 / float(np.median(np.diff(d0.t))))
    assert (ds.num_episodes, ds.num_frames, len(ds), ds.fps) == (len(demos), sum(n), sum(n), fps)
    texts = list(dict.fromkeys(task_text(d) for d in demos))
    assert ds.meta.total_tasks == len(texts) and ds.meta.tasks.index.tolist() == texts
    feats = ds.features
    assert feats["observation.state"]["shape"] == feats["action"]["shape"] == (d0.n_dofs,)
    assert feats["observation.state"]["names"] == list(d0.dof_names)
    for key, arr in d0.features.items():
        assert feats[f"observation.{key}"]["shape"] == (arr.shape[1],)
    assert ("regime" in feats) == (d0.regime is not None)
    # every frame as a policy's training loop gets it: one batch of the whole dataset
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=len(ds), shuffle=False)))
    x = np.vstack([d.x for d in demos])
    nxt = np.vstack([np.vstack([d.x[1:], d.x[-1:]]) for d in demos])
    # LeRobot hands float32 tensors (torch.tensor of the rows); the Arrow columns under it hold the float64 rows
    np.testing.assert_array_equal(batch["observation.state"].numpy(), x.astype(np.float32))
    np.testing.assert_array_equal(batch["action"].numpy(), nxt.astype(np.float32))
    # (unformatted: HF's numpy format casts floats to float32 too)
    raw = ds.hf_dataset.with_format(None)
    np.testing.assert_array_equal(np.array(raw["observation.state"]), x)
    np.testing.assert_array_equal(np.array(raw["action"]), nxt)
    for key in d0.features:
        got = np.array(raw[f"observation.{key}"]).reshape(len(ds), -1)
        np.testing.assert_array_equal(got, np.vstack([d.features[key] for d in demos]))
        np.testing.assert_array_equal(batch[f"observation.{key}"].numpy().reshape(got.shape), got.astype(np.float32))
    if d0.regime is not None:
        np.testing.assert_array_equal(
            np.array(raw["regime"]), np.vstack([np.tile(d.regime, (len(d.t), 1)) for d in demos])
        )
    assert batch["task"] == [task_text(d) for d in demos for _ in range(d.n_samples)]
    assert batch["episode_index"].tolist() == [e for e, d in enumerate(demos) for _ in range(d.n_samples)]
    assert batch["frame_index"].tolist() == [i for d in demos for i in range(d.n_samples)]
    assert batch["index"].tolist() == list(range(len(ds)))
    stamps = np.concatenate([d.t - d.t[0] for d in demos]).astype(np.float32)
    np.testing.assert_array_equal(batch["timestamp"].numpy(), stamps)
    ends = np.cumsum(n)
    for e in range(len(demos)):
        ep = ds.meta.episodes[e]
        assert (ep["dataset_from_index"], ep["dataset_to_index"], ep["length"]) == (ends[e] - n[e], ends[e], n[e])
        assert ep["tasks"] == [task_text(demos[e])]
    np.testing.assert_allclose(ds.meta.stats["observation.state"]["mean"], x.mean(axis=0), rtol=1e-12)
    np.testing.assert_array_equal(ds.meta.stats["observation.state"]["max"], x.max(axis=0))
    # the boundaries as LeRobot's action chunks use them: a frame past an episode's end is padding,
    # filled with that episode's last frame, never the next episode's first
    step = 1 / fps
    chunks = lerobot_dataset(root, monkeypatch, cache, delta_timestamps={"action": [-step, 0.0, step]})
    for e, d in enumerate(demos):
        first, last = chunks[int(ends[e] - n[e])], chunks[int(ends[e]) - 1]
        assert first["action_is_pad"].tolist() == [True, False, False]
        assert last["action_is_pad"].tolist() == [False, False, True]
        np.testing.assert_array_equal(last["action"][2].numpy(), d.x[-1].astype(np.float32))
        np.testing.assert_array_equal(first["action"][0].numpy(), first["action"][1].numpy())
    # one episode alone: LeRobot finds its frames by its data file and index range
    e = len(demos) - 1
    one = lerobot_dataset(root, monkeypatch, cache, episodes=[e])
    assert (one.num_episodes, len(one)) == (1, n[e])
    item = one[n[e] - 1]
    assert (item["episode_index"].item(), item["frame_index"].item(), item["task"]) == (
        e,
        n[e] - 1,
        task_text(demos[e]),
    )
    np.testing.assert_array_equal(item["observation.state"].numpy(), demos[e].x[-1].astype(np.float32))


def test_lerobot_loads_the_export(tmp_path, demos, monkeypatch):
    pytest.importorskip(
        "lerobot.datasets.lerobot_dataset", reason="LeRobot is not installed (pip install 'cogskills[lerobot-reader]')"
    )
    from scenarios.expert import record_valve

    taught = record_valve(2, current="none", seed=11)  # two valve turns the teacher records (development seeds)
    url = f"sqlite:///{tmp_path / 'm.db'}"
    with SkillMemory(url) as mem:
        mem.register([demos[0], demos[2], *taught])
    out = tmp_path / "lerobot"
    p = cli("export", "--demos", url, "--format", "lerobot", str(out))
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["pick-up", "valve-turn"]
    check_lerobot_reads(out / "pick-up", [demos[0], demos[2]], monkeypatch, tmp_path / "hf")
    check_lerobot_reads(out / "valve-turn", taught, monkeypatch, tmp_path / "hf")
