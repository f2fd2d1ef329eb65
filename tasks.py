#!/usr/bin/env python3
"""Set-up and entry commands that work on a fresh machine (Python, pip, gcc).

    python3 tasks.py run     # the main job (embedded SQLite default)
    python3 tasks.py test    # the test suite
    python3 tasks.py lint    # layers (import-linter), ruff (lint + format) and mypy
    python3 tasks.py docs    # the API site (mkdocs, strict) into site/
    python3 tasks.py bench   # every benchmark, one JSON line each

Each command creates ``.venv`` beside this file (or reuses it), installs the
project with the extras it needs when ``pyproject.toml`` changed, then runs.
Extra arguments after the command go to the program (e.g. ``test -k dmp``).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = Path(os.environ.get("COGSKILLS_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / "python"
#: the main job's MuJoCo valve episode needs ``mujoco`` (named here, not only through the test extra)
EXTRAS = "test,bench,postgres,lint,docs,mujoco"


def _sh(*cmd: str | os.PathLike[str], **kw: object) -> int:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    return subprocess.call([str(c) for c in cmd], cwd=ROOT, **kw)  # type: ignore[arg-type]


def ensure_env() -> None:
    """Create the virtual environment and install the project when needed."""
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes() + EXTRAS.encode()).hexdigest()
    stamp = VENV / ".cogskills-installed"
    if stamp.exists() and stamp.read_text() == digest and PY.exists():
        return
    if not PY.exists():
        if _sh(sys.executable, "-m", "venv", VENV):
            sys.exit("could not create the virtual environment")
    _sh(PY, "-m", "pip", "install", "-q", "--upgrade", "pip")
    if _sh(PY, "-m", "pip", "install", "-q", "-e", f".[{EXTRAS}]"):
        sys.exit("pip install failed; see the messages above")
    stamp.write_text(digest)


def cmd_test(args: list[str]) -> int:
    env = dict(os.environ)
    env.setdefault("HYPOTHESIS_PROFILE", "ci")
    env.setdefault("MPLBACKEND", "Agg")
    rc = _sh(PY, "-m", "pytest", "-n", "2", "--dist", "loadfile", "--durations=15", *args, env=env)
    if rc == 5:
        print("pytest collected no tests: that is a failure here", file=sys.stderr)
        return 1
    return rc


def cmd_run(args: list[str]) -> int:
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return _sh(BIN / "cogskills", "pipeline", *(args or ["--out", "results", "--autonomy"]), env=env)


def cmd_lint(args: list[str]) -> int:
    """The layer contracts, ruff's lint and format check, and mypy (strict on every package)."""
    rc = 0
    for cmd in (
        (BIN / "lint-imports",),
        (BIN / "ruff", "check", "."),
        (BIN / "ruff", "format", "--check", "."),
        (BIN / "mypy",),
    ):
        rc |= _sh(*cmd, *args)
    return rc


def cmd_docs(args: list[str]) -> int:
    """Build the API site with mkdocs in strict mode (a broken reference fails)."""
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return _sh(BIN / "mkdocs", "build", "--strict", *(args or ["--site-dir", "site"]), env=env)


def cmd_bench(args: list[str]) -> int:
    rc = 0
    for script in sorted((ROOT / "benchmarks").glob("[!_]*.py")):
        rc |= _sh(PY, script, *args)
    return rc


COMMANDS = {"test": cmd_test, "run": cmd_run, "lint": cmd_lint, "docs": cmd_docs, "bench": cmd_bench}


def main() -> int:
    if len(sys.argv) < 2 or sys.argv[1] not in COMMANDS:
        print(__doc__, file=sys.stderr)
        return 2
    ensure_env()
    return COMMANDS[sys.argv[1]](sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
