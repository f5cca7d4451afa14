"""Rendering several runs' videos at once: one here, or a pool of worker processes on all cores.

Each worker has its own EGL context; the workers die with the parent (``PR_SET_PDEATHSIG`` on
Linux) and are stopped (SIGTERM, then SIGKILL) if the rendering is interrupted or fails, so none
is left behind and no partial video stays (:mod:`heli_mj.files`).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import multiprocessing
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from heli_mj.files import init_worker, signals_deferred, stop_processes, wait_results, worker_job
from heli_mj.media.video import render_video
from heli_mj.plant.model import Travel, build_model
from heli_mj.plant.params import Params
from heli_mj.sim.result import Result

__all__ = ["VideoJob", "render_videos"]


@dataclass(frozen=True)
class VideoJob:
    """One video to render: a run, the rig it flew (its parameters and travel), where to write it, and
    :func:`~heli_mj.media.video.render_video`'s options (``fps``, ``width``, ``height``, ``camera``, ``overlay``,
    ``quality``)."""

    result: Result
    params: Params
    travel: Travel
    path: Path
    options: Mapping[str, Any] = field(default_factory=dict)


def _render_one(job: VideoJob) -> str:
    """Render one job (here, or in a worker process: module-level, so it pickles)."""
    scene = build_model(params=job.params, travel=job.travel)
    render_video(result=job.result, path=job.path, model=scene, **job.options)
    return str(job.path)


def _render_in_worker(job: VideoJob) -> str:
    """:func:`_render_one` in a render worker: SIGTERM unwinds it (no partial video left) and ends the worker."""
    with worker_job():
        return _render_one(job)


def render_videos(
    *, jobs: Sequence[VideoJob], workers: int | None = None, progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Render every job's video: in this process for one worker, else on a pool of worker processes.

    Parameters
    ----------
    jobs
        The videos to render.
    workers
        Worker processes (default: one per core, at most one per job); 1 renders here.
    progress
        Called with each progress line (ending in a newline) as the rendering goes.

    Returns
    -------
    list of pathlib.Path
        The videos written, in the order of ``jobs``.
    """
    say = progress or (lambda text: None)
    n = len(jobs)
    workers = max(1, min(n, workers if workers is not None else os.cpu_count() or 1))
    if workers == 1:
        for k, job in enumerate(jobs, start=1):
            say(f"rendering {job.path.name} ({k}/{n}) ...\n")
            _render_one(job)
        return [job.path for job in jobs]
    say(f"rendering {n} videos on {workers} processes ...\n")
    ctx = multiprocessing.get_context("spawn")
    before = set(multiprocessing.active_children())
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=functools.partial(init_worker, parent_pid=os.getpid())
    )
    try:
        with signals_deferred():  # the workers start with stop signals blocked until init_worker has run
            futures = [pool.submit(_render_in_worker, job) for job in jobs]
        with contextlib.closing(wait_results(futures)) as rendered:  # a stop ends the wait
            for k, done in enumerate(rendered, start=1):
                say(f"  [{k}/{n}] {done}\n")
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        stop_processes([p for p in multiprocessing.active_children() if p not in before])
        raise
    pool.shutdown()
    return [job.path for job in jobs]
