"""Scenarios as data: TOML files shipped in the package, or a user's own file.

Schema (:class:`ScenarioFile`, read by :mod:`controllers.schema`; angles in degrees, times in seconds; every
key is checked, unknown keys are refused)::

    name = "roll+15"                 # optional; default: the file's stem
    description = "..."              # optional
    group = "table2"                 # optional label (the shipped groups: table2, figures)
    order = 1                        # optional: position within the group (Table 2's row)
    duration_s = 20.0                # > 0
    controller = "dofb"              # lqr | lqservo | dofb | travel-lqservo | travel-dofb | external
    tuning = "table3"                # a shipped tuning name or a .toml path (relative to this file)
    travel = "free"                  # free | locked (the CLI's --travel overrides it)
    control_period_s = 0.001         # optional, a multiple of the model timestep

    [initial]                        # steady trimmed hover at these angles
    roll_deg = 0.0
    pitch_deg = 0.0

    [[steps]]                        # zero or more reference steps
    axis = "roll"                    # roll | pitch | travel (travel: the reference within +-720 deg)
    size_deg = 15.0
    time_s = 1.0
    ramp_s = 0.0                     # optional: take the step as a ramp over this many seconds

    [measurement]                    # optional
    quantize = false                 # encoder resolution (docs/model.md)
    noise_deg = 0.0                  # Gaussian noise, standard deviation
    seed = 0

    [specs]                          # optional: tighten a default or add one (see SPEC_NAMES)
    max_settling_time_s = 8.0
    expect_alarm = "innovation"      # optional: passes only if the health monitor raised this alarm kind

    [[disturbances]]                 # optional: torques and forces, see heli_mj.sim.faults
    [[faults]]                       # optional: rotor, encoder and amplifier faults, see heli_mj.sim.faults
"""

from __future__ import annotations

import importlib.resources
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, PlainValidator, model_validator

from controllers.schema import Choice, Number, Schema, Text, Valid, field_error, read_toml, validate
from heli_mj.errors import ScenarioError
from heli_mj.plant.params import Params
from heli_mj.sim.faults import ALARM_KINDS, Disturbance, Events, Fault

if TYPE_CHECKING:
    from heli_mj.plant.model import Travel

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_HELP",
    "COUPLED_CONTROLLERS",
    "DEFAULT_SPECS",
    "EXTERNAL",
    "MAX_TRAVEL_DEG",
    "PLANS",
    "PLAN_ROLL_LIMIT_DEG",
    "REFERENCE_AXES",
    "SPEC_NAMES",
    "TRAVEL_DEFAULT_SPECS",
    "Measurement",
    "Scenario",
    "ScenarioError",
    "ScenarioFile",
    "Step",
    "as_scenario",
    "is_coupled",
    "load_scenario",
    "parse_scenario",
    "scenario_names",
    "table2_names",
    "travel_names",
]

