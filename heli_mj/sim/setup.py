"""Setting up closed-loop runs: the run's options, the controllers' designs, built and trimmed plants.

:func:`resolve_options` checks a scenario and the caller's overrides;
:func:`design_controllers` designs roll and pitch on the rig's linearisation;
:func:`prepare_runs` builds, trims and initialises one or many runs for the
compiled closed loop (:mod:`heli_mj.sim.kernel`; each axis's controller as a
:class:`~controllers.compensator.Compensator` record) and for the tests' NumPy oracle
(``tests/oracle_engine.py``). :mod:`heli_mj.sim.simulate` (one run) and
:mod:`heli_mj.sim.batch` (many) both start here.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import numbers
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any, Literal, Protocol, overload

import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.analysis import design_loop
from controllers.compensator import Compensator
from controllers.coupled import (
    COUPLED_INPUTS,
    INTEGRATORS,
    coupled_dofb,
    coupled_lq_servo,
)
from controllers.discrete import compensator
from controllers.output_feedback import DofbDesign
from controllers.regulator import LqrDesign, LqServoDesign
from controllers.schedule import Schedule, ScheduledDesign
from controllers.schema import check_field
from controllers.tuning import Tuning, load_tuning
from controllers.weights import roll_scaled, servo_weights
from heli_mj.errors import InputError
from heli_mj.linear.analytic import analytic_model
from heli_mj.linear.linearize import Linearization, linearize
from heli_mj.plant import names
from heli_mj.plant.model import (
    DAMPING_RIG_FIELDS,
    Indices,
    Travel,
    build_model,
    build_spec,
    check_travel,
    indices,
    rig_key,
    with_damping,
)
from heli_mj.plant.params import Params
from heli_mj.plant.rig import rig_from_params
from heli_mj.plant.trim import TrimPoint, apply_trim, hover_trim
from heli_mj.sim import faults as flt
from heli_mj.sim import schedule as sched
from heli_mj.sim.faults import Alarm
from heli_mj.sim.plans import planned
from heli_mj.sim.scenario import COUPLED_CONTROLLERS, EXTERNAL, REFERENCE_AXES, Scenario, ScenarioFile, as_scenario

__all__ = [
    "CHECK_EVERY",
    "COUPLED_CONTROLLERS",
    "ENCODER_READERS",
    "MAX_DURATION",
    "MAX_TRAVEL_RATE",
    "OUTPUT_FEEDBACK",
    "SAT_TOL",
    "SIGNALS",
    "Design",
    "EngineInputs",
    "Prepared",
    "RunOptions",
    "bind_axis",
    "design_controllers",
    "prepare_runs",
    "resolve_options",
    "timestep_of",
    "versions",
]


#: A run stops early (status ``unstable``) if |psi_dot| exceeds this, rad/s.
MAX_TRAVEL_RATE = 50.0
#: The longest run accepted, s (a run records ~40 floats per step: one hour is ~1.2 GB).
MAX_DURATION = 3600.0

#: Divergence is checked every this many steps on the block recorded since the last check
#: (the first bad sample of the block ends the run).
CHECK_EVERY = 10
#: A channel counts as saturated where the applied input differs from the command by more than this, V.
SAT_TOL = 1e-12

#: Signals recorded every step, in :mod:`heli_mj.sim.result`'s names: time, the report's state vector
#: (:data:`heli_mj.plant.names.STATES`), then the rest.
SIGNALS: tuple[str, ...] = (
    "time",
    *names.STATES,
    "omega_front",
    "omega_back",
    "phi_meas",
    "theta_meas",
    "psi_meas",
    "phi_ref",
    "theta_ref",
    "est_phi",
    "est_phi_dot",
    "est_omega_cyc",
    "est_theta",
    "est_theta_dot",
    "est_omega_coll",
    "V_cyc",
    "V_coll",
    "V_front",
    "V_back",
    "thrust_front",
    "thrust_back",
    "stop_contact",
    "psi_ref",
)

#: A per-axis (SISO) design of the report's families.
AxisDesign = LqrDesign | LqServoDesign | DofbDesign
#: A coupled free-rig design (both channels): the same LQ servo and DOFB records, two-channel.
CoupledDesign = LqServoDesign | DofbDesign
Design = AxisDesign | CoupledDesign | ScheduledDesign

#: The output-feedback designs (they read the encoders, so the sensor model applies to them).
OUTPUT_FEEDBACK: tuple[str, ...] = ("dofb", "travel-dofb", "dofb-scheduled", "travel-dofb-scheduled")
#: The controllers that read the encoders as sensed: the output-feedback designs and an external controller.
ENCODER_READERS: tuple[str, ...] = (*OUTPUT_FEEDBACK, EXTERNAL)

# How a per-axis (SISO) design's local signal names bind to the rig's (see controllers.compensator).
_AXIS_NAMES: dict[str, dict[str, dict[str, str]]] = {
    "roll": {
        "references": {"r": "roll"},
        "measures": {"y": "phi_meas", "x0": "phi", "x1": "phi_dot", "x2": "omega_cyc"},
        "outputs": {"u": "V_cyc"},
        "estimates": {"x0": "phi", "x1": "phi_dot", "x2": "omega_cyc"},
    },
    "pitch": {
        "references": {"r": "pitch"},
        "measures": {"y": "theta_meas", "x0": "theta", "x1": "theta_dot", "x2": "omega_coll"},
        "outputs": {"u": "V_coll"},
        "estimates": {"x0": "theta", "x1": "theta_dot", "x2": "omega_coll"},
    },
}


def bind_axis(*, comp: Compensator, axis: str) -> Compensator:
    """A per-axis record (local names ``r``, ``y``, ``x<i>``, ``u``) named for the rig's ``axis`` signals."""
    table = _AXIS_NAMES[axis]
    return comp.named(
        references=table["references"],
        measures={k: v for k, v in table["measures"].items() if k in comp.measures},
        outputs=table["outputs"],
        estimates={k: v for k, v in table["estimates"].items() if k in comp.estimates},
    )


