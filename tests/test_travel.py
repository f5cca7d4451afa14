"""Flying the free rig: the coupled travel designs (issue 15) on the MuJoCo rig, free travel.

Targets (nominal parameters unless stated): a 30 deg travel step settles within 10 s of the
step, overshoot <= 5 %, pitch within +-1 deg of its reference throughout, roll under 25 deg,
|V_cyc| and |V_coll - V_coll0| <= 5 V; the circuit settles every leg before the next and ends
within 0.1 deg; the same with encoder quantisation and 0.02 deg noise; MuJoCo within 5 % RMS
(of the step) of the same design's linear prediction; stable on the worst preset.
"""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from controllers.tuning import load_tuning
from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.linear.linearize import linearize
from heli_mj.plant.params import Params, preset
from heli_mj.sim import setup as sim_setup
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.cases import fly
from heli_mj.sim.prediction import linear_prediction, rms_difference
from heli_mj.sim.scenario import load_scenario
from heli_mj.sim.setup import design_controllers, resolve_options
from heli_mj.sim.simulate import simulate

STEP = math.radians(30.0)
T_STEP = 1.0  # s, the travel step's time in travel+30
COUPLED = ("travel-dofb", "travel-lqservo")


def _figures(case):
    r, m = case.result, case.metrics
    tr = m.axes.travel
    return {
        "settling_s": tr.settling_time_s,
        "overshoot_pct": tr.overshoot_pct,
        "final_error_deg": tr.steady_state_error_deg,
        "max_roll_deg": tr.max_roll_deg,
        "max_pitch_error_deg": float(np.degrees(np.max(np.abs(r["theta"] - r["theta_ref"])))),
        "peak_V_cyc": m.peak_V_cyc,
        "peak_dV_coll": m.peak_dV_coll,
    }


def _assert_step_targets(case):
    f = _figures(case)
    print(case.scenario.name, case.result.info.controller, {k: round(v, 4) for k, v in f.items()})
    assert case.result.status == "ok"
    assert f["settling_s"] is not None
    assert f["settling_s"] <= 10.0
    assert f["overshoot_pct"] <= 5.0
    assert f["max_pitch_error_deg"] <= 1.0
    assert f["max_roll_deg"] < 25.0
    assert f["peak_V_cyc"] <= 5.0
    assert f["peak_dV_coll"] <= 5.0
    assert not case.metrics.stop_contact
    # Roll is what moved travel: a travel step without roll would mean the coupling is not used.
    assert f["max_roll_deg"] > 2.0


@pytest.mark.parametrize("controller", COUPLED)
def test_a_30_deg_travel_step_meets_the_targets(controller):
    case = fly(scenario="travel+30", controller=controller)
    _assert_step_targets(case)
    assert case.metrics.passed, {k: s for k, s in case.metrics.specs.items() if not s.passed}


def test_the_same_step_with_quantised_noisy_encoders():
    case = fly(scenario="travel+30", quantize=True, noise_deg=0.02, seed=3)
    _assert_step_targets(case)
    meas_err = case.result["psi_meas"] - case.result["psi"]
    assert 0.5 * math.radians(0.02) < np.std(meas_err) < 3 * math.radians(0.02)  # the sensor model was on


def test_the_circuit_settles_every_leg_and_ends_on_360_deg():
    case = fly(scenario="travel-circuit")
    tr = case.metrics.axes.travel
    print(
        "circuit legs settle (s from each leg's start):",
        tr.leg_settling_s,
        "final error deg",
        tr.steady_state_error_deg,
    )
    assert case.result.status == "ok"
    assert len(tr.leg_settling_s) == 4
    assert all(s is not None and s < 20.0 for s in tr.leg_settling_s)
    assert abs(case.result["psi"][-1] - math.radians(360.0)) <= math.radians(0.1)
    assert tr.steady_state_error_deg <= 0.1
    assert tr.max_roll_deg < 25.0
    # Pitch, once its own +5 deg step has settled (by t = 10 s), stays within 1 deg through every leg.
    after = case.result.time >= 10.0
    assert np.max(np.abs(case.result["theta"][after] - case.result["theta_ref"][after])) <= math.radians(1.0)
    assert case.metrics.passed, {k: s for k, s in case.metrics.specs.items() if not s.passed}


