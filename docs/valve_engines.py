"""Draw ``docs/img/valve_engines.png``: one valve attempt at the same instant in PyBullet and in MuJoCo.

One learned skill memory (trained from the scripted teacher's PyBullet
demonstrations, development seeds 1000-1003 in calm water and 1100-1103 in a
high current) runs the same p-DMP valve episode (development campaign seed
``--seed``, the engine a setting of the world only) in each engine's world.
Each world is drawn the first time its grip rule engages the V-tool with the
T-bar, from the same camera (PyBullet's TinyRenderer and MuJoCo's own
renderer, ``MUJOCO_GL=egl`` by default), and the two pictures are written
side by side, each captioned with its engine and the attempt's time.

    MUJOCO_GL=egl .venv/bin/python docs/valve_engines.py [docs/img/valve_engines.png] [--seed 700]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: a context without a display

import numpy as np

#: the camera on the target valve, from above the arm on the vehicle's port side (PyBullet's yaw
#: and pitch, degrees; distance m)
CAMERA = {"distance": 1.1, "yaw": -145.0, "pitch": -30.0, "width": 640, "height": 480}


class _Engaged(BaseException):
    """Ends an episode once its picture is taken (past the episode's own handling of faults)."""


def _memory(url: str) -> None:
    from cogskills.memory import SkillMemory
    from scenarios.expert import record_valve
    from trainers import train

    demos = record_valve(4, current="none", seed=1000) + record_valve(4, current="high", seed=1100)
    with SkillMemory(url) as memory:
        memory.register(demos)
        train(memory, random_state=0)


def _picture(spec: dict[str, Any], url: str) -> tuple[np.ndarray, float]:
    """The world of ``spec`` drawn when the grip first engages; the attempt's time then, s."""
    from missions.campaigns import run_episode

    world: dict[str, Any] = {}
    shot: dict[str, Any] = {}

    class Watch:
        def __init__(self, robot: Any) -> None:
            self._robot = robot

        def __getattr__(self, name: str) -> Any:
            return getattr(self._robot, name)

        def advance(self, duration: float) -> Any:
            obs = self._robot.advance(duration)
            w = world["w"]
            if w.engaged and not shot:
                shot["t"] = w.attempt_time
                shot["img"] = _draw(w)
                raise _Engaged
            return obs

    try:
        run_episode(spec, url, watch=Watch, perturb=lambda w: world.update(w=w))
    except _Engaged:
        pass
    if not shot:
        raise SystemExit(f"valve_engines: the grip never engaged in the {spec['engine']} world; try another --seed")
    return shot["img"], shot["t"]


def _draw(world: Any) -> np.ndarray:
    """The world's snapshot (its own engine's renderer), the camera on the target valve."""
    from PIL import Image

    with tempfile.TemporaryDirectory() as tmp:
        path = world.snapshot(Path(tmp) / "pic.png", target=tuple(world.valve_origin), **CAMERA)
        return np.asarray(Image.open(path).convert("RGB"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="docs/img/valve_engines.png")
    ap.add_argument("--seed", type=int, default=700, help="development campaign seed (below 10000)")
    args = ap.parse_args(argv)
    if not 0 <= args.seed < 10000:
        raise SystemExit("valve_engines: --seed must be a development seed (0-9999)")
    from PIL import Image, ImageDraw

    from missions.campaigns import valve_specs

    spec = valve_specs([args.seed], strategies=("pdmp",), turns=1, levels=("none",))[0]
    with tempfile.TemporaryDirectory(prefix="cogskills-engines-") as tmp:
        url = f"sqlite:///{Path(tmp) / 'memory.db'}"
        _memory(url)
        panels = []
        for engine in ("pybullet", "mujoco"):
            img, t = _picture({**spec, "engine": engine}, url)
            pic = Image.fromarray(img)
            ImageDraw.Draw(pic).text((12, 10), f"{engine}: grip engaged at {t:.1f} s", fill=(20, 20, 20))
            panels.append(pic)
    out = Image.new("RGB", (sum(p.width for p in panels), max(p.height for p in panels)), "white")
    x = 0
    for p in panels:
        out.paste(p, (x, 0))
        x += p.width
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    out.save(args.out)
    print(f"{args.out}: world seed {spec['world_seed']}, valve {spec['valve']}, calm water")
    return 0


if __name__ == "__main__":
    sys.exit(main())
