"""Planned travel manoeuvres (heli_mj.plan): the programmes' minimum time, every limit a plan was given, the schema.

The plan is checked on a loop it was not computed on: the compensator record stepped through its own
``output``/``update`` (the arithmetic the kernel's oracle uses) on the rig's linearisation held over
each control period, at every tick, not only at the plan's knots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.discrete import zoh
from controllers.tuning import load_tuning
from heli_mj.errors import InputError, ScenarioError
from heli_mj.plan.lp import Trajectory, minimum_intervals
from heli_mj.plan.travel import (
    PITCH_HOLD_DEG,
    PLAN_VOLTAGE_FRACTION,
    TICK_TOLERANCE,
    Limits,
    _plant,
    minimum_time_bound,
    plan_travel,
)
from heli_mj.plant.params import Params
from heli_mj.sim.metrics import SETTLING_BAND
from heli_mj.sim.scenario import DEFAULT_SPECS, Step, load_scenario, parse_scenario
from heli_mj.sim.setup import design_controllers

V_MAX = DEFAULT_SPECS["max_abs_V_cyc_V"]


def test_minimum_time_of_a_double_integrator_is_the_bang_bang_time():
    """x'' = u, |u| <= 1, from rest to x = 1 at rest: 2 s (bang-bang), 40 intervals of 0.05 s exactly."""
    dt = 0.05
    ad, bd = zoh(a=np.array([[0.0, 1.0], [0.0, 0.0]]), b=np.array([[0.0], [1.0]]), period=dt)

    def build(n: int) -> Trajectory:
        prog = Trajectory(ad=ad, bd=bd, n=n, horizon=n, u_lo=(-1.0,), u_hi=(1.0,), soft_cost=1.0)
        prog.box(c=np.array([1.0, 0.0]), samples=np.array([n]), lo=1.0, hi=1.0, soft=True)
        prog.box(c=np.array([0.0, 1.0]), samples=np.array([n]), lo=0.0, hi=0.0, soft=True)
        return prog

    for guess in (5, 40, 90):  # from below, at, from above
        found = minimum_intervals(build=build, n_max=200, guess=guess)
        assert found.n == 40
        u = found.programme.inputs(found.x)[:, 0]
        assert np.allclose(u[:20], 1.0, atol=1e-6)
        assert np.allclose(u[20:], -1.0, atol=1e-6)


def _fly_linear(*, record, a, b, states, r_travel):
    """The record on the linear plant (held over its period), tick by tick: phi, theta, psi (rad), V_cyc, V_coll (V)."""
    ad, bd = zoh(a=a, b=b, period=record.period)
    x = np.zeros(a.shape[0])
    z = np.zeros(record.Phi.shape[0])
    refs = list(record.references)
    out = np.zeros((r_travel.size, 5))
    for k, rt in enumerate(r_travel):
        r = np.zeros(len(refs))
        r[refs.index("travel")] = rt
        y = np.array([x[states.index(m.removesuffix("_meas"))] for m in record.measures])
        u = np.atleast_1d(record.output(z=z, r=r, y=y))
        v = np.zeros(2)
        for c, name in enumerate(record.outputs):
            v[("V_cyc", "V_coll").index(name)] = u[c]
        out[k] = [x[states.index("phi")], x[states.index("theta")], x[states.index("psi")], v[0], v[1]]
        z = record.update(z=z, r=r, y=y, u_applied=u, saturated=np.zeros(len(u), dtype=bool))
        x = ad @ x + bd @ v
    return out


def test_a_plan_respects_every_limit_it_was_given():
    """45 deg at level, roll within 15 deg: every limit holds at every tick of the loop the kernel flies."""
    p = Params()
    record = design_controllers(controller="travel-dofb", tuning=load_tuning("table3"), params=p)["travel"].discretise(
        period=0.001
    )
    limits = Limits(roll=math.radians(15.0), voltage=V_MAX, band=SETTLING_BAND)
    size = math.radians(45.0)
    plan = plan_travel(record=record, params=p, pitch=0.0, size=size, limits=limits)
    assert plan.fraction[0] == 0.0
    assert plan.fraction[-1] == 1.0
    a, b, states = _plant(p, 0.0, limits.roll)
    t = np.arange(0.0, plan.settling_s + 10.0, record.period)
    knots = np.arange(len(plan.fraction)) * plan.dt
    y = _fly_linear(record=record, a=a, b=b, states=states, r_travel=size * np.interp(t, knots, plan.fraction))
    phi, theta, psi, v = y[:, 0], y[:, 1], y[:, 2], y[:, 3:]
    # at every tick, between the plan's knots too (to the programmes' feasibility tolerance, TICK_TOLERANCE)
    assert np.max(np.abs(phi)) <= limits.roll * (1 + TICK_TOLERANCE)
    assert np.max(np.abs(v)) <= PLAN_VOLTAGE_FRACTION * DEFAULT_SPECS["max_abs_V_cyc_V"] * (1 + TICK_TOLERANCE)
    assert np.max(np.abs(theta)) <= math.radians(PITCH_HOLD_DEG)
    band = SETTLING_BAND * size
    assert np.max(psi) <= size + band  # no overshoot beyond the band
    settled = t >= plan.settling_s - 1e-9
    assert np.all(np.abs(psi[settled] - size) <= band)  # in the band from the plan's settling time on
    assert not np.all(np.abs(psi[t >= plan.settling_s - 0.5] - size) <= band)  # and not much earlier
    assert plan.bound_s <= plan.settling_s  # the rig's bound is a lower bound
    assert plan.peak_roll == pytest.approx(np.max(np.abs(phi)), abs=1e-9)  # what the plan reports is what flies


def test_the_bound_shrinks_with_a_wider_roll_limit_and_grows_with_the_step():
    p = Params()
    b20 = minimum_time_bound(
        params=p,
        pitch=0.0,
        size=math.radians(30.0),
        limits=Limits(roll=math.radians(20.0), voltage=V_MAX, band=SETTLING_BAND),
    )
    b25 = minimum_time_bound(
        params=p,
        pitch=0.0,
        size=math.radians(30.0),
        limits=Limits(roll=math.radians(25.0), voltage=V_MAX, band=SETTLING_BAND),
    )
    b15 = minimum_time_bound(
        params=p,
        pitch=0.0,
        size=math.radians(15.0),
        limits=Limits(roll=math.radians(20.0), voltage=V_MAX, band=SETTLING_BAND),
    )
    assert b25 < b20
    assert b15 < b20
    # Against travel pushed at the roll limit with roll taken at once (a double integrator, |psi''| <= a):
    # the fastest entry into the band for good brakes to rest at its far edge, entering the near edge
    # sqrt(2 (2 band) D / a) before: T = 2 sqrt((1 + band) D / a) - sqrt(4 band D / a). Roll takes time on
    # the rig, so the bound is no faster than this, and it is not far above it.
    a, _, states = _plant(p, 0.0, math.radians(20.0))
    push = a[states.index("psi_dot"), states.index("phi")] * math.radians(20.0)
    d = math.radians(30.0)
    instant = 2.0 * math.sqrt((1.0 + SETTLING_BAND) * d / push) - math.sqrt(4.0 * SETTLING_BAND * d / push)
    assert instant <= b20 <= instant + 1.0


def test_the_plans_push_is_the_rig_held_at_the_roll_limit():
    """The plan's roll-to-travel entry is the rig's travel acceleration held still at the limit, per radian.

    It exceeds the level tangent and grows with the roll (the collective that holds pitch up against the lost
    lift pushes sideways too), so within the limit the plan's push is no less than the rig's held there.
    """
    from heli_mj.plan.travel import held_push
    from heli_mj.plant.trim import hover_trim

    p = Params()
    tangent = linearize_tangent(p)
    pushes = [held_push(params=p, pitch=0.0, roll=math.radians(r)) for r in (5.0, 10.0, 16.0, 22.0)]
    assert all(q > tangent for q in pushes)
    assert np.all(np.diff(pushes) > 0)
    assert 1.05 < pushes[-1] / tangent < 1.10  # 7.2 % at 22 deg
    roll = math.radians(22.0)
    trim = hover_trim(pitch=0.0, roll=roll, params=p)
    assert pushes[-1] == pytest.approx(trim.travel_qacc / roll, rel=1e-12)
    a, _, states = _plant(p, 0.0, roll)
    assert a[states.index("psi_dot"), states.index("phi")] == pushes[-1]


def linearize_tangent(p: Params) -> float:
    """The level linearisation's ``A[psi_dot, phi]`` (1/s^2)."""
    from heli_mj.linear.linearize import linearize

    ss = linearize(params=p, travel="free", pitch=0.0).model.ss()
    states = tuple(ss.state_labels)
    return float(np.asarray(ss.A)[states.index("psi_dot"), states.index("phi")])