#: No compensator: the channel voltages are commanded from outside the loop, tick by tick
#: (:func:`heli_mj.sim.kernel.hold_command`; the Gymnasium environment, a user's controller). Until the first
#: command the rig holds its trim's voltages (open loop).
EXTERNAL = "external"
#: Every controller a scenario can fly: the report's per-axis designs, then the coupled free-rig designs
#: (:mod:`controllers.coupled`: LQ servo on pitch and travel with full state, and its DOFB on the encoders),
#: then those with integral action scheduled on the pitch reference (:mod:`heli_mj.sim.schedule`), then
#: :data:`EXTERNAL`.
CONTROLLERS = (
    "lqr",
    "lqservo",
    "dofb",
    "travel-lqservo",
    "travel-dofb",
    "lqservo-scheduled",
    "dofb-scheduled",
    "travel-lqservo-scheduled",
    "travel-dofb-scheduled",
    EXTERNAL,
)
#: The coupled free-rig designs (:mod:`controllers.coupled`): one MIMO compensator on both channels, following
#: pitch and travel references (roll is their inner variable); they fly the free rig only.
COUPLED_CONTROLLERS: tuple[str, ...] = (
    "travel-lqservo",
    "travel-dofb",
    "travel-lqservo-scheduled",
    "travel-dofb-scheduled",
)
#: What each controller is, for listings (``heli-mj design --help``, ``heli-mj scenarios``).
CONTROLLER_HELP: dict[str, str] = {
    "lqr": "per-axis full-state LQR with N-bar (roll, pitch)",
    "lqservo": "per-axis full-state LQ servo (roll, pitch)",
    "dofb": "per-axis DOFB on the encoders: the report's design (roll, pitch)",
    "travel-lqservo": "coupled full-state LQ servo on pitch and travel (free rig only)",
    "travel-dofb": "coupled DOFB on the three encoders, pitch and travel (free rig only)",
    "lqservo-scheduled": "lqservo made at every 5 deg of pitch, scheduled on the pitch reference",
    "dofb-scheduled": "dofb made at every 5 deg of pitch, scheduled on the pitch reference",
    "travel-lqservo-scheduled": "travel-lqservo made at every 5 deg of pitch, scheduled on the pitch reference",
    "travel-dofb-scheduled": "travel-dofb made at every 5 deg of pitch, scheduled on the pitch reference (free rig)",
    EXTERNAL: "no compensator: voltages commanded from outside (hold_command, the Gymnasium env); trim held until then",
}
#: Axes a step may command: roll and pitch (the report's), travel (the coupled designs follow it).
REFERENCE_AXES = ("roll", "pitch", "travel")
#: The largest travel reference a scenario may ask for, deg (two turns either way).
MAX_TRAVEL_DEG = 720.0
#: How a travel step may be planned (``plan = "min-time"``: :mod:`heli_mj.plan.travel`).
PLANS = ("min-time",)
#: A planned step's default roll limit, deg: the travel specs' 25° less room for what the linear plan misses.
PLAN_ROLL_LIMIT_DEG = 22.0

#: Default specs, what the report states (limits; a scenario can only tighten them).
DEFAULT_SPECS: dict[str, float] = {
    "max_abs_V_cyc_V": 5.0,
    "max_abs_dV_coll_V": 5.0,
    "max_steady_state_error_deg": 0.05,
}
#: Default specs of a stepped travel axis (a scenario can only tighten them): issue 15's final travel error.
TRAVEL_DEFAULT_SPECS: dict[str, float] = {"max_travel_error_deg": 0.1}

#: Specs a scenario may add (no default: not checked unless given).
OPTIONAL_SPECS = (
    "max_settling_time_s",
    "max_rise_time_s",
    "max_overshoot_pct",
    "max_held_deviation_deg",
    "max_travel_rate_deg_s",
    "max_iae_deg_s",
    "max_roll_deg",
    "max_peak_deviation_deg",
    "max_recovery_time_s",
    "max_detection_delay_s",
)
SPEC_NAMES = (*DEFAULT_SPECS, *TRAVEL_DEFAULT_SPECS, *OPTIONAL_SPECS)


@dataclass(frozen=True)
class Step:
    """A reference step on ``axis`` of ``size`` rad at ``time`` s, taken at once, as a ramp over ``ramp`` s, or planned.

    A ramp (``ramp > 0``, a rate-limited step: ``size / ramp`` rad/s) moves the reference
    linearly from ``time`` to ``time + ramp``; the step is complete at ``time + ramp``.

    A planned travel step (``plan = "min-time"``, :mod:`heli_mj.plan.travel`) follows ``profile``: the
    fraction of the step at knots every ``profile_dt`` s from ``time``, linear between them, held at 1
    after the last. The plan is made for the design a run flies (:func:`heli_mj.sim.plans.planned`
    fills ``profile``, ``planned_s`` and ``bound_s``), within roll ``roll_limit`` rad.
    """

    axis: str
    size: float
    time: float
    ramp: float = 0.0
    plan: str = ""
    roll_limit: float = 0.0
    profile: tuple[float, ...] = ()
    profile_dt: float = 0.0
    planned_s: float | None = None
    bound_s: float | None = None

    def knots(self) -> NDArray[np.float64]:
        """The plan's knot times after ``time``, s (empty for an unplanned step)."""
        return np.arange(len(self.profile), dtype=np.float64) * self.profile_dt

    def fraction(self, t: float) -> float:
        """How much of the step the reference has taken at ``t`` s (0 to 1; a plan may pass 1 on the way)."""
        if t < self.time:
            return 0.0
        if self.plan:
            if not self.profile:
                raise ScenarioError(
                    f"the {self.axis} step at t={self.time:g} s is planned ({self.plan!r}) but not yet made for a "
                    "design: fly it (simulate, fly, sweep, envelope), which plans it for the run's controller"
                )
            return float(np.interp(t - self.time, self.knots(), self.profile))
        if self.ramp <= 0.0:
            return 1.0
        return min((t - self.time) / self.ramp, 1.0)


