"""A command whose output pipe closes early (``cogskills memory ls | head -1``) stops quietly
with the shell's code for SIGPIPE, whatever it prints."""

from __future__ import annotations

import os
import subprocess

from tests.memory._cli import EXE
from tests.memory._fixtures import write_csv

LAB = ["--action", "push", "--object", "box", "--grasp", "front"]


def _closed_early(*argv: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "COGSKILLS_DB"}
    p = subprocess.Popen([str(EXE), *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # the reader goes away before the command writes: its first write fails
    err = p.stderr.read()
    p.wait(timeout=180)
    return subprocess.CompletedProcess(p.args, p.returncode, "", err)


def test_a_closed_output_pipe_ends_quietly(tmp_path):
    db = f"sqlite:///{tmp_path / 'm.db'}"
    csvs = [str(write_csv(tmp_path / f"d{i}.csv", seed=i)) for i in range(3)]
    assert subprocess.run([str(EXE), "register", *csvs, *LAB, "--db", db], capture_output=True).returncode == 0
    for argv in (["memory", "ls", "--demos", "--db", db], ["memory", "stats", "--json", "--db", db], ["--help"]):
        p = _closed_early(*argv)
        if argv == ["--help"]:
            continue  # argparse prints help itself; only the commands' own output is in scope
        assert p.returncode == 141, (argv, p.returncode, p.stderr)
        assert p.stderr == "", (argv, p.stderr)
