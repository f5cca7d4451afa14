"""A minimum-time travel manoeuvre within the rig's limits: the rig's bound, and the reference that flies it.

**The limits** (:class:`Limits`, given by the caller: :func:`heli_mj.sim.plans.planned` takes them from the
scenario's step and the run's specs): roll ``|phi| <= phi_max`` (inside the ±32° stops with room for what the
linear plan does not see), the design voltages ``|V_cyc|``, ``|V_coll - V_coll0| <= V_max`` (the report's
5 V, or the scenario's tighter spec), pitch held within :data:`PITCH_HOLD_DEG` of its reference, and travel
kept inside the settling band (2 %) once it is there, with no overshoot beyond it. The planner sits below the simulator: it imports
nothing of :mod:`heli_mj.sim`.

**The bound** (:func:`minimum_time_bound`): the least time any cyclic voltage within the limits can
take the rig's linearisation at the operating pitch (:func:`heli_mj.linear.linearize.linearize`) from
rest into the band of a travel step ``Delta`` and keep it there, roll within ``phi_max``: the
time-optimal control problem

.. math:: \\min T \\;:\\; \\dot x = A x + B V_{cyc},\\; |V_{cyc}| \\le V_{max},\\; |\\phi| \\le \\phi_{max},\\;
          |\\psi(t) - \\Delta| \\le 0.02 |\\Delta|\\ (t \\ge T)

solved exactly for inputs held over :data:`BOUND_DT` (a linear programme per horizon, bisection on
the horizon, :mod:`heli_mj.plan.lp`; "kept there" is the band held for :data:`HOLD_S` ending at rest).
The plant's roll→travel push is the rig's at the roll limit (:func:`held_push`: the rig held still at
``phi_max``, its collective holding pitch up, pushes harder per radian than the tangent at level, by 7.2 %
at 22 deg on the report's rig, and the more the larger ``|phi|``), so within the limit the model's push
``a phi`` is no less than the rig's held at that roll. It is a bound in that sense, not an estimate: the
plan's further limits (no overshoot, pitch, a controller in the loop) only add time; what the held rig
does not show (the rates' own coupling in flight) it leaves out.

**The plan** (:func:`plan_travel`): the travel reference, piecewise linear with knots every
:data:`PLAN_DT`, that brings the closed loop the compensator record flies (:mod:`heli_mj.plan.loop`, on
the same linearisation) into the band soonest within every limit above, found the same way (a
linear programme per horizon, bisection); among the references that do it in that time, the one of
least total variation of its slope. The compensator is the scenario's own (any controller with a
travel reference), so tracking is the existing design's: the plan is what it is fed, a reference
shaped so that the loop's roll stays within ``phi_max`` while it pushes travel at the limit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from controllers.discrete import zoh
from heli_mj.errors import InputError
from heli_mj.linear.linearize import linearize
from heli_mj.plan.loop import OUTPUTS, SampledLoop, sampled_loop
from heli_mj.plan.lp import Infeasible, Trajectory, minimum_intervals
from heli_mj.plant.params import Params
from heli_mj.plant.trim import TrimError, hover_trim

__all__ = [
    "BOUND_DT",
    "HOLD_S",
    "PITCH_HOLD_DEG",
    "PLAN_DT",
    "Limits",
    "TravelPlan",
    "held_push",
    "minimum_time_bound",
    "plan_travel",
]

#: The largest pitch deviation a plan allows, deg (the envelope's "pitch held within 1°").
PITCH_HOLD_DEG = 1.0
#: The bound's input interval, s.
BOUND_DT = 0.05
#: The plan's knot interval, s (a multiple of the control period).
PLAN_DT = 0.05
#: How long the band is held after the settling time, s: the bound's (its input free all along) and the plan's
#: (its reference held at the step: the loop's own response).
HOLD_S = 15.0
PLAN_HOLD_S = 10.0
#: The plan's band as a fraction of the settling band: the room it leaves for what the linear loop misses.
PLAN_BAND_FRACTION = 0.5
#: The plan's voltage limit as a fraction of the design limit: room for what the linear loop misses (on the
#: rig, roll's sin, the pitch coupling and the K_v loss move the voltages a little off the plan's).
PLAN_VOLTAGE_FRACTION = 0.95
#: Rounds of tightening the knots' limits until every tick of the plan is within its limits.
TIGHTEN_ROUNDS = 6
#: The first round's margin beyond the excess, relative (doubled each round: 0.2 % ... 6.4 %).
TIGHTEN_MARGIN = 0.002
#: How far past a limit a tick may be, relative: the programmes' own feasibility tolerance (HiGHS's 1e-7).
TICK_TOLERANCE = 1e-6
#: The longest manoeuvre searched, s.
MAX_PLAN_S = 60.0


@dataclass(frozen=True)
class Limits:
    """A plan's limits: roll (rad), the design voltage (V), the settling band (fraction), the pitch hold (rad)."""

    roll: float
    voltage: float
    band: float
    pitch: float = math.radians(PITCH_HOLD_DEG)