@dataclass(frozen=True)
class Measurement:
    """What the controller's sensors add: encoder quantisation and Gaussian noise (rad)."""

    quantize: bool = False
    noise: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    """One test condition. Angles in rad, times in s."""

    name: str
    description: str
    duration: float
    controller: str
    tuning: str
    travel: Travel
    initial_roll: float
    initial_pitch: float
    steps: tuple[Step, ...]
    measurement: Measurement = field(default_factory=Measurement)
    specs: dict[str, float] = field(default_factory=dict)
    control_period: float | None = None
    source: str = ""
    group: str = ""
    order: int = 0
    disturbances: tuple[Disturbance, ...] = ()
    faults: tuple[Fault, ...] = ()
    expect_alarms: tuple[str, ...] = ()

    @property
    def onset(self) -> float | None:
        """When the first disturbance or fault starts, s (``None`` for a fault-free scenario)."""
        starts = [d.start for d in self.disturbances] + [f.start for f in self.faults]
        return min(starts) if starts else None

    @property
    def commanded_axes(self) -> tuple[str, ...]:
        """Axes with at least one step, in ``roll, pitch, travel`` order."""
        return tuple(a for a in REFERENCE_AXES if any(s.axis == a for s in self.steps))

    def initial(self, axis: str) -> float:
        """Initial angle of ``axis`` (rad; travel starts at 0)."""
        if axis not in REFERENCE_AXES:
            raise ScenarioError(f"axis={axis!r} is not valid; valid: {', '.join(REFERENCE_AXES)}")
        return {"roll": self.initial_roll, "pitch": self.initial_pitch, "travel": 0.0}[axis]

    def with_controller(self, controller: str) -> Scenario:
        """This scenario flown by ``controller`` (``ScenarioError`` naming the valid ones)."""
        if controller not in CONTROLLERS:
            raise ScenarioError(f"controller={controller!r} is not valid; valid: {', '.join(CONTROLLERS)}")
        return replace(self, controller=controller)

    def reference(self, axis: str, t: float) -> float:
        """Reference of ``axis`` at time ``t`` (rad)."""
        return self.initial(axis) + sum(s.size * s.fraction(t) for s in self.steps if s.axis == axis and t >= s.time)

    def level_before(self, axis: str, t: float) -> float:
        """Reference of ``axis`` once every step that starts before ``t`` is complete (rad)."""
        return self.initial(axis) + sum(s.size for s in self.steps if s.axis == axis and s.time < t)

    def level_after(self, axis: str, t: float) -> float:
        """Reference of ``axis`` once every step that starts at or before ``t`` is complete (rad)."""
        return self.initial(axis) + sum(s.size for s in self.steps if s.axis == axis and s.time <= t)

    def final_reference(self, axis: str) -> float:
        """Reference of ``axis`` after every step (rad)."""
        return self.initial(axis) + sum(s.size for s in self.steps if s.axis == axis)

    def with_duration(self, duration: float) -> Scenario:
        """This scenario lasting ``duration`` s (``ScenarioError`` if not positive or before a step)."""
        if not (math.isfinite(duration) and duration > 0):
            raise ScenarioError(f"duration={duration!r} must be a positive number of seconds")
        late = [s for s in self.steps if s.time >= duration]
        if late:
            raise ScenarioError(
                f"duration={duration:g} s ends before the step at t={late[0].time:g} s of {self.name!r}"
            )
        starts = [(d.start, "disturbance") for d in self.disturbances] + [(f.start, "fault") for f in self.faults]
        late_events = sorted(e for e in starts if e[0] >= duration)
        if late_events:
            t0, what = late_events[0]
            raise ScenarioError(f"duration={duration:g} s ends before the {what} at t={t0:g} s of {self.name!r}")
        return replace(self, duration=float(duration))

    def all_specs(self) -> dict[str, float]:
        """Defaults with this scenario's tightenings and additions (travel's defaults where travel is stepped)."""
        travel = TRAVEL_DEFAULT_SPECS if "travel" in self.commanded_axes else {}
        return {**DEFAULT_SPECS, **travel, **self.specs}

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict in the file's units (degrees, seconds)."""
        return {
            "name": self.name,
            "description": self.description,
            "duration_s": self.duration,
            "controller": self.controller,
            "tuning": self.tuning,
            "travel": self.travel,
            "control_period_s": self.control_period,
            "group": self.group,
            "initial": {"roll_deg": math.degrees(self.initial_roll), "pitch_deg": math.degrees(self.initial_pitch)},
            "steps": [_step_dict(s) for s in self.steps],
            "measurement": {**asdict(self.measurement), "noise_deg": math.degrees(self.measurement.noise)},
            "specs": self.all_specs(),
            "disturbances": [d.as_dict() for d in self.disturbances],
            "faults": [f.as_dict() for f in self.faults],
            "expect_alarms": list(self.expect_alarms),
        }


