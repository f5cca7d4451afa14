"""Disturbances, faults and the health monitor (heli_mj.sim.faults), flown by the compiled kernel.

The NumPy oracle (tests/oracle_engine.py) models no disturbances or faults (it refuses them), so the kernel's
faults are checked here against first principles: a clean twin run (identical up to the onset, bit for bit)
and the physics the fault claims (MuJoCo's mass matrix and Jacobians, the actuator's gain, the encoder's
reading). The fault-free path stays equal to the oracle: tests/test_kernel.py, unchanged.
"""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from oracle_engine import run_engine

from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.plant.model import build_model, indices
from heli_mj.plant.params import Params
from heli_mj.sim import faults as F
from heli_mj.sim.cases import fly
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import ScenarioError, load_scenario, parse_scenario, scenario_names, table2_names
from heli_mj.sim.setup import COUPLED_CONTROLLERS, OUTPUT_FEEDBACK, prepare_runs, resolve_options
from heli_mj.sim.simulate import simulate

H = 0.001  # the model's timestep, s
#: Dof addresses of the free rig's joints (roll, pitch, travel), from the model's names.
DOF = indices(build_model(params=Params(), travel="free", scene=False)).dof

BASE = {
    "duration_s": 3.0,
    "controller": "dofb",
    "tuning": "table3",
    "travel": "free",
    "initial": {"roll_deg": 0.0, "pitch_deg": 0.0},
}


def scenario(**extra):
    return parse_scenario({**BASE, **extra}, name="t")


def code_of(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def _step(t):
    return round(t / H)


def _qacc_of(result, k, *, qfrc=None, site=None, force=None):
    """(M + h D)^-1 applied to a generalized force at sample k's state (implicitfast: damping implicit)."""
    model = build_model(params=Params(), travel="free", scene=False)
    data = mujoco.MjData(model)
    data.qpos[:] = result.qpos[k]
    mujoco.mj_forward(model, data)
    f = np.zeros(model.nv)
    if qfrc is not None:
        f += qfrc
    if site is not None:
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, model.site(site).id)
        f += jacp.T @ force
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return np.linalg.solve(M + H * np.diag(model.dof_damping), f)


def test_torque_step_gives_the_expected_acceleration():
    tau, t0 = 0.02, 1.0
    sc = scenario(disturbances=[{"kind": "torque", "axis": "roll", "shape": "step", "start_s": t0, "amplitude": tau}])
    clean, hit = simulate(scenario=scenario()), simulate(scenario=sc)
    k0 = _step(t0)
    for sig in ("phi", "phi_dot", "theta_dot", "V_front"):
        np.testing.assert_array_equal(hit[sig][: k0 + 1], clean[sig][: k0 + 1])  # identical up to the onset
    f = np.zeros(3)
    f[DOF["roll"]] = tau
    dqacc = _qacc_of(clean, k0, qfrc=f)
    d_rate = hit["phi_dot"][k0 + 1] - clean["phi_dot"][k0 + 1]
    assert d_rate == pytest.approx(H * dqacc[DOF["roll"]], rel=1e-3)
    assert d_rate > 0


def test_constant_roll_torque_is_rejected_by_the_integrator():
    """A roll torque step on the locked rig: the DOFB's integrator brings roll back (zero static error)."""
    sc = dataclasses.replace(
        scenario(
            duration_s=12.0,
            disturbances=[{"kind": "torque", "axis": "roll", "shape": "step", "start_s": 1.0, "amplitude": 0.02}],
        ),
        travel="locked",
    )
    r = simulate(scenario=sc)
    phi = np.degrees(r["phi"])
    assert np.max(phi) > 0.3  # the torque moved it ...
    assert abs(np.mean(phi[r.time > 11.0])) < 0.02  # ... and the integrator took it back


def test_force_at_a_site_acts_through_its_jacobian():
    f_n, t0 = 0.3, 1.0
    dist = {
        "kind": "force",
        "site": "rotor_front",
        "direction": [0, 0, 2],
        "shape": "pulse",
        "start_s": t0,
        "duration_s": 0.5,
        "amplitude": f_n,
    }
    clean, hit = simulate(scenario=scenario()), simulate(scenario=scenario(disturbances=[dist]))
    k0 = _step(t0)
    np.testing.assert_array_equal(hit["theta"][: k0 + 1], clean["theta"][: k0 + 1])
    dqacc = _qacc_of(clean, k0, site="rotor_front", force=np.array([0.0, 0.0, f_n]))
    for axis, sig in (("roll", "phi_dot"), ("pitch", "theta_dot")):
        assert hit[sig][k0 + 1] - clean[sig][k0 + 1] == pytest.approx(H * dqacc[DOF[axis]], rel=1e-3, abs=1e-12)
    assert hit["theta_dot"][k0 + 1] > clean["theta_dot"][k0 + 1]  # lifting the front rotor pitches up