def test_travel_90_with_a_pitch_step_and_pitch_with_travel_held():
    big = fly(scenario="travel+90-pitch+10")
    print("travel+90-pitch+10", _figures(big))
    assert big.metrics.passed, {k: s for k, s in big.metrics.specs.items() if not s.passed}
    assert big.metrics.axes.travel.max_roll_deg < 25.0
    held = fly(scenario="pitch+15-travel-held")
    print("pitch+15-travel-held", held.metrics.axes.pitch, held.metrics.specs["travel_held_deviation_deg"])
    assert held.metrics.passed, {k: s for k, s in held.metrics.specs.items() if not s.passed}
    # The report's decoupled DOFB on the same case lets travel drift further than the coupled one holds it.
    report = fly(scenario="pitch+15-travel-held", controller="dofb")
    drift = np.max(np.abs(report.result["psi"]))
    assert drift > 5 * np.max(np.abs(held.result["psi"]))


@pytest.mark.parametrize("controller", COUPLED)
def test_mujoco_follows_the_linear_prediction_of_the_same_design(controller):
    case = fly(scenario="travel+30", controller=controller)
    r = case.result
    designs = design_controllers(controller=controller, tuning=r.info.tuning, params=Params(), travel="free")
    pred = linear_prediction(scenario=case.scenario, designs=designs, t=r.time)
    figures = {
        axis: rms_difference(a=r[sig], b=pred[axis]["y"], scale=STEP)
        for axis, sig in (("travel", "psi"), ("roll", "phi"), ("pitch", "theta"))
    }
    print(controller, "RMS(MuJoCo - linear) / step:", figures)
    assert all(v <= 0.05 for v in figures.values())
    # The prediction is not trivially close: it moves travel by the step and roll by degrees.
    assert abs(pred["travel"]["y"][-1] - STEP) < math.radians(0.5)
    assert np.max(np.abs(pred["roll"]["y"])) > math.radians(2.0)


def test_the_worst_preset_is_stable():
    worst = preset("worst")
    assert (worst.L_p, worst.M_q) == (0.02, 0.1)
    for label, dp in (("designed on worst", worst), ("nominal design", Params())):
        case = fly(scenario="travel+30", params=worst, design_params=dp)
        f = _figures(case)
        print(f"worst preset, {label}:", {k: round(v, 4) for k, v in f.items()})
        assert case.result.status == "ok"
        assert f["settling_s"] is not None  # settled: stable and tracking
        assert abs(case.result["psi"][-1] - STEP) < math.radians(0.5)
        assert np.max(np.abs(case.result["psi_dot"][-1000:])) < math.radians(0.5)
    design = design_controllers(controller="travel-dofb", tuning=load_tuning("table3"), params=worst)["travel"]
    assert np.all(design.poles.real < 0)


