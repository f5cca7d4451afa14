"""The compiled closed loop's driver: runs packed, started and flown through :mod:`heli_mj.sim.tick`.

:func:`run` flies the runs :func:`heli_mj.sim.setup.prepare_runs` prepared: one :class:`Flight` per
simulation, each on its own ``MjData`` (and its own ``MjModel``), spread over a thread pool (the compiled
loop releases the GIL, so the runs use every core). :func:`heli_mj.sim.simulate.simulate` is one such
run, :func:`heli_mj.sim.batch.simulate_batch` many (through :func:`start`, which submits runs to an
executor so the caller can prepare the next ones while they fly); a run gives bit-identical signals
alone and inside a batch. :func:`flight` packs one run and starts it; :func:`advance` flies it k steps
from where it is and returns, which is all :func:`run` does (once, all steps) and what the live viewer
(:mod:`heli_mj.live`) does each frame. The tick itself, its order and its caching: :mod:`heli_mj.sim.tick`.

A run without disturbances or faults flies exactly the reference tick's arithmetic (the test oracles
``tests/oracle_engine.py`` and ``tests/reference_loop.py``; equal to 1e-9).

The kernel knows nothing of which design made a compensator, nor how many there are: the report's
per-axis designs fly as one :class:`~controllers.compensator.Compensator` record per channel, a coupled
free-rig design as one record on both. What each reads, follows and drives is named data (``measures``,
``references``, ``outputs``), bound to the kernel's codes when the flight is packed:

* measures (:data:`MEASURE_NAMES`, code = position): 0-2 ``phi_meas``, ``theta_meas``, ``psi_meas`` (the
  encoders as sensed, rad); 3-5 ``phi``, ``theta``, ``psi`` (rad); 6-8 ``phi_dot``, ``theta_dot``,
  ``psi_dot`` (rad/s); 9 ``omega_cyc`` = ``w (a_f - a_b) - omega_cyc0``; 10 ``omega_coll`` = ``w (a_f + a_b) -
  omega_coll0`` (rad/s);
* references (:data:`REFERENCE_NAMES`): 0 ``roll``, 1 ``pitch``, 2 ``travel`` (rad);
* channels (:data:`CHANNEL_NAMES`): 0 ``V_cyc``, 1 ``V_coll`` (V, deviations from the design point)

(the true states are deviations from the design point, in the rig's 8-state order; ``a_f``, ``a_b`` the
rotors' activations, V; ``w`` the rotor speed per volt.) A record's ``estimates`` name which of the 8
states its ``estimate`` entries hold (recorded as ``est_<state>``).

The records are views of buffers kept for reuse (:data:`POOL_BYTES`, :mod:`heli_mj.sim.kernel_io`): a
buffer is handed to a new run only once no record, signal or ``Result`` refers to it.

MuJoCo's fatal errors inside the loop (a full arena, for one) cannot be raised through the compiled
code; this model is far from those limits. Its warnings (e.g. a bad ``qacc`` when a state diverges) are
printed and counted in ``MjData.warning`` as they are when Python calls MuJoCo.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from controllers.schedule import Schedule
from heli_mj.errors import InputError
from heli_mj.files import check_stop, wait_results
from heli_mj.plant import thrust_curve
from heli_mj.plant.model import Indices, indices
from heli_mj.sim import faults as flt
from heli_mj.sim import kernel_io, tick
from heli_mj.sim.faults import MAX_ALARMS, alarms_from_buffer
from heli_mj.sim.kernel_io import POOL_BYTES, Io, Run, State, Views, header_views, threads
from heli_mj.sim.scenario import EXTERNAL
from heli_mj.sim.setup import CHECK_EVERY, SIGNALS, Prepared
from heli_mj.sim.tick import (
    A_ACT,
    A_CTRL,
    A_DOF,
    A_INN_TICKS,
    A_LOSS,
    A_QPOS,
    A_SENSOR,
    A_STOP,
    CACHE_DIR,
    CACHE_KEY,
    CHANNEL_NAMES,
    FAST,
    I_CODE,
    I_K,
    I_KEPT,
    I_NEV,
    MEASURE_NAMES,
    NAN_CONTROL,
    NAN_STATE,
    NCOD,
    NPAR,
    NSF,
    NSI,
    P_CURVE,
    P_H,
    P_INN,
    P_LOSS_GAIN,
    P_MAX_RATE,
    P_MIX,
    P_OMEGA0,
    P_QUANT,
    P_R0,
    P_REARM,
    P_ROTOR_GAIN,
    P_SAT_TICKS,
    P_U0,
    P_U_DESIGN,
    P_VMAX,
    P_W,
    P_WIDEN,
    REFERENCE_NAMES,
    S_EST,
    S_MEAS,
    S_TSTOP,
    S_V,
)
from heli_mj.sim.tick_schedule import (
    C_BUMP,
    C_EST,
    C_MEAS,
    C_NPT,
    C_NU,
    C_NZ,
    C_OUT,
    C_REF,
    C_SREF,
    M_D,
    M_FREEZE,
    M_G,
    M_H,
    M_OFF,
    M_PHI,
    M_Z0,
    NCIDX,
    NCMAT,
    NSMOOTH,
    NSV,
)

__all__ = [
    "CACHE_DIR",
    "CACHE_KEY",
    "CHANNEL_NAMES",
    "MEASURE_NAMES",
    "POOL_BYTES",
    "REFERENCE_NAMES",
    "Flight",
    "Outcome",
    "Views",
    "advance",
    "flight",
    "hold_command",
    "measure",
    "run",
    "start",
    "threads",
]
# ----- packing ----------------------------------------------------------------------------------------------


def _code(kind: str, name: str, valid: tuple[str, ...], key: str) -> int:
    if name not in valid:
        raise InputError(f"the {key!r} compensator's {kind} {name!r} is not one the rig has; valid: {', '.join(valid)}")
    return valid.index(name)


#: The rig's 8-state vector (:data:`controllers.coupled.COUPLED_STATES` order): what an estimate may name.
_RIG_STATES = MEASURE_NAMES[3:]


def _pack_compensators(
    comps: dict[str, Compensator | Schedule],
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """A run's compensators as ``cidx``, ``cmat`` and ``cgrid`` (in the dict's order), names bound to the rig's codes.

    A fixed record is the one-point case of a :class:`~controllers.schedule.Schedule` (``cmat[c, 0]``).

    None (an :data:`~heli_mj.sim.scenario.EXTERNAL` run) packs an empty table: the kernel's compensator loops
    run zero times and the channels carry what :func:`hold_command` holds.

    Raises
    ------
    InputError
        A reference, measure, output or estimate that is not the rig's (the message lists the valid names),
        or more of them than the rig has.
    """
    if not comps:
        return np.full((0, NCIDX), -1, dtype=np.int64), np.zeros((0, 1, NCMAT, 1, 4)), np.zeros((0, 1 + NSMOOTH))
    grids: dict[str, Schedule | None] = {}
    points: dict[str, tuple[Compensator, ...]] = {}
    for key, comp in comps.items():
        grids[key] = comp if isinstance(comp, Schedule) else None
        points[key] = comp.points if isinstance(comp, Schedule) else (comp,)
    cs = [p[0] for p in points.values()]
    rows = max(max(max(c.nz, c.nu) for c in cs), 1)
    cols = max(max(max(c.nz, c.nr + c.ny + c.nu) for c in cs), 4)
    npt = max(len(p) for p in points.values())
    cidx = np.full((len(cs), NCIDX), -1, dtype=np.int64)
    cmat = np.zeros((len(cs), npt, NCMAT, rows, cols))
    cgrid = np.zeros((len(cs), npt + NSMOOTH))  # the grid, then the expected-value filter (the last NSMOOTH)
    for j, (key, c) in enumerate(zip(comps, cs, strict=True)):
        nz, nr, ny, nu = c.nz, c.nr, c.ny, c.nu
        if nr > len(REFERENCE_NAMES) or ny > len(MEASURE_NAMES) or nu > len(CHANNEL_NAMES):
            raise InputError(
                f"the {key!r} compensator has {nr} references, {ny} measures, {nu} outputs; the rig has "
                f"{len(REFERENCE_NAMES)}, {len(MEASURE_NAMES)}, {len(CHANNEL_NAMES)}"
            )
        cidx[j, C_NZ : C_NU + 1] = nz, nr, ny, nu
        cidx[j, C_REF : C_REF + nr] = [_code("reference", v, REFERENCE_NAMES, key) for v in c.references]
        cidx[j, C_MEAS : C_MEAS + ny] = [_code("measure", v, MEASURE_NAMES, key) for v in c.measures]
        cidx[j, C_OUT : C_OUT + nu] = [_code("output", v, CHANNEL_NAMES, key) for v in c.outputs]
        for name, iz in zip(c.estimates, c.estimate, strict=True):
            cidx[j, C_EST + _code("estimate", name, _RIG_STATES, key)] = iz
        sched = grids[key]
        cidx[j, C_NPT] = len(points[key])
        if sched is not None:
            cidx[j, C_SREF] = _code("reference", sched.variable, REFERENCE_NAMES, key)
            cidx[j, C_BUMP : C_BUMP + nu] = sched.bumpless
            cgrid[j, : len(points[key])] = sched.grid
            cgrid[j, npt:] = sched.smoothing
        for i, p in enumerate(points[key]):
            m = cmat[j, i]
            m[M_PHI, :nz, :nz] = p.Phi
            m[M_G, :nz, : nr + ny + nu] = p.G
            m[M_H, :nu, :nz] = p.H
            m[M_D, :nu, : nr + ny] = p.D
            m[M_Z0, :nz, : nr + ny + nu] = p.Z0
            m[M_FREEZE, :nz, :nu] = p.freeze
            m[M_OFF, :nz, 0] = p.update_offset
            m[M_OFF, :nz, 1] = p.start_offset
            m[M_OFF, :nu, 2] = p.output_offset
            if sched is not None:
                m[M_OFF, :nu, 3] = sched.feedforward[i]
    return cidx, cmat, cgrid


def _pack_codes(*, idx: Indices, static: bool, monitor_adr: NDArray[np.int64]) -> NDArray[np.int64]:
    """The int64 codes ``cod`` of a rig (see :func:`flight`)."""
    cod = np.full(NCOD, -1, dtype=np.int64)
    for j, joint in enumerate(REFERENCE_NAMES):
        cod[A_SENSOR + j] = idx.sensor.get(joint, -1)
        cod[A_QPOS + j] = idx.qpos.get(joint, -1)
        cod[A_DOF + j] = idx.dof.get(joint, -1)
    # A static-thrust rig has no rotor state (na = 0): its rotors act at once on their controls, so the
    # kernel reads those where a lagging rotor's activations are (thrust = gain * this; omega = w * this, w = 0).
    cod[A_ACT : A_ACT + 2] = idx.rotor_ctrl if static else idx.rotor_act
    cod[A_CTRL : A_CTRL + 2] = idx.rotor_ctrl
    cod[A_LOSS] = -1 if idx.loss_ctrl is None else idx.loss_ctrl
    cod[A_STOP : A_STOP + 2] = monitor_adr[:2]
    cod[A_INN_TICKS] = monitor_adr[2]
    return cod


def _pack_params(prep: Prepared) -> NDArray[np.float64]:
    """The float64 parameters ``par`` of every run, ``(nsim, NPAR)`` (see :func:`flight`)."""
    inp = prep.inputs
    par = np.zeros((len(prep.models), NPAR))
    par[:, P_W] = inp.w
    par[:, P_MIX] = inp.cyc_mix
    par[:, P_VMAX] = inp.vmax_sim if inp.vmax_sim is not None else inp.vmax
    par[:, P_ROTOR_GAIN] = inp.rotor_gain
    par[:, P_LOSS_GAIN] = inp.loss_gain
    if inp.quant_sim is not None:
        par[:, P_QUANT : P_QUANT + 3] = inp.quant_sim
    else:
        par[:, P_QUANT : P_QUANT + 3] = [inp.quant[j] for j in REFERENCE_NAMES]
    par[:, P_MAX_RATE] = inp.max_travel_rate
    external = not prep.compensators  # the channels' command is the held input, from the trim's on
    compiled = prep.user_entry is not None  # a compiled controller's voltages (absolute) are the whole command
    for ch, axis in enumerate(("roll", "pitch")):
        held = inp.u_design[axis] + (inp.u0[axis] if external else 0.0)
        par[:, P_U_DESIGN + ch] = 0.0 if compiled else held
        par[:, P_OMEGA0 + ch] = inp.omega0[axis]
        par[:, P_U0 + ch] = inp.u0[axis]
    for j, ref in enumerate(REFERENCE_NAMES):
        par[:, P_R0 + j] = inp.r0[ref]
    mon = np.asarray(inp.monitor, dtype=np.float64)
    par[:, P_SAT_TICKS] = mon[0]
    par[:, P_INN : P_INN + 3] = mon[1:4]
    par[:, P_H], par[:, P_REARM], par[:, P_WIDEN] = mon[4], mon[5], mon[6]
    for i, m in enumerate(prep.models):
        par[i, P_CURVE:] = thrust_curve.pack(model=m, actuators=prep.inputs.idx.rotor_ctrl)
    return par


@dataclass
class Flight:
    """One simulation in the compiled loop: its packed inputs and its state, flown by :func:`advance`.

    Attributes
    ----------
    model, data
        The run's own ``MjModel`` / ``MjData`` (the kernel steps ``data``; a thrust fault scales
        ``model.actuator_gainprm`` while it acts).
    views
        Live views of their arrays (:class:`Views`).
    every
        Control ticks every this many physics steps.
    last
        The run's last step (no physics step after it), or -1 for an open-ended flight (the live viewer).
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    views: Views
    every: int
    last: int
    _run: Run
    _state: State

    @property
    def k(self) -> int:
        """The next physics step to fly (steps flown so far)."""
        return int(self._state.si[I_K])

    @property
    def code(self) -> int:
        """0 flying; 1 the controller's output became non-finite; 2 the state did; 3 ``|travel rate|`` too high."""
        return int(self._state.si[I_CODE])

    @property
    def status(self) -> str:
        """``"ok"`` or why the flight stopped."""
        return _status(self.code, float(self._state.sf[S_TSTOP]), float(self._run.par[P_MAX_RATE]))

    @property
    def kept(self) -> int:
        """Valid samples once stopped (``k`` while flying)."""
        return int(self._state.si[I_KEPT]) if self.code else self.k

    @property
    def alarms(self) -> tuple[flt.Alarm, ...]:
        """The health monitor's alarms so far (at most :data:`~heli_mj.sim.faults.MAX_ALARMS`)."""
        return alarms_from_buffer(events=self._state.ev[0], count=self.alarm_count)

    @property
    def alarm_count(self) -> int:
        """Alarms raised so far, those beyond the buffer included."""
        return int(self._state.si[I_NEV])

    @property
    def held(self) -> dict[str, float]:
        """The latest control tick's values: ``phi_meas``, ``theta_meas``, ``psi_meas``, ``phi_ref``,
        ``theta_ref``, ``psi_ref`` (rad), ``V_cyc``, ``V_coll``, ``V_front``, ``V_back`` (V, as applied),
        ``est_phi``, ``est_theta`` (rad; NaN without an estimate)."""
        sf = self._state.sf
        names = ("phi_meas", "theta_meas", "psi_meas", "phi_ref", "theta_ref", "psi_ref")
        out = {name: float(sf[S_MEAS + j]) for j, name in enumerate(names)}
        out |= {name: float(sf[S_V + j]) for j, name in enumerate(("V_cyc", "V_coll", "V_front", "V_back"))}
        return out | {"est_phi": float(sf[S_EST]), "est_theta": float(sf[S_EST + 1])}

    def ticks(self, steps: int) -> NDArray[np.int64]:
        """The control ticks (indices) the next ``steps`` steps hold: the rows :func:`advance` reads."""
        k0 = self.k
        return np.arange((k0 + self.every - 1) // self.every, (k0 + steps - 1) // self.every + 1, dtype=np.int64)


def _views(model: mujoco.MjModel, data: mujoco.MjData) -> Views:
    t, nefc = header_views(data)
    return Views(
        qpos=data.qpos,
        qvel=data.qvel,
        act=data.ctrl if model.na == 0 else data.act,
        ctrl=data.ctrl,
        sens=data.sensordata,
        time=t,
        nefc=nefc,
        qfrc=data.qfrc_applied,
        xfrc=data.xfrc_applied,
        xipos=data.xipos,
        site_xpos=data.site_xpos,
        gainprm=model.actuator_gainprm,
    )


def flight(
    *,
    prep: Prepared,
    i: int = 0,
    model: mujoco.MjModel | None = None,
    data: mujoco.MjData | None = None,
) -> Flight:
    """Simulation ``i`` of ``prep`` packed for the kernel and started (``mj_step1``): its step 0 is next.

    ``model`` / ``data`` (default ``prep``'s ``i``-th) are what it flies: the live viewer's rig with its scene.

    The packed vectors (each entry: index, name, unit):

    ``par`` float64: 0 ``w`` rotor speed per volt of activation (rad/s/V); 1 mixer ratio ``k_cyc / k_coll``;
    2 amplifier limit per rotor (V); 3 thrust per volt of activation (N/V); 4 K_v gain (N s/rad); 5-7
    quantisation step of roll, pitch, travel (rad, 0: none); 8 divergence limit on ``|travel rate|``
    (rad/s); 9-10 the design point's input per channel ``V_cyc``, ``V_coll`` (V; with no compensator, an
    :data:`~heli_mj.sim.scenario.EXTERNAL` flight, the channels' whole command: the trim's inputs until
    :func:`hold_command` sets them); 11-12 the design
    point's ``omega_cyc``, ``omega_coll`` (rad/s); 13-15 initial reference of roll, pitch, travel (rad);
    16-17 the trim's deviation input per channel (V); 18 ticks a rotor's command may be clipped before
    ``saturation`` (1); 19-21 innovation threshold of roll, pitch, travel (rad); 22 timestep ``h`` (s);
    23 ticks an alarm's condition must be clear before it rearms (1); 24 the innovation threshold's
    widening per squared travel rate (rad s^2/rad^2); from 25 the rotors' thrust curves
    (:func:`heli_mj.plant.thrust_curve.pack`: each rotor's segment count, 0 where its control is the voltage,
    then per segment its start V and coefficients N/V^2, N/V, N).

    ``cod`` int64 (-1: absent; the locked rig has no travel): 0-2 sensordata address of the roll, pitch,
    travel jointpos sensor; 3-5 their qpos address; 6-8 their dof; 9-10 activation address of the front,
    back rotor (their control on a static-thrust rig); 11-12 their control index; 13 the K_v actuator's
    control; 14-15 sensordata address of the roll and pitch stop sensors; 16 ticks in a row the
    innovation must exceed its threshold (1).

    ``cidx`` int64 per compensator (-1: unused): 0-3 ``nz``, ``nr``, ``ny``, ``nu``; 4-6 reference codes
    (:data:`REFERENCE_NAMES`); 7-17 measure codes (:data:`MEASURE_NAMES`); 18-19 channel codes
    (:data:`CHANNEL_NAMES`); 20-27 per rig state (the 8-state order) the index of its estimate in ``z``.
    28 grid points (1: a fixed record); 29 the scheduling reference's code; 30-31 the bumpless states.
    ``cmat`` float64 per compensator and grid point, padded with zeros: 0 ``Phi``; 1 ``G``; 2 ``H``; 3 ``D``;
    4 ``Z0``; 5 ``freeze`` (state, output; 1 where held); 6 the offsets (column 0 ``g0``, 1 ``s0``, 2 ``h0``, 3 the
    point's trim feed-forward).
    ``cgrid`` float64 per compensator and grid point: the scheduling value there (rad); its last ``NSMOOTH``
    columns the filter from the scheduling reference to the value blended at (:mod:`controllers.smoothing`).

    The state: ``z`` float64 (compensator, state); ``cm`` the record each compensator flies now (its
    grid point 0, or a schedule's blend) and ``sv`` (compensator, NSV) the scheduling value it was blended at and the filter's state; ``sf`` float64: 0-2 ``phi_meas``, ``theta_meas``,
    ``psi_meas`` as the last tick read them (rad); 3-5 its references (rad); 6-9 ``V_cyc``, ``V_coll``,
    ``V_front``, ``V_back`` applied (V); 10-17 the estimates of the 8 rig states (deviations; NaN: none);
    18-20 each encoder's last reading before a freeze (rad); 21-22 the rotors' thrust per volt now (N/V);
    23-24 their gains as the model has them (N/V); 25 the start time ``t0`` (s); 26 time of the stop (s).
    ``si`` int64: 0 next step; 1 stop code; 2 valid samples once stopped; 3 alarms raised; 4 the last
    step checked for divergence; 5-6, 7-8, 9-10 per rotor the ticks clipped, clear, whether its alarm is
    up; 11-13, 14-16, 17-19 the same of each angle's innovation; 20-21, 22-23 ticks clear and up of the
    roll and pitch stops.

    Raises
    ------
    InputError
        A compensator naming what the rig lacks (the message lists what it has).
    """
    idx = prep.inputs.idx if model is None else indices(model)
    model = prep.models[i] if model is None else model
    data = prep.datas[i] if data is None else data
    return _flight(prep, i, model, data, _pack(prep, idx, model.na == 0))


#: A run's packed constants shared by its simulations: ``par`` (all rows), ``cod``, ``cidx``, ``cmat``, ``cgrid``.
_Packed = tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]


