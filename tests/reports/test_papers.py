"""The papers' figures and tables (cogskills.reports._papers) and benchmarks/papers.py."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.image import imread

from cogskills import Demonstration, ValidationError
from cogskills.reports import (
    SANTOS_FUNCTIONS,
    _papers,
    encode_functions,
    phase_gaussians,
    plot_dmp_attractors,
    plot_encoding,
    plot_phase_gaussians,
    trajectory_spread,
)
from cogskills.skills import AttractorDMP

PHASES3 = ("approach", "reach", "manipulation")


@pytest.fixture
def figures(monkeypatch):
    """Every figure a plot function saves, kept for inspection (the PNG is still written)."""
    kept = []
    save = _papers._save

    def keep(fig, path, dpi):
        kept.append(fig)
        return save(fig, path, dpi)

    monkeypatch.setattr(_papers, "_save", keep)
    return kept


def _decodes(path: Path) -> np.ndarray:
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    return img


# ------------------------------------------------------------------ trajectory_spread
def test_spread_two_constant_trajectories_is_the_sample_std():
    a, b = np.zeros((10, 3)), np.ones((7, 3)) * [1.0, 2.0, 4.0]
    # two values v1, v2: sample std = |v1 - v2| / sqrt(2)
    np.testing.assert_allclose(trajectory_spread([a, b]), np.array([1.0, 2.0, 4.0]) / np.sqrt(2.0), rtol=1e-12)


def test_spread_is_taken_on_normalised_time():
    # the same ramp sampled at different rates and durations: no spread at all
    trajs = [np.linspace(0.0, 1.0, n)[:, None] * [1.0, -2.0] for n in (5, 17, 40)]
    np.testing.assert_allclose(trajectory_spread(trajs), 0.0, atol=1e-12)


def test_spread_of_angles_wraps_around_pi():
    a = np.full((6, 1), np.pi - 0.1)
    b = np.full((6, 1), -np.pi + 0.1)
    # 0.2 rad apart through pi, not 2 pi - 0.2
    np.testing.assert_allclose(trajectory_spread([a, b], angular=[True]), [0.2 / np.sqrt(2.0)], rtol=1e-9)
    assert trajectory_spread([a, b])[0] > 4.0  # as a plain number they are far apart


def test_spread_matches_an_independent_oracle():
    rng = np.random.default_rng(3)
    trajs = [rng.normal(size=(25, 2)).cumsum(axis=0) for _ in range(5)]  # same length: the grid is the samples
    expect = np.std(np.stack(trajs), axis=0, ddof=1).mean(axis=0)
    np.testing.assert_allclose(trajectory_spread(trajs, n_points=25), expect, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    shift=st.floats(-50, 50),
    scale=st.floats(0.1, 10),
    seed=st.integers(0, 2**16),
    n=st.integers(2, 6),
)
def test_spread_is_shift_invariant_and_scales(shift, scale, seed, n):
    rng = np.random.default_rng(seed)
    trajs = [rng.normal(size=(int(rng.integers(3, 30)), 2)) for _ in range(n)]
    base = trajectory_spread(trajs)
    np.testing.assert_allclose(trajectory_spread([t + shift for t in trajs]), base, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(trajectory_spread([t * scale for t in trajs]), base * scale, rtol=1e-7, atol=1e-9)
    assert np.all(base >= 0)


@pytest.mark.parametrize(
    ("trajs", "kwargs", "match"),
    [
        ([np.zeros((4, 2))], {}, "at least 2 trajectories"),
        ([np.zeros((4, 2)), np.zeros((4, 3))], {}, "trajectories\\[1\\] has 3 DoFs"),
        ([np.zeros((4, 2)), np.full((4, 2), np.nan)], {}, "NaN"),
        ([np.zeros((4, 2)), np.zeros((4, 2))], {"angular": [True]}, "angular must have 2"),
        ([np.zeros((4, 2)), np.zeros((4, 2))], {"n_points": 1}, "n_points"),
    ],
)
def test_spread_rejects_bad_input(trajs, kwargs, match):
    with pytest.raises(ValidationError, match=match):
        trajectory_spread(trajs, **kwargs)


# --------------------------------------------------------------- DMP attractors figure
def _arc_demos(n: int = 3) -> list[Demonstration]:
    out = []
    for k in range(n):
        t = np.linspace(0.0, 4.0, 120)
        s = t / 4.0
        x = np.column_stack([s, np.sin(np.pi * s) * (0.5 + 0.05 * k)])
        out.append(Demonstration(t, x, action="valve-turn", object="valve", grasp="front", dof_names=["x", "y"]))
    return out


def test_dmp_figure_has_the_demos_the_reproduction_and_one_activation_per_gaussian(tmp_path, figures):
    demos = _arc_demos(3)
    dmp = AttractorDMP(6).fit(demos)
    path = plot_dmp_attractors(dmp, demos, tmp_path / "dmp.png")
    assert path == tmp_path / "dmp.png"
    _decodes(path)
    (fig,) = figures
    top, bottom = fig.axes
    assert len(top.lines) == 3 + 1  # demonstrations and the reproduction
    assert len(top.collections) == 1 and top.collections[0].get_offsets().shape == (6, 2)  # the attractors
    assert len(bottom.lines) == 6  # h_i(t), one per Gaussian
    h = np.array([ln.get_ydata() for ln in bottom.lines])
    np.testing.assert_allclose(h.sum(axis=0), 1.0, atol=1e-9)  # the activations are normalised


def test_dmp_figure_rejects_bad_dofs(tmp_path):
    demos = _arc_demos(2)
    dmp = AttractorDMP(4).fit(demos)
    with pytest.raises(ValidationError, match="dofs"):
        plot_dmp_attractors(dmp, demos, tmp_path / "x.png", dofs=(0, 0))
    with pytest.raises(ValidationError, match="reproduction has 3 DoFs"):
        plot_dmp_attractors(dmp, demos, tmp_path / "x.png", reproduction=np.zeros((5, 3)))


# --------------------------------------------------------------------- Santos Fig. 4
def _pick_streams(n: int, seed: int = 0, means=(0.2, -0.3, 0.5), sds=(0.05, 0.1, 0.2)) -> list[Demonstration]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        m = 30
        t = np.arange(3 * m) * 0.1
        phase = np.repeat(PHASES3, m)
        theta = np.column_stack(
            [np.concatenate([rng.normal(mu, sd, m) for mu, sd in zip(means, sds)]), rng.normal(0, 1, 3 * m)]
        )
        dist = np.linspace(1.0, 0.0, 3 * m)[:, None] + rng.normal(0, 0.01, (3 * m, 1))
        out.append(
            Demonstration(
                t,
                theta,
                action="pick-up",
                object="box",
                grasp="top",
                dof_names=["theta_1", "theta_2"],
                phase=phase,
                features={"theta": theta, "distance": dist},
            )
        )
    return out


def test_phase_gaussians_are_the_per_phase_sample_moments():
    streams = _pick_streams(4)
    g = phase_gaussians(streams, feature="theta", column=0, states=PHASES3)
    assert list(g) == list(PHASES3)
    x = np.concatenate([d.features["theta"][:, 0] for d in streams])
    lab = np.concatenate([d.phase for d in streams])
    for p in PHASES3:
        mean, sd = g[p]
        assert mean == pytest.approx(x[lab == p].mean(), rel=1e-9)
        assert sd == pytest.approx(np.sqrt(x[lab == p].var() + 1e-6), rel=1e-6)  # ML variance + reg_covar
    # and they recover the generating Gaussians
    for p, mu, s in zip(PHASES3, (0.2, -0.3, 0.5), (0.05, 0.1, 0.2)):
        assert g[p][0] == pytest.approx(mu, abs=4 * s / np.sqrt(120))
        assert g[p][1] == pytest.approx(s, rel=0.2)


def test_phase_gaussians_rejects_bad_input():
    streams = _pick_streams(1)
    with pytest.raises(ValidationError, match="no feature 'laser'"):
        phase_gaussians(streams, feature="laser")
    with pytest.raises(ValidationError, match="column 5"):
        phase_gaussians(streams, column=5)
    with pytest.raises(ValidationError, match="empty"):
        phase_gaussians([])


def test_phase_figure_one_curve_per_state(tmp_path, figures):
    path = plot_phase_gaussians(
        {"approach": (0.0, 0.1), "reach": (0.5, 0.05), "manipulation": (1.0, 0.3)}, tmp_path / "f4.png"
    )
    _decodes(path)
    (ax,) = figures[0].axes
    assert len(ax.lines) == 3
    peak = max(ax.lines[1].get_ydata())
    assert peak == pytest.approx(1.0 / (0.05 * np.sqrt(2 * np.pi)), rel=1e-3)  # a normalised density
    with pytest.raises(ValidationError, match="positive std"):
        plot_phase_gaussians({"approach": (0.0, 0.0)}, tmp_path / "bad.png")


# ------------------------------------------------------------------ Santos Figs. 5-7
def test_encode_functions_fits_the_three_functions_of_eq_2():
    streams = [d.phase_slice("approach") for d in _pick_streams(4)]
    sk = encode_functions(streams, joint=1, n_components=2)
    assert tuple(sk) == SANTOS_FUNCTIONS
    assert sk["d(t)"].inputs_ == ("t",) and sk["d(t)"].outputs_ == ("distance",)
    assert sk["theta(t)"].outputs_ == ("theta[1]",)
    assert sk["theta(d)"].inputs_ == ("distance",) and sk["theta(d)"].outputs_ == ("theta[1]",)
    assert all(s.n_components_ == 2 for s in sk.values())
    # d = f(t) is a ramp from 1 to 0 over the approach (the first third of the stream)
    pred = sk["d(t)"].predict([[0.0], [2.9]])[:, 0]
    assert pred[0] == pytest.approx(1.0, abs=0.05) and pred[1] == pytest.approx(1.0 - 29 / 89, abs=0.05)


@pytest.mark.parametrize("stage", ["raw", "gmm", "gmr"])
def test_encoding_figure_panels(tmp_path, figures, stage):
    streams = [d.phase_slice("approach") for d in _pick_streams(3)]
    skills = encode_functions(streams, n_components=2)
    path = plot_encoding(streams, tmp_path / f"{stage}.png", stage=stage, skills=skills)
    _decodes(path)
    axes = figures[0].axes
    assert len(axes) == 3
    for ax in axes:
        if stage == "raw":
            assert len(ax.lines) == 3 and not ax.patches
        elif stage == "gmm":
            assert len(ax.lines) == 3 and len(ax.patches) == 2  # one ellipse per Gaussian
        else:
            assert len(ax.lines) == 3 + 1 and len(ax.collections) == 1  # GMR mean and its band
            assert ax.lines[-1].get_color() == "tab:red"


def test_encoding_figure_rejects_bad_input(tmp_path):
    streams = [d.phase_slice("approach") for d in _pick_streams(2)]
    with pytest.raises(ValidationError, match="unknown stage"):
        plot_encoding(streams, tmp_path / "x.png", stage="pdf")
    with pytest.raises(ValidationError, match="joint 7"):
        plot_encoding(streams, tmp_path / "x.png", joint=7)
    with pytest.raises(ValidationError, match="skills lacks"):
        plot_encoding(streams, tmp_path / "x.png", stage="gmr", skills={})


# ------------------------------------------------------------------------ benchmark
_BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "papers.py"


def _bench():
    spec = importlib.util.spec_from_file_location("papers_benchmark", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmark_lbd_smoke(tmp_path):
    pytest.importorskip("pybullet")
    b = _bench()
    out = b.lbd_experiment(
        tmp_path, n_demos=2, n_attractors=8, n_reproductions=2, first_seed=700, workers=1, progress=False
    )
    # a development seed (the benchmark's own figures come from evaluation blocks): calm water,
    # the single-strategy skill from two demonstrations turned both valves it was given (measured 2 / 2)
    assert out["lbd_attempts"] == 2 and out["lbd_successes"] == 2
    assert out["lbd_attractors"] == 8 and out["lbd_demos"] == 2
    assert out["seeds"]["lbd"] == [700] and out["seeds"]["lbd_demonstrations"] == [1000, 1001]
    assert len(out["lbd_spread"]) == 8
    # two demonstrations of different worlds differ on every DoF; the two reproductions too
    assert all(v["demonstrations"] > 0 and v["reproductions"] > 0 for v in out["lbd_spread"].values())
    for p in out["figures"].values():
        _decodes(Path(p))
    json.dumps(out, allow_nan=False)


@pytest.mark.slow
def test_benchmark_main_prints_one_json_line_last(tmp_path, capsys, monkeypatch):
    pytest.importorskip("pybullet")
    # a development run: were it an evaluation run, it would record its block here, never in the project's
    monkeypatch.setenv("COGSKILLS_EVALUATION_BLOCKS", str(tmp_path / "blocks.json"))
    b = _bench()
    sys.modules.pop("interpretation_sim", None)
    rc = b.main(
        [
            "--out", str(tmp_path), "--first-seed", "700", "--workers", "2", "--lbd-demos", "3", "--lbd-reproductions", "2",
            "--turns", "1", "--table-demos", "3", "--pick-train", "1", "--pick-test", "1",
            "--santos-trials", "2", "--no-progress", "--cache", str(tmp_path / "streams"),
        ]
    )  # fmt: skip
    assert rc == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    res = json.loads(last)
    assert res["lbd_attempts"] == 2 and isinstance(res["lbd_successes"], int)
    assert set(res["table_i"]) == {"pdmp", "single"} and set(res["table_i"]["pdmp"]) == {"none", "moderate", "high"}
    assert res["table_i_episodes"] == 24
    assert set(res["santos_table_ii"]) == {"action", "object", "grasp", "phase_filtered"}
    # development seeds: nothing claimed, nothing recorded; Santos's held-out worlds are the development ones
    assert res["evaluation_block"] is None and res["in_sample"] is False and res["santos_in_sample"] is False
    assert not (tmp_path / "blocks.json").exists()
    assert res["santos_table_i"]["phase"]["states"] == list(PHASES3)
    assert res["seeds"]["first_evaluation_seed"] == 700 and res["seeds"]["table_i"] == [700]
    assert res["seeds"]["santos_test"] == sys.modules["interpretation_sim"].DEV_TEST_SEED
    assert set(res["santos_precision_per_family"]) == {"pick-up", "push"}
    assert "action" in res["santos_precision_per_family"]["push"]["left_out"]
    for p in res["figures"].values():
        _decodes(Path(p))
