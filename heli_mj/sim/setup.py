"""Setting up closed-loop runs: the run's options, the controllers' designs, built and trimmed plants.

:func:`resolve_options` checks a scenario and the caller's overrides;
:func:`design_controllers` designs roll and pitch on the rig's linearisation;
:func:`prepare_runs` builds, trims and initialises one or many runs for the
stepping engine (:mod:`heli_mj.sim.engine`). :mod:`heli_mj.sim.simulate` (one
run) and :mod:`heli_mj.sim.batch` (many) both start here.
"""

from __future__ import annotations

import functools
import math
import platform
from dataclasses import dataclass
from importlib.metadata import version
from typing import Any

import mujoco
import numpy as np

from controllers.discrete import discrete_controller
from controllers.output_feedback import DofbDesign, dofb
from controllers.regulator import LqrDesign, LqServoDesign, lq_servo, lqr
from controllers.tuning import Tuning, load_tuning
from heli_mj.linear.linearize import Linearization, linearize
from heli_mj.plant import names
from heli_mj.plant.model import Travel, build_model, check_travel, indices
from heli_mj.plant.params import Params
from heli_mj.plant.trim import TrimPoint, apply_trim, hover_trim
from heli_mj.sim.engine import EngineInputs
from heli_mj.sim.scenario import Scenario, load_scenario

