"""One control tick, compiled: the only implementation of sensors -> compensator -> mixer -> saturation ->
anti-windup -> faults / monitor, and the loop of physics steps around it.

``numba.njit(nogil=True, cache=True)`` helpers calling ``mj_step1`` / ``mj_step2`` in the ``libmujoco``
shared library shipped inside the ``mujoco`` wheel (declared as external symbols after ``llvmlite``
loads the library, so the compiled code is cached on disk), on the ``MjModel`` / ``MjData`` C pointers
and NumPy views of their arrays (:class:`~heli_mj.sim.kernel_io.Views`). :mod:`heli_mj.sim.kernel` packs a run, starts it
(:func:`begin`: ``mj_step1``, sensors current) and flies it k steps at a time (:func:`advance`).
Per physics step ``k`` (time ``t_k = t_0 + k h``):

1. the K_v actuator's control is set to the travel rate; :func:`_gains`: thrust faults scale the rotor
   actuators' gains; :func:`_disturb`: the disturbances' torques and forces go into ``qfrc_applied`` /
   ``xfrc_applied``;
2. at control ticks (``k % every == 0``): :func:`_sense` reads the jointpos sensors, quantises, adds the
   pre-drawn noise, applies the encoder faults, then the true state; :func:`~heli_mj.sim.tick_schedule.schedule` blends a scheduled
   compensator's record at its scheduling reference (and re-solves its integrators where the blend changed, so
   the change moves no voltage); :func:`_command` gives each compensator's ``u = H z + D [r; y] + h0``
   (after the bumpless start ``z0 = Z0 [r0; y0; u0] + s0`` at ``k = 0``),
   summed per channel, with a compiled controller's two voltages (its C entry, ``Run.user``) added;
   :func:`_saturate` adds the design point's inputs, mixes ``(V_cyc, V_coll)`` to the
   rotors and clips each at the amplifier's limit (:func:`_amplifier`: an ``amplifier_limit`` fault lowers
   it); :func:`_update` advances the compensators with the *applied* inputs, a state ``i`` held where
   ``freeze[i, c]`` and the amplifier changed channel ``c``'s input (anti-windup); :func:`_monitor` raises
   the health monitor's alarms; a voltage bias is added; the rotor voltages are held until the next tick
   (:func:`_hold`);
3. :func:`_record` writes every signal of :data:`heli_mj.sim.setup.SIGNALS` for sample ``k``;
   :func:`_check` looks for divergence (a non-finite state, or ``|travel rate|`` above the limit) every
   :data:`~heli_mj.sim.setup.CHECK_EVERY` steps on the block since the last check (and at a call's last
   step), and stops the run at the first bad sample;
4. ``mj_step2`` then ``mj_step1`` advance the physics (sensors current at the new state).

The helpers read a few packed arrays through named offsets (module-level ints, compile-time constants
in numba), documented by index, name and unit in :func:`heli_mj.sim.kernel.flight`: per simulation the
float64 parameters ``par`` (``P_*``) and int64 codes ``cod`` (``A_*``); the compensators' int64 table
``cidx`` (``C_*``) and float64 matrices ``cmat`` (``M_*``); the state a flight carries from one call
to the next, float64 ``sf`` (``S_*``), int64 ``si`` (``I_*``) and the compensator states ``z``.

The record's rows (``_R_*``) are taken from :data:`heli_mj.sim.setup.SIGNALS`, where the signal list is
defined once; the disturbance and fault columns and codes from :mod:`heli_mj.sim.faults`. numba keys its
cache on this file alone, so the cache directory is named after a digest of every constant taken from
other modules and of the intrinsics' source (:mod:`heli_mj.sim.intrinsics`; :data:`CACHE_KEY`): a change of
the signal list compiles afresh, never loads a stale kernel. The base directory is next to this file (``__pycache__``) when that is writable, otherwise (a
read-only install) :data:`CACHE_DIR`, the user cache directory ``$XDG_CACHE_HOME/heli-mj/numba``; a
``NUMBA_CACHE_DIR`` the user set wins over both.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from heli_mj.plant import names
from heli_mj.sim import faults as flt
from heli_mj.sim.kernel_io import Io, choose_cache_dir
from heli_mj.sim.setup import CHECK_EVERY, SAT_TOL, SIGNALS

#: What a compensator may read, by name (kernel code = position): the three encoders as sensed, then the
#: rig's true 8-state vector (deviations from the design point; ``omega_coll`` less ``omega_coll0``).
MEASURE_NAMES = ("phi_meas", "theta_meas", "psi_meas", *names.STATES)
#: The references a compensator may follow (kernel code = position), rad.
REFERENCE_NAMES = ("roll", "pitch", "travel")
#: The channels a compensator's outputs land on (kernel code = position), V (deviations from the design point).
CHANNEL_NAMES = ("V_cyc", "V_coll")

# ----- compile-time constants taken from other modules (hashed into the cache key) --------------------------
_ROW = {name: r for r, name in enumerate(SIGNALS)}
_R_TIME, _R_PHI, _R_THETA, _R_PSI = _ROW["time"], _ROW["phi"], _ROW["theta"], _ROW["psi"]
_R_PHI_DOT, _R_THETA_DOT, _R_PSI_DOT = _ROW["phi_dot"], _ROW["theta_dot"], _ROW["psi_dot"]
_R_OMEGA_CYC, _R_OMEGA_COLL = _ROW["omega_cyc"], _ROW["omega_coll"]
_R_OMEGA_FRONT, _R_OMEGA_BACK = _ROW["omega_front"], _ROW["omega_back"]
_R_PHI_MEAS, _R_THETA_MEAS, _R_PSI_MEAS = _ROW["phi_meas"], _ROW["theta_meas"], _ROW["psi_meas"]
_R_PHI_REF, _R_THETA_REF, _R_PSI_REF = _ROW["phi_ref"], _ROW["theta_ref"], _ROW["psi_ref"]
_R_EST_PHI, _R_EST_PHI_DOT, _R_EST_OMEGA_CYC = _ROW["est_phi"], _ROW["est_phi_dot"], _ROW["est_omega_cyc"]
_R_EST_THETA, _R_EST_THETA_DOT = _ROW["est_theta"], _ROW["est_theta_dot"]
_R_EST_OMEGA_COLL = _ROW["est_omega_coll"]
_R_V_CYC, _R_V_COLL, _R_V_FRONT, _R_V_BACK = _ROW["V_cyc"], _ROW["V_coll"], _ROW["V_front"], _ROW["V_back"]
_R_THRUST_FRONT, _R_THRUST_BACK = _ROW["thrust_front"], _ROW["thrust_back"]
_R_STOP_CONTACT = _ROW["stop_contact"]
if len(_ROW) != 30:
    raise ImportError(f"the kernel records 30 signals, one row each; heli_mj.sim.setup.SIGNALS has {len(SIGNALS)}")
_F_THRUST_LOSS, _F_ROTOR_DEAD, _F_FROZEN, _F_DROPOUT, _F_BIAS, _F_LIMIT = (
    flt.FAULT_KINDS.index(k)
    for k in ("thrust_loss", "rotor_dead", "encoder_frozen", "encoder_dropout", "voltage_bias", "amplifier_limit")
)
_AL_SAT, _AL_STOP, _AL_INN, _AL_DIV = (
    flt.ALARM_KINDS.index(k) for k in ("saturation", "stop_contact", "innovation", "divergence")
)
_AX_FRONT, _AX_NONE = flt.ALARM_AXES.index("front"), flt.ALARM_AXES.index("-")
_D_KIND, _D_INDEX, _D_SHAPE, _D_K0, _D_K1 = flt.D_KIND, flt.D_INDEX, flt.D_SHAPE, flt.D_K0, flt.D_K1
_D_AMP, _D_FREQ, _D_DIR, _D_SITE = flt.D_AMP, flt.D_FREQ, flt.D_DIR, flt.D_SITE
_D_SINUSOID = flt.DISTURBANCE_SHAPES.index("sinusoid")
_FK, _FT, _FK0, _FK1, _FV = flt.F_KIND, flt.F_TARGET, flt.F_K0, flt.F_K1, flt.F_VALUE
_IMPORTED = (
    SIGNALS,
    CHECK_EVERY,
    SAT_TOL,
    flt.FAULT_KINDS,
    flt.ALARM_KINDS,
    flt.ALARM_AXES,
    flt.DISTURBANCE_SHAPES,
    (flt.D_KIND, flt.D_INDEX, flt.D_SHAPE, flt.D_K0, flt.D_K1, flt.D_AMP, flt.D_FREQ, flt.D_DIR, flt.D_SITE),
    (flt.F_KIND, flt.F_TARGET, flt.F_K0, flt.F_K1, flt.F_VALUE),
    (Path(__file__).with_name("tick_thrust.py").read_text(),),  # the thrust-curve step, likewise
    # the scheduling step and the compensator table's layout are compiled into the loop: their source is part
    # of the key (read, not imported: numba must not load before the cache decision below)
    (Path(__file__).with_name("tick_schedule.py").read_text(),),
    # the LLVM-level helpers the compiled code calls, by their source (read, not imported: numba is set up below)
    hashlib.sha256((Path(__file__).resolve().parent / "intrinsics.py").read_bytes()).hexdigest(),
)
#: Digest of every constant and helper the compiled code takes from other modules: the cache directory's name.
CACHE_KEY = hashlib.sha256(repr(_IMPORTED).encode()).hexdigest()[:16]


#: Where the compiled code is cached when the package directory is read-only (None: next to this file or
#: the user's NUMBA_CACHE_DIR); either way inside a directory named after :data:`CACHE_KEY`.
CACHE_DIR: str | None = choose_cache_dir()

# numba is imported after the cache decision above, which must precede its set-up.
import llvmlite.binding
import numba
from numba import types
from numba.core import config as numba_config

from heli_mj.sim.intrinsics import borrowed as _borrowed
from heli_mj.sim.intrinsics import call_user as _call_user


def _libmujoco() -> Path:
    """The MuJoCo shared library inside the ``mujoco`` wheel (the one the bindings use)."""
    here = Path(mujoco.__file__).resolve().parent
    found = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not found:
        raise ImportError(f"no libmujoco shared library next to {mujoco.__file__}; the kernel needs MuJoCo's C API")
    return found[0]


llvmlite.binding.load_library_permanently(str(_libmujoco()))
# The keyed cache directory applies to this module's kernel only: numba fixes a function's cache location
# when it is decorated, so the setting is restored right after the last helper.
_numba_cache_dir = numba_config.CACHE_DIR  # type: ignore[attr-defined]
_base = _numba_cache_dir or CACHE_DIR or str(Path(__file__).resolve().parent / "__pycache__")
numba_config.CACHE_DIR = str(Path(_base) / f"kernel-{CACHE_KEY}")  # type: ignore[attr-defined]
_STEP_SIG = types.void(types.voidptr, types.voidptr)
_mj_step1: Any = types.ExternalFunction("mj_step1", _STEP_SIG)
_mj_step2: Any = types.ExternalFunction("mj_step2", _STEP_SIG)
_jit = numba.njit(nogil=True, cache=True)
#: The helpers are inlined into the loop at numba's IR level: one compiled loop, as fast as one written out.
_inline = numba.njit(nogil=True, cache=True, inline="always")


# ----- packed vectors: the offsets (see flight() for each entry's name and unit) ----------------------------
# par, float64, per simulation
P_W, P_MIX, P_VMAX, P_ROTOR_GAIN, P_LOSS_GAIN = 0, 1, 2, 3, 4
P_QUANT = 5  # 5-7
P_MAX_RATE = 8
P_U_DESIGN = 9  # 9-10
P_OMEGA0 = 11  # 11-12
P_R0 = 13  # 13-15
P_U0 = 16  # 16-17
P_SAT_TICKS = 18
P_INN = 19  # 19-21
P_H, P_REARM, P_WIDEN = 22, 23, 24
from heli_mj.sim.tick_thrust import NCURVE, P_CURVE  # 25-: the thrust curves (heli_mj.sim.tick_thrust)
from heli_mj.sim.tick_thrust import thrust_control as _thrust_control

NPAR = P_CURVE + NCURVE
# cod, int64, per simulation (-1: absent)
A_SENSOR, A_QPOS, A_DOF = 0, 3, 6  # each 3: roll, pitch, travel
A_ACT, A_CTRL = 9, 11  # each 2: front, back rotor
A_LOSS = 13
A_STOP = 14  # 14-15
A_INN_TICKS = 16
NCOD = 17
# cidx, cmat: the compensator table (its layout lives with the scheduling step, heli_mj.sim.tick_schedule)
from heli_mj.sim.tick_schedule import (
    C_EST,
    C_MEAS,
    C_NPT,
    C_NR,
    C_NU,
    C_NY,
    C_NZ,
    C_OUT,
    C_REF,
    M_D,
    M_FREEZE,
    M_G,
    M_H,
    M_OFF,
    M_PHI,
    M_Z0,
)
from heli_mj.sim.tick_schedule import schedule as _schedule

# sf, float64 state
S_MEAS = 0  # 0-2
S_REF = 3  # 3-5
S_V = 6  # 6-9: V_cyc, V_coll, V_front, V_back
S_EST = 10  # 10-17
S_HELD = 18  # 18-20
S_GAIN = 21  # 21-22
S_GAIN0 = 23  # 23-24
S_T0, S_TSTOP = 25, 26
NSF = 27
# si, int64 state
I_K, I_CODE, I_KEPT, I_NEV, I_LAST = 0, 1, 2, 3, 4
I_SAT_CNT, I_SAT_CLR, I_SAT_UP = 5, 7, 9  # each 2: front, back
I_INN_CNT, I_INN_CLR, I_INN_UP = 11, 14, 17  # each 3: roll, pitch, travel
I_STOP_CLR, I_STOP_UP = 20, 22  # each 2: roll, pitch
NSI = 24

#: Why a run stopped (``si[I_CODE]``): flying, the controller's output non-finite, the state, too fast.
OK, NAN_CONTROL, NAN_STATE, FAST = 0, 1, 2, 3


# The tick's work vector (float64, per call): what one tick computes and the next step does not need.
_W_MV = 0  # 0-10: every MEASURE_NAMES signal
_W_UCMD = 11  # 11-12: the compensators' outputs summed per channel (V, deviations)
_W_UAPP = 13  # 13-14: the applied inputs per channel (V, deviations)
_W_VCMD = 15  # 15-16: the rotors' commands (V)
_W_VAPP = 17  # 17-18: the rotors' voltages applied (V)
_W_SAT = 19  # 19-20: whether the amplifier changed each channel's input (1)
_W_EST_ON = 21  # 21-23: whether roll, pitch, travel have an estimate (1)
NWK = 24

# The helpers take arrays, never the NamedTuples, and :func:`advance` hands them borrowed ones
# (:func:`_borrowed`): numba counts a reference at each attribute read of a tuple of arrays and at each
# array passed to a helper, atomic operations that in the step loop cost more than the tick's arithmetic.


@_inline
def _alarm(si: Any, ev: Any, t: float, kind: int, axis: int, value: float) -> None:
    """Record an alarm in ``ev[0]`` (if there is room) and count it in ``si``."""
    nev = si[I_NEV]
    if nev < ev.shape[1]:
        ev[0, nev, 0] = t
        ev[0, nev, 1] = kind
        ev[0, nev, 2] = axis
        ev[0, nev, 3] = value
    si[I_NEV] = nev + 1


@_inline
def _active(f: Any, j: int, k: int) -> bool:
    """Whether fault row ``j`` acts at step ``k``."""
    return f[j, _FK0] <= k < f[j, _FK1]


@_inline
def _gains(k: int, gainprm: Any, cod: Any, f: Any, sf: Any) -> None:
    """Thrust loss / dead rotor: each rotor actuator's gain (thrust per volt of activation) scaled while active."""
    for r in range(2):
        sf[S_GAIN + r] = sf[S_GAIN0 + r]
    for j in range(f.shape[0]):
        if f[j, _FK] <= _F_ROTOR_DEAD and _active(f, j, k):
            sf[S_GAIN + int(f[j, _FT])] *= 1.0 - f[j, _FV]
    for r in range(2):
        gainprm[cod[A_CTRL + r], 0] = sf[S_GAIN + r]