def is_coupled(controller: str) -> bool:
    """Whether ``controller`` (a run's controller label) is one of the :data:`COUPLED_CONTROLLERS`.

    Any other label (a per-axis design, :data:`EXTERNAL`, a gains file's ``gains:<file>``, your own controller's
    ``module:object``) is not.
    """
    return controller in COUPLED_CONTROLLERS


def _step_dict(s: Step) -> dict[str, Any]:
    """A step in the file's units; a planned step with its plan (the profile, the planned and bound times)."""
    out: dict[str, Any] = {"axis": s.axis, "size_deg": math.degrees(s.size), "time_s": s.time, "ramp_s": s.ramp}
    if s.plan:
        out |= {
            "plan": s.plan,
            "roll_limit_deg": math.degrees(s.roll_limit),
            "profile_dt_s": s.profile_dt,
            "profile": list(s.profile),
            "planned_s": s.planned_s,
            "bound_s": s.bound_s,
        }
    return out


# ----- the file's schema (read by controllers.schema) ------------------------------------------------------------

_DEG = Number(unit="deg")
_SPEC = Number(ge=0.0)


def _tighter(default: float, unit: str) -> Number:
    """A default spec's rule: ``0 <= value <= default`` (a scenario can only tighten it)."""
    valid = f"[0, {default:g}] {unit} (a scenario can only tighten the default {default!r}, not loosen it)"
    return Number(ge=0.0, le=default, unit=unit, valid=valid)


def _alarms(value: object) -> tuple[str, ...]:
    """``expect_alarm``: one alarm kind or a list of them."""
    kinds = [value] if isinstance(value, str) else value
    if not isinstance(kinds, list) or any(k not in ALARM_KINDS for k in kinds):
        raise ValueError("not an alarm kind")
    return tuple(kinds)


class _Initial(Schema):
    """``[initial]``: the steady trimmed hover the run starts from."""

    roll_deg: Annotated[float, _DEG] = 0.0
    """Initial roll, deg (strictly inside the hardware stops)."""
    pitch_deg: Annotated[float, _DEG] = 0.0
    """Initial pitch, deg (strictly inside the hardware stops)."""


class _Step(Schema):
    """One ``[[steps]]`` entry: a reference step."""

    axis: Annotated[str, Choice(*REFERENCE_AXES)]
    """The stepped axis."""
    size_deg: Annotated[float, Number(unit="deg", check=bool, valid="a finite non-zero number, deg")]
    """The step's size, deg (the reference stays inside the stops; travel within +-MAX_TRAVEL_DEG)."""
    time_s: Annotated[float, Number(ge=0.0, unit="s")]
    """When it starts, s (before ``duration_s``)."""
    ramp_s: Annotated[float, Number(ge=0.0, unit="s")] = 0.0
    """Taken as a ramp over this long, s (0: at once; ends before ``duration_s``)."""
    plan: Annotated[str, Choice(*PLANS)] | None = None
    """Planned: ``"min-time"``, the fastest reference within the limits (travel steps only; not with ``ramp_s``)."""
    roll_limit_deg: (
        Annotated[float, Number(gt=0.0, lt=32.0, unit="deg", valid="above 0 and below the 32 deg roll stops")] | None
    ) = None
    """A plan's roll limit, deg (default :data:`PLAN_ROLL_LIMIT_DEG`; with ``plan`` only)."""

    @model_validator(mode="after")
    def _plan_fits(self) -> Self:
        if self.plan is not None and self.axis != "travel":
            raise field_error("plan", f"={self.plan!r} on axis={self.axis!r}; valid: a plan on a travel step only")
        if self.plan is not None and self.ramp_s > 0.0:
            raise field_error("ramp_s", f"={self.ramp_s!r} with plan={self.plan!r}; valid: a planned step has no ramp")
        if self.plan is None and self.roll_limit_deg is not None:
            raise field_error("roll_limit_deg", f"={self.roll_limit_deg!r} without plan; valid: with plan only")
        return self


