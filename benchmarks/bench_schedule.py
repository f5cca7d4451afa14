"""Benchmark row (s): the compiled loop's time per step flying a scheduled design vs the fixed design it schedules.

One 20-s free-rig case with a point change (pitch reference +15 deg at 1 s, travel +30 deg at 8 s), flown
by ``travel-dofb`` and ``travel-dofb-scheduled`` (its records at 11 pitch points blended at the expected
pitch: re-blended per 1e-4 rad of its swing), ``prepare_runs`` then ``kernel.run`` on one thread, the loop alone timed. The repeats alternate
between the two so that load on a shared machine falls on both alike; the ratio of the bests is the
scheduling's cost (target: at most 1.10).
"""

from __future__ import annotations

import time
from typing import Any

from heli_mj.plant.params import Params
from heli_mj.sim import kernel
from heli_mj.sim.scenario import Scenario, parse_scenario
from heli_mj.sim.setup import prepare_runs, resolve_options

DURATION = 20.0
CONTROLLERS = ("travel-dofb", "travel-dofb-scheduled")


def scenario() -> Scenario:
    """The timed case: pitch +15 deg at 1 s (the point changes), travel +30 deg at 8 s, 20 s, free rig."""
    steps = [
        {"axis": "pitch", "size_deg": 15.0, "time_s": 1.0},
        {"axis": "travel", "size_deg": 30.0, "time_s": 8.0},
    ]
    doc = {"duration_s": DURATION, "controller": CONTROLLERS[0], "travel": "free", "steps": steps}
    return parse_scenario(doc, name="bench-schedule")


def loop_times(*, repeats: int) -> dict[str, list[float]]:
    """Per controller, the compiled loop's time per step of each repeat (µs/step), alternating (after a warm-up)."""
    sc, p = scenario(), Params()
    out: dict[str, list[float]] = {c: [] for c in CONTROLLERS}
    for rep in range(repeats + 1):
        for c in CONTROLLERS:
            opts = resolve_options(scenario=sc, controller=c)
            prep = prepare_runs(opts=opts, params=[p], design_params=p, seeds=[opts.seed])
            t0 = time.perf_counter()
            status = kernel.run(prep=prep, nthread=1)[3]
            t1 = time.perf_counter()
            assert status == ["ok"], status
            if rep:
                out[c].append((t1 - t0) / (opts.n + 1) * 1e6)
    return out


def schedule_cost(b: Any, *, repeats: int) -> None:
    """Rows ``s_fixed`` and ``s_scheduled`` of bench ``b`` (its ``add``)."""
    times = loop_times(repeats=repeats)
    note = "pitch +15 deg at 1 s, travel +30 deg at 8 s, 20 s; kernel.run alone, 1 thread, alternating repeats"
    b.add("s_fixed", "(s) compiled loop per step, travel-dofb (fixed)", "µs/step", times[CONTROLLERS[0]], note=note)
    b.add(
        "s_scheduled", "(s) compiled loop per step, travel-dofb-scheduled", "µs/step", times[CONTROLLERS[1]], note=note
    )