def _pack(prep: Prepared, idx: Indices, static: bool) -> _Packed:
    cidx, cmat, cgrid = _pack_compensators(prep.compensators)
    cod = _pack_codes(idx=idx, static=static, monitor_adr=np.asarray(prep.inputs.monitor_adr))
    return _pack_params(prep), cod, cidx, cmat, cgrid


def _flight(prep: Prepared, i: int, model: mujoco.MjModel, data: mujoco.MjData, packed: _Packed) -> Flight:
    """:func:`flight` of packed constants."""
    inp = prep.inputs
    par, cod, cidx, cmat, cgrid = packed
    dist = np.ascontiguousarray(inp.disturbances, dtype=np.float64)
    faults = np.ascontiguousarray(inp.faults, dtype=np.float64)
    address = 0 if prep.user_entry is None else int(prep.user_entry.address)
    user = np.array([address], dtype=np.int64)
    us = np.zeros(0) if prep.user_states is None else np.ascontiguousarray(prep.user_states[i], dtype=np.float64)
    run = Run(
        par=np.array(par[i], dtype=np.float64),
        cod=cod,
        cidx=cidx,
        cmat=cmat,
        cgrid=cgrid,
        dist=dist,
        flt=faults,
        user=user,
    )
    state = State(
        z=np.zeros((cmat.shape[0], cmat.shape[3])),
        cm=cmat[:, 0].copy(),  # the flight's own: a schedule blends into it (never into the shared grid)
        sv=np.full((cmat.shape[0], NSV), np.nan),
        sf=np.zeros(NSF),
        si=np.zeros(NSI, dtype=np.int64),
        ev=np.zeros((1, MAX_ALARMS, 4)),
        wk=np.zeros(tick.NWK),
        wv=np.zeros((cmat.shape[0], cmat.shape[4])),
        znew=np.zeros(cmat.shape[3]),
        blk=np.zeros((CHECK_EVERY + 1, 3)),
        us=us,
        ub=np.zeros(8),
    )
    views = _views(model, data)
    tick.begin(model._address, data._address, views, run, state)
    return Flight(model=model, data=data, views=views, every=inp.every, last=-1, _run=run, _state=state)