@dataclass(frozen=True)
class TravelPlan:
    """A planned travel step: the reference's fraction of the step at knots ``k dt`` and what the plan predicts.

    Attributes
    ----------
    dt
        The knot interval, s.
    fraction
        The reference at each knot as a fraction of the step, from 0 to 1 (then held at 1).
    settling_s
        When the linear closed loop enters the 2 % band for good, s after the step's start.
    bound_s
        The rig's minimum-time bound for the same step and limits, s (:func:`minimum_time_bound`).
    peak_roll
        The largest ``|phi|`` of the linear closed loop, rad.
    peak_voltage
        The largest ``|V_cyc|``, ``|V_coll - V_coll0|`` of the linear closed loop, V.
    """

    dt: float
    fraction: tuple[float, ...]
    settling_s: float
    bound_s: float
    peak_roll: float
    peak_voltage: float


@functools.lru_cache(maxsize=32)
def _plant(
    params: Params, pitch: float, roll_limit: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[str, ...]]:
    """The plan's plant at ``pitch``: the rig's linearisation, its roll-to-travel push taken at the roll limit.

    ``A[psi_dot, phi]`` is the tangent at level roll; the rig held at roll ``phi`` (pitch and roll still, its
    rotors trimmed there: :func:`heli_mj.plant.trim.hover_trim`) pushes travel harder than ``A[psi_dot, phi] phi``
    (the collective that holds pitch up against the roll's lost lift also pushes sideways; on the report's rig
    2 % more at 5 deg, 7.2 % at 22 deg, at level pitch), and a planned manoeuvre spends most of its time at the
    limit. So the entry is the secant ``psi''(phi_max) / phi_max`` of the rig so held (:func:`held_push`): the
    push the loop meets at the limit, and, the ratio growing with ``|phi|``, no less than the rig's anywhere
    inside it (what keeps the bound a bound).
    """
    ss = linearize(params=params, travel="free", pitch=pitch).model.ss()
    a = np.array(ss.A, dtype=np.float64)
    states = tuple(ss.state_labels)
    a[states.index("psi_dot"), states.index("phi")] = held_push(params=params, pitch=pitch, roll=roll_limit)
    return a, np.asarray(ss.B, dtype=np.float64), states


@functools.lru_cache(maxsize=32)
def held_push(*, params: Params, pitch: float, roll: float) -> float:
    """``psi'' / phi`` of the rig held still at ``pitch``, ``roll`` (rad), 1/s^2: its travel push per radian of roll.

    Raises
    ------
    InputError
        ``roll`` zero or not finite (the push is per radian of roll), or no trim there (the rotors cannot hold
        that attitude within the amplifier's limit).
    """
    if not (math.isfinite(roll) and roll != 0.0):
        raise InputError(f"roll={roll!r} is not valid; valid: a finite non-zero roll, rad (the push is per radian)")
    try:
        trim = hover_trim(pitch=pitch, roll=roll, params=params)
    except TrimError as exc:
        raise InputError(
            f"no trim at pitch {math.degrees(pitch):g} deg, roll {math.degrees(roll):g} deg for the plan: {exc}"
        ) from exc
    return trim.travel_qacc / roll


def _check(size: float, limits: Limits) -> None:
    if not (math.isfinite(size) and size != 0.0):
        raise InputError(f"size={size!r} must be a finite non-zero travel step, rad")
    if not (0.0 < limits.roll < Params().roll_max):
        raise InputError(
            f"roll limit {math.degrees(limits.roll):g} deg is not valid; valid: above 0 and below the "
            f"{math.degrees(Params().roll_max):g} deg stops"
        )
    if not limits.voltage > 0.0:
        raise InputError(f"voltage limit {limits.voltage!r} V must be positive")


