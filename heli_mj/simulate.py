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
bump. A run whose state turns non-finite, whose travel rate passes
``MAX_TRAVEL_RATE``, or on which MuJoCo raises a warning stops early; the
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
from heli_mj.linearize import Linearization, linearize
from heli_mj.mixer import mix, unmix
from heli_mj.model import Travel, build_model, indices
from heli_mj.params import Params
from heli_mj.result import Result
from heli_mj.scenario import Scenario, load_scenario
from heli_mj.trim import apply_trim, hover_trim

__all__ = ["MAX_TRAVEL_RATE", "Design", "design_controllers", "simulate"]

#: A run stops early (status ``unstable``) if |psi_dot| exceeds this, rad/s.
MAX_TRAVEL_RATE = 50.0
#: Divergence checks run every this many steps (the first bad sample is then found in the record).
CHECK_EVERY = 20

Design = LqrDesign | LqServoDesign | DofbDesign

_AXIS_SIGNALS = {
    "roll": ("phi", "phi_dot", "omega_cyc"),
    "pitch": ("theta", "theta_dot", "omega_coll"),
}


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


@dataclass(frozen=True)
class _Sensors:
    """What the controller sees: quantisation step per joint (rad, 0 = none) and noise (rad)."""

    step: dict[str, float]
    noise: float
    rng: np.random.Generator

    def read(self, true: dict[str, float]) -> dict[str, float]:
        out = {}
        for joint, value in true.items():
            q = self.step[joint]
            v = round(value / q) * q if q > 0 else value
            if self.noise > 0:
                v += float(self.rng.normal(0.0, self.noise))
            out[joint] = v
        return out


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("heli-mj", "mujoco", "numpy", "scipy", "control"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # noqa: BLE001 - a missing distribution is reported, not fatal
            out[pkg] = "unknown"
    return out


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
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    rig: str = travel if travel is not None else sc.travel
    if rig not in ("free", "locked"):
        raise ValueError(f"travel={rig!r} is not a rig; valid: free, locked")
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning if tuning is not None else sc.tuning)
    p = params if params is not None else Params()
    dp = design_params if design_params is not None else p
    T_end = float(duration if duration is not None else sc.duration)
    if not (math.isfinite(T_end) and T_end > 0):
        raise ValueError(f"duration={duration!r} must be a positive number of seconds")
    model = build_model(params=p, travel=rig, scene=False)  # type: ignore[arg-type]
    h = float(model.opt.timestep)
    period = control_period if control_period is not None else (sc.control_period or h)
    ratio = period / h
    if not (math.isfinite(ratio) and ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) < 1e-6):
        raise ValueError(f"control_period={period!r} s must be a positive multiple of the timestep {h:g} s")
    every = round(ratio)
    meas = sc.measurement
    q_on = meas.quantize if quantize is None else quantize
    noise = meas.noise if noise_deg is None else math.radians(noise_deg)
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise_deg={noise_deg!r} must be a non-negative number")
    rng_seed = meas.seed if seed is None else seed
    sensors = _Sensors(
        step={
            "roll": 2 * math.pi / p.counts_roll if q_on else 0.0,
            "pitch": 2 * math.pi / p.counts_pitch if q_on else 0.0,
            "travel": 2 * math.pi / p.counts_travel if q_on else 0.0,
        },
        noise=noise,
        rng=np.random.default_rng(rng_seed),
    )

    designs = design_controllers(controller=sc.controller, tuning=tun, params=dp, travel=rig)  # type: ignore[arg-type]
    ctrls = {axis: discrete_controller(design=designs[axis], period=period * 1.0) for axis in names.AXES}
    idx = indices(model)
    data = mujoco.MjData(model)
    trim0 = hover_trim(pitch=sc.initial_pitch, roll=sc.initial_roll, params=p, model=model)
    apply_trim(model, data, trim0)

    V0 = dp.V_coll0  # the design point's collective (feed-forward)
    w = p.rotor_speed_per_volt
    omega0 = {"roll": 0.0, "pitch": dp.omega_coll0}
    u_design = {"roll": 0.0, "pitch": V0}
    qa = {j: idx.qpos[j] for j in idx.qpos}
    da = {j: idx.dof[j] for j in idx.dof}
    sa = idx.sensor
    act_f, act_b = idx.rotor_act
    c_f, c_b = idx.rotor_ctrl
    g_rotor = float(model.actuator_gainprm[c_f, 0])
    g_loss = float(model.actuator_gainprm[idx.loss_ctrl, 0]) if idx.loss_ctrl is not None else 0.0
    vmax = float(model.actuator_ctrlrange[c_f, 1])
    free = idx.travel_free
    limit_type = int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)

    def axis_state(axis: str) -> np.ndarray:
        joint = axis
        af, ab = data.act[act_f], data.act[act_b]
        omega = w * (af - ab) if axis == "roll" else w * (af + ab) - omega0["pitch"]
        return np.array([data.qpos[qa[joint]], data.qvel[da[joint]], omega])

    # Bumpless start: references = initial angles, inputs = the trim's deviation from the design point.
    y_init = sensors.read({"roll": sc.initial_roll, "pitch": sc.initial_pitch})
    u_init = {"roll": trim0.V_cyc - u_design["roll"], "pitch": trim0.V_coll - u_design["pitch"]}
    for axis in names.AXES:
        ctrls[axis].initialize(r=sc.initial(axis), y=y_init[axis], x=axis_state(axis), u=u_init[axis])

    n = round(T_end / h)
    keys = ("time", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "omega_cyc", "omega_coll",
            "omega_front", "omega_back", "phi_meas", "theta_meas", "psi_meas", "phi_ref", "theta_ref",
            "est_phi", "est_phi_dot", "est_omega_cyc", "est_theta", "est_theta_dot", "est_omega_coll",
            "V_cyc", "V_coll", "V_front", "V_back", "thrust_front", "thrust_back", "stop_contact")
    sig = {k: np.full(n + 1, np.nan) for k in keys}
    qpos = np.zeros((n + 1, model.nq))
    status = "ok"
    is_dofb = sc.controller == "dofb"
    y: dict[str, float] = dict(y_init)
    refs = {a: sc.initial(a) for a in names.AXES}
    applied = {"V_cyc": trim0.V_cyc, "V_coll": trim0.V_coll, "V_front": trim0.V_front, "V_back": trim0.V_back}
    last = n
    for k in range(n + 1):
        if idx.loss_ctrl is not None:
            data.ctrl[idx.loss_ctrl] = data.qvel[da[names.JOINT_TRAVEL]]
        mujoco.mj_step1(model, data)
        t = data.time
        est = {}
        if k % every == 0:
            true_angles = {"roll": data.sensordata[sa["roll"]], "pitch": data.sensordata[sa["pitch"]]}
            if free:
                true_angles["travel"] = data.sensordata[sa["travel"]]
            y = sensors.read(true_angles)
            refs = {a: sc.reference(a, t) for a in names.AXES}
            u_cmd = {}
            for axis in names.AXES:
                x = None if is_dofb else axis_state(axis)
                u_cmd[axis] = float(ctrls[axis].output(r=refs[axis], y=y[axis], x=x))
            v_cyc = u_design["roll"] + u_cmd["roll"]
            v_coll = u_design["pitch"] + u_cmd["pitch"]
            vf, vb = mix(V_cyc=v_cyc, V_coll=v_coll, params=p)
            vf_a, vb_a = min(max(vf, -vmax), vmax), min(max(vb, -vmax), vmax)
            v_cyc_a, v_coll_a = unmix(V_front=vf_a, V_back=vb_a, params=p)
            clipped = vf_a != vf or vb_a != vb
            u_app = {"roll": v_cyc_a - u_design["roll"], "pitch": v_coll_a - u_design["pitch"]}
            if is_dofb:
                for axis, (s0, s1, s2) in _AXIS_SIGNALS.items():
                    xh = ctrls[axis].estimator.estimate
                    est = est | {s0: xh[0], s1: xh[1], s2: xh[2] + omega0[axis]}
            for axis in names.AXES:
                ctrls[axis].update(r=refs[axis], y=y[axis], u_applied=u_app[axis], saturated=clipped)
            data.ctrl[c_f], data.ctrl[c_b] = vf_a, vb_a
            applied = {"V_cyc": v_cyc_a, "V_coll": v_coll_a, "V_front": vf_a, "V_back": vb_a}
        # Record sample k (the state at t and the input held over [t, t + h)).
        af, ab = data.act[act_f], data.act[act_b]
        row = {
            "time": t, "phi": data.qpos[qa["roll"]], "theta": data.qpos[qa["pitch"]],
            "phi_dot": data.qvel[da["roll"]], "theta_dot": data.qvel[da["pitch"]],
            "omega_front": w * af, "omega_back": w * ab, "omega_cyc": w * (af - ab), "omega_coll": w * (af + ab),
            "phi_meas": y["roll"], "theta_meas": y["pitch"], "phi_ref": refs["roll"], "theta_ref": refs["pitch"],
            "thrust_back": g_rotor * ab, **applied,
        }
        psi_dot = data.qvel[da[names.JOINT_TRAVEL]] if free else 0.0
        row["psi"] = data.qpos[qa[names.JOINT_TRAVEL]] if free else 0.0
        row["psi_dot"] = psi_dot
        row["psi_meas"] = y.get("travel", 0.0)
        row["thrust_front"] = g_rotor * af + g_loss * psi_dot
        contact = data.nefc > 0 and bool(np.any(data.efc_type[: data.nefc] == limit_type))
        row["stop_contact"] = 1.0 if contact else 0.0
        for key, value in row.items():
            sig[key][k] = value
        for key, value in est.items():
            sig[f"est_{key}"][k] = value
        if is_dofb and not est and k > 0:  # between control ticks the estimate is held
            for key in ("est_phi", "est_phi_dot", "est_omega_cyc", "est_theta", "est_theta_dot", "est_omega_coll"):
                sig[key][k] = sig[key][k - 1]
        qpos[k] = data.qpos
        if k % CHECK_EVERY == 0 or k == n:
            status = _check(data, psi_dot)
            if status != "ok":
                # The first bad sample since the last check ends the run.
                bad = ~np.isfinite(qpos[: k + 1]).all(axis=1) | (np.abs(sig["psi_dot"][: k + 1]) > MAX_TRAVEL_RATE)
                first = int(np.argmax(bad)) if bad.any() else k
                last = first - 1 if status.startswith("nan") else first
                status = status.replace("{t}", f"{sig['time'][max(first, 0)]:.4f}")
                break
        if k < n:
            mujoco.mj_step2(model, data)
    keep = max(last + 1, 0)
    signals = {key: v[:keep].copy() for key, v in sig.items()}
    metadata: dict[str, Any] = {
        "scenario": sc.as_dict(),
        "tuning": tun.as_dict(),
        "controller": sc.controller,
        "travel": rig,
        "params": p.as_dict(),
        "design_params": dp.as_dict(),
        "control_period_s": period,
        "timestep_s": h,
        "quantize": q_on,
        "noise_deg": math.degrees(noise),
        "seed": rng_seed,
        "V_coll0": V0,
        "initial_trim": trim0.as_dict(),
        "gains": {axis: _gains(designs[axis]) for axis in names.AXES},
        "versions": _versions(),
    }
    return Result(signals=signals, qpos=qpos[:keep].copy(), metadata=metadata, status=status)


def _check(data: mujoco.MjData, psi_dot: float) -> str:
    """``"ok"`` or why the run must stop (``{t}`` is filled in by the caller)."""
    if not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all() and np.isfinite(data.act).all()):
        return "nan: the state became non-finite at t={t} s"
    if abs(psi_dot) > MAX_TRAVEL_RATE:
        return f"unstable: |travel rate| exceeds {MAX_TRAVEL_RATE:g} rad/s at t={{t}} s"
    bad = [mujoco.mjtWarning(i).name for i, wn in enumerate(data.warning) if wn.number]
    if bad:
        return f"unstable: MuJoCo warning {', '.join(bad)} by t={{t}} s"
    return "ok"


def _gains(design: Design) -> dict[str, Any]:
    if isinstance(design, LqrDesign):
        return {"K": np.asarray(design.K).tolist(), "Nbar": float(design.Nbar)}
    if isinstance(design, LqServoDesign):
        return {"K": np.asarray(design.K).tolist()}
    return {"K": np.asarray(design.K).tolist(), "L": np.asarray(design.L).ravel().tolist()}