def hold_command(*, flight: Flight, v_cyc: float, v_coll: float) -> None:
    """Hold the channel voltages ``v_cyc``, ``v_coll`` (V, absolute) from ``flight``'s next control tick on.

    For a flight with no compensator (controller :data:`~heli_mj.sim.scenario.EXTERNAL`): the kernel's
    ``_saturate`` adds the design-point input ``par[9:11]`` to the compensators' sum, so with none that slot is
    the command, ``u = (v_cyc, v_coll)``, held until changed. The tick then does what it does for a shipped
    controller: the mixer ``V_front,back = (v_coll ± (k_cyc/k_coll) v_cyc) / 2``, each rotor clipped at the
    amplifier's limit (an ``amplifier_limit`` fault lowers it), the faults, a voltage bias, the monitor and the
    record. A flight starts holding its trim's inputs. The slot is this flight's own copy: no other flight and
    nothing of the run's setup reads it. A non-finite command stops the flight at its next tick, as a shipped
    controller's non-finite output does (``status`` ``nan: the controller's output ...``).

    Raises
    ------
    InputError
        ``flight`` flies compensators (its voltages are theirs), or a voltage that is not a real number.
    """
    if flight._run.cidx.shape[0] != 0:
        raise InputError(
            f"hold_command needs a flight with no compensator (controller {EXTERNAL!r}); this one flies "
            f"{flight._run.cidx.shape[0]} compensator(s), whose outputs are its voltages"
        )
    for key, value in (("v_cyc", v_cyc), ("v_coll", v_coll)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise InputError(f"{key}={value!r} must be a real number of volts")
    flight._run.par[P_U_DESIGN] = v_cyc
    flight._run.par[P_U_DESIGN + 1] = v_coll


def measure(*, flight: Flight, noise: NDArray[np.float64] | None = None, row: int = 0) -> NDArray[np.float64]:
    """The encoders ``flight``'s next control tick reads (roll, pitch, travel, rad), read ahead of that tick.

    The tick's own sensor model (:func:`heli_mj.sim.tick.measure`: quantisation, the noise, encoder faults), so
    a controller answering these readings between two :func:`advance` calls answers the tick they belong to.
    ``noise`` is the next :func:`advance` window's (its first row is this tick's). Returns a read-only
    ``(3,)`` array.

    Raises
    ------
    ValueError
        The next step is not a control tick, or ``noise`` is not a window's.
    """
    if flight.k % flight.every != 0:
        raise ValueError(f"step {flight.k} is not a control tick (every {flight.every} steps)")
    if noise is None:
        noise = np.zeros((0, row + 1, 3))
    elif noise.ndim != 3 or noise.shape[0] < 1 or noise.shape[2] != 3 or not 0 <= row < noise.shape[1]:
        raise ValueError(f"noise {noise.shape} is not (>= 1 tick, > {row} runs, 3 joints)")
    out = np.empty(len(MEASURE_NAMES))
    tick.measure(flight.views, flight._run, flight._state, np.ascontiguousarray(noise, dtype=np.float64), 0, row, out)
    enc = out[:3]
    enc.flags.writeable = False
    return enc


def advance(
    *,
    flight: Flight,
    steps: int,
    refs: NDArray[np.float64],
    noise: NDArray[np.float64] | None = None,
    record: NDArray[np.float64] | None = None,
    qpos: NDArray[np.float64] | None = None,
    row: int = 0,
) -> int:
    """Fly ``steps`` physics steps of ``flight`` from where it is (fewer if it stops); the steps flown.

    Parameters
    ----------
    flight
        From :func:`flight`.
    steps
        Steps to fly.
    refs : (len(flight.ticks(steps)), 3) float64
        Per control tick the window holds (:meth:`Flight.ticks`), the reference of roll, pitch, travel (rad).
    noise : (len(flight.ticks(steps)), nrow, 3) float64, optional
        Per tick the measurement noise of roll, pitch, travel (rad); row ``row`` is this flight's.
    record : (len(SIGNALS), nrow, steps) float64, optional
        Written where given: row ``r`` of ``record[:, row]`` is signal ``SIGNALS[r]`` per step, NaN after a stop.
    qpos : (nrow, steps, nq) float64, optional
        Written where given (with ``record``): ``qpos`` per step, NaN after a stop.
    row
        This flight's row in ``noise``, ``record`` and ``qpos``.
    """
    nticks = flight.ticks(steps).size
    refs = np.ascontiguousarray(refs, dtype=np.float64)
    if refs.shape != (nticks, 3):
        raise ValueError(f"refs {refs.shape} are not ({nticks} ticks, 3 references)")
    if noise is None:
        noise = np.zeros((0, row + 1, 3))
    elif noise.shape[0] != nticks or noise.shape[2] != 3 or not 0 <= row < noise.shape[1]:
        raise ValueError(f"noise {noise.shape} is not ({nticks} ticks, > {row} runs, 3 joints)")
    if record is None:
        record = np.empty((len(SIGNALS), row + 1, 0))
    elif record.shape[0] != len(SIGNALS) or record.shape[2] < steps or not 0 <= row < record.shape[1]:
        raise ValueError(f"record {record.shape} is not ({len(SIGNALS)} signals, > {row} runs, {steps} steps)")
    if qpos is None:
        qpos = np.empty((row + 1, 0, flight.model.nq))
    elif qpos.shape[1] not in (0, record.shape[2]) or qpos.shape[2] != flight.model.nq or not 0 <= row < qpos.shape[0]:
        # the compiled tick writes qpos[row, c] for every recorded column c (none when it has no columns)
        raise ValueError(f"qpos {qpos.shape} is not (> {row} runs, 0 or {record.shape[2]} steps, {flight.model.nq})")
    for name, arr in (("noise", noise), ("record", record), ("qpos", qpos)):
        if arr.dtype != np.float64 or not arr.flags.c_contiguous or not arr.flags.writeable:
            raise ValueError(f"{name} must be a writeable C-contiguous float64 array (the compiled tick's layout)")
    io = Io(refs=refs, noise=noise, rec=record, qrec=qpos)
    m, d = flight.model._address, flight.data._address
    k1 = flight.k + steps
    return int(tick.advance(m, d, flight.views, flight._run, flight._state, io, row, flight.every, flight.last, k1))


# ----- many runs --------------------------------------------------------------------------------------------


def _status(code: int, t: float, max_rate: float) -> str:
    if code == NAN_CONTROL:
        return f"nan: the controller's output became non-finite at t={t:.4f} s"
    if code == NAN_STATE:
        return f"nan: the state became non-finite at t={t:.4f} s"
    if code == FAST:
        return f"unstable: |travel rate| exceeds {max_rate:g} rad/s at t={t:.4f} s"
    return "ok"


Outcome = tuple[dict[str, NDArray[np.float64]], NDArray[np.float64] | None, NDArray[np.int64], list[str]]


def run(*, prep: Prepared, nthread: int = 0) -> Outcome:
    """Fly every prepared run through the compiled kernel, on ``nthread`` threads (0: all cores).

    Returns
    -------
    signals : dict of ``(nsim, n+1)`` arrays
        Every signal of :data:`~heli_mj.sim.setup.SIGNALS` (row ``i``: simulation ``i``), NaN after a stop.
    qpos : ``(nsim, n+1, nq)`` array, or None unless ``prep.inputs.keep_qpos``
    kept : ``(nsim,)`` int array
        The number of valid samples per simulation.
    status : list of str
        ``"ok"`` or why the simulation stopped early.
    """
    workers = min(threads(nthread), len(prep.models))
    if workers <= 1:
        return start(prep=prep, executor=None)()
    # numba compiles (or loads) the kernel once under its lock; the runs then share it.
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers, thread_name_prefix="heli-mj-kernel") as pool:
        return start(prep=prep, executor=pool)()