class _Measurement(Schema):
    """``[measurement]``: what the sensors add."""

    quantize: bool = False
    """Encoder resolution (docs/model.md)."""
    noise_deg: Annotated[float, Number(ge=0.0, le=180.0, unit="deg")] = 0.0
    """Gaussian noise's standard deviation, deg (at most half a turn: beyond it a reading says nothing of the
    angle, and its square would overflow a float)."""
    seed: Annotated[int, Number(ge=0, integer=True)] = 0
    """The noise's seed."""


class _Specs(Schema):
    """``[specs]``: tighten a default (:data:`DEFAULT_SPECS`, :data:`TRAVEL_DEFAULT_SPECS`) or add a spec."""

    max_abs_V_cyc_V: Annotated[float, _tighter(DEFAULT_SPECS["max_abs_V_cyc_V"], "V")] | None = None
    """Largest |cyclic voltage|, V."""
    max_abs_dV_coll_V: Annotated[float, _tighter(DEFAULT_SPECS["max_abs_dV_coll_V"], "V")] | None = None
    """Largest |collective voltage - trim|, V."""
    max_steady_state_error_deg: (
        Annotated[float, _tighter(DEFAULT_SPECS["max_steady_state_error_deg"], "deg")] | None
    ) = None
    """Largest steady-state error, deg."""
    max_travel_error_deg: Annotated[float, _tighter(TRAVEL_DEFAULT_SPECS["max_travel_error_deg"], "deg")] | None = None
    """Largest final travel error, deg (a stepped travel axis)."""
    max_settling_time_s: Annotated[float, _SPEC] | None = None
    """Longest settling time, s."""
    max_rise_time_s: Annotated[float, _SPEC] | None = None
    """Longest rise time, s."""
    max_overshoot_pct: Annotated[float, _SPEC] | None = None
    """Largest overshoot, %."""
    max_held_deviation_deg: Annotated[float, _SPEC] | None = None
    """Largest deviation of a held (unstepped) axis, deg."""
    max_travel_rate_deg_s: Annotated[float, _SPEC] | None = None
    """Largest |travel rate|, deg/s."""
    max_iae_deg_s: Annotated[float, _SPEC] | None = None
    """Largest integrated absolute error, deg s."""
    max_roll_deg: Annotated[float, _SPEC] | None = None
    """Largest |roll|, deg."""
    max_peak_deviation_deg: Annotated[float, _SPEC] | None = None
    """Largest deviation after a disturbance or fault, deg."""
    max_recovery_time_s: Annotated[float, _SPEC] | None = None
    """Longest recovery after a disturbance or fault, s."""
    max_detection_delay_s: Annotated[float, _SPEC] | None = None
    """Longest delay from a fault to its alarm, s."""
    expect_alarm: Annotated[
        tuple[str, ...], PlainValidator(_alarms), Valid(f"one of (or a list of) {', '.join(ALARM_KINDS)}")
    ] = ()
    """Passes only if the health monitor raised these alarm kinds (:data:`ALARM_KINDS`)."""


