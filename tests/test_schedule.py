"""Designs scheduled on the pitch reference: per-point designs, the blend, the bumpless transfer, the kernel."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controllers.compensator import Compensator
from controllers.coupled import coupled_dofb
from controllers.errors import DesignInputError
from controllers.schedule import Schedule, ScheduledDesign, schedule
from controllers.smoothing import blend_values
from controllers.tuning import load_tuning
from controllers.weights import roll_scaled
from heli_mj import fly, simulate_batch
from heli_mj.errors import InputError
from heli_mj.export import export_compensator, load_export
from heli_mj.linear.linearize import linearize
from heli_mj.plant.params import Params
from heli_mj.plant.trim import hover_trim
from heli_mj.sim import kernel
from heli_mj.sim.scenario import parse_scenario
from heli_mj.sim.schedule import pitch_grid
from heli_mj.sim.setup import design_controllers, design_point, prepare_runs, resolve_options

PERIOD = 0.001
TUNING = load_tuning("table3")


@pytest.fixture(scope="module")
def travel_sched() -> ScheduledDesign:
    d = design_controllers(controller="travel-dofb-scheduled", tuning=TUNING, params=Params(), travel="free")
    assert isinstance(d["travel"], ScheduledDesign)
    return d["travel"]


@pytest.fixture(scope="module")
def travel_schedule(travel_sched: ScheduledDesign) -> Schedule:
    return travel_sched.discretise(period=PERIOD)


def _case(*, pitch_deg: float, travel_deg: float, controller: str, duration: float = 20.0) -> object:
    steps = [{"axis": "travel", "size_deg": travel_deg, "time_s": 8.0}]
    if pitch_deg:
        steps.insert(0, {"axis": "pitch", "size_deg": pitch_deg, "time_s": 1.0})
    doc = {"duration_s": duration, "controller": controller, "tuning": "table3", "travel": "free", "steps": steps}
    return parse_scenario(doc, name="sched-case")


def made_tuning(design: ScheduledDesign, index: int) -> object:
    return design.designs[index].tuning  # type: ignore[attr-defined]


def test_grid_spans_the_stops() -> None:
    grid = np.degrees(pitch_grid(params=Params()))
    assert grid.tolist() == pytest.approx([-20, -15, -10, -5, 0, 5, 10, 15, 20, 25, 30])


@pytest.mark.parametrize("index", [0, 2, 4, 8, 10])
def test_per_point_design_equals_a_design_made_at_that_trim(travel_sched: ScheduledDesign, index: int) -> None:
    theta = float(travel_sched.grid[index])
    lin = linearize(params=Params(), travel="free", pitch=theta)
    plant = lin.model.ss()
    level = linearize(params=Params(), travel="free").model
    # the [travel] table's roll scales priced by the travel a roll buys at this trim (controllers.weights.roll_scaled)
    states = tuple(plant.state_labels)
    a = (
        lin.model.A[states.index("psi_dot"), states.index("phi")]
        / level.A[states.index("psi_dot"), states.index("phi")]
    )
    assert TUNING.travel is not None
    direct = coupled_dofb(plant=plant, tuning=roll_scaled(TUNING.travel, authority=a), states=states)
    assert made_tuning(travel_sched, index).phi_max_deg == pytest.approx(TUNING.travel.phi_max_deg / a, rel=1e-15)
    made = travel_sched.designs[index]
    assert np.array_equal(made.gains.K, direct.gains.K)
    assert np.array_equal(made.gains.L, direct.gains.L)
    assert np.array_equal(made.poles, direct.poles)
    # and its record, carried to the loop's coordinates, is that design's own record about its trim
    rec = travel_sched.record(index=index, period=PERIOD)
    own = direct.discretise(period=PERIOD)
    for f in ("Phi", "G", "H", "D", "Z0"):
        assert np.array_equal(getattr(rec, f), getattr(own, f)), f
    u_design, _ = design_point(Params())
    assert travel_sched.points[index].outputs["V_coll"] == pytest.approx(lin.trim.V_coll - u_design["pitch"], abs=0)


def test_per_axis_schedule_equals_the_design_at_each_trim() -> None:
    d = design_controllers(controller="dofb-scheduled", tuning=TUNING, params=Params(), travel="locked")
    direct = design_controllers(
        controller="dofb", tuning=TUNING, params=Params(), travel="locked", pitch=math.radians(15)
    )
    i = int(np.flatnonzero(np.isclose(np.degrees(d["pitch"].grid), 15.0))[0])
    for axis in ("roll", "pitch"):
        assert np.array_equal(d[axis].designs[i].gains.K, direct[axis].gains.K)
        assert np.array_equal(d[axis].designs[i].gains.L, direct[axis].gains.L)


def test_the_point_is_an_equilibrium_of_its_record(travel_schedule: Schedule, travel_sched: ScheduledDesign) -> None:
    """At a grid point, the record started at the point's trim holds it: u is the trim, z does not move."""
    for i in (0, 3, 9):
        pt, rec = travel_sched.points[i], travel_schedule.at(float(travel_schedule.grid[i]))
        assert rec is travel_schedule.points[i]
        r = [pt.references[n] for n in rec.references]
        y = [pt.signals[n] for n in rec.measures]
        u = [pt.outputs[n] for n in rec.outputs]
        z = rec.initial_state(r=r, y=y, u=u)
        np.testing.assert_allclose(rec.output(z=z, r=r, y=y), u, atol=1e-9)
        np.testing.assert_allclose(rec.update(z=z, r=r, y=y, u_applied=u, saturated=[False, False]), z, atol=1e-9)
        est = z[list(rec.estimate)]
        np.testing.assert_allclose(est[rec.estimates.index("theta")], pt.signals["theta"], atol=1e-9)


