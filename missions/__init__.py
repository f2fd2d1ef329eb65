"""The application: the whole loop over the worlds, the trainers and the library.

- :mod:`missions.campaigns`: the main job as one list of stages (demonstrations,
  training, autonomous campaigns, the results page) and the campaign API;
- :mod:`missions.teleop`: teleoperation sessions, a person's input turned into
  labelled demonstrations in the skill memory (Santos et al.; Carrera et al.);
- ``_cli`` and ``_teleop_cli``: the ``cogskills`` command families that need a
  world or the trainers (``record``, ``run``, ``autonomy``, ``pipeline``,
  ``snapshot``, ``teleop``), found through the ``cogskills.commands`` entry points.

Layers: this package sits above :mod:`scenarios` (the worlds) and :mod:`trainers`,
which never import it; both sit above :mod:`cogskills` and :mod:`memory_db`.
"""

from __future__ import annotations

# the worlds first: importing scenarios loads PyBullet with its C-level banner kept off
# stderr, so the modules below that import pybullet find it loaded and stay quiet
import scenarios as _scenarios  # noqa: F401

__all__: list[str] = []
