"""The MJCF model: files, compilation, mass matrix, gravity and thrust torques, motor lag, hover."""

import math

import mujoco
import numpy as np
import pytest

from heli_mj.linear.analytic import travel_roll_inertia
from heli_mj.plant import names
from heli_mj.plant.model import (
    build_model,
    build_spec,
    indices,
    mass_matrix,
    model_dir,
    set_travel_rate_loss,
    step,
)
from heli_mj.plant.params import Params, preset

RNG_SEED = 20261212


def test_model_folder_has_menagerie_files():
    folder = model_dir()
    for f in ("quanser_3dof.xml", "scene.xml", "README.md", "CHANGELOG.md", "LICENSE"):
        assert (folder / f).is_file(), f


@pytest.mark.parametrize("scene", ["quanser_3dof.xml", "scene.xml"])
def test_scene_compiles_and_steps_under_random_voltages(scene):
    model = mujoco.MjModel.from_xml_path(str(model_dir() / scene))
    data = mujoco.MjData(model)
    idx = indices(model)
    rng = np.random.default_rng(RNG_SEED)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    for k in range(2000):
        if k % 100 == 0:
            data.ctrl[list(idx.rotor_ctrl)] = rng.uniform(-24, 24, size=2)
        step(model=model, data=data, idx=idx)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]