def test_blend_between_points_is_linear(travel_schedule: Schedule) -> None:
    g = travel_schedule.grid
    mid = 0.25 * g[5] + 0.75 * g[6]
    rec, a, b = travel_schedule.at(mid), travel_schedule.points[5], travel_schedule.points[6]
    np.testing.assert_allclose(rec.H, 0.75 * b.H + 0.25 * a.H, rtol=1e-14, atol=1e-14)
    assert travel_schedule.at(-1.0) is travel_schedule.points[0]  # clipped to the grid's ends
    assert travel_schedule.at(1.0) is travel_schedule.points[-1]


def test_transfer_moves_the_output_by_the_trim_change_only(
    travel_schedule: Schedule, travel_sched: ScheduledDesign
) -> None:
    """The bound: a point change moves u by u*(new) - u*(old), to rounding; without the transfer it would jump volts."""
    old, new = 0.0, math.radians(20.0)
    pt, rec = travel_sched.points[travel_sched.home], travel_schedule.at(old)
    r = [pt.references[n] for n in rec.references]
    y = [pt.signals[n] for n in rec.measures]
    u = [pt.outputs[n] for n in rec.outputs]
    z = rec.initial_state(r=r, y=y, u=u)
    r_new = [r[0] + new, r[1]]  # the pitch reference stepped
    u_old = rec.output(z=z, r=r_new, y=y)
    z2 = travel_schedule.transfer(z=z, r=r_new, y=y, old=old, new=new)
    u_new = travel_schedule.at(new).output(z=z2, r=r_new, y=y)
    dtrim = travel_schedule.trim(new) - travel_schedule.trim(old)
    np.testing.assert_allclose(np.asarray(u_new) - np.asarray(u_old), dtrim, atol=1e-9)
    assert abs(dtrim[1]) > 0.5  # the trim's own change at +20 deg (V_coll)
    naive = np.asarray(travel_schedule.at(new).output(z=z, r=r_new, y=y)) - np.asarray(u_old)
    assert np.max(np.abs(naive - dtrim)) > 1.0  # what the switch alone would add: volts