@dataclass
class EngineInputs:
    """Everything the loop needs, per simulation (leading axis ``nsim``) or shared.

    ``refs[axis]`` (axis ``roll``, ``pitch``, ``travel``) is ``(n_ticks, nsim)`` (rad); ``noise`` is ``(n_ticks, nsim, 3)`` (rad, roll,
    pitch, travel); ``quant`` the quantisation step per joint (rad, 0 = none);
    ``u_design`` the design point's inputs (V); ``omega0`` the design point's rotor
    speed per axis (rad/s); ``rotor_gain``, ``loss_gain`` the thrust per volt of
    activation and the K_v gain (per simulation); ``w`` the rotor speed per volt;
    ``r0`` per reference axis (``roll``, ``pitch``, ``travel``) the initial reference (rad) and ``u0``
    per channel (``roll``: ``V_cyc``, ``pitch``: ``V_coll``) the trim's deviation input (V), at which the controllers start without a bump. ``vmax_sim`` (V, ``(nsim,)``) and
    ``quant_sim`` (rad, ``(nsim, 3)``: roll, pitch, travel) are each simulation's own
    amplifier limit and encoder steps, which the kernel uses (the tests' NumPy oracle uses the shared
    ``vmax`` and ``quant`` of the first simulation).
    """

    idx: Indices
    n: int
    every: int
    refs: dict[str, NDArray[np.float64]]
    noise: NDArray[np.float64] | None
    quant: dict[str, float]
    u_design: dict[str, float]
    omega0: dict[str, float]
    w: NDArray[np.float64]
    rotor_gain: NDArray[np.float64]
    loss_gain: NDArray[np.float64]
    vmax: float
    cyc_mix: NDArray[np.float64]
    max_travel_rate: float
    is_dofb: bool
    r0: dict[str, NDArray[np.float64]]
    u0: dict[str, NDArray[np.float64]]
    keep_qpos: bool = True
    vmax_sim: NDArray[np.float64] | None = None
    quant_sim: NDArray[np.float64] | None = None
    #: Disturbance rows (:func:`heli_mj.sim.faults.pack_disturbances`, ``(nd, 11)``), fault rows
    #: (:func:`~heli_mj.sim.faults.pack_faults`, ``(nf, 5)``), the monitor's parameters (``(7,)``: saturation
    #: ticks, innovation thresholds of roll, pitch, travel in rad, the timestep in s, ticks clear before an alarm
    #: rearms, the threshold's widening per squared travel rate in rad/(rad/s)^2) and addresses (``(3,)``:
    #: roll stop and pitch stop sensordata, -1 none; innovation ticks in a row); see :mod:`heli_mj.sim.kernel`.
    disturbances: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 11)))
    faults: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 5)))
    monitor: NDArray[np.float64] = field(default_factory=lambda: np.array([np.inf, np.inf, np.inf, np.inf, 1e-3, 1, 0]))
    monitor_adr: NDArray[np.int64] = field(default_factory=lambda: np.array([-1, -1, 1], dtype=np.int64))