def test_frozen_encoder_holds_and_dropout_reads_zero():
    t0, t1 = 1.5, 2.0
    steps = [{"axis": "pitch", "size_deg": 10.0, "time_s": 1.0}]
    frozen = simulate(
        scenario=scenario(steps=steps, faults=[{"kind": "encoder_frozen", "axis": "pitch", "start_s": t0, "end_s": t1}])
    )
    k0, k1 = _step(t0), _step(t1)
    meas, true = frozen["theta_meas"], frozen["theta"]
    assert np.all(meas[k0:k1] == meas[k0 - 1])  # holds the last reading before the fault
    assert np.ptp(true[k0:k1]) > math.radians(1.0)  # while the rig moves
    assert meas[k1] == true[k1]  # reads again after end_s (no quantisation or noise here)
    dropped = simulate(scenario=scenario(faults=[{"kind": "encoder_dropout", "axis": "roll", "start_s": t0}]))
    assert np.all(dropped["phi_meas"][k0:] == 0.0)
    assert np.all(dropped["phi_meas"][:k0] == dropped["phi"][:k0])


@pytest.mark.parametrize(("kind", "fraction"), [("thrust_loss", 0.2), ("rotor_dead", 1.0)])
def test_thrust_loss_scales_the_rotor_gain(kind, fraction):
    t0, t1 = 1.0, 2.0
    fault = {"kind": kind, "rotor": "back", "start_s": t0, "end_s": t1}
    if kind == "thrust_loss":
        fault["fraction"] = fraction
    opts = resolve_options(scenario=scenario(faults=[fault]), timestep=H)
    prep = prepare_runs(opts=opts, params=[Params()], design_params=Params(), seeds=[0])
    gain = float(prep.models[0].actuator_gainprm[prep.inputs.idx.rotor_ctrl[1], 0])
    r = simulate(scenario=scenario(faults=[fault]))
    w = Params().rotor_speed_per_volt
    k0, k1 = _step(t0), _step(t1)
    per_speed = r["thrust_back"] / r["omega_back"]  # thrust per rad/s = gain / w
    np.testing.assert_allclose(per_speed[:k0], gain / w, rtol=1e-12)
    np.testing.assert_allclose(per_speed[k0:k1], (1 - fraction) * gain / w, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(per_speed[k1:], gain / w, rtol=1e-12)
    # The run's model has its own gain back when the run ends.
    prep2 = prepare_runs(opts=opts, params=[Params()], design_params=Params(), seeds=[0])
    from heli_mj.sim import kernel

    kernel.run(prep=prep2, nthread=1)
    assert prep2.models[0].actuator_gainprm[prep2.inputs.idx.rotor_ctrl[1], 0] == gain


def test_voltage_bias_adds_to_the_rotor_and_amplifier_limit_clips():
    t0 = 1.0
    clean = simulate(scenario=scenario())
    biased = simulate(
        scenario=scenario(faults=[{"kind": "voltage_bias", "rotor": "front", "bias_V": 0.2, "start_s": t0}])
    )
    k0 = _step(t0)
    assert biased["V_front"][k0] - clean["V_front"][k0] == pytest.approx(0.2, abs=1e-12)
    assert biased["V_back"][k0] == clean["V_back"][k0]
    assert biased["V_front"][k0 - 1] == clean["V_front"][k0 - 1]
    clipped = simulate(scenario=scenario(faults=[{"kind": "amplifier_limit", "limit_V": 0.3, "start_s": t0}]))
    assert np.max(np.abs(clipped["V_front"][k0:])) <= 0.3
    assert np.max(np.abs(clipped["V_front"][:k0])) > 0.3  # hover needs ~0.41 V a rotor: it clipped


def test_engine_refuses_faults():
    opts = resolve_options(
        scenario=scenario(faults=[{"kind": "rotor_dead", "rotor": "front", "start_s": 1.0}]), timestep=H
    )
    prep = prepare_runs(opts=opts, params=[Params()], design_params=Params(), seeds=[0])
    with pytest.raises(InputError, match="models no disturbances or faults"):
        run_engine(backend=None, controllers={}, inp=prep.inputs)


SHIPPED = {
    "gust-roll": ("innovation", 1.0),
    "thrust-loss-back": ("innovation", 1.0),
    "encoder-frozen-pitch": ("innovation", 0.5),
    "amp-clip-3v": ("saturation", 1.0),
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_fault_scenarios_pass_and_raise_their_alarm(name):
    kind, delay = SHIPPED[name]
    case = fly(scenario=name)
    m = case.metrics
    assert m.passed, {k: v for k, v in m.specs.items() if not v.passed}
    assert m.specs[f"alarm_{kind}"].passed
    hits = [a for a in m.alarms if a["kind"] == kind]
    assert hits
    assert 0.0 <= hits[0]["delay_s"] <= delay
    assert m.false_alarms == 0
    assert m.rejection is not None
    assert set(m.rejection) == {"roll", "pitch"}
    assert load_scenario(name).expect_alarms == (kind,)


def test_expect_alarm_spec_fails_when_the_alarm_is_missing():
    sc = scenario(
        disturbances=[
            {"kind": "torque", "axis": "roll", "shape": "pulse", "start_s": 1.0, "duration_s": 0.1, "amplitude": 1e-4}
        ],
        specs={"expect_alarm": "saturation"},
    )
    m = fly(scenario=sc).metrics
    assert not m.specs["alarm_saturation"].passed
    assert not m.passed


@pytest.mark.parametrize("travel", ["free", "locked"])
def test_no_false_alarms_on_the_fault_free_table2_cases(travel):
    for name in table2_names():
        r = simulate(scenario=name, travel=travel, quantize=True, noise_deg=0.02, seed=0)
        assert r.status == "ok"
        assert r.alarms == (), (name, travel, r.alarms)


def test_no_false_alarms_on_any_fault_free_shipped_scenario():
    """Every other fault-free shipped scenario on the rigs it flies (the sensor model where the design reads it)."""
    for name in scenario_names():
        sc = load_scenario(name)
        if sc.faults or sc.disturbances or name in table2_names():
            continue
        rigs = ("free",) if sc.controller in COUPLED_CONTROLLERS else ("free", "locked")
        sensor = {"quantize": True, "noise_deg": 0.02, "seed": 0} if sc.controller in OUTPUT_FEEDBACK else {}
        for travel in rigs:
            r = simulate(scenario=name, travel=travel, **sensor)
            assert r.status == "ok"
            assert r.alarms == (), (name, travel, r.alarms)


def test_alarms_survive_npz_and_the_outputs(tmp_path):
    from heli_mj.sim.cases import write_outputs

    case = fly(scenario="gust-roll")
    paths = write_outputs(case=case, out_dir=tmp_path)
    back = Result.load_npz(paths[1])
    assert back.alarms == case.result.alarms
    assert back.info.scenario.disturbances == case.scenario.disturbances
    text = (tmp_path / f"{case.stem}.alarms.csv").read_text().splitlines()
    assert text[0] == "time_s,kind,axis,value,delay_s"
    assert text[1].split(",")[1:3] == ["innovation", "roll"]


def test_divergence_is_an_alarm():
    sc = scenario(
        duration_s=6.0,
        disturbances=[{"kind": "torque", "axis": "travel", "shape": "step", "start_s": 0.5, "amplitude": 20.0}],
    )
    r = simulate(scenario=sc)
    assert r.status.startswith("unstable")
    assert r.alarms[-1].kind == "divergence"
    assert r.alarms[-1].time_s == pytest.approx(r.time[-1] + H, abs=2 * H)


def test_encoder_dropout_raises_innovation():
    sc = scenario(
        initial={"roll_deg": 0.0, "pitch_deg": -5.0},
        faults=[{"kind": "encoder_dropout", "axis": "pitch", "start_s": 1.0}],
    )
    alarms = [a for a in simulate(scenario=sc).alarms if a.kind == "innovation"]
    assert alarms
    assert alarms[0].axis == "pitch"
    assert 1.0 <= alarms[0].time_s <= 1.0 + 0.05


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("[[faults]]\nkind = 'thrust_loss'\nrotor = 'back'\nfraction = 1.5\nstart_s = 1\n", "faults[0].fraction=1.5"),
        ("[[faults]]\nkind = 'thrust_loss'\nrotor = 'middle'\nfraction = 0.2\nstart_s = 1\n", "rotor='middle'"),
        ("[[faults]]\nkind = 'melt'\nstart_s = 1\n", "faults[0].kind='melt' is not valid; valid: thrust_loss"),
        ("[[faults]]\nkind = 'rotor_dead'\nrotor = 'back'\nstart_s = 9\n", "faults[0].start_s=9"),
        ("[[faults]]\nkind = 'rotor_dead'\nrotor = 'back'\nstart_s = 2\nend_s = 1\n", "faults[0].end_s=1"),
        ("[[faults]]\nkind = 'encoder_frozen'\naxis = 'pitch'\nstart_s = 1\nfraction = 2\n", "faults[0].fraction"),
        ("[[faults]]\nkind = 'amplifier_limit'\nlimit_V = -3\nstart_s = 1\n", "limit_V=-3"),
        (
            "[[disturbances]]\nkind = 'torque'\naxis = 'yaw'\nshape = 'step'\nstart_s = 1\namplitude = 1\n",
            "disturbances[0].axis='yaw'",
        ),
        (
            "[[disturbances]]\nkind = 'torque'\naxis = 'roll'\nshape = 'pulse'\nstart_s = 1\namplitude = 1\n",
            "duration_s",
        ),
        (
            (
                "[[disturbances]]\nkind = 'torque'\naxis = 'roll'\nshape = 'sinusoid'\nstart_s = 1\nduration_s = 1\n"
                "amplitude = 1\nfrequency_hz = 0\n"
            ),
            "frequency_hz=0",
        ),
        (
            "[[disturbances]]\nkind = 'force'\nsite = 'nose'\nshape = 'step'\nstart_s = 1\namplitude = 1\n",
            "site='nose' is not a site of the model; valid: rotor_front, rotor_back",
        ),
        (
            (
                "[[disturbances]]\nkind = 'force'\nsite = 'rotor_front'\ndirection = [0, 0, 0]\nshape = 'step'\n"
                "start_s = 1\namplitude = 1\n"
            ),
            "direction=[0, 0, 0]",
        ),
        ("[specs]\nexpect_alarm = 'smoke'\n", "expect_alarm='smoke'"),
    ],
)
def test_bad_disturbance_and_fault_entries_exit_2(tmp_path, capsys, body, needle):
    f = tmp_path / "bad.toml"
    f.write_text("duration_s = 5\ncontroller = 'dofb'\n" + body)
    assert code_of(["simulate", str(f)]) == 2
    assert needle in capsys.readouterr().err