@pytest.mark.parametrize("pitch_deg", [-10.0, 20.0, 7.5])
def test_kernel_point_change_is_bumpless(pitch_deg: float) -> None:
    """In flight, the blend following the expected pitch: the trim is fed in by ticks of at most 1 % of the
    points' difference, and no tick moves V_coll or V_cyc by more than the level design's largest change in the
    same case plus that largest trim tick (on the raw reference the step's tick jumped by the whole difference)."""
    sc = _case(pitch_deg=pitch_deg, travel_deg=30.0, controller="travel-dofb-scheduled", duration=9.0)
    prep = prepare_runs(opts=resolve_options(scenario=sc), params=[Params()], design_params=Params(), seeds=[0])
    sched = prep.compensators["travel"]
    assert isinstance(sched, Schedule)
    r = fly(scenario=sc).result
    level = fly(scenario=sc, controller="travel-dofb").result
    s = blend_values(
        smoothing=sched.smoothing, references=np.asarray(r["theta_ref"]), lo=sched.grid[0], hi=sched.grid[-1]
    )
    trim = np.array([sched.trim(float(v))[1] for v in s])
    dtrim = hover_trim(pitch=math.radians(pitch_deg)).V_coll - hover_trim(pitch=0.0).V_coll
    assert 0.95 <= (trim[-1] - trim[0]) / dtrim <= 1.0  # 8 s after the step, most of the trim is fed (97.7 %)
    step = float(np.max(np.abs(np.diff(trim))))
    assert step <= 0.01 * abs(dtrim)
    for ch in ("V_coll", "V_cyc"):
        assert np.max(np.abs(np.diff(r[ch]))) <= np.max(np.abs(np.diff(level[ch]))) + step, ch


def test_kernel_flies_a_grid_point_as_that_points_record() -> None:
    """At a constant reference on a grid point the schedule flies exactly that point's record (one tick)."""
    sc = _case(pitch_deg=0.0, travel_deg=30.0, controller="travel-dofb-scheduled", duration=10.0)
    opts = resolve_options(scenario=sc)
    runs = []
    for fixed in (False, True):
        prep = prepare_runs(opts=opts, params=[Params()], design_params=Params(), seeds=[0])
        if fixed:
            s = prep.compensators["travel"]
            assert isinstance(s, Schedule)
            prep.compensators = {"travel": s.at(0.0)}
        runs.append(kernel.run(prep=prep)[0])
    for name in ("V_cyc", "V_coll", "psi", "theta"):
        assert np.array_equal(runs[0][name], runs[1][name]), name


def test_level_design_vs_scheduled_at_plus_15() -> None:
    """The level design misses at +15 deg (never settles), the scheduled one settles within 10 s."""
    sc = _case(pitch_deg=15.0, travel_deg=30.0, controller="travel-dofb", duration=40.0)
    level = fly(scenario=sc).metrics.axes.travel
    sched = fly(scenario=sc, controller="travel-dofb-scheduled").metrics.axes.travel
    assert level.settling_time_s is None or level.settling_time_s > 10.0
    assert sched.settling_time_s is not None
    assert sched.settling_time_s <= 10.0
    assert sched.overshoot_pct is not None
    assert sched.overshoot_pct <= 5.0
    assert sched.max_roll_deg <= 25.0


def test_lqr_cannot_be_scheduled_bumplessly(travel_schedule: Schedule) -> None:
    rec = travel_schedule.points[0]
    with pytest.raises(DesignInputError, match="integrators"):
        schedule(
            variable="pitch",
            grid=[0.0],
            points=[rec.__class__(**{**rec.__dict__, "freeze": np.zeros_like(rec.freeze)})],
            feedforward=[[0.0, 0.0]],
        )
    with pytest.raises(InputError, match="scheduled"):
        design_controllers(controller="travel-dofb-scheduled", tuning=TUNING, params=Params(), model="analytic")


def _rebuilt(block: dict) -> Compensator:
    fields = {f.name for f in dataclasses.fields(Compensator)}
    return Compensator(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in block.items() if k in fields})


