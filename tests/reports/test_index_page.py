"""The report page in a real browser: headless Chromium from the system, driven by Playwright.

The page under test is the main job's: ``.ci/run`` runs the quick main job
first and points ``COGSKILLS_RESULTS`` at its folder; without it, the test
builds the smallest whole main job itself (the LASA models and the whole
loop).  No browser is downloaded: Playwright drives the system's Chromium
(Debian's ``chromium`` package).

Beyond loading offline, the page must say how sure it is and where it came
from: counts and a 95 % interval beside the success rates, the provenance
(commit or version, date, seeds, package versions) on the page and in the
JSON, the LASA section, run replays that open as HTML pages, the open scenes
(their tables and a picture of every run, linked to its replay) and the
engines' row.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from importlib import metadata
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

import pytest

from tests._loop import TINY

#: the smallest loop with open scenes and the MuJoCo episode (the page's every section)
TINY_WITH_SCENES = {
    **TINY,
    "scenes": {"demos": {"pick-up": 8, "push": 6}, "track_scenes": 0, "runs": {"pick-up": 1, "push": 1}},
    "engines": True,
}

CHROMIUM = next(
    (
        p
        for p in (os.environ.get("COGSKILLS_CHROMIUM"), shutil.which("chromium"), shutil.which("chromium-browser"))
        if p
    ),
    None,
)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no system Chromium (apt-get install chromium)")
playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

#: launch flags for a closed network (no background connections) and a root user
FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


#: load every image, lazy ones far down the page too, and wait for them (at most 30 s: an
#: image that never loads then shows as broken instead of hanging the test)
LOAD_IMAGES = """() => {
  const imgs = [...document.images];
  imgs.forEach(i => { i.loading = "eager"; });
  const all = Promise.all(imgs.map(i => i.decode().catch(() => null)));
  return Promise.race([all, new Promise(r => setTimeout(r, 30000))]);
}"""


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("COGSKILLS_RESULTS")
    if given and (Path(given) / "index.html").exists():
        return Path(given)
    from missions.campaigns import PipelineState, run_pipeline

    out = tmp_path_factory.mktemp("results")
    run_pipeline(PipelineState(out=out, quick=True, autonomy=True, scale=TINY_WITH_SCENES, workers=2), progress=False)
    return out


def _visit(pw: Any, url: str, shot: Path | None = None) -> dict[str, Any]:
    """Load ``url`` offline; what failed, what left the machine, the images, links and text."""
    problems: list[str] = []
    outside: list[str] = []
    browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
    try:
        ctx = browser.new_context(viewport={"width": 1280, "height": 900}, user_agent="cogskills-test")
        page = ctx.new_page()
        page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
        page.on("request", lambda r: outside.append(r.url) if not r.url.startswith("file://") else None)
        page.goto(url, wait_until="load")
        page.evaluate(LOAD_IMAGES)
        out = {
            "problems": problems,
            "outside": outside,
            "images": page.eval_on_selector_all("img", "els => els.map(e => [e.getAttribute('src'), e.naturalWidth])"),
            "links": page.eval_on_selector_all("a[href]", "els => els.map(e => e.href)"),
            "styled": page.evaluate("() => getComputedStyle(document.body).fontFamily"),
            "sections": page.eval_on_selector_all("section[id]", "els => els.map(e => e.id)"),
            "text": {
                sid: page.inner_text(f"#{sid}")
                for sid in page.eval_on_selector_all("section[id]", "els => els.map(e => e.id)")
            },
            "lead": page.inner_text("header"),
            "rows": dict(
                page.eval_on_selector_all(
                    "table[id]", "els => els.map(e => [e.id, e.querySelectorAll('tbody tr').length])"
                )
            ),
        }
        if shot is not None:
            page.screenshot(path=str(shot), full_page=True)
    finally:
        browser.close()
    return out


def test_the_page_loads_offline_with_every_image_and_link(results: Path, tmp_path: Path) -> None:
    page_url = (results / "index.html").resolve().as_uri()
    problems: list[str] = []
    outside: list[str] = []
    with playwright_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        try:
            ctx = browser.new_context(viewport={"width": 1280, "height": 900}, user_agent="cogskills-test")
            page = ctx.new_page()
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
            page.on("request", lambda r: outside.append(r.url) if not r.url.startswith("file://") else None)
            page.goto(page_url, wait_until="load")
            page.evaluate(LOAD_IMAGES)
            images = page.eval_on_selector_all("img", "els => els.map(e => [e.getAttribute('src'), e.naturalWidth])")
            links = page.eval_on_selector_all("a[href]", "els => els.map(e => e.href)")
            styled = page.evaluate("() => getComputedStyle(document.body).fontFamily")
            shot = tmp_path / "report_page.png"
            page.screenshot(path=str(shot), full_page=True)
        finally:
            browser.close()
    assert not problems, problems
    assert not outside, f"the page asked the network for {outside}"
    assert images, "the page shows its figures"
    broken = [src for src, width in images if not width]
    assert not broken, f"images that did not load: {broken}"
    for href in links:
        u = urlparse(href)
        if u.scheme == "file":
            assert Path(unquote(u.path)).exists(), f"broken link {href}"
        else:
            assert u.scheme == "" or href.startswith(page_url + "#"), f"link leaves the report: {href}"
    assert "system-ui" in styled or "sans-serif" in styled, "the stylesheet was applied"
    assert shot.stat().st_size > 20_000
    docs_img = Path(__file__).resolve().parents[2] / "docs" / "img" / "report_page.png"
    if os.environ.get("COGSKILLS_UPDATE_SCREENSHOTS"):
        shutil.copyfile(shot, docs_img)


#: a success rate as the page shows it: percentage, then successes / trials
RATE = re.compile(r"\d+(?:\.\d)? % \((\d+) / (\d+)\)")
#: its interval
CI = re.compile(r"95 % CI (\d+(?:\.\d)?)\u2013(\d+(?:\.\d)?) %")


def test_the_page_says_how_sure_it_is_and_where_it_came_from(results: Path) -> None:
    autonomy = json.loads((results / "autonomy.json").read_text())
    prov = autonomy["provenance"]
    with playwright_api.sync_playwright() as pw:
        seen = _visit(pw, (results / "index.html").resolve().as_uri())
    assert not seen["problems"] and not seen["outside"], (seen["problems"], seen["outside"])
    text = seen["text"]

    # every valve and pick rate with its counts and its interval, matching autonomy.json
    for sid, table in (("valve", autonomy["counts"]["valve"]), ("pick", autonomy["counts"]["pick"]["cells"])):
        shown = RATE.findall(text[sid])
        entries = [e for row in table.values() for e in row.values()] if sid == "valve" else list(table.values())
        assert shown, f"no counts in the {sid} table: {text[sid][:300]}"
        assert len(CI.findall(text[sid])) >= len(entries), f"an interval beside every {sid} rate"
        for e in entries:
            assert (str(e["successes"]), str(e["trials"])) in shown, (sid, e)
            assert 0.0 <= e["ci95"][0] <= e["rate"] <= e["ci95"][1] <= 1.0
    assert re.search(r"\d+\.\d+ % \(\d+ / \d+ frames, \d+ streams\)", text["precision"]), "frame counts"

    # provenance on the page and in the JSON
    assert prov["date"] and prov["versions"]["numpy"] == metadata.version("numpy")
    assert prov["seeds"]["base"] == 0 and prov["seeds"]["campaign_worlds"]
    code = prov["commit"][:12] if prov["commit"] else f"cogskills {prov['version']}"
    assert code in seen["lead"], "the header says which code made the results"
    page_prov = text["provenance"]
    assert (prov["commit"] or "not a checkout") in page_prov
    assert prov["date"][:10] in page_prov
    for dist in ("cogskills", "numpy", "scipy", "scikit-learn"):
        assert f"{dist}\t{prov['versions'][dist]}" in page_prov, dist

    # the LASA part of the main job, when it ran
    summary = results / "summary.json"
    if summary.exists():
        lasa = autonomy["lasa"]
        assert "lasa" in seen["sections"] and "GMR" in text["lasa"] and "DMP" in text["lasa"]
        assert json.loads(summary.read_text())["provenance"]["date"] == prov["date"], "one provenance per run"
        assert any(src == lasa["figure"] and width for src, width in seen["images"]), "the LASA figure loads"


def test_run_replays_open_as_html_pages_that_work_offline(results: Path) -> None:
    autonomy = json.loads((results / "autonomy.json").read_text())
    assert autonomy["replays"], "the main job replays a few runs"
    with playwright_api.sync_playwright() as pw:
        index = _visit(pw, (results / "index.html").resolve().as_uri())
        pages = sorted({h for h in index["links"] if "/replay/" in h and h.endswith(".html")})
        wanted = {(results / r["html"]).resolve().as_uri() for r in autonomy["replays"]}
        scenes = {(results / r["html"]).resolve().as_uri() for r in (autonomy.get("scene") or {}).get("runs", [])}
        assert wanted and set(pages) == wanted | scenes, "every replay is linked as its HTML page"
        for url in pages:
            seen = _visit(pw, url)
            assert not seen["problems"] and not seen["outside"], (url, seen["problems"], seen["outside"])
            assert seen["images"] and all(width for _, width in seen["images"]), f"{url}: its figure loads"
            assert "system-ui" in seen["styled"] or "sans-serif" in seen["styled"]
            assert {"phases", "memory"} <= set(seen["sections"])
            for href in seen["links"]:
                u = urlparse(href)
                assert u.scheme == "file" and Path(unquote(u.path)).exists(), f"broken link {href} in {url}"


def test_the_open_scenes_and_the_engines_are_on_the_page(results: Path) -> None:
    autonomy = json.loads((results / "autonomy.json").read_text())
    m, sc = autonomy["scene_metrics"], autonomy["scene"]
    assert m and sc, "the main job runs open scenes"
    assert m["n"] >= 2 and set(m["by_cell"]) and sc["runs"]
    with playwright_api.sync_playwright() as pw:
        seen = _visit(pw, (results / "index.html").resolve().as_uri())
        assert not seen["problems"] and not seen["outside"], (seen["problems"], seen["outside"])
        assert {"scenes", "engines"} <= set(seen["sections"])
        text, rows = seen["text"]["scenes"], seen["rows"]
        assert rows["scene-cells"] == len(m["by_cell"]) and rows["scene-objects"] == len(m["by_objects"])
        assert rows["scene-flags"] == 4
        assert rows["scene-decisions"] == len(m["decisions"]) and rows["scene-tracks"] == len(m["confusion"])
        shown = RATE.findall(text)
        for name in ("by_cell", "by_objects"):
            for entry in sc["counts"][name].values():
                assert (str(entry["successes"]), str(entry["trials"])) in shown, (name, entry)
        total = sc["counts"]["success"]
        assert (str(total["successes"]), str(total["trials"])) in shown
        assert len(CI.findall(text)) >= len(m["by_cell"]) + len(m["by_objects"]) + 1
        # a picture of every scene run that ran, loaded, linked to its replay page
        assert len(sc["runs"]) == m["n"], "every open scene run has its picture"
        loaded = {src: width for src, width in seen["images"]}
        page_url = (results / "index.html").resolve().as_uri()
        for run in sc["runs"]:
            assert loaded.get(run["png"]), f"{run['png']} did not load"
            assert (results / run["html"]).resolve().as_uri() in seen["links"]
            assert (results / "logs" / (Path(run["html"]).stem + ".scene.json")).exists(), "the world's record"
        replay = _visit(pw, (results / sc["runs"][0]["html"]).resolve().as_uri())
        assert not replay["problems"] and replay["images"] and all(w for _, w in replay["images"])
        assert page_url in replay["links"], "the replay links back to the page"
    # the engines' row: the MuJoCo valve episode ran with the PyBullet-learned skills, or says why not
    engines = {r["task"]: r for r in autonomy["engines"]}
    valve, etext = engines["valve"], seen["text"]["engines"]
    assert "mujoco" in etext
    try:
        import mujoco  # noqa: F401
    except ImportError:
        assert not valve["ran"] and "not run: the mujoco package is not installed" in etext
    else:
        assert valve["ran"] and not valve.get("error"), valve
        assert ("success (" if valve["success"] else "failure (") in etext
        assert (results / valve["log"]).exists()
        # the first open scene again on MuJoCo, on the scene memory, beside its PyBullet outcome
        scene, first = engines["scene"], autonomy["scene"]["runs"][0]
        assert scene["ran"] and not scene.get("error"), scene
        assert "_mujoco_" in scene["log"] and (results / scene["log"]).exists()
        assert scene["own_success"] is first["success"] and scene["learned_in"] == "pybullet"
