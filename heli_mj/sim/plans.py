"""A scenario's planned steps made for the design a run flies: the one place a plan meets a run.

It sits with the run's preparation (:mod:`heli_mj.sim.setup` calls it): the planner
(:mod:`heli_mj.plan`) sits below the simulator and gets its limits from here, the step's roll limit,
the design voltage of the scenario's specs (:meth:`~heli_mj.sim.scenario.Scenario.all_specs`: the tighter
of ``max_abs_V_cyc_V`` and ``max_abs_dV_coll_V``, 5 V by default, :data:`~heli_mj.sim.scenario.DEFAULT_SPECS`)
and the settling band :data:`~heli_mj.sim.metrics.SETTLING_BAND`.

:func:`planned` replaces every step with ``plan = "min-time"`` by the same step carrying its plan
(:func:`heli_mj.plan.travel.plan_travel`: the reference profile, the linear loop's settling time,
the rig's minimum-time bound), made for the run's compensator record on the design's
linearisation at the pitch reference when the step starts. A scheduled design
(:class:`~controllers.schedule.Schedule`) is planned on the record it flies there,
:meth:`Schedule.at` of that pitch: a grid point's own design, or the blend of its two neighbours
(its trim feed-forward and state offsets are the operating point's, so the loop's deviations from
it are that record's ``Phi``, ``G``, ``H``, ``D``, as a fixed design's are). Plans are remembered per design and step, so a
batch, a sweep and the envelope plan each manoeuvre once per process.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Hashable, Mapping
from dataclasses import replace

from controllers.compensator import Compensator
from controllers.schedule import Schedule
from heli_mj.errors import InputError
from heli_mj.plan.travel import Limits, TravelPlan, plan_travel
from heli_mj.plant.params import Params
from heli_mj.sim.metrics import SETTLING_BAND
from heli_mj.sim.scenario import Scenario, Step

__all__ = ["planned"]

_PLANS: dict[tuple[Hashable, ...], TravelPlan] = {}
_LOCK = threading.Lock()


def _record(compensators: Mapping[str, Compensator | Schedule], pitch: float) -> Compensator:
    """The one record that follows a travel reference, as flown at pitch reference ``pitch`` (rad).

    A schedule's is the record it flies there (:meth:`Schedule.at`), provided the schedule is on the pitch
    reference: one scheduled on another variable has no single record to plan on.
    """
    found = [c for c in compensators.values() if "travel" in c.references]
    if len(found) != 1:
        raise InputError(
            "a planned travel step (plan = 'min-time') needs a controller that follows a travel reference "
            "(a coupled free-rig design, e.g. travel-dofb); this one follows "
            + ", ".join(sorted({r for c in compensators.values() for r in c.references}))
        )
    rec = found[0]
    if isinstance(rec, Schedule):
        if rec.variable != "pitch":
            raise InputError(
                f"a planned travel step is planned on the record flown at the step's pitch reference; this schedule "
                f"is on {rec.variable!r}; valid: a design scheduled on 'pitch' (e.g. travel-dofb-scheduled)"
            )
        return rec.at(pitch)
    return rec


def planned(
    *,
    scenario: Scenario,
    compensators: Mapping[str, Compensator | Schedule],
    params: Params,
    key: tuple[Hashable, ...],
) -> Scenario:
    """``scenario`` with each planned step's plan made for ``compensators`` (unchanged if none is planned).

    Parameters
    ----------
    scenario
        The run's scenario.
    compensators
        The records the run flies (:class:`~heli_mj.sim.setup.Prepared`'s).
    params
        The parameters the design is made for (the plan's linearisation).
    key
        What identifies the design (controller, tuning, parameters, rig, period): plans are remembered by it.

    Raises
    ------
    InputError
        A planned step with a controller that does not follow travel, or no plan within the step's limits.
    """
    if not any(s.plan for s in scenario.steps):
        return scenario
    specs = scenario.all_specs()
    voltage = min(specs["max_abs_V_cyc_V"], specs["max_abs_dV_coll_V"])  # Limits.voltage bounds both
    steps: list[Step] = []
    for s in scenario.steps:
        if not s.plan or s.profile:
            steps.append(s)
            continue
        pitch = scenario.reference("pitch", s.time)  # the operating pitch when the step starts
        record = _record(compensators, pitch)
        at = (*key, s.plan, s.size, s.roll_limit, voltage, pitch)
        with _LOCK:
            plan = _PLANS.get(at)
        if plan is None:
            plan = plan_travel(
                record=record,
                params=params,
                pitch=pitch,
                size=s.size,
                limits=Limits(roll=s.roll_limit, voltage=voltage, band=SETTLING_BAND),
            )
            with _LOCK:
                _PLANS[at] = plan
        end = s.time + plan.dt * (len(plan.fraction) - 1)
        if end >= scenario.duration:
            raise InputError(
                f"the planned travel step of {math.degrees(s.size):g} deg at t={s.time:g} s of {scenario.name!r} "
                f"takes {end - s.time:.4g} s, past duration_s={scenario.duration:g}; valid: a longer duration"
            )
        steps.append(
            replace(s, profile=plan.fraction, profile_dt=plan.dt, planned_s=plan.settling_s, bound_s=plan.bound_s)
        )
    return replace(scenario, steps=tuple(steps))
