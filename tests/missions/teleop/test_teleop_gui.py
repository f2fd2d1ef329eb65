"""The teleoperation GUI under a virtual X display (Xvfb): a replay with the monitor drawn, a screenshot, the keyboard."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys

import numpy as np
import pytest

from missions.teleop import PHASE_COLORS

SCRIPT = '{"t": 0.0, "tool": [0.05, 0.0, -0.05, 0.0], "gripper": false}\n{"t": 1.0}\n{"t": 1.5, "done": true}\n'


@pytest.fixture(scope="module")
def display():
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb); the GUI test needs a virtual X display")
    r, w = os.pipe()
    # -displayfd: Xvfb picks a free display itself and writes its number when it is ready
    proc = subprocess.Popen(
        [exe, "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], 30.0)
        number = os.read(r, 64).decode().strip() if ready else ""
        if not number:
            raise RuntimeError("Xvfb did not report a display within 30 s")
        yield f":{number}"
    finally:
        os.close(r)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()


def _teleop(display, *argv, timeout=240):
    env = {**os.environ, "DISPLAY": display}
    env.pop("WAYLAND_DISPLAY", None)
    return subprocess.run(
        [sys.executable, "-m", "missions._teleop_cli", "teleop", *argv],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_a_replay_in_the_gui_draws_the_monitor_and_saves_a_screenshot(display, tmp_path):
    from PIL import Image

    script = tmp_path / "short.jsonl"
    script.write_text(SCRIPT)
    png = tmp_path / "gui.png"
    res = _teleop(
        display, "pick", "--replay", str(script), "--seed", "3", "--gui", "--screenshot", str(png), "--no-register"
    )
    assert res.returncode == 0, res.stderr[-2000:]
    (r,) = json.loads(res.stdout.strip().splitlines()[-1])["results"]
    assert r["reason"] == "done" and r["screenshot"] == str(png)
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.std() > 10.0  # a rendered scene, not a blank window
    if shutil.which("xwd"):
        assert img.shape == (800, 1280, 3)  # the whole X screen
        # the monitor's first line is drawn in the phase's colour (approach: blue)
        blue = np.round(np.array(PHASE_COLORS["approach"]) * 255)
        near = np.abs(img - blue).sum(axis=2) < 60
        assert near.sum() > 30, "the monitor overlay is not on the screen"


def test_the_keyboard_drives_a_live_attempt_in_the_gui(display):
    res = _teleop(display, "pick", "--input", "keyboard", "--seed", "3", "--time-limit", "0.5", "--no-register")
    assert res.returncode == 0, res.stderr[-2000:]
    (r,) = json.loads(res.stdout.strip().splitlines()[-1])["results"]
    assert r["reason"] == "time limit" and r["kept"] and r["samples"] == 11