@_inline
def _disturb(k: int, h: float, qfrc: Any, xfrc: Any, xipos: Any, site_xpos: Any, dist: Any) -> None:
    """The disturbances at step ``k``: torques into ``qfrc_applied``, forces at sites into ``xfrc_applied``."""
    nd = dist.shape[0]
    for j in range(nd):
        ix = int(dist[j, _D_INDEX])
        if dist[j, _D_KIND] == 0:
            qfrc[ix] = 0.0
        else:
            xfrc[ix, :] = 0.0
    for j in range(nd):
        k0, k1 = dist[j, _D_K0], dist[j, _D_K1]
        if not (k0 <= k < k1):
            continue
        val = dist[j, _D_AMP]
        if dist[j, _D_SHAPE] == _D_SINUSOID:
            val = val * np.sin(2.0 * np.pi * dist[j, _D_FREQ] * (k - k0) * h)
        ix = int(dist[j, _D_INDEX])
        if dist[j, _D_KIND] == 0:
            qfrc[ix] += val
            continue
        s = int(dist[j, _D_SITE])
        fx, fy, fz = val * dist[j, _D_DIR], val * dist[j, _D_DIR + 1], val * dist[j, _D_DIR + 2]
        rx = site_xpos[s, 0] - xipos[ix, 0]
        ry = site_xpos[s, 1] - xipos[ix, 1]
        rz = site_xpos[s, 2] - xipos[ix, 2]
        xfrc[ix, 0] += fx
        xfrc[ix, 1] += fy
        xfrc[ix, 2] += fz
        xfrc[ix, 3] += ry * fz - rz * fy
        xfrc[ix, 4] += rz * fx - rx * fz
        xfrc[ix, 5] += rx * fy - ry * fx


