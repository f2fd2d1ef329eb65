"""Provenance: the commit of a checkout (or the installed version), the date, the seeds, the versions."""

from __future__ import annotations

import json
import shutil
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import pytest

import cogskills
from cogskills.reports import dependency_versions, provenance, source_revision

PACKAGE = Path(cogskills.__file__).resolve().parent


def _git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(PACKAGE.parent), *args], capture_output=True, text=True).stdout.strip()


@pytest.mark.skipif(shutil.which("git") is None or not _git("rev-parse", "HEAD"), reason="not run from a git checkout")
def test_a_checkout_reports_its_commit() -> None:
    rev = source_revision()
    assert rev is not None and rev["commit"] == _git("rev-parse", "HEAD")
    assert rev["dirty"] == bool(_git("status", "--porcelain", "--untracked-files=no"))
    prov = provenance({"base": 3})
    assert prov["source"] == "checkout" and prov["commit"] == rev["commit"]


def test_a_copy_outside_a_checkout_reports_its_version_only(tmp_path: Path) -> None:
    copy = tmp_path / "site-packages" / "cogskills"
    copy.mkdir(parents=True)
    (copy / "__init__.py").write_text("")
    assert source_revision(copy) is None
    # a package dropped inside some other repository is not that repository's code
    if shutil.which("git"):
        subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
        assert source_revision(copy) is None


def test_the_record_is_json_with_date_seeds_and_versions() -> None:
    when = datetime(2026, 1, 2, 3, 4, 5, tzinfo=timezone.utc)
    prov = provenance({"base": 0, "campaign_worlds": [0, 1, 2]}, now=when)
    assert prov["date"] == "2026-01-02T03:04:05+00:00"
    assert prov["seeds"] == {"base": 0, "campaign_worlds": [0, 1, 2]}
    assert prov["version"] == cogskills.__version__
    versions = prov["versions"]
    assert next(iter(versions)) == "cogskills"
    for dist in ("numpy", "scipy", "scikit-learn", "jinja2"):
        assert versions[dist] == metadata.version(dist), dist
    assert "pytest" not in versions, "only the runtime dependencies, not the extras"
    json.dumps(prov, allow_nan=False)
    assert dependency_versions()["scipy"] == metadata.version("scipy")