@functools.lru_cache(maxsize=64)
def minimum_time_bound(*, params: Params, pitch: float, size: float, limits: Limits) -> float:
    """The rig's minimum time into the settling band of a travel step ``size`` (rad) at ``pitch`` (rad), s.

    See the module's docstring for the problem; inputs held over :data:`BOUND_DT`, exact to one interval.
    ``V_coll`` stays at its trim: on the linearisation it moves pitch only.

    Raises
    ------
    InputError
        Bad size or limits, or no manoeuvre within them in :data:`MAX_PLAN_S` (the message names the limits).
    """
    _check(size, limits)
    a, b, states = _plant(params, pitch, limits.roll)
    ad, bd = zoh(a=a, b=b[:, [0]], period=BOUND_DT)  # input 0: V_cyc
    i_phi, i_psi = states.index("phi"), states.index("psi")
    eye = np.eye(a.shape[0])
    hold = round(HOLD_S / BOUND_DT)
    band = limits.band * abs(size)
    # the search starts at the bang-bang time of travel pushed at the roll limit: 2 sqrt(d / (a phi_max))
    push = abs(a[states.index("psi_dot"), i_phi]) * limits.roll
    guess = math.ceil(2.0 * math.sqrt(abs(size) * (1.0 - limits.band) / push) / BOUND_DT) if push > 0 else 1

    def build(n: int) -> Trajectory:
        prog = Trajectory(
            ad=ad, bd=bd, n=n + hold, horizon=n + hold, u_lo=(-limits.voltage,), u_hi=(limits.voltage,), soft_cost=1.0
        )
        prog.box(c=eye[i_phi], samples=np.arange(n + hold + 1), lo=-limits.roll, hi=limits.roll)
        prog.box(c=eye[i_psi], samples=np.arange(n, n + hold + 1), lo=size - band, hi=size + band, soft=True)
        return prog

    try:
        return minimum_intervals(build=build, n_max=round(MAX_PLAN_S / BOUND_DT), guess=guess).n * BOUND_DT
    except Infeasible:
        raise InputError(
            f"no travel manoeuvre of {math.degrees(size):g} deg within roll {math.degrees(limits.roll):g} deg and "
            f"{limits.voltage:g} V in {MAX_PLAN_S:g} s"
        ) from None