@_inline
def _sense(
    k: int, tr: int, row: int, qpos: Any, qvel: Any, act: Any, sens: Any, par: Any, cod: Any, f: Any, sf: Any,
    noise: Any, wk: Any,
) -> None:  # fmt: skip
    """Every :data:`MEASURE_NAMES` signal into ``wk``: the encoders (quantised, noisy, faulted), the true state."""
    for j in range(3):
        a = cod[A_SENSOR + j]
        if a < 0:
            wk[_W_MV + j] = 0.0
            continue
        x = sens[a]
        q = par[P_QUANT + j]
        if q > 0:
            x = np.rint(x / q) * q
        if noise.shape[0] > 0:
            x = x + noise[tr, row, j]
        wk[_W_MV + j] = x
    if f.shape[0] > 0:
        for j in range(3):
            frozen = False
            for jf in range(f.shape[0]):
                if f[jf, _FT] == j and _active(f, jf, k):
                    if f[jf, _FK] == _F_FROZEN:
                        frozen = True
                    elif f[jf, _FK] == _F_DROPOUT:
                        wk[_W_MV + j] = 0.0
            if frozen and k > 0:  # frozen from the first step: the first reading is the one held
                wk[_W_MV + j] = sf[S_HELD + j]
            else:
                sf[S_HELD + j] = wk[_W_MV + j]
    for j in range(3):
        wk[_W_MV + 3 + j] = qpos[cod[A_QPOS + j]] if cod[A_QPOS + j] >= 0 else 0.0
        wk[_W_MV + 6 + j] = qvel[cod[A_DOF + j]] if cod[A_DOF + j] >= 0 else 0.0
    af, ab = act[cod[A_ACT]], act[cod[A_ACT + 1]]
    wk[_W_MV + 9] = par[P_W] * (af - ab) - par[P_OMEGA0]
    wk[_W_MV + 10] = par[P_W] * (af + ab) - par[P_OMEGA0 + 1]


