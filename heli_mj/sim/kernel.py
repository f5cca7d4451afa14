"""The compiled closed loop: one whole simulation per call, MuJoCo's C API, no Python per step.

:func:`run` flies the runs :func:`heli_mj.sim.setup.prepare_runs` prepared: one call of
the compiled kernel per simulation, each on its own ``MjData`` (and its own ``MjModel``),
spread over a thread pool (the kernel releases the GIL, so the runs use every core).
:func:`heli_mj.sim.simulate.simulate` is one such run, :func:`heli_mj.sim.batch.simulate_batch`
many (through :func:`start`, which submits runs to an executor so the caller can prepare
the next ones while they fly); a run gives bit-identical signals alone and inside a batch.

The kernel
----------
``numba.njit(nogil=True, cache=True)`` code calling ``mj_step1`` / ``mj_step2`` in the
``libmujoco`` shared library shipped inside the ``mujoco`` wheel (declared as external
symbols after ``llvmlite`` loads the library, so the compiled code is cached on disk),
on the ``MjModel`` / ``MjData`` C pointers and NumPy views of ``MjData``'s arrays. Per
physics step ``k`` (time ``t_k``), in the order of the NumPy engine it replaces
(:mod:`heli_mj.sim.engine`, kept as the test oracle; equal to 1e-9):

1. the K_v actuator's control is set to the travel rate;
2. at control ticks (``k % every == 0``): read the jointpos sensors, quantise, add the
   pre-drawn noise; each of the run's :class:`~controllers.compensator.Compensator` records
   gives ``u = H z + D [r; y]``, its outputs summed onto their channels (``V_cyc``,
   ``V_coll``; plus the design point's inputs), the mixer maps ``(V_cyc, V_coll)`` to the
   rotors, each rotor is saturated at the amplifier's limit, and the compensators advance
   with the *applied* inputs, a state ``i`` held where ``freeze[i, c]`` and the amplifier
   changed channel ``c``'s input; the rotor voltages are held until the next tick;
3. every signal of :data:`heli_mj.sim.setup.SIGNALS` is recorded for sample ``k``;
   divergence (a non-finite state, or ``|travel rate|`` above the limit) is checked
   every :data:`~heli_mj.sim.setup.CHECK_EVERY` steps on the block since the last
   check, and stops the run at the first bad sample, as the engine does;
4. ``mj_step2`` then ``mj_step1`` advance the physics (sensors current at the new state).

Disturbances, faults and the health monitor (:mod:`heli_mj.sim.faults`) are data too: per step
the disturbances' torques and forces go into ``qfrc_applied`` / ``xfrc_applied`` and a thrust fault
scales the rotor actuator's gain; per tick an encoder fault changes the reading, an amplifier limit
the saturation, a bias the rotor's voltage; the monitor writes alarms into a bounded event buffer.
A run without any leaves the arithmetic above exactly as it was (the oracle's, to 1e-9).

A run starts with ``mj_step1`` and each compensator at its bumpless initial state
``z0 = Z0 [r0; y0; u0]`` (the trim's references, the sensors as they read at ``t = 0``,
the trim's inputs). The kernel knows nothing of which design made a compensator, nor how
many there are: the report's per-axis designs fly as one record per channel, a coupled
free-rig design as one record on both. What each reads, follows and drives is named data
(``measures``, ``references``, ``outputs``), bound to the kernel's codes when the run starts:

* measures (:data:`MEASURE_NAMES`, code = position): 0-2 ``phi_meas``, ``theta_meas``,
  ``psi_meas`` (the encoders as sensed, rad); 3-5 ``phi``, ``theta``, ``psi`` (rad); 6-8
  ``phi_dot``, ``theta_dot``, ``psi_dot`` (rad/s); 9 ``omega_cyc`` = ``w (a_f - a_b)``; 10
  ``omega_coll`` = ``w (a_f + a_b) - omega_coll0`` (rad/s);
* references (:data:`REFERENCE_NAMES`): 0 ``roll``, 1 ``pitch``, 2 ``travel`` (rad);
* channels (:data:`CHANNEL_NAMES`): 0 ``V_cyc``, 1 ``V_coll`` (V, deviations from the design point)

(the true states are deviations from the design point, in the rig's 8-state order;
``a_f``, ``a_b`` the rotors' activations, V; ``w`` the rotor speed per volt.) A record's
``estimates`` name which of the 8 states its ``estimate`` entries hold (recorded as
``est_<state>``).

Compilation is cached: next to this file (``__pycache__``) when that directory is
writable, otherwise (a read-only install) in the user cache directory
``$XDG_CACHE_HOME/heli-mj/numba`` (default ``~/.cache/heli-mj/numba``); a
``NUMBA_CACHE_DIR`` the user set wins over both. The choice is made when this module is
first imported, which :mod:`heli_mj.sim.simulate` and :mod:`heli_mj.sim.batch` do at the
first run, not when the package is imported.

The records are views of buffers the module keeps for reuse (:data:`POOL_BYTES`): a
buffer is handed to a new run only once no record, signal or ``Result`` refers to it, so a
run's signals are never written over while anything can still read them.

MuJoCo's fatal errors inside a kernel (a full arena, for one) cannot be raised through
the compiled code; this model is far from those limits. Its warnings (e.g. a bad
``qacc`` when a state diverges) are printed and counted in ``MjData.warning`` as they
are when Python calls MuJoCo.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import functools
import os
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from heli_mj.errors import InputError
from heli_mj.files import check_stop, wait_results
from heli_mj.sim.faults import MAX_ALARMS, alarms_from_buffer
from heli_mj.sim.setup import CHECK_EVERY, SAT_TOL, SIGNALS, Prepared

__all__ = [
    "CACHE_DIR",
    "CHANNEL_NAMES",
    "MEASURE_NAMES",
    "POOL_BYTES",
    "REFERENCE_NAMES",
    "Outcome",
    "run",
    "start",
    "threads",
]


def _in_tree_cache_writable() -> bool:
    """Whether numba can cache next to this file (its own test: make ``__pycache__``, write a file)."""
    path = Path(__file__).resolve().parent / "__pycache__"
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _user_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "heli-mj" / "numba"


def _choose_cache_dir() -> str | None:
    """The directory numba caches the kernel in, or None for numba's own choice (in-tree or NUMBA_CACHE_DIR)."""
    if os.environ.get("NUMBA_CACHE_DIR") or _in_tree_cache_writable():
        return None
    path = _user_cache_dir()
    path.mkdir(parents=True, exist_ok=True)
    return str(path)