def test_the_design_uses_the_linearisations_travel_roll_coupling(monkeypatch):
    lm = linearize(travel="free")
    ss = lm.model.ss()
    a = np.asarray(ss.A)
    i_psi_dot, i_phi = ss.state_labels.index("psi_dot"), ss.state_labels.index("phi")
    coupling = a[i_psi_dot, i_phi]
    assert coupling == pytest.approx(0.223, rel=0.05)  # psi_ddot ~ 0.223 phi
    design = design_controllers(controller="travel-dofb", tuning=load_tuning("table3"), params=Params())["travel"]
    assert design.plant.A[5, 0] == coupling
    # Halve the coupling in the linearisation the run designs on: the design changes and the flight with it.
    real = sim_setup._linearization

    def weaker(params, travel):
        lin = real(params, travel)
        m = lin.model
        A = np.array(m.A)
        A[i_psi_dot, i_phi] *= 0.5
        return dataclasses.replace(lin, model=dataclasses.replace(m, A=A))

    monkeypatch.setattr(sim_setup, "_linearization", weaker)
    sim_setup._run_designs.cache_clear()
    sim_setup._run_compensators.cache_clear()
    try:
        wrong = fly(scenario="travel+30")
    finally:
        sim_setup._run_designs.cache_clear()
        sim_setup._run_compensators.cache_clear()
    f = _figures(wrong)
    print("designed with half the coupling:", f)
    # The rig pushes travel twice as hard as the design expects: it misses the targets.
    assert f["overshoot_pct"] > 5.0 or f["settling_s"] is None or f["settling_s"] > 10.0


def test_the_compensator_record_is_the_discretised_design():
    """The MIMO record against an independent discretisation (scipy's expm of the augmented matrix)."""
    T = 0.001
    design = design_controllers(controller="travel-dofb", tuning=load_tuning("table3"), params=Params())["travel"]
    comp = design.discretise(period=T)
    p = design.plant
    A, B, C, L = p.A, p.B, p.C, design.L
    n, nu, ny = 8, 2, 3
    M = np.zeros((n + nu + ny, n + nu + ny))
    M[:n, :n] = A - L @ C
    M[:n, n:] = np.hstack([B, L])
    E = scipy.linalg.expm(M * T)
    Phi_e, Gu, Gy = E[:n, :n], E[:n, n : n + nu], E[:n, n + nu :]
    Kx, Ki = design.servo.K_x, design.servo.K_i
    rng = np.random.default_rng(5)
    xh, xi = rng.normal(size=n) * 0.01, rng.normal(size=2) * 0.01
    z = np.concatenate([xh, xi])
    for _ in range(10):
        r, y, ua = rng.normal(size=2) * 0.1, rng.normal(size=3) * 0.1, rng.normal(size=2)
        u = -Kx @ xh - Ki @ xi
        np.testing.assert_allclose(comp.output(z=z, r=r, y=y), u, rtol=0, atol=1e-10)
        xh, xi = Phi_e @ xh + Gu @ ua + Gy @ y, xi + T * (r - y[[1, 2]])
        z = comp.update(z=z, r=r, y=y, u_applied=ua, saturated=[False, False])
        np.testing.assert_allclose(z, np.concatenate([xh, xi]), rtol=0, atol=1e-10)
    held = comp.update(z=z, r=r, y=y, u_applied=ua, saturated=[False, True])
    np.testing.assert_array_equal(held[n:], z[n:])  # conditional integration: both integrators hold
    assert not np.array_equal(held[:n], z[:n])  # the estimator never does
    # Bumpless: at the trim (r0, y0, u0) the first output is u0.
    r0, y0, u0 = np.array([0.1, 0.0]), np.array([0.0, 0.1, 0.0]), np.array([0.0, 0.4])
    z0 = comp.initial_state(r=r0, y=y0, u=u0)
    np.testing.assert_allclose(comp.output(z=z0, r=r0, y=y0), u0, atol=1e-12)
    assert comp.references == ("pitch", "travel")
    assert comp.outputs == ("V_cyc", "V_coll")
    assert comp.measures == ("phi_meas", "theta_meas", "psi_meas")


def test_one_run_alone_and_in_a_batch_is_bit_identical():
    one = simulate(scenario="travel+30", duration=6.0, quantize=True, noise_deg=0.02)
    both = simulate_batch(
        scenario="travel+30", params=[Params(), preset("worst")], duration=6.0, quantize=True, noise_deg=0.02
    )
    for key in ("psi", "phi", "theta", "V_cyc", "V_coll", "psi_ref", "est_phi", "est_omega_coll"):
        np.testing.assert_array_equal(one[key], both[0][key])
    assert not np.array_equal(one["psi"], both[1]["psi"])
    assert one["psi_ref"][0] == 0.0
    assert one["psi_ref"][-1] == STEP