@pytest.mark.parametrize("travel", ["free", "locked"])
def test_built_rigs_step_without_warnings(travel):
    model = build_model(travel=travel)
    data = mujoco.MjData(model)
    idx = indices(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        data.ctrl[list(idx.rotor_ctrl)] = rng.uniform(-24, 24, size=2)
        step(model=model, data=data, idx=idx, nstep=100)
    assert all(w.number == 0 for w in data.warning)
    assert idx.travel_free == (travel == "free")


def _arrays(model):
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            out[name] = value
    return out


def test_shipped_xml_equals_nominal_build():
    shipped = mujoco.MjModel.from_xml_path(str(model_dir() / "quanser_3dof.xml"))
    built = build_model(params=Params(), scene=False)
    a, b = _arrays(shipped), _arrays(built)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_allclose(a[name], b[name], rtol=1e-9, atol=1e-12, err_msg=name)
    assert shipped.opt.timestep == built.opt.timestep


def test_variant_changes_only_what_it_should():
    worst = build_model(params=preset("worst"), scene=False)
    nominal = build_model(scene=False)
    idx = indices(worst)
    assert worst.dof_damping[idx.dof["roll"]] == pytest.approx(0.02)
    assert worst.dof_damping[idx.dof["pitch"]] == pytest.approx(0.1)
    np.testing.assert_array_equal(worst.body_mass, nominal.body_mass)


def _at(model, *, travel=0.0, pitch=0.0, roll=0.0):
    data = mujoco.MjData(model)
    idx = indices(model)
    data.qpos[idx.qpos["pitch"]] = pitch
    data.qpos[idx.qpos["roll"]] = roll
    if "travel" in idx.qpos:
        data.qpos[idx.qpos["travel"]] = travel
    mujoco.mj_forward(model, data)
    return data, idx


def test_mass_matrix_at_level_hover():
    p = Params()
    model = build_model(params=p, scene=False)
    data, idx = _at(model, travel=1.0)
    M = mass_matrix(model=model, data=data)
    t, q, r = idx.dof["travel"], idx.dof["pitch"], idx.dof["roll"]
    assert M[t, t] == pytest.approx(p.I_zz, rel=1e-12)
    assert M[q, q] == pytest.approx(p.I_yy, rel=1e-12)
    assert M[r, r] == pytest.approx(p.I_xx, rel=1e-12)
    assert M[t, q] == pytest.approx(0.0, abs=1e-12)
    assert M[q, r] == pytest.approx(0.0, abs=1e-12)
    # The 3-D rig's one off-diagonal term (the report's planar equations omit it).
    assert M[t, r] == pytest.approx(travel_roll_inertia(params=p), rel=1e-9)


def _gravity_closed_form(p, pitch, roll):
    """Generalised gravity forces of the 3-D rig derived by hand (see tests' docstring)."""
    tau_pitch = -p.M * p.g * p.l_theta * math.sin(pitch - p.theta_rest) + p.m * p.g * p.l_phi * (
        1 - math.cos(roll)
    ) * math.sin(pitch)
    tau_roll = -p.m * p.g * p.l_phi * math.sin(roll) * math.cos(pitch)
    return tau_pitch, tau_roll


def test_gravity_torques_on_random_states():
    """qfrc_bias at rest equals minus the gravity torques, on 50 random attitudes.

    The pitching assembly's centre of mass is l_theta from the pitch axis, below it at
    theta_rest; the heli's is l_phi below the roll axis. Rolling lifts the heli's centre
    of mass by l_phi (1 - cos phi), which adds m g l_phi (1 - cos phi) sin theta to the
    pitch torque, and pitching tilts the roll axis, scaling the roll torque by cos theta:
    at theta = 0 or phi = 0 these are the report's -M g l_theta sin(theta - theta_rest)
    and -m g l_phi sin(phi) exactly.
    """
    p = Params()
    model = build_model(params=p, scene=False)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        pitch = math.radians(rng.uniform(-25, 30))
        roll = math.radians(rng.uniform(-30, 30))
        data, idx = _at(model, travel=rng.uniform(-3, 3), pitch=pitch, roll=roll)
        tau_pitch, tau_roll = _gravity_closed_form(p, pitch, roll)
        assert -data.qfrc_bias[idx.dof["pitch"]] == pytest.approx(tau_pitch, rel=1e-9, abs=1e-12)
        assert -data.qfrc_bias[idx.dof["roll"]] == pytest.approx(tau_roll, rel=1e-9, abs=1e-12)
        assert data.qfrc_bias[idx.dof["travel"]] == pytest.approx(0.0, abs=1e-12)
    # The report's equations hold exactly where they are meant to (one axis at zero).
    for pitch in np.radians([-25, 0, 30]):
        data, idx = _at(model, pitch=pitch)
        assert -data.qfrc_bias[idx.dof["pitch"]] == pytest.approx(
            -p.M * p.g * p.l_theta * math.sin(pitch - p.theta_rest), rel=1e-9
        )
    data, idx = _at(model, pitch=math.radians(-25))
    assert data.qfrc_bias[idx.dof["pitch"]] == pytest.approx(0.0, abs=1e-12)  # rest is theta_rest


def test_thrust_torques():
    p = Params()
    model = build_model(params=p, scene=False)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        roll = math.radians(rng.uniform(-30, 30))
        pitch = math.radians(rng.uniform(-25, 30))
        data, idx = _at(model, pitch=pitch, roll=roll)
        vf, vb = rng.uniform(-5, 5, size=2)
        data.act[idx.rotor_act[0]], data.act[idx.rotor_act[1]] = vf, vb
        mujoco.mj_forward(model, data)
        w = p.rotor_speed_per_volt
        tau_cyc = p.K_tau * w * (vf - vb)
        tau_coll = p.K_tau * w * (vf + vb)
        assert data.qfrc_actuator[idx.dof["roll"]] == pytest.approx(tau_cyc * p.l_h, rel=1e-9)
        assert data.qfrc_actuator[idx.dof["pitch"]] == pytest.approx(tau_coll * p.l_boom * math.cos(roll), rel=1e-9)
        data, idx = _at(model, pitch=0.0, roll=roll)
        data.act[idx.rotor_act[0]], data.act[idx.rotor_act[1]] = vf, vb
        mujoco.mj_forward(model, data)
        # Positive roll tilts the thrust towards positive travel.
        assert data.qfrc_actuator[idx.dof["travel"]] == pytest.approx(tau_coll * p.l_boom * math.sin(roll), rel=1e-9)


def test_travel_rate_loss_is_the_report_kv_term():
    p = Params()
    model = build_model(params=p, scene=False)
    data, idx = _at(model)
    data.qvel[idx.dof["travel"]] = 0.7
    set_travel_rate_loss(model=model, data=data, idx=idx)
    mujoco.mj_forward(model, data)
    # tau_cyc and tau_coll each lose K_v psi_dot (eqs. 5-6): only the front rotor's thrust drops.
    assert data.qfrc_actuator[idx.dof["roll"]] == pytest.approx(-p.K_v * 0.7 * p.l_h, rel=1e-9)
    assert data.qfrc_actuator[idx.dof["pitch"]] == pytest.approx(-p.K_v * 0.7 * p.l_boom, rel=1e-9)


def test_motor_lag_reaches_63_percent_at_one_time_constant():
    p = Params()
    model = build_model(params=p, scene=False)
    data = mujoco.MjData(model)
    idx = indices(model)
    data.ctrl[idx.rotor_ctrl[0]] = 2.0
    tau = 1.0 / p.motor_pole
    n = round(tau / model.opt.timestep)
    fractions = []
    for _ in range(n):
        mujoco.mj_step(model, data)
        fractions.append(data.act[idx.rotor_act[0]] / 2.0)
    t = np.arange(1, n + 1) * model.opt.timestep
    np.testing.assert_allclose(fractions, 1 - np.exp(-t / tau), rtol=1e-9)
    assert fractions[-1] == pytest.approx(1 - math.exp(-1), abs=2e-3)  # 63.2 % at t = 1/6 s


def test_hover_keyframe_stays_still_open_loop():
    model = build_model()
    data = mujoco.MjData(model)
    idx = indices(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    step(model=model, data=data, idx=idx, nstep=10_000)
    drift = np.degrees(np.abs(data.qpos))
    assert data.time == pytest.approx(10.0)
    assert drift.max() < 0.01, drift


def test_hardware_stops_are_joint_limits():
    p = Params()
    model = build_model(params=p, scene=False)
    idx = indices(model)
    jp = model.joint("pitch")
    jr = model.joint("roll")
    np.testing.assert_allclose(jp.range, [math.radians(-27.5), math.radians(36)])
    np.testing.assert_allclose(jr.range, [math.radians(-32), math.radians(32)])
    assert not model.joint("travel").limited[0]
    # Full voltage drives the boom into its upper stop; the stop sensor sees it.
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    data.ctrl[list(idx.rotor_ctrl)] = 24.0
    step(model=model, data=data, idx=idx, nstep=3000)
    assert data.qpos[idx.qpos["pitch"]] == pytest.approx(math.radians(36), abs=math.radians(1))
    assert abs(data.sensordata[idx.stop_sensor["pitch_stop"]]) > 0


def test_locked_rig_has_no_travel():
    model = build_model(travel="locked", scene=False)
    assert model.nq == 2
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.JOINT_TRAVEL) == -1
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, names.TRAVEL_RATE_LOSS) == -1


def test_build_spec_rejects_unknown_rig():
    with pytest.raises(ValueError, match="travel='spinning' is not a rig; valid: free, locked"):
        build_spec(travel="spinning")  # type: ignore[arg-type]


def test_non_physical_inertia_is_refused():
    with pytest.raises(ValueError, match="non-physical inertia"):
        build_model(params=Params(I_yy=0.6))