@pytest.mark.parametrize(
    ("step", "key"),
    [
        ({"axis": "pitch", "size_deg": 5.0, "time_s": 1.0, "plan": "min-time"}, "plan"),
        ({"axis": "travel", "size_deg": 90.0, "time_s": 1.0, "plan": "min-time", "ramp_s": 2.0}, "ramp_s"),
        ({"axis": "travel", "size_deg": 90.0, "time_s": 1.0, "roll_limit_deg": 20.0}, "roll_limit_deg"),
        ({"axis": "travel", "size_deg": 90.0, "time_s": 1.0, "plan": "min-time", "roll_limit_deg": 40.0}, "roll_limit"),
        ({"axis": "travel", "size_deg": 90.0, "time_s": 1.0, "plan": "fastest"}, "plan"),
    ],
)
def test_a_bad_plan_is_refused_by_the_schema(step, key):
    doc = {"duration_s": 30.0, "controller": "travel-dofb", "steps": [step]}
    with pytest.raises(ScenarioError, match=key):
        parse_scenario(doc, name="bad")


def test_an_unplanned_plan_has_no_reference_and_says_so():
    sc = load_scenario("travel+180")
    assert sc.steps[0].plan == "min-time"
    assert not sc.steps[0].profile
    with pytest.raises(ScenarioError, match="not yet made for a design"):
        sc.reference("travel", 5.0)
    assert Step(axis="travel", size=1.0, time=0.0).knots().size == 0