def _knot_map(loop: SampledLoop, every: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The loop from knot to knot of a piecewise-linear travel reference: state ``q = [s; r]``, input the slope.

    Over ``every`` ticks of length ``h`` the reference is ``r_k + w j h`` at tick ``j``, so
    ``s_{k+1} = F^m s_k + P r_k + Q w`` with ``P = sum_j F^{m-1-j} E``, ``Q = sum_j F^{m-1-j} E j h``
    and ``r_{k+1} = r_k + m h w``. Returns the map ``(aq, bq)`` and the output rows ``c`` (:data:`OUTPUTS`).
    """
    j_ref = loop.references.index("travel")
    e, h = loop.E[:, j_ref], loop.period
    ns = loop.F.shape[0]
    P, Q = np.zeros(ns), np.zeros(ns)
    for tick in range(every):
        P, Q = loop.F @ P + e, loop.F @ Q + e * (tick * h)
    aq = np.zeros((ns + 1, ns + 1))
    aq[:ns, :ns] = np.linalg.matrix_power(loop.F, every)
    aq[:ns, ns] = P
    aq[ns, ns] = 1.0
    bq = np.concatenate([Q, [every * h]])[:, None]
    c = np.hstack([loop.M, loop.N[:, [j_ref]]])
    return aq, bq, c


def _per_tick(loop: SampledLoop, r: NDArray[np.float64]) -> NDArray[np.float64]:
    """The loop's outputs (:data:`OUTPUTS`) at every tick for the travel reference ``r`` (one value a tick)."""
    j_ref = loop.references.index("travel")
    e, n_col = loop.E[:, j_ref], loop.N[:, j_ref]
    s = np.zeros(loop.F.shape[0])
    out = np.zeros((r.size, len(OUTPUTS)))
    for k, rk in enumerate(r):
        out[k] = loop.M @ s + n_col * rk
        s = loop.F @ s + e * rk
    return out


def plan_travel(*, record: Compensator, params: Params, pitch: float, size: float, limits: Limits) -> TravelPlan:
    """The minimum-time travel reference for ``record`` flying a step of ``size`` rad at ``pitch`` rad.

    Parameters
    ----------
    record
        The compensator the run flies (its references must include ``travel``).
    params
        The parameters the design is made for (the plan's linearisation).
    pitch
        The operating pitch (the scenario's initial pitch), rad.
    size
        The travel step, rad.
    limits
        The plan's limits.

    Raises
    ------
    InputError
        A record without a travel reference, bad limits, or no plan within the limits in :data:`MAX_PLAN_S`.
    """
    _check(size, limits)
    if "travel" not in record.references:
        raise InputError(
            f"a planned travel step needs a controller that follows a travel reference; this one follows "
            f"{', '.join(record.references)}"
        )
    every = round(PLAN_DT / record.period)
    if every < 1 or abs(every * record.period - PLAN_DT) > 1e-9:
        raise InputError(f"control period {record.period:g} s does not divide the plan's knot interval {PLAN_DT:g} s")
    a, b, states = _plant(params, pitch, limits.roll)
    loop = sampled_loop(record=record, a=a, b=b, states=states)
    aq, bq, c = _knot_map(loop, every)
    col = {name: c[i] for i, name in enumerate(OUTPUTS)}
    r_row = np.zeros(aq.shape[0])
    r_row[-1] = 1.0
    hold = round(PLAN_HOLD_S / PLAN_DT)
    band = PLAN_BAND_FRACTION * limits.band * abs(size)
    far, near = size + math.copysign(band, size), size - math.copysign(band, size)

    knot_limits = {"phi": limits.roll, "V": PLAN_VOLTAGE_FRACTION * limits.voltage}

    def build(n: int) -> Trajectory:
        # the slope as w+ - w- (both >= 0) over n intervals, then held (the reference at the step); the cost
        # sum(w+ + w-), tiny beside the slack's: of the references that work, one of least total variation
        prog = Trajectory(
            ad=aq,
            bd=np.hstack([bq, -bq]),
            n=n,
            horizon=n + hold,
            u_lo=(0.0, 0.0),
            u_hi=(None, None),
            u_cost=(1e-6, 1e-6),
            soft_cost=1.0,
        )
        every_sample, settled = np.arange(n + hold + 1), np.arange(n, n + hold + 1)
        prog.equal(c=r_row, sample=n, value=np.array([size]))  # the reference ends at the step
        prog.box(c=col["phi"], samples=every_sample, lo=-knot_limits["phi"], hi=knot_limits["phi"], soft=True)
        prog.box(c=col["theta"], samples=every_sample, lo=-limits.pitch, hi=limits.pitch, soft=True, lazy=True)
        v_max = knot_limits["V"]
        prog.box(c=col["V_cyc"], samples=every_sample, lo=-v_max, hi=v_max, soft=True)
        prog.box(c=col["V_coll"], samples=every_sample, lo=-v_max, hi=v_max, soft=True, lazy=True)
        beyond = (None, far) if size > 0 else (far, None)  # no overshoot beyond the band
        prog.box(c=col["psi"], samples=every_sample, lo=beyond[0], hi=beyond[1], soft=True)
        prog.box(c=col["psi"], samples=settled, lo=min(near, far), hi=max(near, far), soft=True)
        return prog

    bound = minimum_time_bound(params=params, pitch=pitch, size=size, limits=limits)
    guess = round(bound / PLAN_DT)
    # The programme sees the loop at the knots; between them the voltage (and a little the roll) moves on.
    # So: plan, fly the plan tick by tick, and where it passes a limit between knots, tighten that limit at
    # the knots by the excess and plan again (a few rounds), until every tick is within every limit.
    targets = {"phi": limits.roll, "V": PLAN_VOLTAGE_FRACTION * limits.voltage}
    for round_ in range(TIGHTEN_ROUNDS):
        try:
            found = minimum_intervals(build=build, n_max=round(MAX_PLAN_S / PLAN_DT), guess=guess)
        except Infeasible:
            raise InputError(
                f"no plan for a travel step of {math.degrees(size):g} deg at pitch {math.degrees(pitch):g} deg "
                f"within roll {math.degrees(limits.roll):g} deg, {limits.voltage:g} V in {MAX_PLAN_S:g} s"
            ) from None
        q = found.programme.states(found.x)
        frac = q[: found.n + 1, -1] / size
        frac[-1] = 1.0
        t = np.arange((found.n + hold) * every + 1) * record.period
        y = _per_tick(loop, size * np.interp(t, np.arange(frac.size) * PLAN_DT, frac))
        peaks = {"phi": float(np.max(np.abs(y[:, 0]))), "V": float(np.max(np.abs(y[:, 3:])))}
        over = {k: peaks[k] / targets[k] for k in targets if peaks[k] > targets[k] * (1.0 + TICK_TOLERANCE)}
        if not over:
            break
        for k, ratio in over.items():
            # the excess, and a little more, doubling each round: one round seldom clears it, and where the new
            # plan moves its peak between other knots the excess comes back smaller than the margin at most once
            knot_limits[k] /= ratio * (1.0 + TIGHTEN_MARGIN * 2.0**round_)
        guess = found.n
    else:
        raise RuntimeError(f"the plan still passes its limits between knots after {TIGHTEN_ROUNDS} rounds: {over}")
    return TravelPlan(
        dt=PLAN_DT,
        fraction=tuple(float(f) for f in frac),
        settling_s=found.n * PLAN_DT,
        bound_s=bound,
        peak_roll=peaks["phi"],
        peak_voltage=peaks["V"],
    )
