"""The API site: every page in the nav and the API index, maths marked up for MathJax, and,
on a built site, maths typeset and search working from the files alone.

The build itself (``mkdocs build --strict``) runs in CI (``python3 tasks.py docs``)
and takes minutes; ``.ci/run`` points ``COGSKILLS_SITE`` at the site it built, and
the browser test here opens it with the system's Chromium (skipped without one).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _nav_pages() -> list[str]:
    text = (ROOT / "mkdocs.yml").read_text()
    nav = text[text.index("\nnav:") :]
    return re.findall(r"(?:^|:|-)\s*([\w./-]+\.md)\s*$", nav, flags=re.M)


def test_every_page_is_in_the_nav() -> None:
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    nav = _nav_pages()
    assert len(nav) == len(set(nav)), "a page listed twice"
    assert pages == set(nav), {"not in the nav": sorted(pages - set(nav)), "missing": sorted(set(nav) - pages)}


def test_the_api_index_lists_every_api_page() -> None:
    index = (DOCS / "api" / "index.md").read_text()
    linked = set(re.findall(r"\]\(([\w-]+\.md)\)", index))
    pages = {p.name for p in (DOCS / "api").glob("*.md")} - {"index.md"}
    assert pages <= linked, sorted(pages - linked)
    for name in ("datasets.md", "valve.md", "pick.md", "expert.md", "expert_pick.md", "sensors.md", "navigation.md"):
        assert name in pages, name


def test_the_site_has_an_address_and_ships_its_renderers() -> None:
    conf = (ROOT / "mkdocs.yml").read_text()
    assert re.search(r"^site_url:", conf, flags=re.M)
    assert re.search(r"^\s+- offline$", conf, flags=re.M), "the theme's offline plugin (search from files)"
    assert "generic: true" in conf and "assets/mathjax/tex-svg-full.js" in conf
    scripts = re.findall(r"^\s+- (\S+\.js)$", conf, flags=re.M)
    assert scripts and not [s for s in scripts if "://" in s], "no script from a CDN"


def _roles() -> ModuleType:
    pytest.importorskip("griffe", reason="the docs extra is not installed")
    spec = importlib.util.spec_from_file_location("sphinx_roles", DOCS / "api" / "sphinx_roles.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_math_roles_and_blocks_become_arithmatex_delimiters() -> None:
    rewrite = _roles().rewrite
    assert rewrite(r"the rate :math:`\alpha = -\ln(s)/T` here") == r"the rate \(\alpha = -\ln(s)/T\) here"
    doc = "Encode\n\n.. math::\n\n    p(x) = \\sum_k \\phi_k\n\n    + c\n\nover samples."
    out = rewrite(doc)
    assert "\\[\np(x) = \\sum_k \\phi_k\n+ c\n\\]\n" in out, out
    assert "```" not in out
    indented = rewrite("    Notes\n    .. math:: a = b\n    after")
    assert "    \\[\n    a = b\n    \\]" in indented


CHROMIUM = next(
    (
        p
        for p in (os.environ.get("COGSKILLS_CHROMIUM"), shutil.which("chromium"), shutil.which("chromium-browser"))
        if p
    ),
    None,
)
SITE = Path(os.environ.get("COGSKILLS_SITE", "")) if os.environ.get("COGSKILLS_SITE") else None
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


@pytest.mark.skipif(SITE is None or not (SITE / "index.html").exists(), reason="COGSKILLS_SITE names no built site")
@pytest.mark.skipif(CHROMIUM is None, reason="no system Chromium (apt-get install chromium)")
def test_the_built_site_typesets_maths_and_searches_from_its_files(tmp_path: Path) -> None:
    playwright_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    assert SITE is not None
    assert (SITE / "assets" / "mathjax" / "tex-svg-full.js").exists()
    assert (SITE / "search" / "search_index.js").exists(), "the offline plugin's inlined index"
    problems: list[str] = []
    outside: list[str] = []
    with playwright_api.sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
            page.on("request", lambda r: outside.append(r.url) if not r.url.startswith("file://") else None)
            page.goto((SITE / "api" / "skills.html").as_uri(), wait_until="load")
            page.wait_for_function("() => document.querySelectorAll('mjx-container svg').length > 0", timeout=30_000)
            marked = page.evaluate("() => document.querySelectorAll('.arithmatex').length")
            typeset = page.evaluate("() => document.querySelectorAll('.arithmatex mjx-container').length")
            raw = page.evaluate(
                "() => [...document.querySelectorAll('.arithmatex')].filter(e => !e.querySelector('mjx-container')).length"
            )
            page.locator("div.arithmatex").first.scroll_into_view_if_needed()
            page.screenshot(path=str(tmp_path / "maths.png"))
            page.goto((SITE / "index.html").as_uri(), wait_until="load")
            page.wait_for_function("() => window.Worker === window.IFrameWorker", timeout=10_000)
            page.focus(".md-search__input")
            page.keyboard.type("attractor", delay=30)
            page.wait_for_selector(".md-search-result__item", timeout=30_000)
            hits = page.evaluate("() => document.querySelectorAll('.md-search-result__item').length")
        finally:
            browser.close()
    assert not problems, problems
    assert not outside, f"the site asked the network for {outside}"
    assert marked > 5 and typeset >= marked and raw == 0, (marked, typeset, raw)
    assert hits > 0, "search finds pages when the site is opened from its files"
    docs_img = DOCS / "img" / "site_maths.png"
    if os.environ.get("COGSKILLS_UPDATE_SCREENSHOTS"):
        shutil.copyfile(tmp_path / "maths.png", docs_img)