def test_a_planned_step_needs_a_controller_that_follows_travel():
    from heli_mj.sim.simulate import simulate

    with pytest.raises(InputError, match="follows a travel reference"):
        simulate(scenario="travel+180", controller="lqservo")


def test_the_held_push_refuses_a_roll_it_cannot_divide_by():
    from heli_mj.plan.travel import held_push

    for roll in (0.0, math.nan):
        with pytest.raises(InputError, match=f"roll={roll!r} is not valid; valid: a finite non-zero roll"):
            held_push(params=Params(), pitch=0.0, roll=roll)


def test_a_planned_step_keeps_the_scenarios_own_voltage_spec():
    """A scenario that tightens the design voltage (``[specs] max_abs_V_cyc_V = 2``) is planned to it: at every
    tick of the plan on the linear loop the voltages stay within 0.95 x 2 V (planned to the default 5 V they
    pass it: 3.4 V, the roll limit binding), and the tighter plan takes longer; the same step, design and key with the default specs
    is not given the tighter plan (plans are remembered per voltage)."""
    from heli_mj.sim.plans import planned

    p = Params()
    record = design_controllers(controller="travel-dofb", tuning=load_tuning("table3"), params=p)["travel"].discretise(
        period=0.001
    )
    step = {"axis": "travel", "size_deg": 45.0, "time_s": 1.0, "plan": "min-time", "roll_limit_deg": 15.0}

    def scenario(specs: dict) -> object:
        doc = {"duration_s": 40.0, "controller": "travel-dofb", "steps": [step], **({"specs": specs} if specs else {})}
        return parse_scenario(doc, name="planned-volts")

    key = ("test", "voltage-spec")
    (tight,) = planned(
        scenario=scenario({"max_abs_V_cyc_V": 2.0}), compensators={"travel": record}, params=p, key=key
    ).steps
    (free,) = planned(scenario=scenario({}), compensators={"travel": record}, params=p, key=key).steps
    a, b, states = _plant(p, 0.0, math.radians(15.0))
    size = math.radians(45.0)
    peaks = []
    for st in (tight, free):
        t = np.arange(0.0, st.planned_s + 5.0, record.period)
        knots = np.arange(len(st.profile)) * st.profile_dt
        y = _fly_linear(record=record, a=a, b=b, states=states, r_travel=size * np.interp(t, knots, st.profile))
        peaks.append(float(np.max(np.abs(y[:, 3:]))))
    assert peaks[0] <= PLAN_VOLTAGE_FRACTION * 2.0 * (1 + TICK_TOLERANCE)
    assert peaks[1] > PLAN_VOLTAGE_FRACTION * 2.0
    assert tight.planned_s > free.planned_s


def _fly_about(*, record, point, a, b, states, r_travel):
    """``record`` in the loop's coordinates about ``point`` (an OperatingPoint), on the linear plant about that trim.

    The loop's measures are the point's signals plus the plant's deviation, its references the point's with
    travel ``r_travel``, its output less the point's trim input drives the plant; ``z`` starts as the kernel
    starts it (``initial_state``). Returns the deviations phi, theta, psi (rad), V_cyc, V_coll (V), per tick.
    """
    ad, bd = zoh(a=a, b=b, period=record.period)
    refs = list(record.references)
    r0 = np.array([point.references.get(n, 0.0) for n in refs])
    y0 = np.array([point.signals[m] for m in record.measures])
    u0 = np.array([point.outputs.get(o, 0.0) for o in record.outputs])
    x = np.zeros(a.shape[0])
    z = record.initial_state(r=r0, y=y0, u=u0)
    out = np.zeros((r_travel.size, 5))
    for k, rt in enumerate(r_travel):
        r = r0.copy()
        r[refs.index("travel")] += rt
        y = y0 + np.array([x[states.index(m.removesuffix("_meas"))] for m in record.measures])
        u = np.atleast_1d(record.output(z=z, r=r, y=y))
        v = np.zeros(2)
        for c, name in enumerate(record.outputs):
            v[("V_cyc", "V_coll").index(name)] = u[c] - u0[c]
        out[k] = [x[states.index("phi")], x[states.index("theta")], x[states.index("psi")], v[0], v[1]]
        z = record.update(z=z, r=r, y=y, u_applied=u, saturated=np.zeros(len(u), dtype=bool))
        x = ad @ x + bd @ v
    return out