@_inline
def _amplifier(k: int, par: Any, f: Any) -> tuple[float, float, float]:
    """The amplifier limit now (V, the lower of the rig's and an ``amplifier_limit`` fault's) and the biases (V)."""
    vlim, bias_f, bias_b = par[P_VMAX], 0.0, 0.0
    for j in range(f.shape[0]):
        if _active(f, j, k):
            if f[j, _FK] == _F_LIMIT and f[j, _FV] < vlim:
                vlim = f[j, _FV]
            elif f[j, _FK] == _F_BIAS:
                if f[j, _FT] == 0:
                    bias_f += f[j, _FV]
                else:
                    bias_b += f[j, _FV]
    return vlim, bias_f, bias_b


@_inline
def _command(k: int, tr: int, t: float, par: Any, ci: Any, cm: Any, z: Any, refs: Any, wk: Any, wv: Any, user: Any,
             us: Any, ub: Any) -> None:  # fmt: skip
    """Each compensator's ``u = H z + D [r; y] + h0`` summed per channel into ``wk`` (bumpless start at ``k = 0``), and
    a compiled controller's two voltages (``user[0] != 0``; called on the encoders and references) added to it."""
    wk[_W_UCMD] = 0.0
    wk[_W_UCMD + 1] = 0.0
    if user[0] != 0:
        ub[0:3] = wk[_W_MV : _W_MV + 3]
        ub[3:6] = refs[tr]
        ub[6] = ub[7] = np.nan  # a controller writing no output stops the run (NAN_CONTROL), never flies stale ones
        _call_user(user[0], t, ub, us)  # type: ignore[call-arg]  # numba passes typingctx
        wk[_W_UCMD] += ub[6]
        wk[_W_UCMD + 1] += ub[7]
    for c in range(ci.shape[0]):
        nz, nr, ny, nu = ci[c, C_NZ], ci[c, C_NR], ci[c, C_NY], ci[c, C_NU]
        if k == 0:  # z0 = Z0 [r0; y0; u0] at the trim's reference and input
            for j in range(nr):
                wv[c, j] = par[P_R0 + ci[c, C_REF + j]]
            for j in range(ny):
                wv[c, nr + j] = wk[_W_MV + ci[c, C_MEAS + j]]
            for j in range(nu):
                wv[c, nr + ny + j] = par[P_U0 + ci[c, C_OUT + j]]
            for r in range(nz):
                s = 0.0
                for j in range(nr + ny + nu):
                    if cm[c, M_Z0, r, j] != 0.0:
                        s += cm[c, M_Z0, r, j] * wv[c, j]
                z[c, r] = s + cm[c, M_OFF, r, 1]
        for j in range(nr):
            wv[c, j] = refs[tr, ci[c, C_REF + j]]
        for j in range(ny):
            wv[c, nr + j] = wk[_W_MV + ci[c, C_MEAS + j]]
        for o in range(nu):
            s = 0.0
            for r in range(nz):
                if cm[c, M_H, o, r] != 0.0:
                    s += cm[c, M_H, o, r] * z[c, r]
            for j in range(nr + ny):
                if cm[c, M_D, o, j] != 0.0:
                    s += cm[c, M_D, o, j] * wv[c, j]
            wk[_W_UCMD + ci[c, C_OUT + o]] += s + cm[c, M_OFF, o, 2]


