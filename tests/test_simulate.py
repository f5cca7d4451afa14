"""Closed loop in MuJoCo: the report's Table 2 cases, the figures' cases, metrics, determinism, errors."""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from controllers.tuning import load_tuning
from heli_mj.plant import names
from heli_mj.plant.params import Params
from heli_mj.sim import setup as sim_module
from heli_mj.sim.cases import fly
from heli_mj.sim.metrics import step_metrics
from heli_mj.sim.prediction import linear_prediction, rms_difference
from heli_mj.sim.scenario import load_scenario, table2_names
from heli_mj.sim.setup import design_controllers
from heli_mj.sim.simulate import simulate
from heli_mj.tables import metrics_table

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def table2():
    """Every Table 2 case on both rigs (the README's table), flown once for this module."""
    return {(name, rig): fly(scenario=name, travel=rig) for rig in ("locked", "free") for name in table2_names()}


def test_table2_is_the_reports_six_cases():
    assert table2_names() == ("roll+15", "roll-15", "roll+15-pitch10", "roll-15-pitch10", "pitch+15", "pitch+15-roll20")
    sc = load_scenario("pitch+15-roll20")
    assert math.degrees(sc.initial_pitch) == pytest.approx(-5.0)
    assert math.degrees(sc.initial_roll) == pytest.approx(20.0)
    assert [(s.axis, round(math.degrees(s.size), 9), s.time) for s in sc.steps] == [("pitch", 15.0, 1.0)]
    assert sc.duration == 20.0
    assert sc.controller == "dofb"
    assert sc.tuning == "table3"


@pytest.mark.parametrize("name", table2_names())
def test_locked_rig_meets_specs_and_follows_linear_prediction(table2, name):
    case = table2[(name, "locked")]
    failed = {k: v for k, v in case.metrics.specs.items() if not v.passed}
    assert case.metrics.passed, failed
    assert case.result.status == "ok"
    designs = design_controllers(controller="dofb", tuning=load_tuning("table3"), params=Params(), travel="locked")
    pred = linear_prediction(scenario=case.scenario, designs=designs, t=case.result.time)
    axis = case.scenario.commanded_axes[0]
    sig = names.AXIS_ANGLE[axis]
    step = case.scenario.steps[0].size
    # Whole trajectories, not only the settling time: RMS difference within 2 % of the step.
    assert rms_difference(a=case.result[sig], b=pred[axis]["y"], scale=step) < 0.02
    held = "pitch" if axis == "roll" else "roll"
    assert case.metrics.axes[held].max_deviation_deg < 1.0


def test_free_rig_is_measured_and_reported_in_readme(table2):
    """The decoupled design on the free rig: travel spins up. The README's table is this table."""
    for name in table2_names():
        free = table2[(name, "free")]
        if abs(free.scenario.initial_roll) > 0 or free.scenario.commanded_axes == ("roll",):
            assert free.metrics.axes.travel.max_rate_deg_s > 10.0  # rolled thrust turns the rig
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- run-table:start -->\n```\n(.*?)\n```\n<!-- run-table:end -->", readme, re.DOTALL)
    assert block, "README has no run-table block"
    expected = metrics_table(cases=[table2[(n, r)] for r in ("locked", "free") for n in table2_names()])
    assert [line.rstrip() for line in block.group(1).splitlines()] == [line.rstrip() for line in expected.splitlines()]


def test_lqr_roll20_matches_report_claim():
    case = fly(scenario="lqr-roll20")
    roll = case.metrics.axes["roll"]
    assert roll.settling_time_s == pytest.approx(1.5, abs=0.3)
    assert case.metrics.peak_V_cyc <= 5.0


def test_lqservo_pitch20_has_no_steady_state_error():
    case = fly(scenario="lqservo-pitch20")
    assert case.metrics.axes["pitch"].steady_state_error_deg < 0.01
    assert case.metrics.passed


def test_same_seed_same_result_bit_for_bit():
    kw = {"scenario": "roll+15", "travel": "free", "duration": 3.0, "noise_deg": 0.05, "quantize": True, "seed": 3}
    a, b = simulate(**kw), simulate(**kw)
    for key in a.signals:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    c = simulate(**{**kw, "seed": 4})
    assert not np.array_equal(a["phi_meas"], c["phi_meas"])


def test_quantisation_and_noise_change_the_measurement_not_the_plant():
    base = simulate(scenario="roll+15", travel="locked", duration=2.0)
    q = simulate(scenario="roll+15", travel="locked", duration=2.0, quantize=True)
    count = 2 * math.pi / Params().counts_roll
    steps = q["phi_meas"] / count
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # whole encoder counts
    assert np.max(np.abs(q["phi_meas"] - q["phi"])) <= count / 2 + 1e-12
    np.testing.assert_array_equal(base["phi_meas"], base["phi"])  # no sensor model: exact
    noisy = simulate(scenario="roll+15", travel="locked", duration=2.0, noise_deg=0.1, seed=1)
    err = noisy["phi_meas"] - noisy["phi"]
    assert np.std(err) == pytest.approx(math.radians(0.1), rel=0.1)
    # Same plant: the rig's initial state and parameters do not depend on the sensor model.
    assert noisy["phi"][0] == base["phi"][0] == q["phi"][0]
    assert noisy.info is not None
    assert base.info is not None
    assert noisy.info.params == base.info.params