@functools.lru_cache(maxsize=64)
def _linearization(params: Params, travel: Travel) -> Linearization:
    return linearize(params=params, travel=travel)


def _linearization_at(params: Params, travel: Travel, pitch: float) -> Linearization:
    """The linearisation at the hover trim of ``pitch`` (rad; level hover's is :func:`_linearization`), remembered."""
    return _linearization(params, travel) if pitch == 0.0 else _off_level(params, travel, pitch)


@functools.lru_cache(maxsize=128)
def _off_level(params: Params, travel: Travel, pitch: float) -> Linearization:
    return linearize(params=params, travel=travel, pitch=pitch)


def design_point(params: Params) -> tuple[dict[str, float], dict[str, float]]:
    """The operating point every closed loop runs about, level hover: its inputs ``u_design`` (V) and rotor
    speeds ``omega0`` (rad/s) per channel (``roll``: ``V_cyc``, ``omega_cyc``; ``pitch``: ``V_coll``, ``omega_coll``)."""
    return {"roll": 0.0, "pitch": params.V_coll0}, {"roll": 0.0, "pitch": params.omega_coll0}


@overload
def design_controllers(  # a Literal name narrows the str overload below
    *,
    controller: Literal["travel-lqservo", "travel-dofb"],
    tuning: Tuning,
    params: Params,
    travel: Travel = "free",
    model: str = "mujoco",
    pitch: float = 0.0,
) -> dict[str, CoupledDesign]: ...


@overload
def design_controllers(
    *,
    controller: str,
    tuning: Tuning,
    params: Params,
    travel: Travel = "free",
    model: str = "mujoco",
    pitch: float = 0.0,
) -> dict[str, AxisDesign]: ...


