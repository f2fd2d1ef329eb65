"""The installed ``cogskills`` console script, run in a fresh process as a user runs it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

#: the console script beside this interpreter (the virtual environment's), else on PATH
SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent)) or shutil.which("cogskills")
#: skip a test when the script is not installed
needs_script = pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")


def run_script(*argv: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """``cogskills ARGV...`` in ``cwd`` without ``$COGSKILLS_DB``, matplotlib headless, no stdin."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("COGSKILLS_DB", None)
    return subprocess.run(
        [str(SCRIPT), *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )
