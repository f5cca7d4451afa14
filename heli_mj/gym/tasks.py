"""The rig's Gymnasium tasks and an environment's options, resolved once (no Gymnasium import here).

A task is a scenario flown by an agent: the shipped scenarios of :mod:`heli_mj.sim.scenario` (its references,
its rig, its sensor model, disturbances and faults) or a level hover, with the controller replaced by
:data:`~heli_mj.sim.scenario.EXTERNAL` (the agent's voltages, :mod:`heli_mj.sim.fleet`), the axes its reward
scores, the episode's length and how far from the trim an episode may start.

:func:`configure` resolves a task and the caller's overrides into an :class:`EnvConfig` through the one run
set-up (:func:`heli_mj.sim.setup.resolve_options`): a bad value raises :class:`~heli_mj.errors.InputError`
naming it and what is valid, before anything is built.
"""

from __future__ import annotations

import inspect
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heli_mj.errors import InputError
from heli_mj.plant.params import Params
from heli_mj.plant.rig import DEFAULT_RIG, load_rig
from heli_mj.sim.scenario import DEFAULT_SPECS, EXTERNAL, Scenario, as_scenario, load_scenario, parse_scenario
from heli_mj.sim.setup import RunOptions, resolve_options, timestep_of

__all__ = [
    "ACTIONS",
    "DEFAULT_CONTROL_PERIOD",
    "OBSERVATIONS",
    "TASKS",
    "TERMINATIONS",
    "EnvConfig",
    "Task",
    "configure",
    "hover_scenario",
]

#: The environment's default step: one control period of 10 ms (10 physics steps of 1 ms).
DEFAULT_CONTROL_PERIOD = 0.01
#: Observation layouts (:mod:`heli_mj.gym.spaces`): the encoders and references, or the full state too.
OBSERVATIONS = ("encoders", "state")
#: Action layouts (:mod:`heli_mj.gym.spaces`): normalised to [-1, 1], or the channel voltages in V.
ACTIONS = ("normalized", "volts")
#: What may end an episode besides divergence (which always does): the health monitor's alarms.
TERMINATIONS = ("stop_contact", "saturation")


@dataclass(frozen=True)
class Task:
    """One registered task.

    Attributes
    ----------
    name
        The id's name (``HeliMJ/<name>-v0``).
    scenario
        A shipped scenario, or ``"hover"`` (:func:`hover_scenario`: level, no reference step).
    travel
        ``locked`` or ``free``.
    tracked
        The reference axes the reward scores (``roll``, ``pitch``, ``travel``).
    init_deg
        Half-width of the uniform random start offset of roll and pitch from the trim, deg.
    duration
        The episode's length, s (None: the scenario's).
    description
        One line.
    """

    name: str
    scenario: str
    travel: str
    tracked: tuple[str, ...]
    init_deg: float
    duration: float | None
    description: str


#: The registered tasks, by name.
TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("Stabilise-Locked", "hover", "locked", ("roll", "pitch"), 10.0, 10.0,
             "locked rig: recover level hover from a random attitude (roll, pitch within +-10 deg)"),
        Task("Stabilise-Free", "hover", "free", ("roll", "pitch", "travel"), 10.0, 10.0,
             "free rig: recover level hover and hold travel from a random attitude (within +-10 deg)"),
        Task("Track-Locked", "pitch+15-roll20", "locked", ("roll", "pitch"), 0.0, None,
             "locked rig: the report's pitch step +15 deg with roll held at 20 deg (Table 2, row 6)"),
        Task("Track-Free", "pitch+15-travel-held", "free", ("pitch", "travel"), 0.0, None,
             "free rig: the pitch step +15 deg with travel held, quantised noisy encoders"),
        Task("Travel30", "travel+30", "free", ("pitch", "travel"), 0.0, None,
             "free rig: a travel step of +30 deg, pitch held"),
        Task("Travel90", "travel+90-pitch+10", "free", ("pitch", "travel"), 0.0, None,
             "free rig: a travel step of +90 deg with a pitch step of +10 deg"),
        Task("TravelCircuit", "travel-circuit", "free", ("pitch", "travel"), 0.0, None,
             "free rig: a 360-deg travel circuit, four 90-deg ramps, pitch +5 deg"),
    )
}  # fmt: skip


def hover_scenario(*, travel: str, duration: float) -> Scenario:
    """Level hover with no reference step, flown :data:`~heli_mj.sim.scenario.EXTERNAL` (the scenario schema's
    document, read by :func:`~heli_mj.sim.scenario.parse_scenario`)."""
    doc = {
        "description": "Level hover: references at zero, no step; the agent's voltages.",
        "duration_s": duration,
        "controller": EXTERNAL,
        "travel": travel,
        "initial": {"roll_deg": 0.0, "pitch_deg": 0.0},
    }
    return parse_scenario(doc, name="hover")