@pytest.mark.parametrize("suffix", [".json", ".mat"])
def test_export_writes_the_schedule_and_replays_a_run(tmp_path, suffix: str) -> None:
    """``design --export`` of a scheduled design: every point's record, the grid, the feed-forward and the bumpless
    states read back equal; the file's per-tick law (module notes of heli_mj.export) replays a kernel run with a
    point change to 1e-6 V."""
    path = tmp_path / f"gains{suffix}"
    export_compensator(path=path, controller="travel-dofb-scheduled", rate_hz=1000.0)
    block = load_export(path)["travel"]
    sc = _case(pitch_deg=12.5, travel_deg=30.0, controller="travel-dofb-scheduled", duration=12.0)
    prep = prepare_runs(opts=resolve_options(scenario=sc), params=[Params()], design_params=Params(), seeds=[0])
    flown = prep.compensators["travel"]
    assert isinstance(flown, Schedule)
    sched = Schedule(
        variable=block["schedule_variable"],
        grid=block["schedule_grid"],
        points=tuple(_rebuilt(p) for p in block["schedule_points"]),
        bumpless=tuple(block["schedule_bumpless"]),
        feedforward=block["schedule_feedforward"],
        smoothing=block["schedule_smoothing"],
    )
    assert np.array_equal(sched.grid, flown.grid)
    assert np.array_equal(sched.smoothing, flown.smoothing)
    assert np.array_equal(sched.feedforward, flown.feedforward)
    assert sched.bumpless == flown.bumpless
    for a, b in zip(sched.points, flown.points, strict=True):
        for f in ("Phi", "G", "H", "D", "Z0", "output_offset", "update_offset", "start_offset", "freeze"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f
    # replay: the recorded readings and references through the file's law, the applied voltages compared
    r = fly(scenario=sc).result
    refs = np.stack([np.asarray(r["theta_ref"]), np.asarray(r["psi_ref"])], axis=1)
    meas = np.stack([np.asarray(r[n]) for n in ("phi_meas", "theta_meas", "psi_meas")], axis=1)
    trim = r.info.initial_trim
    u0 = [trim.V_cyc, trim.V_coll - Params().V_coll0]
    sched_at = blend_values(smoothing=sched.smoothing, references=refs[:, 0], lo=sched.grid[0], hi=sched.grid[-1])
    s_prev = float(sched_at[0])
    rec = sched.at(s_prev)
    z = rec.initial_state(r=[trim.pitch, 0.0], y=meas[0], u=u0)
    v0 = np.array([0.0, Params().V_coll0])
    worst = 0.0
    for k in range(refs.shape[0] - 1):
        s = float(sched_at[k])
        if s != s_prev:
            z = sched.transfer(z=z, r=refs[k], y=meas[k], old=s_prev, new=s)
            rec, s_prev = sched.at(s), s
        u = np.asarray(rec.output(z=z, r=refs[k], y=meas[k]))
        worst = max(worst, float(np.max(np.abs(v0 + u - [r["V_cyc"][k], r["V_coll"][k]]))))
        z = rec.update(z=z, r=refs[k], y=meas[k], u_applied=u, saturated=[False, False])
    assert worst <= 1e-6


def test_sweep_and_tune_take_the_scheduled_design() -> None:
    """A sweep flies it over the damping box; the tuner's plan scores it (MuJoCo runs of the schedule)."""
    from heli_mj.sim.sweep import sweep
    from heli_mj.tune.score import Box, Plan
    from heli_mj.tune.validate import check_points

    sc = _case(pitch_deg=15.0, travel_deg=30.0, controller="travel-dofb-scheduled", duration=40.0)
    sw = sweep(scenario=sc, lp=(0.02, 0.2, 2), mq=(0.1, 0.9, 1))
    assert sw.n_samples == 2
    plan = Plan.make(controller="travel-dofb-scheduled", scenarios=[sc], samples=0, linear_n=3)
    check = check_points(plan=plan, tuning=TUNING, points=Box().corners())
    assert check.runs == 4
    level = check_points(
        plan=Plan.make(controller="travel-dofb", scenarios=[sc], samples=0, linear_n=3),
        tuning=TUNING,
        points=Box().corners(),
    )
    assert check.runs_passed == 4, check.failures  # every corner meets the default specs at +15 deg
    assert level.runs_passed < 4


def test_bad_schedules_and_points_are_refused_by_name(travel_schedule: Schedule) -> None:
    pts = travel_schedule.points
    ff = travel_schedule.feedforward
    with pytest.raises(DesignInputError, match="strictly increasing"):
        Schedule(
            variable="pitch", grid=[0.1, 0.0], points=pts[:2], bumpless=travel_schedule.bumpless, feedforward=ff[:2]
        )
    with pytest.raises(DesignInputError, match="feedforward has shape"):
        Schedule(variable="pitch", grid=[0.0, 0.1], points=pts[:2], bumpless=travel_schedule.bumpless, feedforward=ff)
    with pytest.raises(DesignInputError, match="bumpless"):
        Schedule(variable="pitch", grid=[0.0, 0.1], points=pts[:2], bumpless=(0,), feedforward=ff[:2])
    b = travel_schedule.bumpless
    deaf = dataclasses.replace(pts[1], H=np.where(np.isin(np.arange(pts[1].nz), b)[None, :], 0.0, pts[1].H))
    with pytest.raises(DesignInputError, match="singular"):  # integrators that drive no channel
        Schedule(variable="pitch", grid=[0.0, 0.1], points=(pts[0], deaf), bumpless=b, feedforward=ff[:2])
    with pytest.raises(DesignInputError, match="variable"):
        Schedule(
            variable="not a name", grid=[0.0], points=pts[:1], bumpless=travel_schedule.bumpless, feedforward=ff[:1]
        )
    with pytest.raises(DesignInputError, match="signals has no 'nope'"):
        pts[0].about(signals={"nope": 1.0})
    with pytest.raises(DesignInputError, match="outputs has no 'V_front'"):
        pts[0].about(outputs={"V_front": 1.0})


def test_cli_flies_and_designs_the_scheduled_controllers(capsys) -> None:
    from heli_mj.cli import main

    assert main(["design", "--controller", "travel-dofb-scheduled"]) == 0
    out = capsys.readouterr().out
    assert "11 designs on a pitch grid" in out
    assert "expected pitch: the pitch reference through -1.938" in out
    assert "+0.044±0.834j" in out  # the level design closed around +20 deg's plant: unstable
    assert main(["design", "--controller", "travel-dofb-scheduled", "--model", "analytic"]) == 2
    assert main(["simulate", "roll+15", "--controller", "travel-dofb-scheduled"]) == 2  # a roll step


def test_scheduled_runs_in_a_batch_are_each_the_run_alone() -> None:
    """Each flight blends into its own record: runs on threads at once equal each run flown alone, bit for bit,
    and the packed grid is left as it was."""
    sc = _case(pitch_deg=15.0, travel_deg=30.0, controller="travel-dofb-scheduled", duration=12.0)
    plants = [Params(L_p=lp, M_q=mq) for lp in (0.02, 0.2) for mq in (0.1, 0.9)]
    batch = simulate_batch(scenario=sc, params=plants, design_params=Params())
    for p, b in zip(plants, batch, strict=True):
        alone = simulate_batch(scenario=sc, params=[p], design_params=Params())[0]
        for name in ("V_coll", "V_cyc", "psi", "theta"):
            assert np.array_equal(b[name], alone[name]), name
    opts = resolve_options(scenario=sc)
    prep = prepare_runs(opts=opts, params=[Params()], design_params=Params(), seeds=[0])
    fl = kernel.flight(prep=prep)
    grid = fl._run.cmat.copy()
    assert not np.shares_memory(fl._state.cm, fl._run.cmat)
    n = 3000  # through the pitch step at 1 s: the record is blended and the integrators transferred
    refs = np.stack([np.asarray(prep.inputs.refs[a])[:n, 0] for a in ("roll", "pitch", "travel")], axis=1)
    kernel.advance(flight=fl, steps=n, refs=refs)
    assert np.array_equal(fl._run.cmat, grid)  # the packed grid is left as it was


def test_the_scheduled_names_are_the_one_controller_list_s():
    from heli_mj.sim.scenario import CONTROLLERS
    from heli_mj.sim.schedule import SCHEDULED

    assert tuple(SCHEDULED) == tuple(c for c in CONTROLLERS if c.endswith("-scheduled"))
    assert all(base in CONTROLLERS and f"{base}-scheduled" == name for name, base in SCHEDULED.items())


def test_a_scheduled_export_is_not_flown_as_its_home_point(tmp_path) -> None:
    """Read back as a gains file, a scheduled design's export would fly its level record alone (not the schedule):
    refused, naming the design to fly by name; the CLI exits 2."""
    from heli_mj.cli import main
    from heli_mj.sim.given import given_controller

    path = tmp_path / "sched.json"
    export_compensator(path=path, controller="lqservo-scheduled", travel="locked", rate_hz=1000.0)
    with pytest.raises(InputError, match=r"block roll is scheduled on the pitch reference .* lqservo-scheduled"):
        given_controller(path)
    assert main(["simulate", "pitch+15", "--travel", "locked", "--gains", str(path)]) == 2