def test_scenario_errors_are_input_errors():
    with pytest.raises(ScenarioError, match=r"faults\[0\]\.bias_V=30"):
        scenario(faults=[{"kind": "voltage_bias", "rotor": "front", "bias_V": 30, "start_s": 1.0}])
    assert issubclass(ScenarioError, InputError)


def test_innovation_threshold_rule():
    q = 2 * math.pi / 4096
    sigma = math.radians(0.02)
    assert F.innovation_threshold(axis="pitch", quant=0.0, noise=0.0) == F.INNOVATION_FLOOR["pitch"]
    big = math.radians(0.5)
    assert F.innovation_threshold(axis="roll", quant=q, noise=big) == pytest.approx(
        F.INNOVATION_K * math.sqrt(q**2 / 12 + big**2)
    )
    assert F.innovation_threshold(axis="roll", quant=q, noise=sigma) == F.INNOVATION_FLOOR["roll"]


def test_sinusoidal_torque_drives_roll_at_its_frequency():
    f_hz = 2.0
    dist = {"kind": "torque", "axis": "roll", "shape": "sinusoid", "start_s": 1.0, "duration_s": 8.0}
    sc = dataclasses.replace(
        scenario(duration_s=9.0, disturbances=[{**dist, "amplitude": 0.02, "frequency_hz": f_hz}]), travel="locked"
    )
    r = simulate(scenario=sc)
    window = r.time >= 3.0  # past the transient
    phi = r["phi"][window] - np.mean(r["phi"][window])
    spectrum = np.abs(np.fft.rfft(phi))
    freqs = np.fft.rfftfreq(phi.size, d=H)
    assert freqs[np.argmax(spectrum)] == pytest.approx(f_hz, abs=1 / 6.0)
    assert np.ptp(np.degrees(phi)) > 0.05


def test_shortening_a_run_before_its_fault_is_refused():
    sc = load_scenario("thrust-loss-back")
    with pytest.raises(ScenarioError, match="ends before the fault at t=6 s"):
        sc.with_duration(5.0)
    assert code_of(["simulate", "gust-roll", "--duration", "3"]) == 2
