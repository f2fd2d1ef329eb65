"""Run many episodes: in this process, on local worker processes, or on Ray.

Episodes are independent and seeded, so every backend gives the same
results, returned in the order of the specs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import cogskills.tasks  # noqa: F401  (registers the built-in tasks' skills with the executor)
from cogskills._limits import check_workers
from cogskills.progress import bar
from cogskills.validation import ValidationError

from ._episodes import run_episode

__all__ = ["run_episodes"]


def _run_one(args: tuple[Mapping[str, Any], str, str | None]) -> dict[str, Any]:
    return run_episode(*args)


def run_episodes(
    specs: Sequence[Mapping[str, Any]],
    db_url: str,
    *,
    workers: int = 1,
    ray: str | None = None,
    log_dir: str | os.PathLike[str] | None = None,
    progress: bool | None = None,
    desc: str = "episodes",
) -> list[dict[str, Any]]:
    """Run episodes locally (``workers`` processes) or on Ray (``ray`` = address, ``"auto"`` or ``"local"``).

    Parameters
    ----------
    specs : sequence of dict
        Episode specs (:func:`valve_specs`, :func:`pick_specs`).
    db_url : str
        The skill memory every episode reads.
    workers : int, default=1
        Local processes (spawned): at most ``max_workers()`` of the limit table (docs/limits.md:
        the CPU cores, at least 2), and never more than there are episodes.
    ray : str, optional
        Ray address instead of local processes.
    log_dir : path, optional
        Folder of the run logs (created by the caller).
    progress : bool or None, default=None
        Progress bar (see :func:`cogskills.progress.bar`).
    desc : str, default="episodes"
        Label of the progress bar.

    Returns
    -------
    list of dict
        One result per spec, in order.
    """
    ld = None if log_dir is None else str(log_dir)
    jobs = [(dict(s), db_url, ld) for s in specs]
    if ray is not None:
        return _run_ray(jobs, ray, progress, desc)
    check_workers("--workers", workers)
    if workers == 1 or len(jobs) <= 1:
        return list(bar((_run_one(j) for j in jobs), total=len(jobs), desc=desc, enabled=progress))
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=mp.get_context("spawn")) as pool:
        return list(bar(pool.map(_run_one, jobs, chunksize=1), total=len(jobs), desc=desc, enabled=progress))


def _run_ray(jobs: list[tuple[Any, ...]], address: str, progress: bool | None, desc: str) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise ValidationError("--ray needs the ray package: pip install 'cogskills[ray]'") from None
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_run_one)
        refs = [remote.remote(j) for j in jobs]
        out: list[dict[str, Any]] = [ray.get(r) for r in bar(refs, desc=desc, enabled=progress)]
    finally:
        if started:
            ray.shutdown()
    return out