__all__ = [
    "MAX_DURATION",
    "MAX_TRAVEL_RATE",
    "Design",
    "Prepared",
    "RunOptions",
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

Design = LqrDesign | LqServoDesign | DofbDesign


@functools.lru_cache(maxsize=64)
def _linearization(params: Params, travel: str) -> Linearization:
    return linearize(params=params, travel=travel)  # type: ignore[arg-type]


def design_controllers(
    *, controller: str, tuning: Tuning, params: Params, travel: Travel = "free", model: str = "mujoco"
) -> dict[str, Design]:
    """Design the roll and pitch controllers on the rig's linearisation (or the report's model).

    Parameters
    ----------
    controller
        ``lqr`` (full-state LQR with N-bar), ``lqservo`` (full-state LQ servo) or ``dofb``.
    tuning
        Per-axis weights.
    params
        Physical parameters of the plant the design is made for.
    travel
        Which rig's linearisation to design on.
    model
        ``mujoco`` (``mjd_transitionFD``) or ``analytic`` (the report's Appendix 1 model).
    """
    if model == "mujoco":
        lm = _linearization(params, travel).model
    elif model == "analytic":
        from heli_mj.linear.analytic import analytic_model

        lm = analytic_model(params=params)
    else:
        raise ValueError(f"model={model!r} is not valid; valid: mujoco, analytic")
    out: dict[str, Design] = {}
    for axis in names.AXES:
        plant = lm.subsystem(axis).ss()
        t = tuning.axis(axis)
        if controller == "lqr":
            out[axis] = lqr(plant=plant, rho=t.rho)
        elif controller == "lqservo":
            out[axis] = lq_servo(plant=plant, rho=t.rho, int_penalty=t.int_penalty)
        elif controller == "dofb":
            out[axis] = dofb(plant=plant, tuning=t)
        else:
            raise ValueError(f"controller={controller!r} is not valid; valid: lqr, lqservo, dofb")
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


@dataclass(frozen=True)
class RunOptions:
    """A run's options, resolved from the scenario and the caller's overrides (SI units)."""

    scenario: Scenario
    travel: str
    tuning: Tuning
    duration: float
    period: float
    every: int
    n: int
    quantize: bool
    noise: float
    seed: int


def resolve_options(
    *,
    scenario: Scenario | str,
    travel: str | None = None,
    tuning: Tuning | str | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
    timestep: float = 0.001,
) -> RunOptions:
    """Validate the caller's overrides against the scenario (``ValueError`` naming the bad value)."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    rig = travel if travel is not None else sc.travel
    check_travel(rig)
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning if tuning is not None else sc.tuning)
    if duration is not None:
        sc = sc.with_duration(float(duration))
    T_end = sc.duration
    if T_end > MAX_DURATION:
        raise ValueError(f"duration={T_end:g} s is longer than the {MAX_DURATION:g} s a run may last")
    steps = T_end / timestep
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ValueError(f"duration={T_end:g} s must be a whole number (>= 1) of timesteps of {timestep:g} s")
    period = control_period if control_period is not None else (sc.control_period or timestep)
    ratio = period / timestep
    if not (math.isfinite(ratio) and ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) < 1e-6 and period <= T_end):
        raise ValueError(
            f"control_period={period!r} s must be a positive multiple of the timestep {timestep:g} s, "
            f"at most the duration {T_end:g} s"
        )
    noise = sc.measurement.noise if noise_deg is None else math.radians(noise_deg)
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise_deg={noise_deg!r} must be a non-negative number")
    q_on = sc.measurement.quantize if quantize is None else bool(quantize)
    if sc.controller != "dofb" and (noise > 0 or q_on):
        raise ValueError(
            f"quantize={q_on!r}, noise_deg={math.degrees(noise):g}: the sensor model applies to output feedback "
            f"(controller dofb) only; {sc.controller!r} is a full-state design that reads the true state"
        )
    rng_seed = sc.measurement.seed if seed is None else seed
    if isinstance(rng_seed, bool) or not isinstance(rng_seed, int) or rng_seed < 0:
        raise ValueError(f"seed={rng_seed!r} must be a non-negative integer")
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
    )


@dataclass
class Prepared:
    """Runs built, trimmed and initialised, ready for :func:`heli_mj.sim.engine.run_engine`."""

    models: list[mujoco.MjModel]
    datas: list[mujoco.MjData]
    trims: list[TrimPoint]
    inputs: EngineInputs
    controllers: dict[str, Any]
    designs: dict[str, Design]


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
    offsets = initial_offsets or [(0.0, 0.0)] * nsim
    models, datas, trims = [], [], []
    for p, (d_roll, d_pitch) in zip(params, offsets, strict=True):
        model = build_model(params=p, travel=opts.travel, scene=False)  # type: ignore[arg-type]
        data = mujoco.MjData(model)
        trim = hover_trim(pitch=sc.initial_pitch + d_pitch, roll=sc.initial_roll + d_roll, params=p, model=model)
        apply_trim(model=model, data=data, trim=trim)
        models.append(model)
        datas.append(data)
        trims.append(trim)
    idx = indices(models[0])
    designs = design_controllers(
        controller=sc.controller,
        tuning=opts.tuning,
        params=design_params,
        travel=opts.travel,  # type: ignore[arg-type]
    )
    ctrls = {
        axis: discrete_controller(design=designs[axis], period=opts.period, batch_shape=(nsim,)) for axis in names.AXES
    }
    n_ticks = opts.n // opts.every + 1
    h = float(models[0].opt.timestep)
    quant = {
        j: (2 * math.pi / getattr(params[0], f"counts_{j}") if opts.quantize else 0.0)
        for j in ("roll", "pitch", "travel")
    }
    noise = None
    if opts.noise > 0:
        noise = np.stack([np.random.default_rng(s).normal(0.0, opts.noise, size=(n_ticks, 3)) for s in seeds], axis=1)
    tick_times = np.arange(n_ticks) * opts.every * h
    refs = {
        a: np.repeat(np.array([sc.reference(a, float(t)) for t in tick_times])[:, None], nsim, axis=1)
        for a in names.AXES
    }
    u_design = {"roll": 0.0, "pitch": design_params.V_coll0}
    omega0 = {"roll": 0.0, "pitch": design_params.omega_coll0}
    loss = idx.loss_ctrl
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
        cyc_mix=np.array([p.cyc_mix for p in params]),
        max_travel_rate=MAX_TRAVEL_RATE,
        is_dofb=sc.controller == "dofb",
        keep_qpos=keep_qpos,
        r0={"roll": np.array([t.roll for t in trims]), "pitch": np.array([t.pitch for t in trims])},
        u0={
            "roll": np.array([t.V_cyc for t in trims]) - u_design["roll"],
            "pitch": np.array([t.V_coll for t in trims]) - u_design["pitch"],
        },
    )
    return Prepared(models=models, datas=datas, trims=trims, inputs=inp, controllers=ctrls, designs=designs)


@functools.lru_cache(maxsize=8)
def timestep_of(params: Params) -> float:
    return float(build_model(params=params, scene=False).opt.timestep)