#: Where the kernel's compiled code is cached when the package directory is read-only (None: in-tree or
#: the user's NUMBA_CACHE_DIR).
CACHE_DIR: str | None = _choose_cache_dir()

# numba is imported after the cache decision above, which must precede its set-up.
import llvmlite.binding
import numba
from numba import types
from numba.core import config as numba_config


def _libmujoco() -> Path:
    """The MuJoCo shared library inside the ``mujoco`` wheel (the one the bindings use)."""
    here = Path(mujoco.__file__).resolve().parent
    found = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not found:
        raise ImportError(f"no libmujoco shared library next to {mujoco.__file__}; the kernel needs MuJoCo's C API")
    return found[0]


llvmlite.binding.load_library_permanently(str(_libmujoco()))
# The user cache directory (read-only install) applies to this module's kernel only: numba fixes a
# function's cache location when it is decorated, so the setting is restored right after.
_numba_cache_dir = numba_config.CACHE_DIR  # type: ignore[attr-defined]
if CACHE_DIR is not None:
    numba_config.CACHE_DIR = CACHE_DIR  # type: ignore[attr-defined]
_STEP_SIG = types.void(types.voidptr, types.voidptr)
_mj_step1 = types.ExternalFunction("mj_step1", _STEP_SIG)
_mj_step2 = types.ExternalFunction("mj_step2", _STEP_SIG)

