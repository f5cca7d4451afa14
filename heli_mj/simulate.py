"""The closed loop in MuJoCo: a scenario flown by the report's controllers.

Per physics step ``h`` (the model timestep, 1 ms):

1. the K_v actuator's control is set to the travel rate (:func:`heli_mj.model.set_travel_rate_loss`);
2. ``mj_step1`` computes the position and velocity stages, including the
   jointpos sensors at the current state;
3. every control period ``T`` (a multiple of ``h``; default ``h``) the
   controllers sample the sensors (optionally quantised to the encoders' counts
   and with seeded Gaussian noise), compute the deviation inputs
   ``u_roll = V_cyc`` and ``u_pitch = V_coll - V_coll0`` (the level-hover trim is
   the design point, added as feed-forward), the mixer maps them to the rotors,
   each rotor is saturated at the amplifier's +-24 V, and the controllers advance
   with the *applied* inputs (integrators frozen while saturated); the rotor
   voltages are then held for ``T`` (zero-order hold);
4. ``mj_step2`` integrates.

Roll and pitch each have their own SISO design, as in the report, on the
roll and pitch subsystems of the rig's own linearisation
(:func:`heli_mj.linearize.linearize`, the rig being flown: free or locked).
Full-state designs (``lqr``, ``lqservo``) read the true axis state
``(angle, rate, omega)`` as a deviation from the design point; ``dofb`` reads
only the measured angle.

Every run starts in steady trimmed hover at the scenario's initial angles
(:func:`heli_mj.trim.hover_trim`) with the compensators initialised without a
bump (the LQ servo and the DOFB; LQR with N-bar has no state, so it starts
bumplessly only where ``N r0 - K x0`` is the trim's input, as at level hover). A
run whose state or controller output turns non-finite, or whose travel rate
passes ``MAX_TRAVEL_RATE``, stops early (the model disables MuJoCo's automatic
reset, so a diverging state shows as NaN); the
:class:`~heli_mj.result.Result` then holds the samples before the stop and its
``status`` says why.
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
from heli_mj import names
from heli_mj.engine import EngineInputs, SingleBackend, run_engine
from heli_mj.linearize import Linearization, linearize
from heli_mj.model import Travel, build_model, check_travel, indices
from heli_mj.params import Params
from heli_mj.result import Result
from heli_mj.scenario import Scenario, load_scenario
from heli_mj.trim import TrimPoint, apply_trim, hover_trim

__all__ = [
    "MAX_DURATION",
    "MAX_TRAVEL_RATE",
    "Design",
    "Prepared",
    "RunOptions",
    "design_controllers",
    "make_result",
    "prepare_runs",
    "resolve_options",
    "simulate",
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
        from heli_mj.analytic import analytic_model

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
def _versions() -> dict[str, str]:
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
        scenario=sc, travel=rig, tuning=tun, duration=T_end, period=float(period), every=round(ratio),
        n=round(steps), quantize=q_on, noise=noise, seed=rng_seed,
    )


@dataclass
class Prepared:
    """Runs built, trimmed and initialised, ready for :func:`heli_mj.engine.run_engine`."""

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
        controller=sc.controller, tuning=opts.tuning, params=design_params, travel=opts.travel  # type: ignore[arg-type]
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
        idx=idx, n=opts.n, every=opts.every, refs=refs, noise=noise, quant=quant, u_design=u_design, omega0=omega0,
        w=np.array([p.rotor_speed_per_volt for p in params]),
        rotor_gain=np.array([float(m.actuator_gainprm[idx.rotor_ctrl[0], 0]) for m in models]),
        loss_gain=np.array([float(m.actuator_gainprm[loss, 0]) if loss is not None else 0.0 for m in models]),
        vmax=float(models[0].actuator_ctrlrange[idx.rotor_ctrl[0], 1]),
        cyc_mix=np.array([p.cyc_mix for p in params]),
        max_travel_rate=MAX_TRAVEL_RATE, is_dofb=sc.controller == "dofb", keep_qpos=keep_qpos,
        r0={"roll": np.array([t.roll for t in trims]), "pitch": np.array([t.pitch for t in trims])},
        u0={"roll": np.array([t.V_cyc for t in trims]) - u_design["roll"],
            "pitch": np.array([t.V_coll for t in trims]) - u_design["pitch"]},
    )
    return Prepared(models=models, datas=datas, trims=trims, inputs=inp, controllers=ctrls, designs=designs)


def simulate(
    *,
    scenario: Scenario | str,
    travel: Travel | None = None,
    tuning: Tuning | str | None = None,
    params: Params | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
    design_params: Params | None = None,
) -> Result:
    """Fly ``scenario`` on the MuJoCo rig in closed loop.

    Parameters
    ----------
    scenario
        A :class:`~heli_mj.scenario.Scenario`, a shipped name or a TOML path.
    travel
        ``"free"`` or ``"locked"``; default the scenario's.
    tuning
        A :class:`~controllers.tuning.Tuning`, a shipped name or a path; default the scenario's.
    params
        The plant's physical parameters (default nominal).
    duration
        Seconds; default the scenario's.
    control_period
        Controller period, s, a multiple of the model timestep; default the scenario's or the timestep.
    quantize, noise_deg, seed
        Override the scenario's measurement settings.
    design_params
        Parameters the controllers are designed for (default ``params``); differ
        from ``params`` to test robustness to model error.

    Returns
    -------
    Result
        See :mod:`heli_mj.result` for the signals.
    """
    p = params if params is not None else Params()
    dp = design_params if design_params is not None else p
    opts = resolve_options(
        scenario=scenario, travel=travel, tuning=tuning, duration=duration, control_period=control_period,
        quantize=quantize, noise_deg=noise_deg, seed=seed, timestep=_timestep(p),
    )
    prep = prepare_runs(opts=opts, params=[p], design_params=dp, seeds=[opts.seed])
    backend = SingleBackend(prep.models[0], prep.datas[0])
    sig, qpos, kept, status = run_engine(backend=backend, controllers=prep.controllers, inp=prep.inputs)
    return make_result(opts=opts, prep=prep, sim=0, sig=sig, qpos=qpos, kept=int(kept[0]), status=status[0],
                       params=p, design_params=dp, seed=opts.seed)


@functools.lru_cache(maxsize=8)
def _timestep(params: Params) -> float:
    return float(build_model(params=params, scene=False).opt.timestep)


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
    """Simulation ``sim``'s :class:`~heli_mj.result.Result` out of the engine's ``(nsim, n+1)`` record.

    The signals are views of rows of the record (no copies).
    """
    signals = {key: v[sim, :kept] for key, v in sig.items()}
    q = qpos[sim, :kept] if qpos is not None else np.zeros((kept, 0))
    metadata: dict[str, Any] = {
        "scenario": opts.scenario.as_dict(),
        "tuning": opts.tuning.as_dict(),
        "controller": opts.scenario.controller,
        "travel": opts.travel,
        "params": params.as_dict(),
        "design_params": design_params.as_dict(),
        "control_period_s": opts.period,
        "timestep_s": float(prep.models[sim].opt.timestep),
        "quantize": opts.quantize,
        "noise_deg": math.degrees(opts.noise),
        "seed": seed,
        "V_coll0": design_params.V_coll0,
        "initial_trim": prep.trims[sim].as_dict(),
        "gains": {axis: _gains(prep.designs[axis]) for axis in names.AXES},
        "versions": dict(_versions()),
    }
    return Result(signals=signals, qpos=q, metadata=metadata, status=status)


def _gains(design: Design) -> dict[str, Any]:
    if isinstance(design, LqrDesign):
        return {"K": np.asarray(design.K).tolist(), "Nbar": float(design.Nbar)}
    if isinstance(design, LqServoDesign):
        return {"K": np.asarray(design.K).tolist()}
    return {"K": np.asarray(design.K).tolist(), "L": np.asarray(design.L).ravel().tolist()}