@pytest.mark.parametrize("controller", ["travel-dofb-scheduled", "travel-lqservo-scheduled"])
def test_a_scheduled_design_is_planned_on_the_record_it_flies_at_the_steps_pitch(controller):
    """45 deg at +15 deg pitch, roll within 15 deg: every limit at every tick of the schedule's record flown there.

    The record is the schedule's at +15 deg (a grid point: that trim's design, with its feed-forward and state
    offsets), flown in the loop's coordinates about that trim, started as the kernel starts it: the plan made
    through :func:`heli_mj.sim.plans.planned` holds on it, the offsets included.
    """
    from heli_mj.sim import schedule as sched
    from heli_mj.sim.plans import planned
    from heli_mj.sim.setup import _linearization_at, design_point, records

    p = Params()
    pitch, size = math.radians(15.0), math.radians(45.0)
    schedule = records(
        designs=design_controllers(controller=controller, tuning=load_tuning("table3"), params=p), period=0.001
    )["travel"]
    sc = parse_scenario(
        {
            "duration_s": 40.0,
            "controller": controller,
            "initial": {"pitch_deg": 15.0},
            "steps": [{"axis": "travel", "size_deg": 45.0, "time_s": 1.0, "plan": "min-time", "roll_limit_deg": 15.0}],
        },
        name="planned-scheduled",
    )
    (step,) = planned(scenario=sc, compensators={"travel": schedule}, params=p, key=("test", controller)).steps
    assert step.profile[0] == 0.0
    assert step.profile[-1] == 1.0
    assert step.bound_s is not None
    assert step.planned_s is not None
    assert step.bound_s <= step.planned_s
    u_design, omega0 = design_point(p)
    point = sched.operating_point(
        trim=_linearization_at(p, "free", pitch).trim, params=p, u_design=u_design, omega0=omega0
    )
    a, b, states = _plant(p, pitch, math.radians(15.0))
    t = np.arange(0.0, step.planned_s + 10.0, 0.001)
    knots = np.arange(len(step.profile)) * step.profile_dt
    y = _fly_about(
        record=schedule.at(pitch),
        point=point,
        a=a,
        b=b,
        states=states,
        r_travel=size * np.interp(t, knots, step.profile),
    )
    phi, theta, psi, v = y[:, 0], y[:, 1], y[:, 2], y[:, 3:]
    assert np.max(np.abs(phi)) <= math.radians(15.0) * (1 + TICK_TOLERANCE)
    assert np.max(np.abs(v)) <= PLAN_VOLTAGE_FRACTION * DEFAULT_SPECS["max_abs_V_cyc_V"] * (1 + TICK_TOLERANCE)
    assert np.max(np.abs(theta)) <= math.radians(PITCH_HOLD_DEG)
    band = SETTLING_BAND * size
    assert np.max(psi) <= size + band
    assert np.all(np.abs(psi[t >= step.planned_s - 1e-9] - size) <= band)
    assert not np.all(np.abs(psi[t >= step.planned_s - 0.5] - size) <= band)


@pytest.mark.slow
@pytest.mark.parametrize("controller", [None, "travel-dofb-scheduled"])
def test_a_planned_180_deg_turn_at_level_meets_the_issue_targets(controller):
    """travel+180 on the MuJoCo rig: settles within 14 s and within 15 % of the bound, roll <= 25 deg, 5 V, no stop.

    With the scenario's own controller and with the scheduled design, planned on its record at level."""
    from heli_mj.sim.cases import fly
    from heli_mj.sim.result import RunInfo

    case = fly(scenario="travel+180", controller=controller)
    m = case.metrics
    (plan,) = m.plans
    tr = m.axes.travel
    assert tr.settling_time_s is not None
    assert tr.settling_time_s <= 14.0
    assert plan["settling_s"] == tr.settling_time_s
    assert plan["over_bound"] <= 1.15
    assert tr.max_roll_deg <= 25.0
    assert not m.stop_contact
    assert max(m.peak_V_cyc, m.peak_dV_coll) <= DEFAULT_SPECS["max_abs_V_cyc_V"]
    assert m.passed
    # the run keeps its plan: the profile reads back from the run's record
    info = case.result.info
    assert info is not None
    back = RunInfo.from_dict(info.as_dict()).scenario.steps[0]
    assert back.profile == info.scenario.steps[0].profile
    assert back.fraction(1e9) == 1.0