# The record's rows, in the kernel's own order (a literal, so a change here recompiles the cache).
_REC = (
    "time",
    "phi",
    "theta",
    "psi",
    "phi_dot",
    "theta_dot",
    "psi_dot",
    "omega_cyc",
    "omega_coll",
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
if set(_REC) != set(SIGNALS) or len(_REC) != len(SIGNALS):
    raise ImportError(f"the kernel records {_REC}; heli_mj.sim.setup.SIGNALS is {SIGNALS}")

# Addresses (int64 vector ``adr``), -1 where absent (the locked rig has no travel joint).
_A_SENSOR = 0  # 0, 1, 2: sensordata address of the roll, pitch, travel jointpos sensor
_A_QPOS = 3  # 3, 4, 5: qpos address of roll, pitch, travel
_A_DOF = 6  # 6, 7, 8: dof address of roll, pitch, travel
_A_ACT = 9  # 9, 10: activation address of the front, back rotor
_A_CTRL = 11  # 11, 12: control index of the front, back rotor
_A_LOSS = 13  # control index of the K_v travel-rate actuator
_NADR = 14

# Per-simulation parameters (float64 row ``par[i]``).
_P_W = 0  # rotor speed per volt of activation, rad/s/V
_P_MIX = 1  # the mixer's ratio k_cyc / k_coll, 1
_P_VMAX = 2  # amplifier limit per rotor, V
_P_ROTOR_GAIN = 3  # thrust per volt of activation, N/V
_P_LOSS_GAIN = 4  # K_v actuator gain (thrust per travel rate), N s/rad
_P_QUANT = 5  # 5, 6, 7: quantisation step of roll, pitch, travel, rad (0: none)
_P_MAX_RATE = 8  # the divergence limit on |travel rate|, rad/s
_P_U_DESIGN = 9  # 9, 10: the design point's input per channel (V_cyc, V_coll), V
_P_OMEGA0 = 11  # 11, 12: the design point's rotor speed omega_cyc, omega_coll, rad/s
_P_R0 = 13  # 13, 14, 15: initial reference of roll, pitch, travel, rad
_P_U0 = 16  # 16, 17: the trim's deviation input per channel (V_cyc, V_coll), V
_NPAR = 18

#: What a compensator may read, by name (kernel code = position): the three encoders as sensed, then the
#: rig's true 8-state vector (deviations from the design point; ``omega_coll`` less ``omega_coll0``).
MEASURE_NAMES = (
    "phi_meas",
    "theta_meas",
    "psi_meas",
    "phi",
    "theta",
    "psi",
    "phi_dot",
    "theta_dot",
    "psi_dot",
    "omega_cyc",
    "omega_coll",
)
#: The references a compensator may follow (kernel code = position), rad.
REFERENCE_NAMES = ("roll", "pitch", "travel")
#: The channels a compensator's outputs land on (kernel code = position), V (deviations from the design point).
CHANNEL_NAMES = ("V_cyc", "V_coll")
_N_MEAS = 11

# Why a run stopped (the kernel's code -> the status the engine writes).
_OK, _NAN_CONTROL, _NAN_STATE, _FAST = 0, 1, 2, 3


@numba.njit(nogil=True, cache=True)
def _alarm(ev: Any, i: int, nev: int, t: float, kind: int, axis: int, value: float) -> int:
    """Record an alarm in simulation ``i``'s rows of ``ev`` (if there is room); the new count."""
    if nev < ev.shape[1]:
        ev[i, nev, 0] = t
        ev[i, nev, 1] = kind
        ev[i, nev, 2] = axis
        ev[i, nev, 3] = value
    return nev + 1


@numba.njit(nogil=True, cache=True)
def _closed_loop(
    m: Any,
    d: Any,
    qpos: Any,
    qvel: Any,
    act: Any,
    ctrl: Any,
    sens: Any,
    tim: Any,
    nefc: Any,
    n: int,
    every: int,
    i: int,
    check_every: int,
    sat_tol: float,
    adr: Any,
    par: Any,
    refs: Any,
    noise: Any,
    csize: Any,
    cref: Any,
    cmeas: Any,
    cout: Any,
    cphi: Any,
    cg: Any,
    ch: Any,
    cd: Any,
    cfrz: Any,
    cz0: Any,
    cest: Any,
    rec: Any,
    qrec: Any,
    qfrc: Any,
    xfrc: Any,
    xipos: Any,
    site_xpos: Any,
    gainprm: Any,
    dist: Any,
    flt: Any,
    mon: Any,
    madr: Any,
    ev: Any,
) -> tuple[int, int, float, int]:
    """Fly simulation ``i`` from its prepared state to the end or to its first bad sample.

    Parameters
    ----------
    m, d
        ``MjModel._address``, ``MjData._address``: the C ``mjModel*`` and ``mjData*``.
    qpos, qvel, act, ctrl, sensordata
        Live NumPy views of ``d``'s arrays (``(nq,)`` rad, ``(nv,)`` rad/s, ``(na,)`` V,
        ``(nu,)``, ``(nsensordata,)``).
    tim, nefc
        1-element views of ``d.time`` (s) and ``d.nefc`` (number of active constraints).
    n, every, i
        The run has ``n`` steps (``n + 1`` samples); control ticks every ``every`` steps;
        ``i`` is this simulation's row in ``par``, ``noise``, ``rec`` and ``qrec``.
    check_every, sat_tol
        :data:`~heli_mj.sim.setup.CHECK_EVERY` and :data:`~heli_mj.sim.setup.SAT_TOL` (V)
        (arguments, not globals, so a cached kernel cannot hold stale values).
    adr : (14,) int64
        Addresses, -1 where absent: 0-2 jointpos sensordata of roll, pitch, travel; 3-5 their
        qpos; 6-8 their dofs; 9-10 activation of the front, back rotor; 11-12 their controls;
        13 the K_v actuator's control.
    par : (nsim, 18) float64
        Per simulation: 0 rotor speed per volt ``w`` (rad/s/V); 1 mixer ratio
        ``k_cyc / k_coll``; 2 amplifier limit (V); 3 thrust per volt (N/V); 4 K_v gain
        (N s/rad); 5-7 quantisation step of roll, pitch, travel (rad, 0: none); 8 travel-rate
        limit (rad/s); 9-10 the design point's input per channel (V); 11-12 the design point's
        ``omega_cyc``, ``omega_coll`` (rad/s); 13-15 initial reference of roll, pitch, travel
        (rad); 16-17 the trim's deviation input per channel (V).
    refs : (n_ticks, 3) float64
        Reference per tick: roll, pitch, travel, rad.
    noise : (n_ticks, nsim, 3) or (0, nsim, 3) float64
        Pre-drawn measurement noise per tick: roll, pitch, travel (rad); empty for none.
    csize, cref, cmeas, cout, cphi, cg, ch, cd, cfrz, cz0, cest
        The run's ``nc`` compensators, padded: ``(nz, nr, ny, nu)``; reference codes
        (:data:`REFERENCE_NAMES`); measure codes (:data:`MEASURE_NAMES`); channel codes
        (:data:`CHANNEL_NAMES`); ``Phi``; ``G``; ``H``; ``D``; ``freeze`` (state, output);
        ``Z0``; per rig state (the 8-state order) the index of its estimate in ``z`` (-1: none).
    rec : (len(SIGNALS), nsim, n+1) float64
        Written: row ``r`` of simulation ``i`` is signal ``_REC[r]``, NaN after a stop.
    qrec : (nsim, n+1, nq) or (nsim, 0, nq) float64
        Written where not empty: ``qpos`` per sample, NaN after a stop.
    qfrc, xfrc, xipos, site_xpos, gainprm
        Live views of ``d.qfrc_applied`` (nv,), ``d.xfrc_applied`` (nbody, 6), ``d.xipos`` (nbody, 3),
        ``d.site_xpos`` (nsite, 3) and the run's own ``m.actuator_gainprm`` (nu, 10).
    dist : (nd, 11) float64
        Disturbances (:func:`heli_mj.sim.faults.pack_disturbances`), evaluated every step; empty for none.
    flt : (nf, 5) float64
        Faults (:func:`heli_mj.sim.faults.pack_faults`); empty for none.
    mon : (7,) float64
        Health monitor: 0 saturation ticks that raise ``saturation``; 1-3 innovation threshold of roll,
        pitch, travel (rad); 4 the timestep h (s); 5 ticks an alarm's condition must be clear before it
        can be raised again; 6 the innovation threshold's widening per squared travel rate (rad s^2/rad^2).
    madr : (3,) int64
        Sensordata address of the roll stop and the pitch stop sensors (-1: none); 2 innovation ticks in a row.
    ev : (nsim, max_alarms, 4) float64
        Written: row ``j`` of simulation ``i`` is alarm ``j`` (time s, kind code, axis code, value) of
        :data:`heli_mj.sim.faults.ALARM_KINDS` / ``ALARM_AXES``.

    Returns
    -------
    kept : int
        Valid samples.
    code : int
        0 ok; 1 the controller's output became non-finite; 2 the state became non-finite;
        3 ``|travel rate|`` exceeded the limit.
    t : float
        Time of the event, s (0 if none).
    nev : int
        Alarms raised (those beyond ``ev``'s rows are counted, not kept).
    """
    free = adr[5] >= 0
    loss = adr[13]
    t_dof = adr[8]
    af_i, ab_i = adr[9], adr[10]
    cf_i, cb_i = adr[11], adr[12]
    w = par[i, 0]
    ratio = par[i, 1]
    vmax = par[i, 2]
    rgain = par[i, 3]
    lgain = par[i, 4]
    max_rate = par[i, 8]
    has_noise = noise.shape[0] > 0
    keep_q = qrec.shape[1] > 0
    nq, nv, na = qpos.shape[0], qvel.shape[0], act.shape[0]
    nc = csize.shape[0]
    nzm = cphi.shape[1]
    nwm = cg.shape[2]
    z = np.zeros((nc, nzm))
    znew = np.zeros(nzm)
    wv = np.zeros((nc, nwm))
    mv = np.zeros(11)
    sat = np.zeros(2, dtype=np.bool_)
    u_cmd = np.zeros(2)
    u_app = np.zeros(2)
    est = np.full(8, np.nan)
    blk_bad = np.zeros(check_every + 1, dtype=np.bool_)
    blk_fast = np.zeros(check_every + 1, dtype=np.bool_)
    blk_t = np.zeros(check_every + 1)
    # Disturbances, faults, health monitor (none of this touches the fault-free path's arithmetic).
    nd, nf = dist.shape[0], flt.shape[0]
    h = mon[4]
    # Sample k is at t0 + k h: a step count times the timestep, never MuJoCo's accumulated float time.
    t0 = tim[0]
    gain0 = np.array([gainprm[cf_i, 0], gainprm[cb_i, 0]])
    has_gain = False
    for j in range(nf):
        if flt[j, 0] <= 1:
            has_gain = True
    held = np.zeros(3)
    rgain_r = np.array([rgain, rgain])
    nev = 0
    sat_cnt = np.zeros(2, dtype=np.int64)
    sat_up = np.zeros(2, dtype=np.bool_)
    stop_up = np.zeros(2, dtype=np.bool_)
    inn_cnt = np.zeros(3, dtype=np.int64)
    inn_up = np.zeros(3, dtype=np.bool_)
    sat_clr = np.zeros(2, dtype=np.int64)
    inn_clr = np.zeros(3, dtype=np.int64)
    stop_clr = np.zeros(2, dtype=np.int64)
    est_on = np.zeros(3, dtype=np.bool_)
    for c in range(nc):
        for e in range(3):
            if cest[c, e] >= 0:
                est_on[e] = True

    # Held tick values: measured (roll, pitch, travel), references, applied voltages.
    m_roll = m_pitch = m_travel = 0.0
    r_roll = r_pitch = r_travel = 0.0
    v_cyc_a = v_coll_a = vf_a = vb_a = 0.0

    _mj_step1(m, d)
    kept, code, t_event = n + 1, 0, 0.0
    last_checked = -1
    for k in range(n + 1):
        if loss >= 0:
            ctrl[loss] = qvel[t_dof]
        if has_gain:
            # Thrust loss / dead rotor: the rotor actuator's gain (thrust per volt of activation) scaled.
            for r in range(2):
                rgain_r[r] = gain0[r]
            for j in range(nf):
                if flt[j, 0] <= 1 and flt[j, 2] <= k < flt[j, 3]:
                    rgain_r[int(flt[j, 1])] *= 1.0 - flt[j, 4]
            gainprm[cf_i, 0] = rgain_r[0]
            gainprm[cb_i, 0] = rgain_r[1]
        if nd > 0:
            for j in range(nd):
                ix = int(dist[j, 1])
                if dist[j, 0] == 0:
                    qfrc[ix] = 0.0
                else:
                    for cc in range(6):
                        xfrc[ix, cc] = 0.0
            for j in range(nd):
                k0, k1 = dist[j, 3], dist[j, 4]
                if not (k0 <= k < k1):
                    continue
                val = dist[j, 5]
                if dist[j, 2] == 2:
                    val = val * np.sin(2.0 * np.pi * dist[j, 6] * (k - k0) * h)
                ix = int(dist[j, 1])
                if dist[j, 0] == 0:
                    qfrc[ix] += val
                else:
                    st = int(dist[j, 10])
                    fx, fy, fz = val * dist[j, 7], val * dist[j, 8], val * dist[j, 9]
                    rx = site_xpos[st, 0] - xipos[ix, 0]
                    ry = site_xpos[st, 1] - xipos[ix, 1]
                    rz = site_xpos[st, 2] - xipos[ix, 2]
                    xfrc[ix, 0] += fx
                    xfrc[ix, 1] += fy
                    xfrc[ix, 2] += fz
                    xfrc[ix, 3] += ry * fz - rz * fy
                    xfrc[ix, 4] += rz * fx - rx * fz
                    xfrc[ix, 5] += rx * fy - ry * fx
        if k % every == 0:
            tick = k // every
            # Measurements: jointpos sensors, quantised, plus the pre-drawn noise; then the true state.
            for j in range(3):
                a = adr[j]
                if a < 0:
                    mv[j] = 0.0
                    continue
                v = sens[a]
                q = par[i, 5 + j]
                if q > 0:
                    v = np.rint(v / q) * q
                if has_noise:
                    v = v + noise[tick, i, j]
                mv[j] = v
            vlim = vmax
            bias_f = bias_b = 0.0
            if nf > 0:
                for j in range(3):
                    frozen = False
                    for jf in range(nf):
                        if flt[jf, 1] == j and flt[jf, 2] <= k < flt[jf, 3]:
                            if flt[jf, 0] == 2:
                                frozen = True
                            elif flt[jf, 0] == 3:
                                mv[j] = 0.0
                    if frozen:
                        mv[j] = held[j]
                    else:
                        held[j] = mv[j]
                for jf in range(nf):
                    if flt[jf, 2] <= k < flt[jf, 3]:
                        if flt[jf, 0] == 5 and flt[jf, 4] < vlim:
                            vlim = flt[jf, 4]
                        elif flt[jf, 0] == 4:
                            if flt[jf, 1] == 0:
                                bias_f += flt[jf, 4]
                            else:
                                bias_b += flt[jf, 4]
            af, ab = act[af_i], act[ab_i]
            psi_dot_t = qvel[t_dof] if free else 0.0
            for j in range(3):
                mv[3 + j] = qpos[adr[3 + j]] if adr[3 + j] >= 0 else 0.0
                mv[6 + j] = qvel[adr[6 + j]] if adr[6 + j] >= 0 else 0.0
            mv[9] = w * (af - ab) - par[i, 11]
            mv[10] = w * (af + ab) - par[i, 12]
            for c in range(nc):
                nz, nr, ny, nu = csize[c, 0], csize[c, 1], csize[c, 2], csize[c, 3]
                if k == 0:
                    # Bumpless start: z0 = Z0 [r0; y0; u0] at the trim's reference and input.
                    for jj in range(nr):
                        wv[c, jj] = par[i, 13 + cref[c, jj]]
                    for jj in range(ny):
                        wv[c, nr + jj] = mv[cmeas[c, jj]]
                    for jj in range(nu):
                        wv[c, nr + ny + jj] = par[i, 16 + cout[c, jj]]
                    for r in range(nz):
                        s = 0.0
                        for cc in range(nr + ny + nu):
                            if cz0[c, r, cc] != 0.0:
                                s += cz0[c, r, cc] * wv[c, cc]
                        z[c, r] = s
                for jj in range(nr):
                    wv[c, jj] = refs[tick, cref[c, jj]]
                for jj in range(ny):
                    wv[c, nr + jj] = mv[cmeas[c, jj]]
            r_roll, r_pitch, r_travel = refs[tick, 0], refs[tick, 1], refs[tick, 2]
            # Outputs u = H z + D [r; y] (deviations) summed per channel, plus the design point's inputs.
            u_cmd[0] = 0.0
            u_cmd[1] = 0.0
            for c in range(nc):
                nz, nr, ny, nu = csize[c, 0], csize[c, 1], csize[c, 2], csize[c, 3]
                for o in range(nu):
                    s = 0.0
                    for r in range(nz):
                        if ch[c, o, r] != 0.0:
                            s += ch[c, o, r] * z[c, r]
                    for cc in range(nr + ny):
                        if cd[c, o, cc] != 0.0:
                            s += cd[c, o, cc] * wv[c, cc]
                    u_cmd[cout[c, o]] += s
            v_cyc = par[i, 9] + u_cmd[0]
            v_coll = par[i, 10] + u_cmd[1]
            vf = 0.5 * (v_coll + ratio * v_cyc)
            vb = 0.5 * (v_coll - ratio * v_cyc)
            # Each rotor saturated at the amplifier's limit (a NaN stays NaN, to be caught below).
            vf_a, vb_a = vf, vb
            if vf > vlim:
                vf_a = vlim
            elif vf < -vlim:
                vf_a = -vlim
            if vb > vlim:
                vb_a = vlim
            elif vb < -vlim:
                vb_a = -vlim
            v_cyc_a = (vf_a - vb_a) / ratio
            v_coll_a = vf_a + vb_a
            sat[0] = abs(v_cyc_a - v_cyc) > sat_tol
            sat[1] = abs(v_coll_a - v_coll) > sat_tol
            u_app[0] = v_cyc_a - par[i, 9]
            u_app[1] = v_coll_a - par[i, 10]
            for c in range(nc):
                nz, nr, ny, nu = csize[c, 0], csize[c, 1], csize[c, 2], csize[c, 3]
                # The estimate before the update (as the engine records it), design point added back.
                for e in range(8):
                    ie = cest[c, e]
                    if ie >= 0:
                        est[e] = z[c, ie]
                for jj in range(nu):
                    wv[c, nr + ny + jj] = u_app[cout[c, jj]]
                for r in range(nz):
                    hold = False
                    for o in range(nu):
                        if cfrz[c, r, o] and sat[cout[c, o]]:
                            hold = True
                    if hold:
                        znew[r] = z[c, r]
                        continue
                    s = 0.0
                    for cc in range(nz):
                        if cphi[c, r, cc] != 0.0:
                            s += cphi[c, r, cc] * z[c, cc]
                    for cc in range(nr + ny + nu):
                        if cg[c, r, cc] != 0.0:
                            s += cg[c, r, cc] * wv[c, cc]
                    znew[r] = s
                for r in range(nz):
                    z[c, r] = znew[r]
            # Health monitor: a rotor clipped too long; the innovation of each estimated angle.
            # (an alarm is raised where its condition starts; raised again only after it was clear mon[5] ticks)
            for r in range(2):
                clipped = abs((vf_a - vf) if r == 0 else (vb_a - vb)) > sat_tol
                sat_cnt[r] = sat_cnt[r] + 1 if clipped else 0
                sat_clr[r] = 0 if clipped else sat_clr[r] + 1
                if sat_cnt[r] > mon[0] and not sat_up[r]:
                    nev = _alarm(ev, i, nev, t0 + k * h, 0, 3 + r, vf if r == 0 else vb)
                    sat_up[r] = True
                elif sat_clr[r] >= mon[5]:
                    sat_up[r] = False
            widen = mon[6] * psi_dot_t * psi_dot_t
            for e in range(3):
                if est_on[e]:
                    inn = mv[e] - est[e]
                    over = abs(inn) > mon[1 + e] + widen
                    inn_cnt[e] = inn_cnt[e] + 1 if over else 0
                    inn_clr[e] = 0 if over else inn_clr[e] + 1
                    if inn_cnt[e] >= madr[2] and not inn_up[e]:
                        nev = _alarm(ev, i, nev, t0 + k * h, 2, e, inn)
                        inn_up[e] = True
                    elif inn_clr[e] >= mon[5]:
                        inn_up[e] = False
            for r in range(2):
                if madr[r] >= 0:
                    on = sens[madr[r]] != 0.0
                    stop_clr[r] = 0 if on else stop_clr[r] + 1
                    if on and not stop_up[r]:
                        nev = _alarm(ev, i, nev, t0 + k * h, 1, r, sens[madr[r]])
                        stop_up[r] = True
                    elif stop_clr[r] >= mon[5]:
                        stop_up[r] = False
            if (bias_f != 0.0 or bias_b != 0.0) and np.isfinite(vf_a) and np.isfinite(vb_a):
                # An amplifier offset the controller does not know, clipped at the limit.
                vf_a = min(max(vf_a + bias_f, -vlim), vlim)
                vb_a = min(max(vb_a + bias_b, -vlim), vlim)
                v_cyc_a = (vf_a - vb_a) / ratio
                v_coll_a = vf_a + vb_a
            ctrl[cf_i] = vf_a
            ctrl[cb_i] = vb_a
            m_roll, m_pitch = mv[0], mv[1]
            m_travel = mv[2] if free else 0.0
            if code == 0 and not (np.isfinite(vf_a) and np.isfinite(vb_a)):
                # MuJoCo would zero a non-finite control silently: stop instead.
                kept, code, t_event = k, _NAN_CONTROL, t0 + k * h
        # Record sample k.
        af, ab = act[af_i], act[ab_i]
        psi_dot = qvel[t_dof] if free else 0.0
        rec[0, i, k] = t0 + k * h
        rec[1, i, k] = qpos[adr[3]]
        rec[2, i, k] = qpos[adr[4]]
        rec[3, i, k] = qpos[adr[5]] if free else 0.0
        rec[4, i, k] = qvel[adr[6]]
        rec[5, i, k] = qvel[adr[7]]
        rec[6, i, k] = psi_dot
        rec[7, i, k] = w * (af - ab)
        rec[8, i, k] = w * (af + ab)
        rec[9, i, k] = w * af
        rec[10, i, k] = w * ab
        rec[11, i, k] = m_roll
        rec[12, i, k] = m_pitch
        rec[13, i, k] = m_travel
        rec[14, i, k] = r_roll
        rec[15, i, k] = r_pitch
        rec[16, i, k] = est[0]
        rec[17, i, k] = est[3]
        rec[18, i, k] = est[6] + par[i, 11]
        rec[19, i, k] = est[1]
        rec[20, i, k] = est[4]
        rec[21, i, k] = est[7] + par[i, 12]
        rec[22, i, k] = v_cyc_a
        rec[23, i, k] = v_coll_a
        rec[24, i, k] = vf_a
        rec[25, i, k] = vb_a
        rec[26, i, k] = rgain_r[0] * af + lgain * psi_dot
        rec[27, i, k] = rgain_r[1] * ab
        rec[28, i, k] = 1.0 if nefc[0] > 0 else 0.0
        rec[29, i, k] = r_travel
        if keep_q:
            for j in range(nq):
                qrec[i, k, j] = qpos[j]
        # Divergence, checked on blocks as the engine does (the first bad sample of the block ends the run).
        finite = True
        for j in range(nq):
            finite = finite and np.isfinite(qpos[j])
        for j in range(nv):
            finite = finite and np.isfinite(qvel[j])
        for j in range(na):
            finite = finite and np.isfinite(act[j])
        b = k - last_checked - 1
        blk_bad[b] = not finite
        blk_fast[b] = free and abs(psi_dot) > max_rate
        blk_t[b] = t0 + k * h
        if k % check_every == 0 or k == n:
            if code == 0:
                for j in range(b + 1):
                    if blk_bad[j]:
                        kept, code, t_event = last_checked + 1 + j, _NAN_STATE, blk_t[j]
                        break
                    if blk_fast[j]:
                        kept, code, t_event = last_checked + 2 + j, _FAST, blk_t[j]
                        break
            last_checked = k
        if code != 0:
            break
        if k < n:
            _mj_step2(m, d)
            _mj_step1(m, d)
    if has_gain:
        gainprm[cf_i, 0] = gain0[0]
        gainprm[cb_i, 0] = gain0[1]
    if code != 0:
        nev = _alarm(ev, i, nev, t_event, 3, 5, float(code))
    # Samples after the stop are not part of the run.
    for r in range(rec.shape[0]):
        for k in range(kept, n + 1):
            rec[r, i, k] = np.nan
    if keep_q:
        for k in range(kept, n + 1):
            for j in range(nq):
                qrec[i, k, j] = np.nan
    return kept, code, t_event, nev


numba_config.CACHE_DIR = _numba_cache_dir  # type: ignore[attr-defined]


@functools.cache
def _header_offsets() -> tuple[int, int]:
    """Byte offsets of ``time`` (double) and ``nefc`` (int) in the C ``mjData`` struct.

    Laid out with ``ctypes`` from the struct description MuJoCo ships
    (``mujoco.introspect``), then checked against the bindings' values on a model whose
    joint sits on its limit (so ``nefc`` is non-zero).
    """
    from mujoco.introspect import ast_nodes, structs

    scalars: dict[str, Any] = {
        "int": ctypes.c_int,
        "mjtNum": ctypes.c_double,
        "mjtSize": ctypes.c_int64,
        "size_t": ctypes.c_size_t,
        "uintptr_t": ctypes.c_size_t,
        "mjtBool": ctypes.c_ubyte,
        "float": ctypes.c_float,
    }

    def ctype(t: Any) -> Any:
        if isinstance(t, ast_nodes.ArrayType):
            c = ctype(t.inner_type)
            for extent in reversed(t.extents):
                c = c * extent
            return c
        if isinstance(t, ast_nodes.PointerType):
            return ctypes.c_void_p
        if t.name in scalars:
            return scalars[t.name]
        fields = [(f.name, ctype(f.type)) for f in structs.STRUCTS[t.name].fields]
        return type(t.name, (ctypes.Structure,), {"_fields_": fields})

    fields = []
    for f in structs.STRUCTS["mjData"].fields:
        fields.append((f.name, ctype(f.type)))
        if f.name == "time":
            break
    header = type("mjDataHeader", (ctypes.Structure,), {"_fields_": fields})
    off_time, off_nefc = int(header.time.offset), int(header.nefc.offset)  # type: ignore[attr-defined]
    probe = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='hinge' range='0 1' limited='true'/><geom size='.1'/>"
        "</body></worldbody></mujoco>"
    )
    pd = mujoco.MjData(probe)
    pd.qpos[0] = 2.0
    mujoco.mj_forward(probe, pd)
    pd.time = 1.25
    t = ctypes.c_double.from_address(pd._address + off_time).value
    ne = ctypes.c_int.from_address(pd._address + off_nefc).value
    if t != pd.time or ne != pd.nefc or pd.nefc == 0:
        raise RuntimeError(
            f"mjData layout check failed (time {t} vs {pd.time}, nefc {ne} vs {pd.nefc}); "
            f"this MuJoCo ({mujoco.__version__}) is not one the kernel knows"
        )
    return off_time, off_nefc


