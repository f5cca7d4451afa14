"""The NumPy closed-loop engine, vectorised over simulations: a test oracle of the compiled kernel.

Production runs go through :mod:`heli_mj.sim.kernel`; this engine is what the kernel was
written from and is tested against (trajectories equal to 1e-9); it is test code, not product.
It flies the report's per-axis designs (through their :mod:`controllers.discrete` classes
(:func:`oracle_controllers`), an implementation independent of the
:class:`~controllers.compensator.Compensator` records the kernel runs); the coupled free-rig
designs and the static-thrust rig are checked against ``tests/reference_loop.py``.

A run of ``nsim`` simulations of one scenario is a loop over physics steps on
``(nsim, ...)`` arrays. The physics is advanced by a *backend*: one
``MjData`` (:class:`SingleBackend`, ``mj_step1``/``mj_step2``) or a
``mujoco.batch.Batch`` on a thread pool (:class:`BatchBackend`, persistent,
``step(stage=mjSTAGE_VEL)``). Both leave the position and velocity stages, and so
the jointpos sensors, current at the state the controller sees, and MuJoCo's
batch is bit-identical to a loop over single ``MjData``; the controllers are
the same NumPy code on the same arrays. So :func:`heli_mj.sim.simulate.simulate` (one
run) and :func:`heli_mj.sim.batch.simulate_batch` (many) give the same numbers.

Per step ``k`` (time ``t_k = k h``):

1. the K_v actuator's control is set to the travel rate;
2. at control ticks (``k % every == 0``): read the jointpos sensors, quantise,
   add the pre-drawn noise, compute the controllers' outputs, mix, saturate each
   rotor at the amplifier limit, advance the controllers with the applied inputs
   (an axis's integrator frozen where the amplifier changed its input), hold the rotor voltages;
3. record sample ``k``; check for divergence (non-finite state or travel rate
   above the limit), which stops that simulation (its record ends there);
4. advance the physics by one step.
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray
from oracle_controllers import discrete_controller

from heli_mj.errors import InputError
from heli_mj.plant import names
from heli_mj.plant.mixer import mix_ratio, rotor_speeds, unmix_ratio
from heli_mj.plant.model import Indices
from heli_mj.sim.setup import CHECK_EVERY, SAT_TOL, SIGNALS, EngineInputs, Prepared

__all__ = ["SIGNALS", "BatchBackend", "EngineInputs", "SingleBackend", "oracle_controllers", "run_engine"]

_EST = {
    "roll": ("est_phi", "est_phi_dot", "est_omega_cyc"),
    "pitch": ("est_theta", "est_theta_dot", "est_omega_coll"),
}


def oracle_controllers(prep: Prepared) -> dict[str, Any]:
    """Per axis, ``prep``'s design as a :func:`~controllers.discrete.discrete_controller` batched over the runs."""
    nsim = len(prep.models)
    if set(prep.designs) != set(names.AXES):
        raise InputError(f"the NumPy engine flies the per-axis designs only; this run's are {sorted(prep.designs)}")
    out: dict[str, Any] = {}
    for axis in names.AXES:
        design = prep.designs[axis]
        out[axis] = discrete_controller(design=design, period=prep.period, batch_shape=(nsim,))
    return out


class Backend(Protocol):
    """Live ``(nsim, ...)`` views of the physics state and a step."""

    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    act: NDArray[np.float64]
    ctrl: NDArray[np.float64]
    sensordata: NDArray[np.float64]
    nefc: NDArray[Any]
    time: NDArray[np.float64]

    def prepare(self) -> None:
        """Compute the position and velocity stages at the current state."""

    def advance(self, active: NDArray[np.bool_]) -> None:
        """Step the ``active`` simulations once; stages current at the new state."""