def design_controllers(
    *,
    controller: str,
    tuning: Tuning,
    params: Params,
    travel: Travel = "free",
    model: str = "mujoco",
    pitch: float = 0.0,
) -> dict[str, AxisDesign] | dict[str, CoupledDesign]:
    """Design the run's controllers on the rig's linearisation (or the report's model).

    Parameters
    ----------
    controller
        Per axis (keys ``roll``, ``pitch``): ``lqr`` (full-state LQR with N-bar), ``lqservo``
        (full-state LQ servo) or ``dofb``. Coupled (one key, ``travel``), on the free rig only:
        ``travel-lqservo`` (:func:`controllers.coupled.coupled_lq_servo`, full state) or
        ``travel-dofb`` (:func:`controllers.coupled.coupled_dofb`, the three encoders).
    tuning
        Per-axis weights; the coupled designs use its ``[travel]`` table.
    params
        Physical parameters of the plant the design is made for.
    travel
        Which rig's linearisation to design on (the coupled designs need ``free``: on the
        locked rig travel cannot move, so there is no travel-roll coupling to design with).
    model
        ``mujoco`` (``mjd_transitionFD``) or ``analytic`` (the report's Appendix 1 model; per-axis only).
    pitch
        The trim the design is made at, rad (default level hover, the loop's point). A scheduled controller
        (:data:`heli_mj.sim.schedule.SCHEDULED`, ``<base>-scheduled``) makes its base design at every pitch of
        its grid instead (:func:`heli_mj.sim.schedule.scheduled_designs`), one
        :class:`~controllers.schedule.ScheduledDesign` per block.
    """
    if controller in sched.SCHEDULED:
        if model != "mujoco":
            raise InputError(
                f"model={model!r} is not valid for {controller!r}; valid: mujoco (the rig's trim and linearisation "
                "at each grid point)"
            )
        base = sched.base_controller(controller)
        tuning.require(controller=base)  # a key the base design needs and the tuning lacks: named before any work
        u_design, omega0 = design_point(params)

        def design_at(th: float) -> dict[str, Any]:
            tun = tuning
            if base in COUPLED_CONTROLLERS and tuning.travel is not None and travel == "free":
                # the level design's travel loop at every trim: roll priced by the travel it buys there
                lin, level = _linearization_at(params, travel, th), _linearization(params, travel)
                a = sched.roll_authority(point=lin.model, level=level.model)
                tun = dataclasses.replace(tuning, travel=roll_scaled(tuning.travel, authority=a))
            return dict(design_controllers(controller=base, tuning=tun, params=params, travel=travel, pitch=th))

        return sched.scheduled_designs(  # type: ignore[return-value]
            controller=controller,
            params=params,
            design_at=design_at,
            trim_at=lambda th: _linearization_at(params, travel, th).trim,
            u_design=u_design,
            omega0=omega0,
            names=_AXIS_NAMES,
        )
    if controller in COUPLED_CONTROLLERS:
        if travel != "free":
            raise InputError(
                f"controller={controller!r} with travel={travel!r}: the coupled travel designs need the free rig "
                "(on the locked rig travel cannot turn, so roll cannot steer it); use travel='free'"
            )
        if model != "mujoco":
            raise InputError(
                f"model={model!r} is not valid for {controller!r}; valid: mujoco (the free rig's linearisation)"
            )
        if tuning.travel is None:
            raise InputError(
                f"tuning {tuning.name!r} has no [travel] table; {controller!r} needs one (e.g. tuning 'table3')"
            )
        plant = _linearization_at(params, travel, pitch).model.ss()
        states = tuple(plant.state_labels)  # the report's 8, or 6 on a static-thrust rig (no rotor speeds)
        coupled: dict[str, CoupledDesign] = {}
        if controller == "travel-dofb":
            coupled["travel"] = coupled_dofb(plant=plant, tuning=tuning.travel, states=states)
        else:
            q, r = servo_weights(tuning.travel, states=states, integrators=INTEGRATORS, inputs=COUPLED_INPUTS)
            coupled["travel"] = coupled_lq_servo(plant=plant, q=q, r=r, states=states)
        return coupled
    if model == "mujoco":
        lm = _linearization_at(params, travel, pitch).model
    elif model == "analytic":
        if pitch != 0.0:
            raise InputError(f"pitch={pitch!r} with model='analytic': the report's model is level hover's; use mujoco")
        lm = analytic_model(params=params)
    else:
        raise InputError(f"model={model!r} is not valid; valid: mujoco, analytic")
    out: dict[str, AxisDesign] = {}
    for axis in names.AXES:
        plant = lm.subsystem(axis).ss()
        out[axis] = design_loop(controller=controller, plant=plant, tuning=tuning.axis(axis))
    return out