def _header_views(data: mujoco.MjData) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """1-element NumPy views of ``data.time`` and ``data.nefc`` (live: the kernel reads them each step)."""
    off_time, off_nefc = _header_offsets()
    t = np.ctypeslib.as_array((ctypes.c_double * 1).from_address(data._address + off_time))
    ne = np.ctypeslib.as_array((ctypes.c_int * 1).from_address(data._address + off_nefc))
    return t, ne


def _code(kind: str, name: str, valid: tuple[str, ...], key: str) -> int:
    if name not in valid:
        raise InputError(f"the {key!r} compensator's {kind} {name!r} is not one the rig has; valid: {', '.join(valid)}")
    return valid.index(name)


#: The rig's 8-state vector (:data:`controllers.coupled.COUPLED_STATES` order): what an estimate may name.
_RIG_STATES = MEASURE_NAMES[3:]


def _pack(comps: dict[str, Compensator]) -> dict[str, NDArray[Any]]:
    """A run's compensators as padded arrays (in the dict's order), their names bound to the rig's codes.

    Raises
    ------
    InputError
        A reference, measure, output or estimate that is not the rig's (the message lists the valid names),
        or no compensator at all.
    """
    if not comps:
        raise InputError("a run needs at least one compensator; got none")
    cs = list(comps.values())
    nc = len(cs)
    nzm = max(max(c.nz for c in cs), 1)
    nwm = max(c.nr + c.ny + c.nu for c in cs)
    out = {
        "csize": np.zeros((nc, 4), dtype=np.int64),
        "cref": np.zeros((nc, max(max(c.nr for c in cs), 1)), dtype=np.int64),
        "cmeas": np.zeros((nc, max(max(c.ny for c in cs), 1)), dtype=np.int64),
        "cout": np.zeros((nc, max(c.nu for c in cs)), dtype=np.int64),
        "cphi": np.zeros((nc, nzm, nzm)),
        "cg": np.zeros((nc, nzm, nwm)),
        "ch": np.zeros((nc, max(c.nu for c in cs), nzm)),
        "cd": np.zeros((nc, max(c.nu for c in cs), nwm)),
        "cfrz": np.zeros((nc, nzm, max(c.nu for c in cs)), dtype=np.bool_),
        "cz0": np.zeros((nc, nzm, nwm)),
        "cest": np.full((nc, len(_RIG_STATES)), -1, dtype=np.int64),
    }
    for j, (key, c) in enumerate(comps.items()):
        nz, nr, ny, nu = c.nz, c.nr, c.ny, c.nu
        out["csize"][j] = nz, nr, ny, nu
        out["cref"][j, :nr] = [_code("reference", v, REFERENCE_NAMES, key) for v in c.references]
        out["cmeas"][j, :ny] = [_code("measure", v, MEASURE_NAMES, key) for v in c.measures]
        out["cout"][j, :nu] = [_code("output", v, CHANNEL_NAMES, key) for v in c.outputs]
        out["cphi"][j, :nz, :nz] = c.Phi
        out["cg"][j, :nz, : nr + ny + nu] = c.G
        out["ch"][j, :nu, :nz] = c.H
        out["cd"][j, :nu, : nr + ny] = c.D
        out["cfrz"][j, :nz, :nu] = c.freeze
        out["cz0"][j, :nz, : nr + ny + nu] = c.Z0
        for name, iz in zip(c.estimates, c.estimate, strict=True):
            out["cest"][j, _code("estimate", name, _RIG_STATES, key)] = iz
    return out


