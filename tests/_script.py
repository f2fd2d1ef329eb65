"""The installed ``cogskills`` console script, run in a fresh process as a user runs it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import pytest

#: the console script beside this interpreter (the virtual environment's), else on PATH
SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent)) or shutil.which("cogskills")
#: skip a test when the script is not installed
needs_script = pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")


def run_command(
    cmd: Sequence[str | os.PathLike[str]], *, cwd: Path, timeout: float, unset: Sequence[str] = ("COGSKILLS_DB",)
) -> subprocess.CompletedProcess[str]:
    """``cmd`` in ``cwd`` in a fresh process: the environment without ``unset``, matplotlib
    headless, no stdin, its output captured as text."""
    env = {k: v for k, v in os.environ.items() if k not in unset}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run(
        [str(c) for c in cmd],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def run_script(*argv: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """``cogskills ARGV...`` in ``cwd`` without ``$COGSKILLS_DB``, matplotlib headless, no stdin."""
    return run_command([str(SCRIPT), *argv], cwd=cwd, timeout=timeout)