def test_result_carries_named_signals_and_run_info():
    r = simulate(scenario="pitch+15", travel="free", duration=1.5)
    assert r.n == 1501
    for key in (
        "phi",
        "theta",
        "psi",
        "est_phi",
        "est_theta",
        "phi_ref",
        "V_cyc",
        "V_coll",
        "V_front",
        "V_back",
        "thrust_front",
        "thrust_back",
    ):
        assert r[key].shape == (1501,)
    assert r.units["V_front"] == "V"
    assert r.units["theta"] == "rad"
    info = r.info
    assert info is not None
    assert info.scenario.name == "pitch+15"
    assert info.travel == "free"
    assert info.tuning.name == "table3"
    assert info.params == Params()
    assert info.versions["mujoco"].startswith("4.")
    assert info.V_coll0 == pytest.approx(Params().V_coll0)
    assert len(info.gains["roll"].K) == 4
    assert info.gains["roll"].L is not None
    # Bumpless start: at rest, the first commanded voltages equal the trim.
    assert r["V_coll"][0] == pytest.approx(info.initial_trim.V_coll, abs=1e-9)
    assert np.max(np.abs(r["theta"][:900] - r["theta"][0])) < 1e-6  # still until the step at 1 s


def test_saturation_at_the_amplifier_with_anti_windup(monkeypatch):
    """A 0.6 V amplifier clips the pitch step; the frozen integrator overshoots less than a windup one."""
    from controllers import discrete

    weak = Params(V_amplifier=0.6)
    kw = {"scenario": "pitch+15", "travel": "locked", "duration": 12.0, "params": weak, "design_params": Params()}
    r = simulate(**kw)
    clipped = np.isclose(np.abs(r["V_front"]), 0.6) | np.isclose(np.abs(r["V_back"]), 0.6)
    assert clipped.mean() > 0.01  # the amplifier really limits this run (2.8 % of the samples)
    assert np.max(np.abs(r["V_front"])) <= 0.6
    assert np.max(np.abs(r["V_back"])) <= 0.6
    # The same run with the integrator never frozen (windup): no compensator state freezes.
    real = discrete.compensator
    monkeypatch.setattr(
        sim_module,
        "compensator",
        lambda **kw: dataclasses.replace(c := real(**kw), freeze=np.zeros_like(c.freeze)),
    )
    wound = simulate(**kw)
    assert np.max(wound["theta"]) > np.max(r["theta"]) + math.radians(0.5)


def test_unstable_run_stops_early_with_a_reason(monkeypatch):
    monkeypatch.setattr(sim_module, "MAX_TRAVEL_RATE", 0.2)
    r = simulate(scenario="roll+15", travel="free")
    assert r.status.startswith("unstable: |travel rate| exceeds 0.2 rad/s at t=")
    assert r.n < 20001
    assert np.all(np.abs(r["psi_dot"][:-1]) <= 0.2)
    assert all(v.shape == (r.n,) for v in r.signals.values())
    case = fly(scenario="roll+15", travel="free", duration=5.0)
    assert case.result.status.startswith("unstable")
    assert case.metrics.specs["ran_to_end"].passed is False
    assert case.metrics.passed is False