@functools.lru_cache(maxsize=1)
def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("heli-mj", "mujoco", "numpy", "scipy", "control"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # noqa: BLE001 - a missing distribution is reported, not fatal
            out[pkg] = "unknown"
    return out


class Given(Protocol):
    """What the run path reads of a controller the user gives (:class:`heli_mj.sim.given.GivenController`)."""

    @property
    def label(self) -> str: ...

    @property
    def designs(self) -> Mapping[str, Any]: ...

    @property
    def period(self) -> float | None: ...

    @property
    def output_feedback(self) -> bool: ...

    @property
    def coupled(self) -> bool: ...

    def compensators(self, *, period: float, params: Params) -> dict[str, Compensator]: ...


@dataclass(frozen=True)
class RunOptions:
    """A run's options, resolved from the scenario and the caller's overrides (SI units).

    ``gains``: a controller the user gives (:mod:`heli_mj.sim.given`), flown instead of the scenario's design.
    """

    scenario: Scenario
    travel: Travel
    tuning: Tuning
    duration: float
    period: float
    every: int
    n: int
    quantize: bool
    noise: float
    seed: int
    gains: Given | None = None

    @property
    def controller(self) -> str:
        """What the run flies: the scenario's design, or the given controller's label."""
        return self.gains.label if self.gains is not None else self.scenario.controller


def resolve_options(
    *,
    scenario: Scenario | str | Path,
    travel: str | None = None,
    tuning: Tuning | str | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
    timestep: float = 0.001,
    controller: str | None = None,
    gains: Given | None = None,
) -> RunOptions:
    """Validate the caller's overrides against the scenario (``ValueError`` naming the bad value).

    ``controller`` (any of :data:`heli_mj.sim.scenario.CONTROLLERS`) flies the scenario with another design;
    ``gains`` with a controller the user gives (:func:`heli_mj.sim.given.given_controller`; its records' period
    is the default control period).
    """
    if gains is not None and controller is not None:
        raise InputError(f"controller={controller!r} and gains: give one controller to fly, not both")
    for key, value in (("duration", duration), ("control_period", control_period), ("noise_deg", noise_deg)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
            raise InputError(f"{key}={value!r} must be a number")
    if quantize is not None and not isinstance(quantize, bool | np.bool_):
        raise InputError(f"quantize={quantize!r} must be True, False or None")
    sc = as_scenario(scenario)
    if controller is not None:
        sc = sc.with_controller(controller)
    rig = check_travel(travel if travel is not None else sc.travel)
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning if tuning is not None else sc.tuning)
    if gains is None:  # a partial tuning: refused, by key, for a controller needing more
        tun.require(controller=sc.controller)
    if duration is not None:
        sc = sc.with_duration(float(duration))
    T_end = sc.duration
    if T_end > MAX_DURATION:
        raise InputError(f"duration={T_end:g} s is longer than the {MAX_DURATION:g} s a run may last")
    steps = T_end / timestep
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise InputError(f"duration={T_end:g} s must be a whole number (>= 1) of timesteps of {timestep:g} s")
    own = gains.period if gains is not None else None
    period = control_period if control_period is not None else (own or sc.control_period or timestep)
    if own is not None and not math.isclose(own, period, rel_tol=1e-9):
        raise InputError(f"control_period={period!r} s: the given records run at {own:g} s; fly them at their period")
    ratio = period / timestep
    if not (math.isfinite(ratio) and ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) < 1e-6 and period <= T_end):
        raise InputError(
            f"control_period={period!r} s must be a positive multiple of the timestep {timestep:g} s, "
            f"at most the duration {T_end:g} s"
        )
    if noise_deg is not None:  # the scenario file's field is the one definition of what is valid
        noise_deg = check_field(
            ScenarioFile, "measurement.noise_deg", float(noise_deg), error=InputError, name="noise_deg"
        )
    noise = sc.measurement.noise if noise_deg is None else math.radians(noise_deg)
    q_on = sc.measurement.quantize if quantize is None else bool(quantize)
    reads_encoders = gains.output_feedback if gains is not None else sc.controller in ENCODER_READERS
    coupled = gains.coupled if gains is not None else sc.controller in COUPLED_CONTROLLERS
    flown = gains.label if gains is not None else sc.controller
    if not reads_encoders and (noise > 0 or q_on):
        raise InputError(
            f"quantize={q_on!r}, noise_deg={math.degrees(noise):g}: the sensor model applies to output feedback "
            f"(controller {' or '.join(OUTPUT_FEEDBACK)}, or records reading *_meas) and to an {EXTERNAL!r} "
            f"controller only; {flown!r} is a full-state design that reads the true state"
        )
    if coupled and rig != "free":
        raise InputError(
            f"controller={flown!r} with travel={rig!r}: the coupled travel designs fly the free rig only "
            "(on the locked rig travel cannot turn); use travel='free'"
        )
    if coupled and "roll" in sc.commanded_axes:
        raise InputError(
            f"controller={flown!r} on scenario {sc.name!r}: a coupled travel design follows pitch and travel "
            "references (roll is its inner variable, set by the travel loop); the scenario steps roll. Step travel "
            "instead, or fly a per-axis design (lqr, lqservo, dofb)"
        )
    rng_seed = sc.measurement.seed if seed is None else seed
    if isinstance(rng_seed, bool) or not isinstance(rng_seed, numbers.Integral) or rng_seed < 0:
        raise InputError(f"seed={rng_seed!r} must be a non-negative integer")
    rng_seed = int(rng_seed)
    return RunOptions(
        scenario=sc,
        travel=rig,
        tuning=tun,
        duration=T_end,
        period=float(period),
        every=round(ratio),
        n=round(steps),
        quantize=q_on,
        noise=noise,
        seed=rng_seed,
        gains=gains,
    )