def start(*, prep: Prepared, executor: concurrent.futures.Executor | None) -> Callable[[], Outcome]:
    """Submit every prepared run to ``executor`` (None: run them now, here); call the result for :func:`run`'s.

    The caller may prepare more runs while these fly (the kernel holds no GIL), then collect.
    """
    kernel_io.header_offsets()  # once, here, before any worker thread needs it
    inp = prep.inputs
    nsim, n = len(prep.models), inp.n
    n_ticks = n // inp.every + 1
    ref_arrays = [np.asarray(inp.refs[ref]) for ref in REFERENCE_NAMES]
    for ref, arr in zip(REFERENCE_NAMES, ref_arrays, strict=True):
        if arr.shape != (n_ticks, nsim):
            raise ValueError(f"references of {ref} {arr.shape} are not ({n_ticks} ticks, {nsim} runs)")
    noise = np.ascontiguousarray(inp.noise) if inp.noise is not None else None
    if noise is not None and noise.shape != (n_ticks, nsim, 3):
        raise ValueError(f"noise {noise.shape} is not ({n_ticks} ticks, {nsim} runs, 3 joints)")
    packed = _pack(prep, inp.idx, prep.models[0].na == 0)
    size = len(SIGNALS) * nsim * (n + 1)
    rec = kernel_io.POOL.take(size)[:size].reshape(len(SIGNALS), nsim, n + 1)
    qrec = np.empty((nsim, n + 1 if inp.keep_qpos else 0, prep.models[0].nq))

    def one(i: int) -> Flight:
        check_stop()  # a safe point before each run flown here (a no-op on the pool's threads)
        fl = _flight(prep, i, prep.models[i], prep.datas[i], packed)
        fl.last = n
        refs = np.stack([arr[:, i] for arr in ref_arrays], axis=1)
        advance(flight=fl, steps=n + 1, refs=refs, noise=noise, record=rec, qpos=qrec, row=i)
        return fl

    notice = kernel_io.first_use(tick.advance)  # the first run in a process compiles (or loads) the loop
    if executor is None:
        with notice:
            done = [one(i) for i in range(nsim)]

        def collect() -> list[Flight]:
            return done

    else:
        futures = [executor.submit(one, i) for i in range(nsim)]

        def collect() -> list[Flight]:
            with notice:
                return list(wait_results(futures))  # a stop ends the wait and cancels the runs not started

    def finish() -> Outcome:
        flights = collect()
        kept = np.array([fl.kept for fl in flights], dtype=np.int64)
        prep.alarms = [fl.alarms for fl in flights]
        prep.alarms_dropped = [max(fl.alarm_count - MAX_ALARMS, 0) for fl in flights]
        signals = {name: rec[r] for r, name in enumerate(SIGNALS)}
        return signals, (qrec if inp.keep_qpos else None), kept, [fl.status for fl in flights]

    return finish
