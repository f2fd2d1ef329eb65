"""Running the installed ``cogskills`` console script in a subprocess (not ``main()``).

A fresh process imports only what the command imports, so these tests see
what a user in a shell sees (an empty model registry, a missing driver...).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

#: the console script installed beside the interpreter running the tests
EXE = Path(sys.executable).with_name("cogskills")
if not EXE.exists():  # pragma: no cover - an install without a bin/ beside python
    EXE = Path(shutil.which("cogskills") or "cogskills")


def cli(*argv: str, prefix: tuple[str, ...] = (), **kw: Any) -> subprocess.CompletedProcess[str]:
    """``cogskills *argv`` in a subprocess with the test environment minus ``COGSKILLS_DB``."""
    env = dict(os.environ)
    env.pop("COGSKILLS_DB", None)
    env.update(kw.pop("env", {}))
    timeout = kw.pop("timeout", 180)
    return subprocess.run([*prefix, str(EXE), *argv], capture_output=True, text=True, env=env, timeout=timeout, **kw)


def refused(p: subprocess.CompletedProcess[str], *needles: str) -> str:
    """Assert exit 2 with exactly one line on stderr (no traceback) holding every needle."""
    assert p.returncode == 2, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


def succeeded(p: subprocess.CompletedProcess[str]) -> str:
    """Assert exit 0 and nothing on stderr; returns stdout."""
    assert p.returncode == 0, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr
    return p.stdout


def digest(*paths: Path) -> dict[str, str | None]:
    """SHA-256 of each file (None when absent): a byte-for-byte comparison."""
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else None for p in paths}


def folder_state(folder: Path) -> dict[str, str | None]:
    """:func:`digest` of every file in ``folder`` (names included)."""
    return digest(*sorted(folder.iterdir()))