class SingleBackend:
    """One ``MjData``: ``mj_step2`` then ``mj_step1`` (sensors current at the new state)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        self.qpos = data.qpos[None, :]
        self.qvel = data.qvel[None, :]
        self.act = data.act[None, :]
        self.ctrl = data.ctrl[None, :]
        self.sensordata = data.sensordata[None, :]

    @property
    def nefc(self) -> NDArray[Any]:
        return np.array([self.data.nefc])

    @property
    def time(self) -> NDArray[np.float64]:
        return np.array([self.data.time])

    def prepare(self) -> None:
        mujoco.mj_step1(self.model, self.data)

    def advance(self, active: NDArray[np.bool_]) -> None:
        mujoco.mj_step2(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)


class BatchBackend:
    """``mujoco.batch.Batch`` (persistent) on ``nthread`` threads (0: all), one model per simulation.

    Models compiled from one spec with other parameters differ only in some fields; those
    are given per-simulation values (``Batch.expand``) on one shared model, which steps
    faster than a list of caller models (``set_models``, the fallback when a differing
    field cannot be expanded). Either way each simulation runs on exactly its own model.
    """

    def __init__(self, models: list[mujoco.MjModel], datas: list[mujoco.MjData], nthread: int = 0) -> None:
        from mujoco.batch import MODEL_FIELDS, Batch

        self.batch = Batch(models[0], nsim=len(models), nthread=nthread, persistent=True)
        differing = sorted(_differing_fields(models)) if len(models) > 1 else []
        if all(name in MODEL_FIELDS for name in differing):
            for name in differing:
                values = self.batch.expand(name)
                for i, m in enumerate(models):
                    values[i] = _model_field(m, name)
            self.expanded = tuple(differing)
        else:
            self.batch.set_models(models)
            self.expanded = ()
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.act = self.batch.bind("act")
        self.ctrl = self.batch.bind("ctrl")
        self.time_view = self.batch.bind("time")
        for i, d in enumerate(datas):
            self.qpos[i], self.qvel[i], self.act[i], self.ctrl[i] = d.qpos, d.qvel, d.act, d.ctrl
            self.time_view[i] = d.time
        self.sensordata = self.batch.bind("sensordata")
        self.nefc = self.batch.bind("nefc")
        self._all = np.arange(len(models))

    @property
    def time(self) -> NDArray[np.float64]:
        return self.time_view

    def prepare(self) -> None:
        self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)

    def advance(self, active: NDArray[np.bool_]) -> None:
        ids = None if active.all() else self._all[active]
        self.batch.step(ids=ids, stage=mujoco.mjtStage.mjSTAGE_VEL)


def _model_field(model: mujoco.MjModel, name: str) -> Any:
    if name.startswith("opt."):
        return getattr(model.opt, name[4:])
    return getattr(model, name)


def _differing_fields(models: list[mujoco.MjModel]) -> list[str]:
    """Numeric MjModel array fields and MjOption fields whose values are not the same in every model."""
    first = models[0]
    out = []
    for name in dir(first):
        if name.startswith("_"):
            continue
        v0 = getattr(first, name, None)
        if not (isinstance(v0, np.ndarray) and v0.dtype.kind in "fiub"):
            continue
        if any(not np.array_equal(v0, getattr(m, name)) for m in models[1:]):
            out.append(name)
    for name in dir(first.opt):
        if name.startswith("_"):
            continue
        v0 = getattr(first.opt, name, None)
        if isinstance(v0, np.ndarray | float | int) and any(
            not np.array_equal(v0, getattr(m.opt, name)) for m in models[1:]
        ):
            out.append(f"opt.{name}")
    return out


def _read(backend: Backend, idx: Indices, inp: EngineInputs, tick: int) -> dict[str, NDArray[np.float64]]:
    out = {}
    for j, joint in enumerate(("roll", "pitch", "travel")):
        if joint not in idx.sensor:
            continue
        v = backend.sensordata[:, idx.sensor[joint]].copy()
        q = inp.quant[joint]
        if q > 0:
            v = np.round(v / q) * q
        if inp.noise is not None:
            v = v + inp.noise[tick, :, j]
        out[joint] = v
    return out


def _axis_state(backend: Backend, inp: EngineInputs, axis: str) -> NDArray[np.float64]:
    """True deviation state ``(angle, rate, omega - omega0)`` of ``axis``, ``(nsim, 3)`` (rad, rad/s, rad/s)."""
    idx = inp.idx
    omega_cyc, omega_coll = rotor_speeds(
        act_front=backend.act[:, idx.rotor_act[0]], act_back=backend.act[:, idx.rotor_act[1]], per_volt=inp.w
    )
    omega = omega_cyc if axis == "roll" else omega_coll - inp.omega0["pitch"]
    return np.stack([backend.qpos[:, idx.qpos[axis]], backend.qvel[:, idx.dof[axis]], omega], axis=-1)


def run_engine(
    *, backend: Backend, controllers: dict[str, Any], inp: EngineInputs
) -> tuple[dict[str, NDArray[np.float64]], NDArray[np.float64] | None, NDArray[np.int64], list[str]]:
    """Run the loop.

    Per physics step only the raw state is recorded (``qpos``, ``qvel``, ``act``,
    whether a constraint is active); per control tick the measurements,
    references, applied voltages and estimates. Every signal of
    :data:`SIGNALS` is derived from these after the loop, vectorised.

    Returns
    -------
    signals : dict of ``(nsim, n+1)`` arrays (row ``i``: simulation ``i``)
    qpos : ``(nsim, n+1, nq)`` array, or None unless ``inp.keep_qpos``
    kept : ``(nsim,)`` int array, the number of valid samples per simulation
    status : list of str, ``"ok"`` or why the simulation stopped early
    """
    if inp.disturbances.shape[0] or inp.faults.shape[0]:
        raise InputError(
            "the NumPy engine (the kernel's oracle) models no disturbances or faults; the compiled kernel "
            "(heli_mj.sim.kernel) flies them, tested against first principles in tests/test_faults.py"
        )
    if backend.act.shape[-1] == 0:
        raise InputError(
            "the NumPy engine (the kernel's oracle) models the report's lagging rotors only; the compiled kernel "
            "(heli_mj.sim.kernel) flies static-thrust rigs"
        )
    idx = inp.idx
    nsim = backend.qpos.shape[0]
    n, every = inp.n, inp.every
    n_ticks = n // every + 1
    nq, nv, na = backend.qpos.shape[1], backend.qvel.shape[1], backend.act.shape[1]
    # Simulation-major records (row i: simulation i), so each run's signals are contiguous rows.
    rec_q = np.full((nsim, n + 1, nq), np.nan)
    rec_v = np.full((nsim, n + 1, nv), np.nan)
    rec_a = np.full((nsim, n + 1, na), np.nan)
    rec_c = np.zeros((nsim, n + 1), dtype=bool)
    rec_t = np.full((nsim, n + 1), np.nan)
    tick_keys = (
        "phi_meas",
        "theta_meas",
        "psi_meas",
        "phi_ref",
        "theta_ref",
        "psi_ref",
        "V_cyc",
        "V_coll",
        "V_front",
        "V_back",
        *_EST["roll"],
        *_EST["pitch"],
    )
    ticks = {k: np.full((nsim, n_ticks), np.nan) for k in tick_keys}
    c_f, c_b = idx.rotor_ctrl
    free = idx.travel_free
    t_dof = idx.dof.get(names.JOINT_TRAVEL)
    loss = idx.loss_ctrl
    r_mix, vmax = inp.cyc_mix, inp.vmax
    u_des, omega0 = inp.u_design, inp.omega0
    is_dofb = inp.is_dofb
    ctrl_roll, ctrl_pitch = controllers["roll"], controllers["pitch"]
    active = np.ones(nsim, dtype=bool)
    kept = np.full(nsim, n + 1, dtype=np.int64)
    status = ["ok"] * nsim
    backend.prepare()
    # Bumpless start at the trim: reference r0, the sensors as they read now, the trim's input.
    y = _read(backend, idx, inp, 0)
    for axis, ctrl in (("roll", ctrl_roll), ("pitch", ctrl_pitch)):
        x0 = None if is_dofb else _axis_state(backend, inp, axis)
        ctrl.initialize(r=inp.r0[axis], y=y[axis], x=x0, u=inp.u0[axis])
    last_checked = -1
    for k in range(n + 1):
        if loss is not None:
            backend.ctrl[:, loss] = backend.qvel[:, t_dof]
        if k % every == 0:
            tick = k // every
            y = _read(backend, idx, inp, tick)
            r_roll, r_pitch = inp.refs["roll"][tick], inp.refs["pitch"][tick]
            x_roll = None if is_dofb else _axis_state(backend, inp, "roll")
            x_pitch = None if is_dofb else _axis_state(backend, inp, "pitch")
            v_cyc = u_des["roll"] + ctrl_roll.output(r=r_roll, y=y["roll"], x=x_roll)
            v_coll = u_des["pitch"] + ctrl_pitch.output(r=r_pitch, y=y["pitch"], x=x_pitch)
            vf, vb = mix_ratio(V_cyc=v_cyc, V_coll=v_coll, ratio=r_mix)
            vf_a = np.minimum(np.maximum(vf, -vmax), vmax)
            vb_a = np.minimum(np.maximum(vb, -vmax), vmax)
            v_cyc_a, v_coll_a = unmix_ratio(V_front=vf_a, V_back=vb_a, ratio=r_mix)
            # Conditional integration per channel: freeze an axis's integrator only where the
            # amplifier changed what that axis asked for.
            sat_roll = np.abs(v_cyc_a - v_cyc) > _SAT_TOL
            sat_pitch = np.abs(v_coll_a - v_coll) > _SAT_TOL
            if is_dofb:
                for axis, ctrl in (("roll", ctrl_roll), ("pitch", ctrl_pitch)):
                    xh = ctrl.estimator.estimate
                    e0, e1, e2 = _EST[axis]
                    ticks[e0][:, tick] = xh[:, 0]
                    ticks[e1][:, tick] = xh[:, 1]
                    ticks[e2][:, tick] = xh[:, 2] + omega0[axis]
            ctrl_roll.update(r=r_roll, y=y["roll"], u_applied=v_cyc_a - u_des["roll"], saturated=sat_roll)
            ctrl_pitch.update(r=r_pitch, y=y["pitch"], u_applied=v_coll_a - u_des["pitch"], saturated=sat_pitch)
            backend.ctrl[:, c_f] = vf_a
            backend.ctrl[:, c_b] = vb_a
            bad_u = ~(np.isfinite(vf_a) & np.isfinite(vb_a)) & active
            if bad_u.any():  # MuJoCo would zero a non-finite control silently: stop instead
                for i in np.nonzero(bad_u)[0]:
                    kept[i] = k
                    status[i] = f"nan: the controller's output became non-finite at t={float(backend.time[i]):.4f} s"
                active &= ~bad_u
            ticks["phi_meas"][:, tick] = y["roll"]
            ticks["theta_meas"][:, tick] = y["pitch"]
            if free:
                ticks["psi_meas"][:, tick] = y["travel"]
            ticks["phi_ref"][:, tick] = r_roll
            ticks["theta_ref"][:, tick] = r_pitch
            ticks["psi_ref"][:, tick] = inp.refs["travel"][tick]
            ticks["V_cyc"][:, tick] = v_cyc_a
            ticks["V_coll"][:, tick] = v_coll_a
            ticks["V_front"][:, tick] = vf_a
            ticks["V_back"][:, tick] = vb_a
        rec_q[:, k] = backend.qpos
        rec_v[:, k] = backend.qvel
        rec_a[:, k] = backend.act
        rec_c[:, k] = backend.nefc > 0  # contacts are off in the model: a constraint is a joint stop
        rec_t[:, k] = backend.time
        if k % _CHECK_EVERY == 0 or k == n:
            lo = last_checked + 1
            bad = ~np.isfinite(rec_v[:, lo : k + 1]).all(axis=2) | ~np.isfinite(rec_q[:, lo : k + 1]).all(axis=2)
            bad |= ~np.isfinite(rec_a[:, lo : k + 1]).all(axis=2)
            fast = np.abs(rec_v[:, lo : k + 1, t_dof]) > inp.max_travel_rate if free else np.zeros_like(bad)
            stop = (bad | fast).any(axis=1) & active
            for i in np.nonzero(stop)[0]:
                first_bad = int(np.argmax(bad[i])) if bad[i].any() else None
                first_fast = int(np.argmax(fast[i])) if fast[i].any() else None
                if first_bad is not None and (first_fast is None or first_bad <= first_fast):
                    kept[i] = lo + first_bad
                    status[i] = f"nan: the state became non-finite at t={rec_t[i, lo + first_bad]:.4f} s"
                else:
                    assert first_fast is not None  # stop means bad or fast somewhere in the block
                    kept[i] = lo + first_fast + 1
                    t_stop = rec_t[i, lo + first_fast]
                    status[i] = f"unstable: |travel rate| exceeds {inp.max_travel_rate:g} rad/s at t={t_stop:.4f} s"
            active &= ~stop
            last_checked = k
        if not active.any():
            break
        if k < n:
            backend.advance(active)
    return _derive(rec_q, rec_v, rec_a, rec_c, rec_t, ticks, inp), (rec_q if inp.keep_qpos else None), kept, status


#: Divergence checks run every this many steps on the recorded block (the first bad sample ends the run).
_CHECK_EVERY = CHECK_EVERY
#: A channel counts as saturated where the applied input differs from the command by more than this, V.
_SAT_TOL = SAT_TOL


def _derive(
    rec_q: NDArray[np.float64],
    rec_v: NDArray[np.float64],
    rec_a: NDArray[np.float64],
    rec_c: NDArray[np.bool_],
    rec_t: NDArray[np.float64],
    ticks: dict[str, NDArray[np.float64]],
    inp: EngineInputs,
) -> dict[str, NDArray[np.float64]]:
    """Every signal of :data:`SIGNALS`, ``(nsim, n+1)``, from the raw record (tick values held between ticks)."""
    idx = inp.idx
    n1 = rec_q.shape[1]
    hold = np.arange(n1) // inp.every
    af, ab = rec_a[:, :, idx.rotor_act[0]], rec_a[:, :, idx.rotor_act[1]]
    w = inp.w[:, None]
    free = idx.travel_free
    psi_dot = rec_v[:, :, idx.dof[names.JOINT_TRAVEL]] if free else np.zeros_like(af)
    omega_cyc, omega_coll = rotor_speeds(act_front=af, act_back=ab, per_volt=w)
    out = {
        "time": rec_t,
        "phi": rec_q[:, :, idx.qpos["roll"]],
        "theta": rec_q[:, :, idx.qpos["pitch"]],
        "psi": rec_q[:, :, idx.qpos[names.JOINT_TRAVEL]] if free else np.zeros_like(af),
        "phi_dot": rec_v[:, :, idx.dof["roll"]],
        "theta_dot": rec_v[:, :, idx.dof["pitch"]],
        "psi_dot": psi_dot,
        "omega_front": w * af,
        "omega_back": w * ab,
        "omega_cyc": omega_cyc,
        "omega_coll": omega_coll,
        "thrust_front": inp.rotor_gain[:, None] * af + inp.loss_gain[:, None] * psi_dot,
        "thrust_back": inp.rotor_gain[:, None] * ab,
        "stop_contact": rec_c.astype(np.float64),
    }
    for key, value in ticks.items():
        out[key] = value[:, hold]
    if not free:
        out["psi_meas"] = np.zeros_like(af)
    return {k: np.ascontiguousarray(out[k]) for k in SIGNALS}