@_inline
def _clip(x: float, lim: float) -> float:
    """``x`` clipped to ``[-lim, lim]`` (a NaN stays NaN)."""
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    return x


@_inline
def _saturate(par: Any, vlim: float, wk: Any) -> None:
    """Channel commands (design point added) mixed to the rotors, each clipped at ``vlim``; the applied inputs
    per channel and whether the amplifier changed them."""
    mix = par[P_MIX]
    v_cyc = par[P_U_DESIGN] + wk[_W_UCMD]
    v_coll = par[P_U_DESIGN + 1] + wk[_W_UCMD + 1]
    wk[_W_VCMD] = 0.5 * (v_coll + mix * v_cyc)
    wk[_W_VCMD + 1] = 0.5 * (v_coll - mix * v_cyc)
    wk[_W_VAPP] = _clip(wk[_W_VCMD], vlim)
    wk[_W_VAPP + 1] = _clip(wk[_W_VCMD + 1], vlim)
    v_cyc_a = (wk[_W_VAPP] - wk[_W_VAPP + 1]) / mix
    v_coll_a = wk[_W_VAPP] + wk[_W_VAPP + 1]
    wk[_W_SAT] = 1.0 if abs(v_cyc_a - v_cyc) > SAT_TOL else 0.0
    wk[_W_SAT + 1] = 1.0 if abs(v_coll_a - v_coll) > SAT_TOL else 0.0
    wk[_W_UAPP] = v_cyc_a - par[P_U_DESIGN]
    wk[_W_UAPP + 1] = v_coll_a - par[P_U_DESIGN + 1]


@_inline
def _update(ci: Any, cm: Any, z: Any, sf: Any, wk: Any, wv: Any, znew: Any) -> None:
    """The estimates before the update into ``sf``; each compensator advanced with the applied inputs.

    A state is held where its ``freeze`` entry names a channel the amplifier changed (anti-windup).
    """
    for c in range(ci.shape[0]):
        nz, nr, ny, nu = ci[c, C_NZ], ci[c, C_NR], ci[c, C_NY], ci[c, C_NU]
        for e in range(8):
            ie = ci[c, C_EST + e]
            if ie >= 0:
                sf[S_EST + e] = z[c, ie]
        for j in range(nu):
            wv[c, nr + ny + j] = wk[_W_UAPP + ci[c, C_OUT + j]]
        for r in range(nz):
            hold = False
            for o in range(nu):
                if cm[c, M_FREEZE, r, o] != 0.0 and wk[_W_SAT + ci[c, C_OUT + o]] != 0.0:
                    hold = True
            if hold:
                znew[r] = z[c, r]
                continue
            s = 0.0
            for j in range(nz):
                if cm[c, M_PHI, r, j] != 0.0:
                    s += cm[c, M_PHI, r, j] * z[c, j]
            for j in range(nr + ny + nu):
                if cm[c, M_G, r, j] != 0.0:
                    s += cm[c, M_G, r, j] * wv[c, j]
            znew[r] = s + cm[c, M_OFF, r, 0]
        for r in range(nz):
            z[c, r] = znew[r]


@_inline
def _rearm(si: Any, up: int, clr: int, cond: bool, on: bool, rearm: float) -> bool:
    """Count the ticks ``cond`` is clear; whether the alarm raises now (``on`` while down; down again once clear
    ``rearm`` ticks)."""
    si[clr] = 0 if cond else si[clr] + 1
    if on and si[up] == 0:
        si[up] = 1
        return True
    if si[clr] >= rearm:
        si[up] = 0
    return False