#: Memory of finished runs' records kept for the next runs, bytes (0: none). Touching fresh memory
#: (page faults, zeroing) can cost more than recording into it: on the 2-core VM this project is
#: benchmarked on it took 12 % of a sweep's CPU time. A sweep's chunk of 200 20-s runs records
#: about 0.93 GB, so the default lets every chunk after the first reuse the one before's memory.
POOL_BYTES = 1 << 30


def _refcount(bufs: list[NDArray[np.float64]], j: int) -> int:
    """``sys.getrefcount`` of ``bufs[j]``, always taken this one way (so it compares with :data:`_UNUSED`)."""
    return sys.getrefcount(bufs[j])


#: The count of a buffer only its list refers to.
_UNUSED = _refcount([np.empty(1)], 0)


class _Pool:
    """Record buffers reused once no record, signal or result refers to them any more.

    A record is a view of a pooled 1-D buffer; every NumPy view of it (the signals, a
    ``Result``'s rows) refers to the buffer itself, so the buffer is free exactly when its
    reference count is the pool's own.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._bufs: list[NDArray[np.float64]] = []

    def take(self, n: int) -> NDArray[np.float64]:
        """A float64 buffer of at least ``n`` entries that nothing else uses (pooled while ``POOL_BYTES`` allows)."""
        with self._lock:
            free = [j for j in range(len(self._bufs)) if _refcount(self._bufs, j) <= _UNUSED]
            fits = [j for j in free if self._bufs[j].size >= n]
            if fits:
                return self._bufs[min(fits, key=lambda j: self._bufs[j].size)]
            buf = np.empty(n)
            # Make room: forget free buffers (all too small for this run), largest first.
            total = sum(b.nbytes for b in self._bufs)
            drop = set()
            for j in sorted(free, key=lambda j: self._bufs[j].size, reverse=True):
                if total + buf.nbytes <= POOL_BYTES:
                    break
                drop.add(j)
                total -= self._bufs[j].nbytes
            if drop:
                self._bufs = [b for j, b in enumerate(self._bufs) if j not in drop]
            if total + buf.nbytes <= POOL_BYTES:
                self._bufs.append(buf)
            return buf

    @property
    def nbytes(self) -> int:
        """Bytes of every pooled buffer, in use or free."""
        with self._lock:
            return sum(b.nbytes for b in self._bufs)

    def clear(self) -> None:
        """Forget every pooled buffer (the ones still in use live on with their records)."""
        with self._lock:
            self._bufs = []


_POOL = _Pool()


def _status(code: int, t: float, max_rate: float) -> str:
    if code == _NAN_CONTROL:
        return f"nan: the controller's output became non-finite at t={t:.4f} s"
    if code == _NAN_STATE:
        return f"nan: the state became non-finite at t={t:.4f} s"
    if code == _FAST:
        return f"unstable: |travel rate| exceeds {max_rate:g} rad/s at t={t:.4f} s"
    return "ok"


def threads(nthread: int) -> int:
    """Worker threads for ``nthread`` (0: every core this process may use)."""
    if isinstance(nthread, bool) or not isinstance(nthread, int) or nthread < 0:
        raise InputError(f"nthread={nthread!r} must be an integer >= 0 (0: every core)")
    if nthread:
        return nthread
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


Outcome = tuple[dict[str, NDArray[np.float64]], NDArray[np.float64] | None, NDArray[np.int64], list[str]]


def run(*, prep: Prepared, nthread: int = 0) -> Outcome:
    """Fly every prepared run through the compiled kernel, on ``nthread`` threads (0: all cores).

    Returns what :func:`heli_mj.sim.engine.run_engine` returns:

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
    _header_offsets()  # once, here, before any worker thread needs it
    inp = prep.inputs
    idx = inp.idx
    nsim, n = len(prep.models), inp.n
    nq = prep.models[0].nq
    travel = "travel"
    adr = np.full(_NADR, -1, dtype=np.int64)
    for j, joint in enumerate(("roll", "pitch", travel)):
        adr[_A_SENSOR + j] = idx.sensor.get(joint, -1)
        adr[_A_QPOS + j] = idx.qpos.get(joint, -1)
        adr[_A_DOF + j] = idx.dof.get(joint, -1)
    # A static-thrust rig has no rotor state (na = 0): its rotors act at once on their controls, so the
    # kernel reads those where a lagging rotor's activations are (thrust = gain * this; omega = w * this, w = 0).
    static = prep.models[0].na == 0
    adr[_A_ACT : _A_ACT + 2] = idx.rotor_ctrl if static else idx.rotor_act
    adr[_A_CTRL : _A_CTRL + 2] = idx.rotor_ctrl
    adr[_A_LOSS] = -1 if idx.loss_ctrl is None else idx.loss_ctrl
    par = np.zeros((nsim, _NPAR))
    par[:, _P_W] = inp.w
    par[:, _P_MIX] = inp.cyc_mix
    par[:, _P_VMAX] = inp.vmax_sim if inp.vmax_sim is not None else inp.vmax
    par[:, _P_ROTOR_GAIN] = inp.rotor_gain
    par[:, _P_LOSS_GAIN] = inp.loss_gain
    if inp.quant_sim is not None:
        par[:, _P_QUANT : _P_QUANT + 3] = inp.quant_sim
    else:
        par[:, _P_QUANT : _P_QUANT + 3] = [inp.quant[j] for j in ("roll", "pitch", travel)]
    par[:, _P_MAX_RATE] = inp.max_travel_rate
    for ax, axis in enumerate(("roll", "pitch")):
        par[:, _P_U_DESIGN + ax] = inp.u_design[axis]
        par[:, _P_OMEGA0 + ax] = inp.omega0[axis]
        par[:, _P_U0 + ax] = inp.u0[axis]
    for j, ref in enumerate(REFERENCE_NAMES):
        par[:, _P_R0 + j] = inp.r0[ref]
    n_ticks = n // inp.every + 1
    ref_arrays = [np.asarray(inp.refs[ref]) for ref in REFERENCE_NAMES]
    noise = np.ascontiguousarray(inp.noise) if inp.noise is not None else np.zeros((0, nsim, 3))
    for ref, arr in zip(REFERENCE_NAMES, ref_arrays, strict=True):
        if arr.shape != (n_ticks, nsim):
            raise ValueError(f"references of {ref} {arr.shape} are not ({n_ticks} ticks, {nsim} runs)")
    if noise.shape[0] and noise.shape != (n_ticks, nsim, 3):
        raise ValueError(f"noise {noise.shape} is not ({n_ticks} ticks, {nsim} runs, 3 joints)")
    packed = _pack(prep.compensators)
    shape = (len(_REC), nsim, n + 1)
    rec = _POOL.take(shape[0] * shape[1] * shape[2])[: shape[0] * shape[1] * shape[2]].reshape(shape)
    qrec = np.empty((nsim, n + 1 if inp.keep_qpos else 0, nq))
    dist = np.ascontiguousarray(inp.disturbances, dtype=np.float64)
    flt = np.ascontiguousarray(inp.faults, dtype=np.float64)
    mon = np.ascontiguousarray(inp.monitor, dtype=np.float64)
    madr = np.ascontiguousarray(inp.monitor_adr, dtype=np.int64)
    ev = np.zeros((nsim, MAX_ALARMS, 4))

    def one(i: int) -> tuple[int, int, float, int]:
        check_stop()  # a safe point before each run flown here (a no-op on the pool's threads)
        model, data = prep.models[i], prep.datas[i]
        t_view, nefc_view = _header_views(data)
        refs = np.ascontiguousarray(np.stack([arr[:, i] for arr in ref_arrays], axis=1), dtype=np.float64)
        return _closed_loop(
            model._address,
            data._address,
            data.qpos,
            data.qvel,
            data.ctrl if static else data.act,
            data.ctrl,
            data.sensordata,
            t_view,
            nefc_view,
            n,
            inp.every,
            i,
            CHECK_EVERY,
            SAT_TOL,
            adr,
            par,
            refs,
            noise,
            packed["csize"],
            packed["cref"],
            packed["cmeas"],
            packed["cout"],
            packed["cphi"],
            packed["cg"],
            packed["ch"],
            packed["cd"],
            packed["cfrz"],
            packed["cz0"],
            packed["cest"],
            rec,
            qrec,
            data.qfrc_applied,
            data.xfrc_applied,
            data.xipos,
            data.site_xpos,
            model.actuator_gainprm,
            dist,
            flt,
            mon,
            madr,
            ev,
        )

    if executor is None:
        done = [one(i) for i in range(nsim)]

        def collect() -> list[tuple[int, int, float, int]]:
            return done

    else:
        futures = [executor.submit(one, i) for i in range(nsim)]

        def collect() -> list[tuple[int, int, float, int]]:
            return list(wait_results(futures))  # a stop ends the wait and cancels the runs not started

    def finish() -> Outcome:
        outcomes = collect()
        kept = np.array([o[0] for o in outcomes], dtype=np.int64)
        status = [_status(code, t, inp.max_travel_rate) for _, code, t, _ in outcomes]
        prep.alarms = [alarms_from_buffer(events=ev[j], count=o[3]) for j, o in enumerate(outcomes)]
        prep.alarms_dropped = [max(o[3] - MAX_ALARMS, 0) for o in outcomes]
        signals = {name: rec[_REC.index(name)] for name in SIGNALS}
        return signals, (qrec if inp.keep_qpos else None), kept, status

    return finish
