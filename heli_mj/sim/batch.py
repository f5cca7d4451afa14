"""Many closed loops at once: ``mujoco.batch.Batch`` for the physics, NumPy for the controllers.

:func:`simulate_batch` runs ``N`` simulations of one scenario, each on its own
compiled model (its own physical parameters), with its own noise seed and
initial-condition offset, all stepped together: the physics by
``mujoco.batch.Batch`` on a thread pool (all cores by default), the discrete
controllers as one set of ``(N, ...)`` arrays. It is the same engine
(:mod:`heli_mj.sim.engine`) as :func:`heli_mj.sim.simulate.simulate`, so each of its
results equals the single run with the same inputs (tested to 1e-12).

The controllers are designed once, for ``design_params`` (default: the nominal
parameters), and flown on every plant: a robustness run, as the report's
"worst case" analysis means it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from controllers.tuning import Tuning
from heli_mj.plant.params import Params
from heli_mj.sim.engine import BatchBackend, run_engine
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import Scenario
from heli_mj.sim.setup import prepare_runs, resolve_options, timestep_of
from heli_mj.sim.simulate import make_result

__all__ = ["simulate_batch"]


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
) -> list[Result]:
    """Fly ``scenario`` on ``len(params)`` rigs at once.

    Parameters
    ----------
    scenario
        A scenario, a shipped name or a TOML path.
    params
        One :class:`~heli_mj.plant.params.Params` per simulation (``N`` of them, N >= 1).
    travel, tuning, duration, control_period, quantize, noise_deg
        As :func:`heli_mj.sim.simulate.simulate`, shared by every simulation.
    design_params
        Parameters the controllers are designed for; default the nominal preset.
    seeds
        One noise seed per simulation; default the scenario's seed for all.
    initial_offsets_deg
        Per simulation ``(roll, pitch)`` offsets of the initial trimmed attitude, deg;
        the references still follow the scenario (an initial-condition error).
    nthread
        Threads for the physics (0: all cores).
    keep_qpos
        Keep each run's ``(n, nq)`` trajectory (memory: ``N (n+1) nq`` floats).

    Returns
    -------
    list of Result
        In the order of ``params``; ``Result.qpos`` is empty unless ``keep_qpos``.
    """
    plist = list(params)
    if not plist:
        raise ValueError("params is empty; give at least one Params")
    dp = design_params if design_params is not None else Params()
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
    )
    seed_list = list(seeds) if seeds is not None else [opts.seed] * len(plist)
    if len(seed_list) != len(plist):
        raise ValueError(f"seeds has {len(seed_list)} entries; expected one per simulation ({len(plist)})")
    offsets = None
    if initial_offsets_deg is not None:
        if len(initial_offsets_deg) != len(plist):
            raise ValueError(f"initial_offsets_deg has {len(initial_offsets_deg)} entries; expected {len(plist)}")
        offsets = [(math.radians(r), math.radians(p)) for r, p in initial_offsets_deg]
    prep = prepare_runs(
        opts=opts, params=plist, design_params=dp, seeds=seed_list, initial_offsets=offsets, keep_qpos=keep_qpos
    )
    backend = BatchBackend(prep.models, prep.datas, nthread=nthread)
    sig, qpos, kept, status = run_engine(backend=backend, controllers=prep.controllers, inp=prep.inputs)
    return [
        make_result(
            opts=opts,
            prep=prep,
            sim=i,
            sig=sig,
            qpos=qpos,
            kept=int(kept[i]),
            status=status[i],
            params=plist[i],
            design_params=dp,
            seed=seed_list[i],
        )
        for i in range(len(plist))
    ]
