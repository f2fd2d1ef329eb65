"""``cogskills completion``: the installed console script prints scripts that complete its commands."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = shutil.which("cogskills", path=str(Path(sys.executable).parent)) or shutil.which("cogskills")
BASH = shutil.which("bash")

pytestmark = pytest.mark.skipif(SCRIPT is None, reason="the cogskills console script is not installed")

#: commands of the library and of the packages above it (found through their entry points)
COMMANDS = ("register", "query", "memory", "report", "export", "record", "run", "train", "completion")


def cogskills(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(
        [str(SCRIPT), *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
    )


@pytest.fixture(scope="module")
def bash_script(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cwd = tmp_path_factory.mktemp("completion")
    proc = cogskills("completion", "bash", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    path = cwd / "cogskills.bash"
    path.write_text(proc.stdout)
    return path


def test_the_bash_script_names_every_command(bash_script: Path) -> None:
    text = bash_script.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("_shtab_cogskills_subparsers=("))
    assert set(COMMANDS) <= set(line.split("(", 1)[1].rstrip(")").split())
    assert "_shtab_cogskills_record_subparsers=(valve pick scene)" in text
    assert "complete -o bashdefault -F _shtab_cogskills cogskills" in text


@pytest.mark.skipif(BASH is None, reason="bash is not installed")
@pytest.mark.parametrize(
    ("words", "expected"),
    [
        (["cogskills", "rec"], {"record"}),
        (["cogskills", "record", "valve", "--cu"], {"--current"}),
        (["cogskills", "memory", "st"], {"stats"}),
    ],
)
def test_bash_completes_commands_and_options(bash_script: Path, words: list[str], expected: set[str]) -> None:
    """The script, sourced by bash, completes the way a user's shell would."""
    words_q = " ".join(f"'{w}'" for w in words)
    program = (
        f"source '{bash_script}'; COMP_WORDS=({words_q}); COMP_CWORD={len(words) - 1}; "
        f'COMP_LINE="${{COMP_WORDS[*]}}"; COMP_POINT=${{#COMP_LINE}}; _shtab_cogskills; '
        'printf "%s\\n" "${COMPREPLY[@]}"'
    )
    proc = subprocess.run(
        [str(BASH), "--norc", "--noprofile", "-c", program], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    assert set(proc.stdout.split()) == expected


def test_zsh_and_tcsh_scripts_and_an_unknown_shell(tmp_path: Path) -> None:
    zsh = cogskills("completion", "zsh", cwd=tmp_path)
    assert zsh.returncode == 0 and zsh.stdout.startswith("#compdef cogskills")
    assert "record" in zsh.stdout and "--current" in zsh.stdout
    tcsh = cogskills("completion", "tcsh", cwd=tmp_path)
    assert tcsh.returncode == 0 and "complete cogskills" in tcsh.stdout
    bad = cogskills("completion", "fish", cwd=tmp_path)
    assert bad.returncode == 2 and bad.stdout == ""
    assert "invalid choice: 'fish'" in bad.stderr