class ScenarioFile(Events):
    """A scenario file (the module's schema), with its ``[[disturbances]]`` and ``[[faults]]`` (:class:`Events`)."""

    name: str | None = None
    """The scenario's name; default the file's stem."""
    description: str = ""
    """Free text."""
    group: str = ""
    """A label (the shipped groups: table2, figures, travel)."""
    order: Annotated[int, Number(integer=True)] = 0
    """Position within the group (Table 2's row)."""
    duration_s: Annotated[float, Number(gt=0.0, unit="s")]
    """The run's length, s."""
    controller: Annotated[str, Choice(*CONTROLLERS)]
    """The design flown (:data:`CONTROLLERS`)."""
    tuning: Annotated[str, Text("a tuning name or a file path")] = "table3"
    """A shipped tuning name or a ``.toml`` path (relative to the file)."""
    travel: Annotated[str, Choice("free", "locked")] = "free"
    """The rig: travel free or locked (the CLI's --travel overrides it)."""
    control_period_s: Annotated[float, Number(gt=0.0, unit="s")] | None = None
    """The control period, s (a multiple of the model timestep); default the timestep."""
    initial: _Initial = _Initial()
    """The initial angles."""
    steps: list[_Step] = Field(default_factory=list)
    """Reference steps."""
    measurement: _Measurement = _Measurement()
    """Sensor quantisation and noise."""
    specs: _Specs = _Specs()
    """Specs beyond (or tighter than) the defaults."""

    @model_validator(mode="after")
    def _steps_fit(self) -> Self:
        for i, st in enumerate(self.steps):
            if st.time_s >= self.duration_s:
                raise field_error(f"steps[{i}].time_s", f"={st.time_s!r} is not before duration_s={self.duration_s!r}")
            if st.time_s + st.ramp_s >= self.duration_s:
                raise field_error(
                    f"steps[{i}].ramp_s",
                    f"={st.ramp_s!r}: the ramp from time_s={st.time_s!r} ends at or after "
                    f"duration_s={self.duration_s!r}; valid: time_s + ramp_s < duration_s",
                )
        _inside_stops(self)
        return self


def _inside_stops(doc: ScenarioFile) -> None:
    """Refuse an initial angle or a reference level (after any step) not strictly inside the hardware stops.

    The stops are the rig's (:class:`~heli_mj.plant.params.Params` defaults: pitch -27.5..+36 deg,
    roll +-32 deg): a reference beyond them cannot be reached, as an initial angle beyond them
    cannot be trimmed at (:func:`heli_mj.plant.trim.hover_trim` refuses that too).
    """
    rig = Params()
    limits = {"roll": (-rig.roll_max, rig.roll_max), "pitch": (rig.pitch_min, rig.pitch_max)}
    level = {"roll": math.radians(doc.initial.roll_deg), "pitch": math.radians(doc.initial.pitch_deg)}
    for axis in ("roll", "pitch"):
        lo, hi = limits[axis]
        if not lo < level[axis] < hi:
            raise field_error(
                f"initial.{axis}_deg",
                f"={math.degrees(level[axis]):.6g} is outside the hardware stops; valid: "
                f"strictly between {math.degrees(lo):.4g} and {math.degrees(hi):.4g} deg",
            )
    travel = 0.0
    for i, st in sorted(enumerate(doc.steps), key=lambda item: item[1].time_s):
        size = math.radians(st.size_deg)
        if st.axis == "travel":
            travel += size
            if abs(math.degrees(travel)) > MAX_TRAVEL_DEG:
                raise field_error(
                    f"steps[{i}].size_deg",
                    f"={math.degrees(size):.6g} takes the travel reference to {math.degrees(travel):.6g} deg at "
                    f"t={st.time_s:g} s; valid: within +-{MAX_TRAVEL_DEG:g} deg",
                )
            continue
        level[st.axis] += size
        lo, hi = limits[st.axis]
        same_time = [s for s in doc.steps if s.axis == st.axis and s.time_s == st.time_s]
        if st is not same_time[-1]:
            continue  # steps at the same instant: only the level after all of them is ever the reference
        if not lo < level[st.axis] < hi:
            raise field_error(
                f"steps[{i}].size_deg",
                f"={math.degrees(size):.6g} takes the {st.axis} reference to {math.degrees(level[st.axis]):.6g} deg "
                f"at t={st.time_s:g} s, beyond the hardware stops; the reference must stay strictly between "
                f"{math.degrees(lo):.4g} and {math.degrees(hi):.4g} deg",
            )