def test_nan_run_stops_early_and_keeps_only_finite_samples(monkeypatch):
    """A sensor that starts reading NaN at t = 0.5 s makes the controller output NaN: the run stops there."""
    from heli_mj.sim import batch as batch_module  # simulate flies the batch path's one-plant case

    real_prepare = batch_module.prepare_runs

    def failing_sensor(**kw):
        prep = real_prepare(**kw)
        inp = prep.inputs
        noise = np.zeros((inp.n // inp.every + 1, len(prep.models), 3))
        noise[500:, :, 0] = np.nan  # the roll sensor's reading, from tick 500 on
        inp.noise = noise
        return prep

    monkeypatch.setattr(batch_module, "prepare_runs", failing_sensor)
    r = simulate(scenario="roll+15", travel="locked", duration=2.0)
    # The compensator is strictly proper: y_k reaches u from k + 1 on.
    assert r.status == "nan: the controller's output became non-finite at t=0.5010 s"
    assert r.n == 501
    for key in ("phi", "theta", "phi_dot", "omega_cyc"):
        assert np.all(np.isfinite(r[key])), key
    assert np.isfinite(r.qpos).all()


def test_step_metrics_known_answers():
    t = np.linspace(0.0, 10.0, 10001)
    # First-order step from 2 to 5 at t = 1 with time constant 0.5: rise = tau ln 9, 2 % settling = tau ln 50.
    y = np.where(t < 1.0, 2.0, 5.0 - 3.0 * np.exp(-(t - 1.0) / 0.5))
    rise, settle, overshoot = step_metrics(t=t, y=y, y0=2.0, r=5.0, t_step=1.0)
    assert rise == pytest.approx(0.5 * math.log(9), abs=2e-3)
    assert settle == pytest.approx(0.5 * math.log(50), abs=2e-3)
    assert overshoot == pytest.approx(0.0, abs=1e-9)
    # Second-order, zeta = 0.5: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) = 16.3 %; negative step.
    zeta, wn = 0.5, 4.0
    wd = wn * math.sqrt(1 - zeta**2)
    s = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    rise, settle, overshoot = step_metrics(t=t, y=-15.0 * s, y0=0.0, r=-15.0, t_step=0.0)
    assert overshoot == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-3)
    # Never settles and never reaches 90 %: a 15 % steady-state error.
    rise, settle, overshoot = step_metrics(t=t, y=0.85 * (1 - np.exp(-t)), y0=0.0, r=1.0, t_step=0.0)
    assert settle is None
    assert rise is None


def test_metrics_follow_the_last_step_and_settling_means_the_last_second(tmp_path):
    f = tmp_path / "back.toml"
    f.write_text(
        "duration_s = 12\ncontroller = 'dofb'\ntravel = 'locked'\n"
        "[[steps]]\naxis = 'roll'\nsize_deg = 5\ntime_s = 1\n[[steps]]\naxis = 'roll'\nsize_deg = -5\ntime_s = 3\n"
    )
    case = fly(scenario=str(f))
    roll = case.metrics.axes["roll"]
    assert roll.reference_deg == pytest.approx(0.0)
    assert roll.settling_time_s is not None  # of the last step (5 -> 0 deg), from t = 3 s
    assert case.metrics.specs["roll_settled_before_end_s"].limit == pytest.approx(12 - 3 - 1)
    assert case.metrics.specs["roll_settled_before_end_s"].passed
    # A run too short to stay settled for its last second fails that spec.
    short = fly(scenario="roll+15", travel="locked", duration=2.5)
    assert short.metrics.specs["roll_settled_before_end_s"].passed is False


def test_full_state_designs_refuse_a_sensor_model():
    with pytest.raises(ValueError, match="sensor model applies to output feedback"):
        simulate(scenario="lqr-roll20", noise_deg=1.0)
    with pytest.raises(ValueError, match="whole number"):
        simulate(scenario="roll+15", duration=1.0005)
    with pytest.raises(ValueError, match="longer than the 3600 s"):
        simulate(scenario="roll+15", duration=1e9)


def test_run_info_round_trips_through_the_npz(tmp_path):
    """The typed RunInfo is written into the NPZ as JSON and read back equal (scenario to rounding of degrees)."""
    from heli_mj.sim.result import Result

    r = simulate(scenario="pitch+15-roll20", travel="locked", duration=1.5, control_period=0.002)
    r.save_npz(tmp_path / "run.npz")
    back = Result.load_npz(tmp_path / "run.npz")
    assert r.info is not None
    assert back.info is not None
    for field in ("tuning", "controller", "travel", "params", "design_params", "initial_trim", "gains", "versions"):
        assert getattr(back.info, field) == getattr(r.info, field), field
    assert back.info.control_period_s == 0.002
    sc, sc_back = r.info.scenario, back.info.scenario
    assert (sc_back.name, sc_back.duration, sc_back.travel, sc_back.specs) == (sc.name, 1.5, sc.travel, sc.all_specs())
    assert sc_back.initial_roll == pytest.approx(sc.initial_roll, abs=1e-15)
    assert [s.size for s in sc_back.steps] == pytest.approx([s.size for s in sc.steps], abs=1e-15)
    np.testing.assert_array_equal(back["theta"], r["theta"])


def test_travel_metrics_on_the_free_rig():
    """Travel has no reference: its metrics are the angle and the rate, measured on the run's psi and psi_dot."""
    case = fly(scenario="roll+15", travel="free", duration=3.0)
    tr = case.metrics.axes.travel
    last = case.result.time >= case.metrics.duration_s - 1.0  # the last second, as the final angles
    assert tr.initial_deg == pytest.approx(math.degrees(case.result["psi"][0]))
    assert tr.final_deg == pytest.approx(math.degrees(np.mean(case.result["psi"][last])))
    assert tr.max_rate_deg_s == pytest.approx(math.degrees(np.max(np.abs(case.result["psi_dot"]))))
    assert tr.final_rate_deg_s == pytest.approx(math.degrees(np.mean(case.result["psi_dot"][last])))
    assert abs(tr.final_rate_deg_s) > 1.0  # 15 deg of roll turns the free rig
    assert set(case.metrics.as_dict()["axes"]["travel"]) == {
        "initial_deg",
        "final_deg",
        "max_rate_deg_s",
        "final_rate_deg_s",
    }
    with pytest.raises(KeyError, match="travel"):
        case.metrics.axes["travel"]
