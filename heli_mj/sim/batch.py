"""Many closed loops at once: the compiled kernel on every core, one run per thread at a time.

:func:`simulate_batch` runs ``N`` simulations of one scenario, each on its own
compiled model (its own physical parameters) and its own ``MjData``, with its own
noise seed and initial-condition offset, spread over a thread pool (all cores by
default; the kernel releases the GIL). It is the same kernel
(:mod:`heli_mj.sim.kernel`) as :func:`heli_mj.sim.simulate.simulate`, so each of its
results is bit-identical to the single run with the same inputs (tested).

The controllers are designed once, for ``design_params`` (default: the nominal
parameters), and flown on every plant: a robustness run, as the report's
"worst case" analysis means it.

:func:`simulate_resolved` is the one path of every closed-loop run: :func:`simulate_batch` reaches it after
resolving its options once, :func:`heli_mj.sim.simulate.simulate` with one plant; :func:`make_result` turns
the kernel's record into each run's :class:`~heli_mj.sim.result.Result`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from controllers.tuning import Tuning
from heli_mj.budget import check_record
from heli_mj.errors import InputError
from heli_mj.plant import names
from heli_mj.plant.params import Params
from heli_mj.sim.arguments import check_plant, check_plants, check_seeds, per_run
from heli_mj.sim.given import given_controller
from heli_mj.sim.result import AxisGains, Result, RunInfo
from heli_mj.sim.scenario import Scenario
from heli_mj.sim.setup import (
    Design,
    Prepared,
    RunOptions,
    prepare_runs,
    resolve_options,
    timestep_of,
    versions,
)

__all__ = ["make_result", "simulate_batch", "simulate_resolved"]


def simulate_batch(
    *,
    scenario: Scenario | str,
    params: Sequence[Params],
    travel: str | None = None,
    tuning: Tuning | str | None = None,
    design_params: Params | None = None,
    seeds: Sequence[int] | None = None,
    initial_offsets_deg: Sequence[tuple[float, float]] | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    nthread: int = 0,
    keep_qpos: bool = False,
    controller: str | None = None,
    gains: Any = None,
) -> list[Result]:
    """Fly ``scenario`` on ``len(params)`` rigs at once.

    Parameters
    ----------
    scenario
        A scenario, a shipped name or a TOML path.
    params
        One :class:`~heli_mj.plant.params.Params` per simulation (``N`` of them, N >= 1).
    travel, tuning, duration, control_period, quantize, noise_deg, controller, gains
        As :func:`heli_mj.sim.simulate.simulate`, shared by every simulation.
    design_params
        Parameters the controllers are designed for; default the nominal preset.
    seeds
        One noise seed per simulation; default the scenario's seed for all.
    initial_offsets_deg
        Per simulation ``(roll, pitch)`` offsets of the initial trimmed attitude, deg;
        the references still follow the scenario (an initial-condition error).
    nthread
        Threads running the simulations (0: every core this process may use).
    keep_qpos
        Keep each run's ``(n, nq)`` trajectory (memory: ``N (n+1) nq`` floats).

    Returns
    -------
    list of Result
        In the order of ``params``; ``Result.qpos`` is empty unless ``keep_qpos``.
    """
    plist = check_plants(params)
    dp = check_plant(design_params, name="design_params") if design_params is not None else Params()
    opts = resolve_options(
        scenario=scenario,
        travel=travel,
        tuning=tuning,
        duration=duration,
        control_period=control_period,
        quantize=quantize,
        noise_deg=noise_deg,
        seed=None,
        timestep=timestep_of(plist[0]),
        controller=controller,
        gains=None if gains is None else given_controller(gains),
    )
    seed_list, offsets = per_run(
        n=len(plist), seeds=seeds, initial_offsets_deg=initial_offsets_deg, default_seed=opts.seed
    )
    return simulate_resolved(
        opts=opts,
        params=plist,
        design_params=dp,
        seeds=seed_list,
        initial_offsets=offsets,
        nthread=nthread,
        keep_qpos=keep_qpos,
    )


def simulate_resolved(
    *,
    opts: RunOptions,
    params: Sequence[Params],
    design_params: Params,
    seeds: Sequence[int],
    initial_offsets: Sequence[tuple[float, float]] | None = None,
    nthread: int = 0,
    keep_qpos: bool = False,
    prepared: Callable[[Prepared, int], None] | None = None,
) -> list[Result]:
    """Fly ``len(params)`` runs of options resolved once (:func:`~heli_mj.sim.setup.resolve_options`).

    The one path every run takes: :func:`simulate_batch` after checking its arguments,
    :func:`heli_mj.sim.simulate.simulate` with one plant (``nthread=1``, ``keep_qpos=True``), and a caller
    that resolved a run's options already (the command line, to refuse bad input before any work) without
    resolving them again.

    Parameters
    ----------
    opts
        The run's options (scenario, travel, tuning, duration, control period, sensors, seed).
    params
        One plant per simulation (N >= 1).
    design_params
        Parameters the controllers are designed for.
    seeds
        One noise seed per simulation (non-negative integers).
    initial_offsets
        Per simulation ``(roll, pitch)`` offsets of the initial trimmed attitude, rad; default none.
    nthread
        Threads running the simulations (0: every core this process may use).
    keep_qpos
        Keep each run's ``(n, nq)`` trajectory.
    prepared
        Called with each piece of prepared runs and the index of its first run, before they fly (a compiled
        controller's entry and states attached: :mod:`heli_mj.sim.user`).

    Returns
    -------
    list of Result
        In the order of ``params``.
    """
    from heli_mj.sim import kernel  # imported at the first run: it sets up numba and its cache (start-up time)

    plist = check_plants(params)
    seed_list = check_seeds(seeds, n=len(plist))
    check_plant(design_params, name="design_params")
    # Every run's record is alive until the last one is made into results: the size bounded before any work.
    check_record(
        duration=opts.duration,
        timestep=opts.duration / opts.n,
        nsim=len(plist),
        qpos_floats=len(names.JOINTS) if keep_qpos else 0,
        what=f"params ({len(plist)} simulations)",
    )
    offsets = list(initial_offsets) if initial_offsets is not None else None
    if offsets is not None and len(offsets) != len(plist):
        raise InputError(f"initial_offsets has {len(offsets)} entries; expected one per simulation ({len(plist)})")
    dp = design_params
    workers = min(kernel.threads(nthread), len(plist))
    # In pieces: this thread builds and trims the next piece's plants while the pool flies the
    # previous ones (the kernel holds no GIL). Each run is on its own model and data either way.
    # The first piece is one run per worker, so the pool starts at once.
    if workers <= 1:
        bounds = [0, len(plist)]
    else:
        size = max(1, math.ceil(len(plist) / (4 * workers)))
        bounds = [0, *range(workers, len(plist), size), len(plist)]
    results: list[Result] = []
    with contextlib.ExitStack() as stack:
        pool = None
        if workers > 1:
            pool = stack.enter_context(
                concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="heli-mj-kernel")
            )
        pending = []
        for lo, hi in itertools.pairwise(bounds):
            part = slice(lo, hi)
            prep = prepare_runs(
                opts=opts,
                params=plist[part],
                design_params=dp,
                seeds=seed_list[part],
                initial_offsets=offsets[part] if offsets is not None else None,
                keep_qpos=keep_qpos,
            )
            if prepared is not None:
                prepared(prep, lo)
            pending.append((lo, prep, kernel.start(prep=prep, executor=pool)))
        for lo, prep, finish in pending:
            sig, qpos, kept, status = finish()
            results.extend(
                make_result(
                    opts=opts,
                    prep=prep,
                    sim=j,
                    sig=sig,
                    qpos=qpos,
                    kept=int(kept[j]),
                    status=status[j],
                    params=plist[lo + j],
                    design_params=dp,
                    seed=seed_list[lo + j],
                )
                for j in range(len(prep.models))
            )
    return results


def make_result(
    *,
    opts: RunOptions,
    prep: Prepared,
    sim: int,
    sig: dict[str, np.ndarray],
    qpos: np.ndarray | None,
    kept: int,
    status: str,
    params: Params,
    design_params: Params,
    seed: int,
) -> Result:
    """Simulation ``sim``'s :class:`~heli_mj.sim.result.Result` out of the kernel's ``(nsim, n+1)`` record.

    The signals are views of rows of the record (no copies).
    """
    signals = {key: v[sim, :kept] for key, v in sig.items()}
    q = qpos[sim, :kept] if qpos is not None else np.zeros((kept, 0))
    info = RunInfo(
        scenario=prep.scenario or opts.scenario,
        tuning=opts.tuning,
        controller=opts.controller,
        travel=opts.travel,
        params=params,
        design_params=design_params,
        control_period_s=opts.period,
        timestep_s=float(prep.models[sim].opt.timestep),
        quantize=opts.quantize,
        noise_deg=math.degrees(opts.noise),
        seed=seed,
        V_coll0=design_params.V_coll0,
        initial_trim=prep.trims[sim],
        gains={key: _gains(design) for key, design in prep.designs.items()},
        versions=dict(versions()),
    )
    alarms = prep.alarms[sim] if prep.alarms is not None else ()
    return Result(signals=signals, qpos=q, info=info, status=status, alarms=alarms)


def _gains(design: Design) -> AxisGains:
    """A design's gains as the result keeps them (:attr:`controllers.lq.Design.gains`, flattened)."""
    g = design.gains
    return AxisGains(
        K=tuple(float(k) for k in np.asarray(g.K).ravel()),
        L=None if g.L is None else tuple(float(v) for v in np.asarray(g.L).ravel()),
        Nbar=None if g.Nbar is None else float(g.Nbar[0, 0]),
    )
