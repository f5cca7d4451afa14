"""Scenarios as data: TOML files shipped in the package, or a user's own file.

Schema (angles in degrees, times in seconds; every key is checked, unknown keys
are refused)::

    name = "roll+15"                 # optional; default: the file's stem
    description = "..."              # optional
    group = "table2"                 # optional label (the shipped groups: table2, figures)
    order = 1                        # optional: position within the group (Table 2's row)
    duration_s = 20.0                # > 0
    controller = "dofb"              # lqr | lqservo | dofb | travel-lqservo | travel-dofb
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
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from heli_mj.errors import InputError
from heli_mj.plant.params import Params
from heli_mj.sim.faults import ALARM_KINDS, Disturbance, Fault, parse_disturbances, parse_faults

if TYPE_CHECKING:
    from heli_mj.plant.model import Travel

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_HELP",
    "DEFAULT_SPECS",
    "MAX_TRAVEL_DEG",
    "REFERENCE_AXES",
    "SPEC_NAMES",
    "TRAVEL_DEFAULT_SPECS",
    "Measurement",
    "Scenario",
    "ScenarioError",
    "Step",
    "load_scenario",
    "parse_scenario",
    "scenario_names",
    "table2_names",
    "travel_names",
]

#: Every controller a scenario can fly: the report's per-axis designs, then the coupled free-rig designs
#: (:mod:`controllers.coupled`: LQ servo on pitch and travel with full state, and its DOFB on the encoders).
CONTROLLERS = ("lqr", "lqservo", "dofb", "travel-lqservo", "travel-dofb")
#: What each controller is, for listings (``heli-mj design --help``, ``heli-mj scenarios``).
CONTROLLER_HELP: dict[str, str] = {
    "lqr": "per-axis full-state LQR with N-bar (roll, pitch)",
    "lqservo": "per-axis full-state LQ servo (roll, pitch)",
    "dofb": "per-axis DOFB on the encoders: the report's design (roll, pitch)",
    "travel-lqservo": "coupled full-state LQ servo on pitch and travel (free rig only)",
    "travel-dofb": "coupled DOFB on the three encoders, pitch and travel (free rig only)",
}
#: Axes a step may command: roll and pitch (the report's), travel (the coupled designs follow it).
REFERENCE_AXES = ("roll", "pitch", "travel")
#: The largest travel reference a scenario may ask for, deg (two turns either way).
MAX_TRAVEL_DEG = 720.0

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


class ScenarioError(InputError):
    """A scenario file or name is invalid (names the field, the value and what is valid)."""


@dataclass(frozen=True)
class Step:
    """A reference step on ``axis`` of ``size`` rad at ``time`` s, taken at once or as a ramp over ``ramp`` s.

    A ramp (``ramp > 0``, a rate-limited step: ``size / ramp`` rad/s) moves the reference
    linearly from ``time`` to ``time + ramp``; the step is complete at ``time + ramp``.
    """

    axis: str
    size: float
    time: float
    ramp: float = 0.0

    def fraction(self, t: float) -> float:
        """How much of the step the reference has taken at ``t`` s (0 to 1)."""
        if t < self.time:
            return 0.0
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
            "steps": [
                {"axis": s.axis, "size_deg": math.degrees(s.size), "time_s": s.time, "ramp_s": s.ramp}
                for s in self.steps
            ],
            "measurement": {**asdict(self.measurement), "noise_deg": math.degrees(self.measurement.noise)},
            "specs": self.all_specs(),
            "disturbances": [d.as_dict() for d in self.disturbances],
            "faults": [f.as_dict() for f in self.faults],
            "expect_alarms": list(self.expect_alarms),
        }


def _where(source: str, key: str) -> str:
    return f"{source}: {key}" if source else key


def _number(
    data: dict[str, Any],
    key: str,
    source: str,
    *,
    default: float | None = None,
    positive: bool = False,
    nonnegative: bool = False,
    prefix: str = "",
) -> float:
    full = f"{prefix}{key}"
    if key not in data:
        if default is None:
            raise ScenarioError(f"{_where(source, full)} is missing; expected a number")
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{_where(source, full)}={value!r} is not a finite number")
    if positive and value <= 0:
        raise ScenarioError(f"{_where(source, full)}={value!r} must be > 0")
    if nonnegative and value < 0:
        raise ScenarioError(f"{_where(source, full)}={value!r} must be >= 0")
    return float(value)


def _choice(data: dict[str, Any], key: str, valid: tuple[str, ...], source: str, default: str | None = None) -> str:
    value = data.get(key, default)
    if value not in valid:
        raise ScenarioError(f"{_where(source, key)}={value!r} is not valid; valid: {', '.join(valid)}")
    return str(value)


def _no_unknown(data: dict[str, Any], allowed: tuple[str, ...], source: str, prefix: str = "") -> None:
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ScenarioError(f"{_where(source, prefix + unknown[0])} is not a known key; valid: {', '.join(allowed)}")


def _check_inside_stops(*, roll0: float, pitch0: float, steps: list[Step], source: str) -> None:
    """Refuse an initial angle or a reference level (after any step) not strictly inside the hardware stops.

    The stops are the rig's (:class:`~heli_mj.plant.params.Params` defaults: pitch -27.5..+36 deg,
    roll +-32 deg): a reference beyond them cannot be reached, as an initial angle beyond them
    cannot be trimmed at (:func:`heli_mj.plant.trim.hover_trim` refuses that too).
    """
    rig = Params()
    limits = {"roll": (-rig.roll_max, rig.roll_max), "pitch": (rig.pitch_min, rig.pitch_max)}
    level = {"roll": roll0, "pitch": pitch0}
    for axis, key in (("roll", "initial.roll_deg"), ("pitch", "initial.pitch_deg")):
        lo, hi = limits[axis]
        if not lo < level[axis] < hi:
            raise ScenarioError(
                f"{_where(source, key)}={math.degrees(level[axis]):.6g} is outside the hardware stops; valid: "
                f"strictly between {math.degrees(lo):.4g} and {math.degrees(hi):.4g} deg"
            )
    travel = 0.0
    for i, st in sorted(enumerate(steps), key=lambda item: item[1].time):
        if st.axis == "travel":
            travel += st.size
            if abs(math.degrees(travel)) > MAX_TRAVEL_DEG:
                raise ScenarioError(
                    f"{_where(source, f'steps[{i}].size_deg')}={math.degrees(st.size):.6g} takes the travel reference "
                    f"to {math.degrees(travel):.6g} deg at t={st.time:g} s; valid: within +-{MAX_TRAVEL_DEG:g} deg"
                )
            continue
        level[st.axis] += st.size
        lo, hi = limits[st.axis]
        same_time_rest = [s for s in steps if s.axis == st.axis and s.time == st.time]
        if st is not same_time_rest[-1]:
            continue  # steps at the same instant: only the level after all of them is ever the reference
        if not lo < level[st.axis] < hi:
            raise ScenarioError(
                f"{_where(source, f'steps[{i}].size_deg')}={math.degrees(st.size):.6g} takes the {st.axis} reference "
                f"to {math.degrees(level[st.axis]):.6g} deg at t={st.time:g} s, beyond the hardware stops; the "
                f"reference must stay strictly between {math.degrees(lo):.4g} and {math.degrees(hi):.4g} deg"
            )


def parse_scenario(data: dict[str, Any], *, name: str, source: str = "", base_dir: Path | None = None) -> Scenario:
    """Validate a scenario mapping (as read from TOML) and build a :class:`Scenario`."""
    top = (
        "name",
        "description",
        "group",
        "order",
        "duration_s",
        "controller",
        "tuning",
        "travel",
        "control_period_s",
        "initial",
        "steps",
        "measurement",
        "specs",
        "disturbances",
        "faults",
    )
    _no_unknown(data, top, source)
    duration = _number(data, "duration_s", source, positive=True)
    controller = _choice(data, "controller", CONTROLLERS, source)
    travel: Travel = (
        "locked" if _choice(data, "travel", ("free", "locked"), source, default="free") == "locked" else "free"
    )
    tuning = data.get("tuning", "table3")
    if not isinstance(tuning, str) or not tuning:
        raise ScenarioError(f"{_where(source, 'tuning')}={tuning!r} must be a tuning name or a file path")
    if tuning.endswith(".toml") and base_dir is not None and not Path(tuning).is_absolute():
        tuning = str(base_dir / tuning)
    period = None
    if "control_period_s" in data:
        period = _number(data, "control_period_s", source, positive=True)
    initial = data.get("initial", {})
    if not isinstance(initial, dict):
        raise ScenarioError(f"{_where(source, 'initial')} must be a table with roll_deg and pitch_deg")
    _no_unknown(initial, ("roll_deg", "pitch_deg"), source, "initial.")
    roll0 = math.radians(_number(initial, "roll_deg", source, default=0.0, prefix="initial."))
    pitch0 = math.radians(_number(initial, "pitch_deg", source, default=0.0, prefix="initial."))
    raw_steps = data.get("steps", [])
    if not isinstance(raw_steps, list):
        raise ScenarioError(f"{_where(source, 'steps')} must be an array of tables ([[steps]])")
    steps = []
    for i, st in enumerate(raw_steps):
        prefix = f"steps[{i}]."
        if not isinstance(st, dict):
            raise ScenarioError(f"{_where(source, f'steps[{i}]')} must be a table with axis, size_deg, time_s")
        _no_unknown(st, ("axis", "size_deg", "time_s", "ramp_s"), source, prefix)
        axis = st.get("axis")
        if axis not in REFERENCE_AXES:
            raise ScenarioError(
                f"{_where(source, prefix + 'axis')}={axis!r} is not valid; valid: {', '.join(REFERENCE_AXES)}"
            )
        size = math.radians(_number(st, "size_deg", source, prefix=prefix))
        if size == 0.0:
            raise ScenarioError(f"{_where(source, prefix + 'size_deg')}=0 is not a step; give a non-zero size")
        time = _number(st, "time_s", source, nonnegative=True, prefix=prefix)
        if time >= duration:
            raise ScenarioError(f"{_where(source, prefix + 'time_s')}={time!r} is not before duration_s={duration!r}")
        ramp = _number(st, "ramp_s", source, default=0.0, nonnegative=True, prefix=prefix)
        if time + ramp >= duration:
            raise ScenarioError(
                f"{_where(source, prefix + 'ramp_s')}={ramp!r}: the ramp from time_s={time!r} ends at or after "
                f"duration_s={duration!r}; valid: time_s + ramp_s < duration_s"
            )
        steps.append(Step(axis=str(axis), size=size, time=time, ramp=ramp))
    _check_inside_stops(roll0=roll0, pitch0=pitch0, steps=steps, source=source)
    meas = data.get("measurement", {})
    if not isinstance(meas, dict):
        raise ScenarioError(f"{_where(source, 'measurement')} must be a table")
    _no_unknown(meas, ("quantize", "noise_deg", "seed"), source, "measurement.")
    quantize = meas.get("quantize", False)
    if not isinstance(quantize, bool):
        raise ScenarioError(f"{_where(source, 'measurement.quantize')}={quantize!r} must be true or false")
    noise = math.radians(_number(meas, "noise_deg", source, default=0.0, nonnegative=True, prefix="measurement."))
    seed = meas.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{_where(source, 'measurement.seed')}={seed!r} must be a non-negative integer")
    specs_in = data.get("specs", {})
    if not isinstance(specs_in, dict):
        raise ScenarioError(f"{_where(source, 'specs')} must be a table")
    specs_in = dict(specs_in)
    expect = specs_in.pop("expect_alarm", [])
    expect_list = [expect] if isinstance(expect, str) else expect
    if not isinstance(expect_list, list) or any(e not in ALARM_KINDS for e in expect_list):
        raise ScenarioError(
            f"{_where(source, 'specs.expect_alarm')}={expect!r} is not valid; valid: one of (or a list of) "
            f"{', '.join(ALARM_KINDS)}"
        )
    _no_unknown(specs_in, (*SPEC_NAMES, "expect_alarm"), source, "specs.")
    specs = {}
    for key in specs_in:
        value = _number(specs_in, key, source, nonnegative=True, prefix="specs.")
        defaults = {**DEFAULT_SPECS, **TRAVEL_DEFAULT_SPECS}
        if key in defaults and value > defaults[key]:
            raise ScenarioError(
                f"{_where(source, 'specs.' + key)}={value!r} loosens the default {defaults[key]!r}; "
                "a scenario can only tighten a default spec"
            )
        specs[key] = value
    description = data.get("description", "")
    group = data.get("group", "")
    for key, value in (("description", description), ("group", group)):
        if not isinstance(value, str):
            raise ScenarioError(f"{_where(source, key)}={value!r} must be a string")
    order = data.get("order", 0)
    if isinstance(order, bool) or not isinstance(order, int):
        raise ScenarioError(f"{_where(source, 'order')}={order!r} must be an integer")
    return Scenario(
        name=str(data.get("name", name)),
        description=description,
        duration=duration,
        controller=controller,
        tuning=tuning,
        travel=travel,
        initial_roll=roll0,
        initial_pitch=pitch0,
        steps=tuple(steps),
        measurement=Measurement(quantize=quantize, noise=noise, seed=seed),
        specs=specs,
        control_period=period,
        source=source,
        group=group,
        order=order,
        disturbances=parse_disturbances(data.get("disturbances", []), duration=duration, source=source),
        faults=parse_faults(data.get("faults", []), duration=duration, source=source),
        expect_alarms=tuple(str(e) for e in expect_list),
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
        Unknown name (lists the valid names), unreadable file, TOML syntax error, or a bad field.
    """
    text_path = str(name_or_path)
    if text_path in scenario_names():
        resource = _scenario_dir() / f"{text_path}.toml"
        return parse_scenario(tomllib.loads(resource.read_text()), name=text_path, source=f"{text_path}.toml")
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ScenarioError(
            f"unknown scenario {text_path!r}; valid names: {', '.join(scenario_names())} (or a .toml file)"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {text_path!r}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"cannot read scenario file {text_path!r}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
            f"offset {exc.start}); a scenario is a TOML text file"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{text_path}: not valid TOML: {exc}") from None
    return parse_scenario(data, name=path.stem, source=str(path), base_dir=path.parent)
