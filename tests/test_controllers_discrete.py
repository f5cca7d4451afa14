"""Discrete implementations (the designs' records, run by the test oracle's NumPy runners, and the LQE): convergence
to the continuous loop, bumpless start, anti-windup, batches."""

from __future__ import annotations

import itertools
import math

import control
import numpy as np
import pytest
import scipy.linalg
from oracle_controllers import DiscreteController, DiscreteDofb, DiscreteLqr, DiscreteLqServo, discrete_controller

from controllers import (
    DiscreteEstimator,
    dofb,
    load_tuning,
    lq_servo,
    lqr,
    zoh,
)
from heli_mj.linear.analytic import analytic_model
from heli_mj.plant.params import Params

R_STEP = math.radians(10.0)


def axis_plant(axis: str) -> control.StateSpace:
    return analytic_model(params=Params()).subsystem(axis).ss()


def plant_zoh(plant: control.StateSpace, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of the plant from the block matrix exponential (independent of controllers.zoh)."""
    n = plant.nstates
    M = scipy.linalg.expm(np.block([[plant.A, plant.B], [np.zeros((1, n + 1))]]) * T)
    return M[:n, :n], M[:n, n]


def simulate(ctrl: DiscreteController, plant: control.StateSpace, *, T: float, t_end: float, r: float) -> np.ndarray:
    """Sampled closed loop from rest: y_k at t = kT (plant discretised exactly)."""
    Phi, Gam = plant_zoh(plant, T)
    C = np.asarray(plant.C)[0]
    x = np.zeros(plant.nstates)
    n_steps = round(t_end / T)
    ys = np.empty(n_steps + 1)
    for k in range(n_steps + 1):
        y = C @ x
        ys[k] = y
        u = ctrl.output(r=r, y=y, x=x)
        ctrl.update(r=r, y=y, u_applied=u, saturated=False)
        x = Phi @ x + Gam * u
    return ys


def test_discrete_dofb_converges_to_continuous_as_period_shrinks() -> None:
    plant = axis_plant("roll")
    d = dofb(plant=plant, tuning=load_tuning().roll)
    errors = []
    periods = (1e-2, 1e-3, 1e-4)
    for T in periods:
        ys = simulate(DiscreteDofb(design=d, period=T), plant, T=T, t_end=3.0, r=R_STEP)
        t = np.arange(len(ys)) * T
        yc = control.step_response(d.closed_loop, T=t, squeeze=False).outputs[0, 0] * R_STEP
        errors.append(float(np.max(np.abs(ys - yc))) / R_STEP)
    # Measured: 1.39e-2, 1.35e-3, 1.35e-4 (first order in T).
    assert errors[0] < 0.05
    for coarse, fine in itertools.pairwise(errors):
        assert 6.0 < coarse / fine < 14.0


def test_discrete_lq_servo_converges_to_continuous() -> None:
    plant = axis_plant("pitch")
    t = load_tuning().pitch
    d = lq_servo(plant=plant, rho=t.rho, int_penalty=t.int_penalty)
    errors = []
    for T in (1e-2, 1e-3):
        ys = simulate(DiscreteLqServo(design=d, period=T), plant, T=T, t_end=8.0, r=R_STEP)
        tt = np.arange(len(ys)) * T
        yc = control.step_response(d.closed_loop, T=tt, squeeze=False).outputs[0, 0] * R_STEP
        errors.append(float(np.max(np.abs(ys - yc))) / R_STEP)
    assert 6.0 < errors[0] / errors[1] < 14.0


def test_discrete_lqr_is_the_static_law() -> None:
    plant = axis_plant("roll")
    d = lqr(plant=plant, rho=0.02)
    c = DiscreteLqr(design=d, period=0.001, batch_shape=(2,))
    x = np.array([[0.1, 0.2, 3.0], [-0.1, 0.0, 1.0]])
    r = np.array([0.3, -0.2])
    np.testing.assert_allclose(c.output(r=r, y=x[:, 0], x=x), d.Nbar * r - x @ d.K)
    # Not bumpless: initialize stores nothing, the law gives what it gives.
    c.initialize(r=r, y=x[:, 0], x=x, u=np.array([1.0, 2.0]))
    np.testing.assert_allclose(c.output(r=r, y=x[:, 0], x=x), d.Nbar * r - x @ d.K)
    assert c.nstate == 0
    assert c.state.shape == (2, 0)


def test_zoh_matches_the_block_exponential() -> None:
    plant = axis_plant("pitch")
    Phi, Gam = zoh(a=plant.A, b=plant.B, period=0.01)
    Phi_ref, Gam_ref = plant_zoh(plant, 0.01)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Gam[:, 0], Gam_ref, rtol=1e-12, atol=1e-15)


def test_estimator_matrices_are_the_exact_zoh_of_the_continuous_estimator() -> None:
    d = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    T = 0.005
    est = DiscreteEstimator(design=d.estimator, period=T)
    p = d.plant
    F = p.A - d.L @ p.C
    G = np.hstack([p.B, d.L])
    M = scipy.linalg.expm(np.block([[F, G], [np.zeros((2, 5))]]) * T)
    np.testing.assert_allclose(est.Phi, M[:3, :3], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.Gamma_u, M[:3, 3], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(est.Gamma_y, M[:3, 4], rtol=1e-10, atol=1e-14)


# ----- bumpless initialisation ---------------------------------------------------------------


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("T", [0.01, 0.001])
def test_dofb_initialize_is_bumpless(axis: str, T: float) -> None:
    d = dofb(plant=axis_plant(axis), tuning=load_tuning().axis(axis))
    c = DiscreteDofb(design=d, period=T, batch_shape=(3,))
    y = np.array([0.1, -0.2, 0.0])  # trimmed: r == y
    u = np.array([1.5, -0.7, 0.0])
    c.initialize(r=y, y=y, u=u)
    x_hat = c.state[..., :3]
    np.testing.assert_allclose(
        x_hat,
        -np.linalg.solve(
            d.plant.A - np.outer(d.L, d.plant.C[0]),
            (np.outer(u, d.plant.B[:, 0]) + np.outer(y, d.L)).T,
        ).T,
    )
    for _ in range(2000):
        out = c.output(r=y, y=y)
        np.testing.assert_allclose(out, u, rtol=0, atol=1e-12)
        c.update(r=y, y=y, u_applied=out, saturated=False)


def test_lq_servo_initialize_is_bumpless() -> None:
    t = load_tuning().roll
    d = lq_servo(plant=axis_plant("roll"), rho=t.rho, int_penalty=t.int_penalty)
    c = DiscreteLqServo(design=d, period=0.002, batch_shape=(2,))
    x = np.array([[0.05, 0.0, 2.0], [-0.1, 0.0, -4.0]])
    y = x[:, 0]
    u = np.array([0.8, -1.2])
    c.initialize(r=y, y=y, x=x, u=u)
    for _ in range(1000):
        out = c.output(r=y, y=y, x=x)
        np.testing.assert_allclose(out, u, rtol=0, atol=1e-12)
        c.update(r=y, y=y, u_applied=out, saturated=False)


def test_reset_zeroes_the_state() -> None:
    d = dofb(plant=axis_plant("pitch"), tuning=load_tuning().pitch)
    c = DiscreteDofb(design=d, period=0.01, batch_shape=(2, 3))
    c.initialize(r=0.1, y=0.1, u=1.0)
    assert c.state.shape == (2, 3, 4)
    assert np.any(c.state != 0)
    c.reset()
    np.testing.assert_array_equal(c.state, np.zeros((2, 3, 4)))
    np.testing.assert_array_equal(c.output(r=0.0, y=0.0), np.zeros((2, 3)))


# ----- anti-windup ---------------------------------------------------------------------------


def test_saturated_freezes_the_integrator_but_not_the_estimator() -> None:
    d = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    c = DiscreteDofb(design=d, period=0.01, batch_shape=(3,))
    c.set_state(state=np.array([[0.1, 0.2, 5.0, 0.3], [0.0, 0.0, 0.0, -0.2], [0.1, 0.0, 1.0, 0.05]]))
    before = c.state
    sat = np.array([True, False, True])
    r, y, u_applied = (
        np.array([0.5, 0.5, -0.5]),
        np.array([0.0, 0.1, 0.2]),
        np.array([5.0, 2.0, -5.0]),
    )
    for _ in range(50):
        c.update(r=r, y=y, u_applied=u_applied, saturated=sat)
    after = c.state
    np.testing.assert_array_equal(after[sat, 3], before[sat, 3])
    np.testing.assert_allclose(after[~sat, 3], before[~sat, 3] + 50 * 0.01 * (r - y)[~sat], atol=1e-12)
    # The estimator ran on the applied input, exactly as a stand-alone estimator would.
    est = DiscreteEstimator(design=d.estimator, period=0.01, batch_shape=(3,))
    est.set_state(state=before[:, :3])
    for _ in range(50):
        est.update(y=y, u_applied=u_applied)
    np.testing.assert_allclose(after[:, :3], est.estimate, rtol=1e-13, atol=1e-13)


def test_lq_servo_saturated_freezes_the_integrator() -> None:
    d = lq_servo(plant=axis_plant("pitch"), rho=0.15, int_penalty=20.0)
    c = DiscreteLqServo(design=d, period=0.01)
    c.set_state(state=[0.25])
    for _ in range(10):
        c.update(r=1.0, y=0.0, u_applied=5.0, saturated=True)
    assert c.state.tolist() == [0.25]
    c.update(r=1.0, y=0.0, u_applied=5.0, saturated=False)
    assert c.state[0] == pytest.approx(0.26)


# ----- batches -------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["lqr", "lqservo", "dofb"])
def test_batch_of_three_equals_three_controllers(kind: str) -> None:
    plant = axis_plant("roll")
    t = load_tuning().roll
    design = {
        "lqr": lambda: lqr(plant=plant, rho=t.rho),
        "lqservo": lambda: lq_servo(plant=plant, rho=t.rho, int_penalty=t.int_penalty),
        "dofb": lambda: dofb(plant=plant, tuning=t),
    }[kind]()
    T = 0.005
    batch = discrete_controller(design=design, period=T, batch_shape=(3,))
    singles = [discrete_controller(design=design, period=T) for _ in range(3)]
    rng = np.random.default_rng(5)
    for k in range(200):
        r = rng.normal(size=3) * 0.2
        y = rng.normal(size=3) * 0.2
        x = rng.normal(size=(3, 3))
        u_b = batch.output(r=r, y=y, x=x)
        sat = np.array([k % 3 == 0, False, k % 2 == 0])
        batch.update(r=r, y=y, u_applied=np.clip(u_b, -1, 1), saturated=sat)
        for i, s in enumerate(singles):
            u_i = s.output(r=r[i], y=y[i], x=x[i])
            assert np.shape(u_i) == ()
            assert float(u_i) == pytest.approx(float(u_b[i]), rel=1e-12, abs=1e-12)
            s.update(r=r[i], y=y[i], u_applied=np.clip(u_i, -1, 1), saturated=bool(sat[i]))
    np.testing.assert_allclose(batch.state, np.stack([s.state for s in singles]), rtol=1e-12, atol=1e-12)


def test_scalar_inputs_broadcast_over_the_batch() -> None:
    d = dofb(plant=axis_plant("pitch"), tuning=load_tuning().pitch)
    c = DiscreteDofb(design=d, period=0.01, batch_shape=(4,))
    c.initialize(r=0.0, y=0.0, u=0.0)
    c.update(r=0.1, y=0.0, u_applied=0.0, saturated=False)
    assert c.output(r=0.1, y=0.0).shape == (4,)
    assert isinstance(c, DiscreteController)


# ----- errors --------------------------------------------------------------------------------


def test_argument_errors_name_the_argument() -> None:
    d = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    c = DiscreteDofb(design=d, period=0.01, batch_shape=(3,))
    with pytest.raises(ValueError, match=r"y has shape \(2,\), which does not broadcast to \(3,\)"):
        c.update(r=0.0, y=np.zeros(2), u_applied=0.0, saturated=False)
    with pytest.raises(ValueError, match=r"saturated must be boolean"):
        c.update(r=0.0, y=0.0, u_applied=0.0, saturated=np.zeros(3))
    with pytest.raises(ValueError, match=r"period=0.0 must be > 0"):
        DiscreteDofb(design=d, period=0.0)
    with pytest.raises(TypeError, match=r"must be an LqServoDesign"):
        DiscreteLqServo(design=d, period=0.01)  # type: ignore[arg-type]
    servo = DiscreteLqServo(design=d.servo, period=0.01)
    with pytest.raises(ValueError, match=r"x is required"):
        servo.output(r=0.0, y=0.0)
    with pytest.raises(ValueError, match=r"x has shape \(2,\)"):
        servo.output(r=0.0, y=0.0, x=np.zeros(2))
