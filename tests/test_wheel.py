"""The wheel: built from a copy of the source tree, checked, installed in a fresh virtual environment
and run from outside the source tree, so a module or a data file the wheel lacks fails here.

The new environment reuses the dependencies already installed beside the test's interpreter (one
``.pth`` line: their folder after the environment's own, where the wheel goes), so nothing is
downloaded: the wheel is installed with ``--no-deps --no-index``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from tests._script import run_command

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("cogskills", "memory_db", "missions", "scenarios", "trainers")
#: what the source tree holds that is not the project's to ship
_SKIP = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", "build", "dist", "*.egg-info", "site")


def _run(*cmd: str | os.PathLike[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    proc = run_command(cmd, cwd=cwd, timeout=timeout, unset=("PYTHONPATH", "COGSKILLS_DB", "PYTHONHOME"))
    assert proc.returncode == 0, (
        f"{' '.join(map(str, cmd))} -> {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    )
    return proc


def _source_files() -> list[str]:
    """The project's files: git's list (tracked and new, not ignored) in a checkout, else every file."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard", "-z"],
            cwd=ROOT,
            capture_output=True,
            check=True,
            timeout=60,
        ).stdout.decode()
        files = [f for f in out.split("\0") if f and (ROOT / f).is_file()]
        if files:
            return files
    except (OSError, subprocess.SubprocessError):
        pass
    return [
        str(p.relative_to(ROOT))
        for p in ROOT.rglob("*")
        if p.is_file() and not any(part in {".git", ".venv", "__pycache__", "build", "dist"} for part in p.parts)
    ]


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[str]]:
    """The sdist and the wheel built (``python -m build``) from a copy of the source tree."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    files = _source_files()
    for rel in files:
        target = src / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target)
    out = tmp / "dist"
    # without isolation: the build backend of [build-system] is installed with the test extra
    _run(sys.executable, "-m", "build", "--no-isolation", "--outdir", out, src, cwd=tmp)
    (wheel,) = out.glob("*.whl")
    (sdist,) = out.glob("*.tar.gz")
    return wheel, sdist, files


def test_twine_check_passes(dist: tuple[Path, Path, list[str]]) -> None:
    wheel, sdist, _ = dist
    out = _run(sys.executable, "-m", "twine", "check", "--strict", wheel, sdist, cwd=wheel.parent).stdout
    assert out.count("PASSED") == 2, out


def test_the_wheel_holds_every_module_and_data_file(dist: tuple[Path, Path, list[str]]) -> None:
    wheel, _, files = dist
    shipped = set(zipfile.ZipFile(wheel).namelist())
    expected = {f for f in files if f.split("/", 1)[0] in PACKAGES}
    assert any(f.endswith(".urdf") for f in expected) and any(f.endswith("py.typed") for f in expected)
    missing = sorted(expected - shipped)
    assert not missing, f"files of the packages the wheel lacks: {missing}"
    meta = next(n for n in shipped if n.endswith(".dist-info/entry_points.txt"))
    entry_points = zipfile.ZipFile(wheel).read(meta).decode()
    assert "cogskills = cogskills.cli:main" in entry_points and "[cogskills.commands]" in entry_points


def test_the_installed_wheel_runs_the_tour_from_outside_the_source_tree(
    dist: tuple[Path, Path, list[str]], tmp_path: Path
) -> None:
    wheel, _, _ = dist
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, symlinks=os.name != "nt").create(env_dir)
    py = env_dir / ("Scripts" if os.name == "nt" else "bin") / "python"
    purelib = Path(
        _run(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp_path).stdout.strip()
    )
    # the dependencies already installed, after the environment's own folder (the wheel's modules win)
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (purelib / "_cogskills_test_deps.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    _run(py, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", wheel, cwd=tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    where = json.loads(
        _run(
            py,
            "-c",
            "import json, cogskills, scenarios, importlib.metadata as m; "
            "print(json.dumps([cogskills.__file__, scenarios.__file__, str(m.distribution('cogskills')._path)]))",
            cwd=work,
        ).stdout
    )
    for path in where:
        assert Path(path).resolve().is_relative_to(env_dir.resolve()), f"{path} is not the wheel's"
    script = env_dir / ("Scripts" if os.name == "nt" else "bin") / "cogskills"
    from cogskills import __version__

    assert _run(script, "--version", cwd=work).stdout.strip() == f"cogskills {__version__}"
    db = f"sqlite:///{work / 'tour.db'}"
    rec = json.loads(_run(script, "record", "valve", "--attempts", "1", "--no-progress", "--db", db, cwd=work).stdout)
    assert rec["attempts"] == 1 and rec["registered"]["new"] == 1
    stats = _run(script, "memory", "stats", "--db", db, cwd=work).stdout
    assert "demonstrations: 1" in stats
    assert "_shtab_cogskills" in _run(script, "completion", "bash", cwd=work).stdout