def test_a_users_own_travel_scenario_flies(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text(
        'duration_s = 15.0\ncontroller = "travel-lqservo"\n'
        '[[steps]]\naxis = "travel"\nsize_deg = -20.0\ntime_s = 0.5\n'
        "[specs]\nmax_settling_time_s = 10.0\nmax_roll_deg = 25.0\n"
    )
    assert main(["simulate", str(path), "--strict"]) == 0
    out = capsys.readouterr().out
    assert "mine" in out
    assert "travel" in out
    assert "pass" in out
    case = fly(scenario=str(path))
    assert case.metrics.axes.travel.final_deg == pytest.approx(-20.0, abs=0.1)
    # Any scenario flies with another design from the command line.
    assert main(["simulate", "travel+30", "--controller", "travel-lqservo", "--strict"]) == 0


@pytest.mark.parametrize(
    ("steps", "message"),
    [
        ("size_deg = 800.0\ntime_s = 1.0", "takes the travel reference to 800 deg"),
        ("size_deg = nan\ntime_s = 1.0", "steps[0].size_deg=nan is not finite; valid: a finite non-zero number, deg"),
        ("size_deg = 500.0\ntime_s = 1.0\n[[steps]]\naxis = 'travel'\nsize_deg = 300.0\ntime_s = 2.0", "to 800 deg"),
        ("size_deg = -721.0\ntime_s = 1.0", "within +-720 deg"),
    ],
)
def test_bad_travel_steps_exit_2(tmp_path, capsys, steps, message):
    path = tmp_path / "bad.toml"
    path.write_text(f'duration_s = 5.0\ncontroller = "travel-dofb"\n[[steps]]\naxis = "travel"\n{steps}\n')
    assert main(["simulate", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_the_coupled_designs_refuse_the_locked_rig_and_roll_steps(capsys):
    assert main(["simulate", "travel+30", "--travel", "locked"]) == 2
    assert "the coupled travel designs fly the free rig only" in capsys.readouterr().err
    assert main(["simulate", "roll+15", "--controller", "travel-dofb"]) == 2
    assert "roll is its inner variable" in capsys.readouterr().err
    with pytest.raises(InputError, match="need the free rig"):
        design_controllers(controller="travel-lqservo", tuning=load_tuning("table3"), params=Params(), travel="locked")
    with pytest.raises(InputError, match="has no \\[travel\\] table"):
        design_controllers(controller="travel-dofb", tuning=load_tuning("report-lqr"), params=Params())
    with pytest.raises(InputError, match="controller='nope' is not valid; valid: lqr, lqservo, dofb, travel-lqservo"):
        resolve_options(scenario="travel+30", controller="nope")
    assert load_scenario("travel+30").controller == "travel-dofb"


def test_design_command_designs_the_coupled_controllers(capsys):
    """``heli-mj design --controller travel-*``: gains, margins and the linear travel step, text and JSON."""
    import json

    from heli_mj import cli

    assert cli.main(["design", "--controller", "travel-dofb"]) == 0
    text = capsys.readouterr().out
    assert "18 closed-loop poles" in text
    assert "loop broken at V_cyc" in text
    assert cli.main(["design", "--controller", "travel-lqservo", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    step = d["coupled"]["step"]
    assert d["controller"] == "travel-lqservo"
    assert step["settling_time_s"] < 10.0
    assert abs(step["peak_roll_deg"]) < 25.0
    assert all(z[0] < 0 for z in d["coupled"]["closed_loop_poles"])
    assert cli.main(["design", "--controller", "travel-dofb", "--travel", "locked"]) == 2
    assert "free rig" in capsys.readouterr().err