@dataclass
class Prepared:
    """Runs built, trimmed and initialised, ready for :func:`heli_mj.sim.kernel.run`.

    ``compensators`` (per axis, or one coupled record) are what the kernel runs.
    """

    models: list[mujoco.MjModel]
    datas: list[mujoco.MjData]
    trims: list[TrimPoint]
    inputs: EngineInputs
    designs: dict[str, Design]
    compensators: dict[str, Compensator | Schedule]
    period: float
    #: Per simulation, the health monitor's alarms (filled when the kernel's runs finish) and how many
    #: did not fit its event buffer.
    alarms: list[tuple[Alarm, ...]] | None = None
    alarms_dropped: list[int] | None = None
    #: A compiled controller flown in the tick (:mod:`heli_mj.sim.user`): its C entry (``.address``, kept alive
    #: here while the runs fly) and per simulation its own state array (float64), or None.
    user_entry: Any = None
    user_states: list[NDArray[np.float64]] | None = None
    #: The scenario flown, its planned steps made for these designs (:func:`heli_mj.sim.plans.planned`).
    scenario: Scenario | None = None


@functools.lru_cache(maxsize=64)
def _run_designs(controller: str, tuning: Tuning, params: Params, travel: Travel) -> dict[str, Design]:
    """:func:`design_controllers`, remembered: designs are immutable, so every run asking for the same shares them.

    :data:`~heli_mj.sim.scenario.EXTERNAL` has none (its voltages come from outside the loop)."""
    if controller == EXTERNAL:
        return {}
    return dict(design_controllers(controller=controller, tuning=tuning, params=params, travel=travel))


@functools.lru_cache(maxsize=64)
def _run_compensators(
    controller: str, tuning: Tuning, params: Params, travel: Travel, period: float, build: Any
) -> dict[str, Compensator | Schedule]:
    """The designs' compensator records at ``period``, remembered (``build`` is the builder, part of the key)."""
    designs = _run_designs(controller, tuning, params, travel)
    if controller == EXTERNAL:  # no compensator: the kernel holds the commanded voltages
        return {}
    return records(designs=designs, period=period, build=build)


def records_digest(comps: dict[str, Compensator | Schedule]) -> str:
    """A digest of every number and name the records hold (a cache key for what they fly)."""
    h = hashlib.sha256()
    for name in sorted(comps):
        c = comps[name]
        for rec in c.points if isinstance(c, Schedule) else (c,):
            h.update(name.encode())
            for f in dataclasses.fields(rec):
                v = getattr(rec, f.name)
                h.update(f.name.encode())
                h.update(np.ascontiguousarray(v).tobytes() if isinstance(v, np.ndarray) else repr(v).encode())
    return h.hexdigest()


def records(
    *, designs: dict[str, Design], period: float, build: Any = compensator
) -> dict[str, Compensator | Schedule]:
    """Each block's record at ``period``, named for the rig: a coupled design's and a schedule's are already
    (:class:`~controllers.schedule.ScheduledDesign` gives a :class:`~controllers.schedule.Schedule`), a per-axis
    design's record (``build(design=..., period=...)``) is bound to its axis (:func:`bind_axis`)."""
    out: dict[str, Compensator | Schedule] = {}
    for block, design in designs.items():
        if isinstance(design, ScheduledDesign):
            out[block] = design.discretise(period=period)
        elif block in names.AXES:
            out[block] = bind_axis(comp=build(design=design, period=period), axis=block)
        else:
            out[block] = design.discretise(period=period)
    return out