def parse_scenario(data: dict[str, Any], *, name: str, source: str = "", base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping (as read from TOML) and build a :class:`Scenario`.

    Parameters
    ----------
    data
        The document (:class:`ScenarioFile`'s keys).
    name
        The scenario's name unless the document has one.
    source
        How messages name the file (``""``: nothing).
    base_dir
        The folder a relative ``tuning = "x.toml"`` is relative to.

    Raises
    ------
    ScenarioError
        The first bad key, naming its value and what is valid (:func:`controllers.schema.describe`).
    """
    doc = validate(ScenarioFile, data, source=source, error=ScenarioError)
    tuning = doc.tuning
    if tuning.endswith(".toml") and base_dir is not None and not Path(tuning).is_absolute():
        tuning = str(base_dir / tuning)
    disturbances, faults = doc.records()
    travel: Travel = "locked" if doc.travel == "locked" else "free"
    return Scenario(
        name=doc.name if doc.name is not None else name,
        description=doc.description,
        duration=doc.duration_s,
        controller=doc.controller,
        tuning=tuning,
        travel=travel,
        initial_roll=math.radians(doc.initial.roll_deg),
        initial_pitch=math.radians(doc.initial.pitch_deg),
        steps=tuple(
            Step(
                axis=st.axis,
                size=math.radians(st.size_deg),
                time=st.time_s,
                ramp=st.ramp_s,
                plan=st.plan or "",
                roll_limit=math.radians(st.roll_limit_deg if st.roll_limit_deg is not None else PLAN_ROLL_LIMIT_DEG)
                if st.plan
                else 0.0,
            )
            for st in doc.steps
        ),
        measurement=Measurement(
            quantize=doc.measurement.quantize,
            noise=math.radians(doc.measurement.noise_deg),
            seed=doc.measurement.seed,
        ),
        specs={k: getattr(doc.specs, k) for k in data.get("specs", {}) if k != "expect_alarm"},  # the file's order
        control_period=doc.control_period_s,
        source=source,
        group=doc.group,
        order=doc.order,
        disturbances=disturbances,
        faults=faults,
        expect_alarms=doc.specs.expect_alarm,
    )


def _scenario_dir() -> Any:
    return importlib.resources.files("heli_mj.sim") / "scenarios"


def scenario_names(*, group: str | None = None) -> tuple[str, ...]:
    """Names of the shipped scenarios, sorted; only those of ``group`` if given (e.g. ``"table2"``)."""
    all_names = sorted(p.name[: -len(".toml")] for p in _scenario_dir().iterdir() if p.name.endswith(".toml"))
    if group is None:
        return tuple(all_names)
    return tuple(n for n in all_names if load_scenario(n).group == group)


def table2_names() -> tuple[str, ...]:
    """The report's Table 2 scenarios in its row order (appendices 7-12): what ``heli-mj run`` flies."""
    rows = {n: load_scenario(n).order for n in scenario_names(group="table2")}
    return tuple(sorted(rows, key=rows.__getitem__))


def travel_names() -> tuple[str, ...]:
    """The shipped free-rig travel scenarios (group ``travel``, flown by the coupled design) in their order."""
    rows = {n: load_scenario(n).order for n in scenario_names(group="travel")}
    return tuple(sorted(rows, key=rows.__getitem__))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A shipped scenario by name, or a TOML file by path.

    Raises
    ------
    ScenarioError
        Unknown name (lists the valid names), unreadable file, TOML syntax error, a bad field, or neither a
        name nor a path.
    """
    if not isinstance(name_or_path, str | Path):
        raise ScenarioError(
            f"scenario={name_or_path!r} is not valid; valid: a shipped scenario name "
            f"({', '.join(scenario_names())}) or a .toml path"
        )
    text_path = str(name_or_path)
    if text_path in scenario_names():
        resource = _scenario_dir() / f"{text_path}.toml"
        label = f"{text_path}.toml"
        data = read_toml(resource, what="scenario", error=ScenarioError, label=label)
        return parse_scenario(data, name=text_path, source=label)
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ScenarioError(
            f"unknown scenario {text_path!r}; valid names: {', '.join(scenario_names())} (or a .toml file)"
        )
    data = read_toml(path, what="scenario", error=ScenarioError)
    return parse_scenario(data, name=path.stem, source=str(path), base_dir=path.parent)


def as_scenario(value: object) -> Scenario:
    """``value`` as a :class:`Scenario`: a scenario as it is, a shipped name or a TOML path loaded
    (:func:`load_scenario`); anything else refused naming it and what is valid.

    The one check of every entry that takes a scenario (the run API, sweeps, tune, the environments).

    Raises
    ------
    ScenarioError
        ``value`` is none of these, or the name or file is not a valid scenario.
    """
    if isinstance(value, Scenario):
        return value
    if not isinstance(value, str | Path):
        raise ScenarioError(
            f"scenario={value!r:.80} must be a Scenario, a shipped scenario name ({', '.join(scenario_names())}) "
            "or a .toml path"
        )
    return load_scenario(value)