@dataclass(frozen=True)
class EnvConfig:
    """An environment's resolved options (SI units).

    ``opts`` the run's options (scenario flown :data:`~heli_mj.sim.scenario.EXTERNAL`, at the control period
    that is one environment step); ``params`` the rig; ``tracked`` the reference axes (codes 0 roll, 1 pitch,
    2 travel) the reward scores; ``init`` the start offset's half-width (rad); ``v_cyc_max``, ``dv_coll_max``
    the action box's half-widths (V, the report's design limits, :data:`~heli_mj.sim.scenario.DEFAULT_SPECS`).
    """

    task: Task
    opts: RunOptions
    params: Params
    obs: str
    action: str
    terminate_on: tuple[str, ...]
    tracked: tuple[int, ...]
    init: float
    v_cyc_max: float
    dv_coll_max: float

    @property
    def steps(self) -> int:
        """Environment steps in an episode (the last one may be cut short by nothing: the duration is whole)."""
        return self.opts.n // self.opts.every


def _number(key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise InputError(f"{key}={value!r} must be a finite number")
    return float(value)


def _choice(key: str, value: object, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise InputError(f"{key}={value!r} is not valid; valid: {', '.join(valid)}")
    return str(value)


def configure(
    *,
    task: str = "Stabilise-Locked",
    scenario: Scenario | str | Path | None = None,
    travel: str | None = None,
    rig: str | Path | None = None,
    params: Params | None = None,
    duration: float | None = None,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    noise_deg: float | None = None,
    quantize: bool | None = None,
    obs: str = "encoders",
    action: str = "normalized",
    terminate_on: tuple[str, ...] | list[str] = TERMINATIONS,
    init_deg: float | None = None,
    **unknown: Any,
) -> EnvConfig:
    """A task with the caller's overrides, checked (see :class:`heli_mj.gym.env.HeliEnv` for each option).

    Raises
    ------
    InputError
        Naming the bad value (or an option that is none of these) and what is valid.
    """
    if unknown:
        valid = [n for n in inspect.signature(configure).parameters if n not in ("task", "unknown")]
        raise InputError(
            f"{', '.join(sorted(unknown))} is not an option of the HeliMJ environments; valid: {', '.join(valid)}"
        )
    if task not in TASKS:
        raise InputError(f"task={task!r} is not valid; valid: {', '.join(TASKS)}")
    t = TASKS[task]
    if params is not None and rig is not None:
        raise InputError(
            f"rig={str(rig)!r} and params: give one (params is a rig's Params, e.g. load_rig(...).params())"
        )
    if params is not None and not isinstance(params, Params):
        raise InputError(f"params={params!r} must be a heli_mj Params")
    p = params if params is not None else load_rig(rig if rig is not None else DEFAULT_RIG).params()
    rig_travel = travel if travel is not None else t.travel
    length = _number("duration", duration) if duration is not None else t.duration
    if scenario is not None:
        sc = as_scenario(scenario)
    elif t.scenario == "hover":
        if rig_travel not in ("free", "locked"):
            raise InputError(f"travel={rig_travel!r} is not valid; valid: free, locked")
        sc = hover_scenario(travel=rig_travel, duration=length if length is not None else 10.0)
    else:
        sc = load_scenario(t.scenario)
    period = _number("control_period", control_period)
    opts = resolve_options(
        scenario=sc,
        travel=rig_travel,
        duration=length,
        control_period=period,
        quantize=quantize,
        noise_deg=noise_deg,
        timestep=timestep_of(p),
        controller=EXTERNAL,
    )
    ends = tuple(terminate_on) if isinstance(terminate_on, tuple | list) else None
    if ends is None or any(e not in TERMINATIONS for e in ends):
        raise InputError(
            f"terminate_on={terminate_on!r} is not valid; valid: a list of {', '.join(TERMINATIONS)} "
            "(divergence always ends an episode)"
        )
    init = _number("init_deg", init_deg) if init_deg is not None else t.init_deg
    sc0 = opts.scenario
    room = min(
        p.roll_max - abs(sc0.initial_roll), sc0.initial_pitch - p.pitch_min, p.pitch_max - sc0.initial_pitch
    )  # how far the start may move before a hardware stop, rad
    if not 0.0 <= math.radians(init) < room:
        raise InputError(
            f"init_deg={init!r} is not valid; valid: 0 <= init_deg < {math.degrees(room):.4g} (the start of "
            f"{sc0.name!r} offset that far stays inside the hardware stops)"
        )
    tracked = t.tracked if opts.travel == "free" else tuple(a for a in t.tracked if a != "travel")
    return EnvConfig(
        task=t,
        opts=opts,
        params=p,
        obs=_choice("obs", obs, OBSERVATIONS),
        action=_choice("action", action, ACTIONS),
        terminate_on=ends,
        tracked=tuple(("roll", "pitch", "travel").index(a) for a in tracked),
        init=math.radians(init),
        v_cyc_max=DEFAULT_SPECS["max_abs_V_cyc_V"],
        dv_coll_max=DEFAULT_SPECS["max_abs_dV_coll_V"],
    )