@_inline
def _monitor(k: int, sens: Any, par: Any, cod: Any, sf: Any, si: Any, ev: Any, wk: Any, psi_dot: float) -> None:
    """The health monitor at a tick: a rotor clipped too long, each estimated angle's innovation, the stops."""
    t = sf[S_T0] + k * par[P_H]
    rearm = par[P_REARM]
    for r in range(2):
        clipped = abs(wk[_W_VAPP + r] - wk[_W_VCMD + r]) > SAT_TOL
        si[I_SAT_CNT + r] = si[I_SAT_CNT + r] + 1 if clipped else 0
        if _rearm(si, I_SAT_UP + r, I_SAT_CLR + r, clipped, si[I_SAT_CNT + r] > par[P_SAT_TICKS], rearm):
            _alarm(si, ev, t, _AL_SAT, _AX_FRONT + r, wk[_W_VCMD + r])
    widen = par[P_WIDEN] * psi_dot * psi_dot
    for e in range(3):
        if wk[_W_EST_ON + e] != 0.0:
            inn = wk[_W_MV + e] - sf[S_EST + e]
            over = abs(inn) > par[P_INN + e] + widen
            si[I_INN_CNT + e] = si[I_INN_CNT + e] + 1 if over else 0
            if _rearm(si, I_INN_UP + e, I_INN_CLR + e, over, si[I_INN_CNT + e] >= cod[A_INN_TICKS], rearm):
                _alarm(si, ev, t, _AL_INN, e, inn)
    for r in range(2):
        a = cod[A_STOP + r]
        if a >= 0 and _rearm(si, I_STOP_UP + r, I_STOP_CLR + r, sens[a] != 0.0, sens[a] != 0.0, rearm):
            _alarm(si, ev, t, _AL_STOP, r, sens[a])


@_inline
def _hold(tr: int, free: bool, sf: Any, wk: Any, refs: Any, mix: float) -> None:
    """The tick's values the record holds until the next: applied voltages, encoders as read, references."""
    sf[S_V] = (wk[_W_VAPP] - wk[_W_VAPP + 1]) / mix
    sf[S_V + 1] = wk[_W_VAPP] + wk[_W_VAPP + 1]
    sf[S_V + 2] = wk[_W_VAPP]
    sf[S_V + 3] = wk[_W_VAPP + 1]
    sf[S_MEAS] = wk[_W_MV]
    sf[S_MEAS + 1] = wk[_W_MV + 1]
    sf[S_MEAS + 2] = wk[_W_MV + 2] if free else 0.0
    for j in range(3):
        sf[S_REF + j] = refs[tr, j]


@_inline
def _stop(sf: Any, si: Any, kept: int, code: int, t: float) -> None:
    """Mark the run stopped: ``kept`` valid samples, why (``NAN_*`` / ``FAST``), when (s)."""
    si[I_KEPT] = kept
    si[I_CODE] = code
    sf[S_TSTOP] = t


@_inline
def _record(
    k: int, col: int, row: int, qpos: Any, qvel: Any, act: Any, nefc: Any, par: Any, cod: Any, sf: Any,
    rec: Any, qrec: Any,
) -> None:  # fmt: skip
    """Every signal of :data:`~heli_mj.sim.setup.SIGNALS` for sample ``k`` into column ``col`` of ``rec``."""
    free = cod[A_QPOS + 2] >= 0
    w = par[P_W]
    af, ab = act[cod[A_ACT]], act[cod[A_ACT + 1]]
    psi_dot = qvel[cod[A_DOF + 2]] if free else 0.0
    rec[_R_TIME, row, col] = sf[S_T0] + k * par[P_H]
    rec[_R_PHI, row, col] = qpos[cod[A_QPOS]]
    rec[_R_THETA, row, col] = qpos[cod[A_QPOS + 1]]
    rec[_R_PSI, row, col] = qpos[cod[A_QPOS + 2]] if free else 0.0
    rec[_R_PHI_DOT, row, col] = qvel[cod[A_DOF]]
    rec[_R_THETA_DOT, row, col] = qvel[cod[A_DOF + 1]]
    rec[_R_PSI_DOT, row, col] = psi_dot
    rec[_R_OMEGA_CYC, row, col] = w * (af - ab)
    rec[_R_OMEGA_COLL, row, col] = w * (af + ab)
    rec[_R_OMEGA_FRONT, row, col] = w * af
    rec[_R_OMEGA_BACK, row, col] = w * ab
    rec[_R_PHI_MEAS, row, col] = sf[S_MEAS]
    rec[_R_THETA_MEAS, row, col] = sf[S_MEAS + 1]
    rec[_R_PSI_MEAS, row, col] = sf[S_MEAS + 2]
    rec[_R_PHI_REF, row, col] = sf[S_REF]
    rec[_R_THETA_REF, row, col] = sf[S_REF + 1]
    rec[_R_PSI_REF, row, col] = sf[S_REF + 2]
    rec[_R_EST_PHI, row, col] = sf[S_EST]
    rec[_R_EST_PHI_DOT, row, col] = sf[S_EST + 3]
    rec[_R_EST_OMEGA_CYC, row, col] = sf[S_EST + 6] + par[P_OMEGA0]
    rec[_R_EST_THETA, row, col] = sf[S_EST + 1]
    rec[_R_EST_THETA_DOT, row, col] = sf[S_EST + 4]
    rec[_R_EST_OMEGA_COLL, row, col] = sf[S_EST + 7] + par[P_OMEGA0 + 1]
    rec[_R_V_CYC, row, col] = sf[S_V]
    rec[_R_V_COLL, row, col] = sf[S_V + 1]
    rec[_R_V_FRONT, row, col] = sf[S_V + 2]
    rec[_R_V_BACK, row, col] = sf[S_V + 3]
    rec[_R_THRUST_FRONT, row, col] = sf[S_GAIN] * af + par[P_LOSS_GAIN] * psi_dot
    rec[_R_THRUST_BACK, row, col] = sf[S_GAIN + 1] * ab
    rec[_R_STOP_CONTACT, row, col] = 1.0 if nefc[0] > 0 else 0.0
    if qrec.shape[1] > 0:
        for j in range(qpos.shape[0]):
            qrec[row, col, j] = qpos[j]