def _references(sc: Scenario, axis: str, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """:meth:`Scenario.reference` at every time of ``t`` at once (rad), checked against it at each step's edges."""
    acc = np.zeros_like(t)
    for s in sc.steps:
        if s.axis == axis:
            if s.plan:
                acc = acc + np.where(t >= s.time, s.size * np.interp(t - s.time, s.knots(), s.profile), 0.0)
            elif s.ramp > 0.0:
                acc = acc + np.where(t >= s.time, s.size * np.minimum((t - s.time) / s.ramp, 1.0), 0.0)
            else:
                acc = acc + np.where(t >= s.time, s.size, 0.0)
    ref = sc.initial(axis) + acc
    edges = {0, t.size - 1}
    for s in sc.steps:  # a plan's knots
        edges |= {int(k) for k in np.searchsorted(t, s.time + s.knots()).clip(0, t.size - 1)}
    for s in sc.steps:
        for edge in (s.time, s.time + s.ramp):
            k = int(np.searchsorted(t, edge))
            edges |= {max(k - 1, 0), min(k, t.size - 1)}
    for k in sorted(edges):
        if ref[k] != sc.reference(axis, float(t[k])):
            raise RuntimeError(f"references of {sc.name!r} on {axis}: the vectorised form disagrees at t={t[k]:g} s")
    return ref


def prepare_runs(
    *,
    opts: RunOptions,
    params: list[Params],
    design_params: Params,
    seeds: list[int],
    initial_offsets: list[tuple[float, float]] | None = None,
    keep_qpos: bool = True,
) -> Prepared:
    """Build, trim and initialise ``len(params)`` runs of one scenario (shared by single and batched runs).

    ``initial_offsets`` (rad, per run: roll, pitch) start a run trimmed away from
    the scenario's initial angles; its reference still follows the scenario.
    """
    sc, nsim = opts.scenario, len(params)
    given = opts.gains.compensators(period=opts.period, params=design_params) if opts.gains is not None else None
    # One thrust model per batch, and the design's: the compiled loop binds the rotors' state once for all
    # runs (activations, or a static rotor's controls), and a design's rotor-speed states mean nothing to a
    # rig without them.
    models_of = {p.thrust_model for p in params} | {design_params.thrust_model}
    if len(models_of) > 1:
        raise InputError(
            f"the plants and the design mix thrust models ({', '.join(sorted(models_of))}): fly a static-thrust "
            "rig with a design made for one (design_params of the same thrust model), and batch one model at a time"
        )
    offsets = initial_offsets or [(0.0, 0.0)] * nsim
    models, datas, trims = [], [], []
    # Damping variants (a sweep's) share one compiled model and one trim: damping acts on the rates only,
    # so it changes neither what MuJoCo's compiler derives nor the voltages that hold the rig at rest.
    built: dict[tuple[Any, ...], mujoco.MjModel] = {}
    trimmed: dict[tuple[Any, ...], TrimPoint] = {}
    for p, (d_roll, d_pitch) in zip(params, offsets, strict=True):
        key = _undamped_key(p)
        if key in built:
            model = with_damping(model=built[key], params=p)
        else:
            model = built[key] = build_model(params=p, travel=opts.travel, scene=False)
        data = mujoco.MjData(model)
        at = (key, d_roll, d_pitch)
        if at not in trimmed:
            pitch, roll = sc.initial_pitch + d_pitch, sc.initial_roll + d_roll
            trimmed[at] = hover_trim(pitch=pitch, roll=roll, params=p, model=model)
        trim = trimmed[at]
        apply_trim(model=model, data=data, trim=trim)
        models.append(model)
        datas.append(data)
        trims.append(trim)
    idx = indices(models[0])
    if opts.gains is not None and given is not None:
        designs: dict[str, Design] = dict(opts.gains.designs)
        comps: dict[str, Compensator | Schedule] = dict(given)
    else:
        designs = dict(_run_designs(sc.controller, opts.tuning, design_params, opts.travel))
        comps = dict(
            _run_compensators(sc.controller, opts.tuning, design_params, opts.travel, opts.period, compensator)
        )
    plan_key: tuple[Any, ...] = (sc.controller, opts.tuning, design_params, opts.travel, opts.period)
    if opts.gains is not None:  # given gains: their plans are remembered by what their records hold
        plan_key = ("gains", design_params, opts.period, records_digest(comps))
    sc = planned(scenario=sc, compensators=comps, params=design_params, key=plan_key)  # planned steps' profiles
    n_ticks = opts.n // opts.every + 1
    h = float(models[0].opt.timestep)
    joints = ("roll", "pitch", "travel")
    quant_sim = np.array([[p.encoder_step(j) if opts.quantize else 0.0 for j in joints] for p in params])
    quant = dict(zip(joints, (float(q) for q in quant_sim[0]), strict=True))
    noise = None
    if opts.noise > 0:
        noise = np.stack([np.random.default_rng(s).normal(0.0, opts.noise, size=(n_ticks, 3)) for s in seeds], axis=1)
    tick_times: NDArray[np.float64] = np.asarray(np.arange(n_ticks) * opts.every * h, dtype=np.float64)
    # One reference for every run: a read-only (n_ticks, nsim) view, not nsim copies.
    refs = {a: np.broadcast_to(_references(sc, a, tick_times)[:, None], (n_ticks, nsim)) for a in REFERENCE_AXES}
    u_design, omega0 = design_point(design_params)
    loss = idx.loss_ctrl
    # Health monitor: saturation ticks, innovation thresholds (rad) from the first run's sensor model.
    sat_ticks = flt.SATURATION_S / (opts.every * h)
    thresholds = [flt.innovation_threshold(axis=j, quant=quant[j], noise=opts.noise) for j in joints]
    stop_adr = [idx.stop_sensor.get(f"{a}_stop", -1) for a in ("roll", "pitch")]
    inp = EngineInputs(
        idx=idx,
        n=opts.n,
        every=opts.every,
        refs=refs,
        noise=noise,
        quant=quant,
        u_design=u_design,
        omega0=omega0,
        w=np.array([p.rotor_speed_per_volt for p in params]),
        rotor_gain=np.array([float(m.actuator_gainprm[idx.rotor_ctrl[0], 0]) for m in models]),
        loss_gain=np.array([float(m.actuator_gainprm[loss, 0]) if loss is not None else 0.0 for m in models]),
        vmax=float(models[0].actuator_ctrlrange[idx.rotor_ctrl[0], 1]),
        vmax_sim=np.array([float(m.actuator_ctrlrange[idx.rotor_ctrl[0], 1]) for m in models]),
        quant_sim=quant_sim,
        cyc_mix=np.array([p.cyc_mix for p in params]),
        max_travel_rate=MAX_TRAVEL_RATE,
        is_dofb=opts.gains.output_feedback if opts.gains is not None else sc.controller in OUTPUT_FEEDBACK,
        keep_qpos=keep_qpos,
        r0={
            "roll": np.array([t.roll for t in trims]),
            "pitch": np.array([t.pitch for t in trims]),
            "travel": np.full(nsim, sc.initial("travel")),
        },
        u0={
            "roll": np.array([t.V_cyc for t in trims]) - u_design["roll"],
            "pitch": np.array([t.V_coll for t in trims]) - u_design["pitch"],
        },
        disturbances=flt.pack_disturbances(disturbances=sc.disturbances, model=models[0], idx=idx, n=opts.n),
        faults=flt.pack_faults(faults=sc.faults, h=h, n=opts.n, joints=tuple(idx.dof)),
        monitor=np.array([sat_ticks, *thresholds, h, flt.REARM_S / (opts.every * h), flt.INNOVATION_PER_TRAVEL_RATE2]),
        monitor_adr=np.array([*stop_adr, flt.INNOVATION_TICKS], dtype=np.int64),
    )
    return Prepared(
        models=models,
        datas=datas,
        trims=trims,
        inputs=inp,
        designs=designs,
        compensators=comps,
        period=opts.period,
        scenario=sc,
    )


def _undamped_key(p: Params) -> tuple[Any, ...]:
    """What of ``p`` a compiled model depends on, damping aside: its rig's :func:`~heli_mj.plant.model.rig_key`
    without the joints' damping (:data:`~heli_mj.plant.model.DAMPING_RIG_FIELDS`)."""
    damping = set(DAMPING_RIG_FIELDS.values())
    return tuple(kv for kv in rig_key(rig_from_params(params=p)) if kv[0] not in damping)


@functools.lru_cache(maxsize=8)
def timestep_of(params: Params) -> float:
    """The physics timestep of ``params``' rig, s: the MJCF's ``option/timestep``, read from its spec (no compile)."""
    return float(build_spec(params=params, scene=False).option.timestep)