@_inline
def _check(k: int, check: bool, qpos: Any, qvel: Any, act: Any, par: Any, cod: Any, sf: Any, si: Any, blk: Any) -> None:
    """Divergence of sample ``k`` noted in the block; at a check the block's first bad sample stops the run."""
    finite = True
    for j in range(qpos.shape[0]):
        finite = finite and np.isfinite(qpos[j])
    for j in range(qvel.shape[0]):
        finite = finite and np.isfinite(qvel[j])
    for j in range(act.shape[0]):
        finite = finite and np.isfinite(act[j])
    last = si[I_LAST]
    b = k - last - 1
    blk[b, 0] = 0.0 if finite else 1.0
    blk[b, 1] = 1.0 if cod[A_QPOS + 2] >= 0 and abs(qvel[cod[A_DOF + 2]]) > par[P_MAX_RATE] else 0.0
    blk[b, 2] = sf[S_T0] + k * par[P_H]
    if not check:
        return
    si[I_LAST] = k
    if si[I_CODE] != OK:
        return
    for j in range(b + 1):
        if blk[j, 0] != 0.0:
            _stop(sf, si, last + 1 + j, NAN_STATE, blk[j, 2])
            return
        if blk[j, 1] != 0.0:
            _stop(sf, si, last + 2 + j, FAST, blk[j, 2])
            return


@_jit
def begin(m: int, d: int, v: Any, ru: Any, st: Any) -> None:
    """A flight's start: ``mj_step1`` (sensors current), the start time, the rotor gains, no estimate yet."""
    _mj_step1(m, d)
    sf = st.sf
    sf[:] = 0.0
    st.si[:] = 0
    st.si[I_LAST] = -1
    sf[S_T0] = v.time[0]
    for r in range(2):
        sf[S_GAIN0 + r] = v.gainprm[ru.cod[A_CTRL + r], 0]
        sf[S_GAIN + r] = ru.par[P_ROTOR_GAIN]
    for e in range(8):
        sf[S_EST + e] = np.nan


@_jit
def advance(m: int, d: int, v: Any, ru: Any, st: Any, io: Any, row: int, every: int, last: int, k1: int) -> int:
    """Fly steps ``si[I_K]`` to ``k1 - 1`` (or to the stop); the physics stepped after each but step ``last``.

    Tick ``t`` reads row ``t - first`` of ``io.refs`` and ``io.noise`` (``first``: the first tick at or after
    the window's first step ``k0``); sample ``k`` is column ``k - k0`` of ``io.rec`` and ``io.qrec``
    (recorded where ``io.rec`` has columns); ``row`` is the run's row in them. Returns the steps flown.
    """
    qpos, qvel, act, ctrl, sens = (
        _borrowed(v.qpos),
        _borrowed(v.qvel),
        _borrowed(v.act),
        _borrowed(v.ctrl),
        _borrowed(v.sens),
    )
    nefc, qfrc, xfrc, xipos = _borrowed(v.nefc), _borrowed(v.qfrc), _borrowed(v.xfrc), _borrowed(v.xipos)
    site_xpos, gainprm = _borrowed(v.site_xpos), _borrowed(v.gainprm)
    par, cod, ci, cs, cg, dist, f = (
        _borrowed(ru.par),
        _borrowed(ru.cod),
        _borrowed(ru.cidx),
        _borrowed(ru.cmat),
        _borrowed(ru.cgrid),
        _borrowed(ru.dist),
        _borrowed(ru.flt),
    )
    z, sf, si, ev = _borrowed(st.z), _borrowed(st.sf), _borrowed(st.si), _borrowed(st.ev)
    cm, sv = _borrowed(st.cm), _borrowed(st.sv)
    wk, wv, znew, blk = _borrowed(st.wk), _borrowed(st.wv), _borrowed(st.znew), _borrowed(st.blk)
    user, us, ub = _borrowed(ru.user), _borrowed(st.us), _borrowed(st.ub)
    refs, noise, rec, qrec = _borrowed(io.refs), _borrowed(io.noise), _borrowed(io.rec), _borrowed(io.qrec)
    k0 = si[I_K]
    if si[I_CODE] != OK or k1 <= k0:
        return 0
    first = (k0 + every - 1) // every
    wk[:] = 0.0
    for c in range(ci.shape[0]):
        for e in range(3):
            if ci[c, C_EST + e] >= 0:
                wk[_W_EST_ON + e] = 1.0
    scheduled = False
    for c in range(ci.shape[0]):
        if ci[c, C_NPT] > 1:
            scheduled = True
    has_gain = False
    for j in range(f.shape[0]):
        if f[j, _FK] <= _F_ROTOR_DEAD:
            has_gain = True
    keep = rec.shape[2] > 0
    free = cod[A_QPOS + 2] >= 0
    k = k0
    for k in range(k0, k1):
        if cod[A_LOSS] >= 0:
            ctrl[cod[A_LOSS]] = qvel[cod[A_DOF + 2]]
        if has_gain:
            _gains(k, gainprm, cod, f, sf)
        if dist.shape[0] > 0:
            _disturb(k, par[P_H], qfrc, xfrc, xipos, site_xpos, dist)
        if k % every == 0:  # the control tick
            tr = k // every - first
            _sense(k, tr, row, qpos, qvel, act, sens, par, cod, f, sf, noise, wk)
            vlim, bias_f, bias_b = _amplifier(k, par, f)
            if scheduled:
                _schedule(k, tr, ci, cs, cg, cm, sv, z, refs, wk, wv, _W_MV)
            _command(k, tr, sf[S_T0] + k * par[P_H], par, ci, cm, z, refs, wk, wv, user, us, ub)
            _saturate(par, vlim, wk)
            _update(ci, cm, z, sf, wk, wv, znew)
            _monitor(k, sens, par, cod, sf, si, ev, wk, qvel[cod[A_DOF + 2]] if free else 0.0)
            if (bias_f != 0.0 or bias_b != 0.0) and np.isfinite(wk[_W_VAPP]) and np.isfinite(wk[_W_VAPP + 1]):
                wk[_W_VAPP] = _clip(wk[_W_VAPP] + bias_f, vlim)  # an amplifier offset the controller does not know
                wk[_W_VAPP + 1] = _clip(wk[_W_VAPP + 1] + bias_b, vlim)
            ctrl[cod[A_CTRL]] = _thrust_control(par, 0, wk[_W_VAPP])
            ctrl[cod[A_CTRL + 1]] = _thrust_control(par, 1, wk[_W_VAPP + 1])
            _hold(tr, free, sf, wk, refs, par[P_MIX])
            if si[I_CODE] == OK and not (np.isfinite(wk[_W_VAPP]) and np.isfinite(wk[_W_VAPP + 1])):
                _stop(sf, si, k, NAN_CONTROL, sf[S_T0] + k * par[P_H])  # MuJoCo would zero it: stop instead
        if keep:
            _record(k, k - k0, row, qpos, qvel, act, nefc, par, cod, sf, rec, qrec)
        _check(k, k % CHECK_EVERY == 0 or k == last or k == k1 - 1, qpos, qvel, act, par, cod, sf, si, blk)
        if si[I_CODE] != OK:
            break
        if k != last:
            _mj_step2(m, d)
            _mj_step1(m, d)
    if has_gain:
        for r in range(2):
            gainprm[cod[A_CTRL + r], 0] = sf[S_GAIN0 + r]
    si[I_K] = k + 1
    if si[I_CODE] != OK:
        _alarm(si, ev, sf[S_TSTOP], _AL_DIV, _AX_NONE, float(si[I_CODE]))
        if keep:  # samples after the stop are not part of the run
            for c in range(max(si[I_KEPT] - k0, 0), rec.shape[2]):
                for r in range(rec.shape[0]):
                    rec[r, row, c] = np.nan
                if qrec.shape[1] > 0:
                    qrec[row, c, :] = np.nan
    return k + 1 - k0


@_jit
def measure(v: Any, ru: Any, st: Any, noise: Any, tr: int, row: int, out: Any) -> None:
    """What the flight's next tick will read (:func:`_sense`: :data:`MEASURE_NAMES`) into ``out``, with noise row
    ``tr`` (its row ``row``), not advancing: the tick then reads the same (a function of the state and noise)."""
    sf, si, wk = _borrowed(st.sf), _borrowed(st.si), _borrowed(st.wk)
    _sense(si[I_K], tr, row, v.qpos, v.qvel, v.act, v.sens, ru.par, ru.cod, ru.flt, sf, noise, wk)
    for j in range(len(MEASURE_NAMES)):
        out[j] = wk[_W_MV + j]


@_jit
def advance_many(
    fleet: Any, u: Any, go: Any, refs: Any, ticks: Any, noise: Any, rec: Any, qrec: Any, i0: int, i1: int, out: Any,
    meas: Any,
) -> None:  # fmt: skip
    """Flights ``i0`` to ``i1 - 1`` of ``fleet`` (typed list of ``(m, d, views, run, state, every)``, no compensator)
    where ``go[i]``: each holds ``u[i]`` (``V_cyc``, ``V_coll``, V) in its design-point slot (what
    :func:`heli_mj.sim.kernel.hold_command` sets), flies one control period open-ended on row ``i`` of ``noise``
    (row 0), ``rec``, ``qrec``, following ``refs[ticks[i]]`` (the last row beyond), counts it in ``ticks[i]`` if
    whole, and senses its next tick into ``meas[i]`` (noise row 1). ``out[i]``: steps flown, stop code, alarms.
    Releases the GIL: threads may fly disjoint ranges at once, on models of their own (a thrust fault writes it)."""
    last = refs.shape[0] - 1
    for i in range(i0, i1):
        if not go[i]:
            continue
        m, d, v, ru, st, every = fleet[i]
        ru.par[P_U_DESIGN] = u[i, 0]
        ru.par[P_U_DESIGN + 1] = u[i, 1]
        t = min(ticks[i], last)
        io = Io(refs[t : t + 1], noise, rec, qrec)
        flown = advance(m, d, v, ru, st, io, i, every, -1, st.si[I_K] + every)
        out[i, 0] = flown
        out[i, 1] = st.si[I_CODE]
        out[i, 2] = st.si[I_NEV]
        if flown == every:
            ticks[i] += 1
        measure(v, ru, st, noise, 1, i, meas[i])


numba_config.CACHE_DIR = _numba_cache_dir  # type: ignore[attr-defined]
