"""LQR (q4.m) and LQ servo (q5.m): closed forms, Riccati cross-checks, cost, and the report's claims."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controllers import load_tuning, lq_servo, lqr, step_metrics
from heli_mj.linear.analytic import analytic_model
from heli_mj.plant.params import Params, preset

AXES = ("roll", "pitch")


def axis_plant(axis: str, params: Params | None = None) -> control.StateSpace:
    return analytic_model(params=params or Params()).subsystem(axis).ss()


# ----- closed forms ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a", "b", "c", "rho"),
    [(-1.0, 2.0, 1.0, 0.1), (0.5, 1.0, 3.0, 2.0), (0.0, 5.0, 0.2, 0.02), (-6.0, 780.0, 1.0, 0.02)],
)
def test_lqr_scalar_closed_form(a: float, b: float, c: float, rho: float) -> None:
    """x' = a x + b u, Q = c^2, R = rho: P = rho (a + sqrt(a^2 + b^2 c^2 / rho)) / b^2, K = b P / rho."""
    d = lqr(plant=control.ss([[a]], [[b]], [[c]], [[0.0]]), rho=rho)
    P = rho * (a + math.sqrt(a * a + b * b * c * c / rho)) / (b * b)
    K = b * P / rho
    assert d.P[0, 0] == pytest.approx(P, rel=1e-10)
    assert d.K[0] == pytest.approx(K, rel=1e-10)
    assert d.poles[0].real == pytest.approx(a - b * K, rel=1e-10)
    # Nbar = -1 / (c (a - b K)^-1 b)
    assert d.Nbar == pytest.approx(-(a - b * K) / (c * b), rel=1e-10)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("rho", [0.02, 0.1, 1.0])
def test_lqr_matches_scipy_care(axis: str, rho: float) -> None:
    plant = axis_plant(axis)
    A, B, C = plant.A, plant.B, plant.C
    P = scipy.linalg.solve_continuous_are(A, B, C.T @ C, np.array([[rho]]))
    d = lqr(plant=plant, rho=rho)
    np.testing.assert_allclose(d.P, P, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d.K, (B.T @ P / rho).ravel(), rtol=1e-8)
    np.testing.assert_allclose(
        np.sort_complex(d.poles),
        np.sort_complex(np.linalg.eigvals(A - B @ d.K[None, :])),
        rtol=1e-9,
    )
    assert np.all(d.poles.real < 0)


@pytest.mark.parametrize("axis", AXES)
def test_lq_servo_matches_scipy_care(axis: str) -> None:
    plant = axis_plant(axis)
    A, B, C = plant.A, plant.B, plant.C
    rho, q = 0.05, 300.0
    A_aug = np.block([[A, np.zeros((3, 1))], [-C, np.zeros((1, 1))]])
    B_aug = np.vstack([B, [[0.0]]])
    Q = scipy.linalg.block_diag(C.T @ C, [[q]])
    P = scipy.linalg.solve_continuous_are(A_aug, B_aug, Q, np.array([[rho]]))
    d = lq_servo(plant=plant, rho=rho, int_penalty=q)
    np.testing.assert_allclose(d.A_aug, A_aug)
    np.testing.assert_allclose(d.B_aug, B_aug)
    np.testing.assert_allclose(d.Q, Q)
    np.testing.assert_allclose(d.P, P, rtol=1e-8, atol=1e-12)
    assert d.K.shape == (1, 4)  # (inputs, states): the one-channel case of the MIMO record
    np.testing.assert_allclose(d.K, B_aug.T @ P / rho, rtol=1e-8)
    assert d.K_i[0, 0] == d.K[0, -1]
    np.testing.assert_array_equal(d.K_x, d.K[:, :3])
    np.testing.assert_array_equal(d.R, [[rho]])


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize(("rho", "q"), [(0.1, 100.0), (0.15, 20.0), (0.05, 300.0), (1.0, 1.0)])
def test_lq_servo_integrator_gain_closed_form(axis: str, rho: float, q: float) -> None:
    """Return-difference equality at s -> 0: k_I^2 = q / rho, with k_I P(0) < 0 (negative feedback)."""
    plant = axis_plant(axis)
    d = lq_servo(plant=plant, rho=rho, int_penalty=q)
    k_I = d.K_i[0, 0]
    assert abs(k_I) == pytest.approx(math.sqrt(q / rho), rel=1e-8)
    assert k_I * float(np.real(plant.dcgain())) < 0


# ----- the report's claims on the linear model ----------------------------------------------


def test_report_lqr_roll_step() -> None:
    """q4.m, rho = 0.02: a 20 deg roll step settles (2 %) in about 1.5 s within |V_cyc| <= 5 V.

    Measured on the analytic roll plant at nominal damping: 1.573 s, peak 2.47 V (at t = 0,
    the Nbar r kick).
    """
    rho = load_tuning("report-lqr").roll.rho
    assert rho == 0.02
    d = lqr(plant=axis_plant("roll"), rho=rho)
    m = step_metrics(closed_loop=d.closed_loop, step_size=math.radians(20.0))
    assert m.settling_time_s == pytest.approx(1.5, abs=0.2)
    assert m.peak_input_V <= 5.0
    assert m.peak_input_V == pytest.approx(d.Nbar * math.radians(20.0), rel=1e-9)


@pytest.mark.parametrize("axis", AXES)
def test_lqr_nbar_gives_unit_dc_gain(axis: str) -> None:
    d = lqr(plant=axis_plant(axis), rho=0.02)
    assert float(np.real(d.closed_loop.dcgain()[0, 0])) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("params", [Params(), preset("worst")], ids=["nominal", "worst"])
def test_lq_servo_zero_steady_state_error(axis: str, params: Params) -> None:
    """Designed on the nominal plant, the integrator removes the step error even on the worst-case one."""
    t = load_tuning().axis(axis)
    d = lq_servo(plant=axis_plant(axis), rho=t.rho, int_penalty=t.int_penalty)
    # The same gains on the (possibly different) true plant.
    true = axis_plant(axis, params)
    A, B, C = true.A, true.B, true.C
    A_aug = np.block([[A, np.zeros((3, 1))], [-C, np.zeros((1, 1))]])
    B_aug = np.vstack([B, [[0.0]]])
    Acl = A_aug - B_aug @ d.K
    assert np.all(np.linalg.eigvals(Acl).real < 0)
    Bcl = np.array([[0.0], [0.0], [0.0], [1.0]])
    Ccl = np.hstack([C, [[0.0]]])
    dc = float((-Ccl @ np.linalg.solve(Acl, Bcl))[0, 0])
    assert dc == pytest.approx(1.0, abs=1e-12)
    r = math.radians(20.0)
    tt = np.linspace(0.0, 40.0, 4001)
    y = control.step_response(control.ss(Acl, Bcl, Ccl, 0.0), T=tt).outputs * r
    assert abs(y[-1] - r) < 1e-6 * r


# ----- optimality: the simulated cost is x0' P x0 --------------------------------------------


def _cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float, K: np.ndarray, x0: np.ndarray) -> float:
    """J = int_0^inf x'Qx + u'Ru dt with u = -K x, integrated numerically alongside the state."""
    n = len(x0)
    Acl = A - B @ K[None, :]
    W = Q + R * np.outer(K, K)

    def rhs(_t: float, z: np.ndarray) -> np.ndarray:
        x = z[:n]
        return np.concatenate([Acl @ x, [x @ W @ x]])

    slowest = float(np.min(np.abs(np.linalg.eigvals(Acl).real)))
    t_end = 40.0 / slowest  # exp(-80): the tail is far below the tolerance
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([x0, [0.0]]), method="DOP853", rtol=1e-11, atol=1e-14)
    assert sol.success
    return float(sol.y[n, -1])


@pytest.mark.parametrize("axis", AXES)
def test_lqr_simulated_cost_is_x0_P_x0(axis: str) -> None:
    plant = axis_plant(axis)
    A, B = plant.A, plant.B
    d = lqr(plant=plant, rho=0.02)
    rng = np.random.default_rng(7)
    for _ in range(3):
        # angle (rad), rate (rad/s), rotor speed (rad/s) at plausible scales
        x0 = rng.normal(size=3) * np.array([0.3, 0.5, 20.0])
        J = _cost(A, B, d.Q, d.rho, d.K, x0)
        assert J == pytest.approx(x0 @ d.P @ x0, rel=1e-7)
        # Any other gain costs more from the same x0.
        for scale in (0.9, 1.1):
            K_other = d.K * scale
            assert _cost(A, B, d.Q, d.rho, K_other, x0) > J * (1 + 1e-6)
        K_other = d.K + rng.normal(size=3) * 0.05 * np.abs(d.K)
        assert _cost(A, B, d.Q, d.rho, K_other, x0) > J


def test_lq_servo_simulated_cost_is_z0_P_z0() -> None:
    plant = axis_plant("roll")
    d = lq_servo(plant=plant, rho=0.1, int_penalty=100.0)
    z0 = np.array([0.2, -0.1, 5.0, 0.05])
    J = _cost(d.A_aug, d.B_aug, d.Q, d.R[0, 0], d.K[0], z0)
    assert J == pytest.approx(z0 @ d.P @ z0, rel=1e-7)


# ----- errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize("rho", [0.0, -1.0, math.nan, math.inf])
def test_bad_rho_is_a_value_error(rho: float) -> None:
    with pytest.raises(ValueError, match=r"rho=") as info:
        lqr(plant=axis_plant("roll"), rho=rho)
    assert repr(rho) in str(info.value)


@pytest.mark.parametrize("rho", ["0.1", None, True])
def test_non_number_rho_is_a_type_error(rho: object) -> None:
    with pytest.raises(TypeError, match=r"rho=.*not a real number"):
        lqr(plant=axis_plant("roll"), rho=rho)  # type: ignore[arg-type]


@pytest.mark.parametrize("q", [0.0, -5.0, math.nan])
def test_bad_int_penalty(q: float) -> None:
    with pytest.raises(ValueError, match=r"int_penalty="):
        lq_servo(plant=axis_plant("pitch"), rho=0.1, int_penalty=q)


def test_plant_must_be_continuous_siso_strictly_proper() -> None:
    full = analytic_model().ss()
    with pytest.raises(ValueError, match=r"SISO .*2 inputs and 3 outputs"):
        lqr(plant=full, rho=0.1)
    with pytest.raises(ValueError, match=r"strictly proper"):
        lqr(plant=control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.5]]), rho=0.1)
    with pytest.raises(ValueError, match=r"continuous-time"):
        lqr(plant=control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.01), rho=0.1)
    with pytest.raises(TypeError, match=r"control.StateSpace"):
        lqr(plant=control.tf([1.0], [1.0, 1.0]), rho=0.1)  # type: ignore[arg-type]


def test_unstabilisable_plant_is_a_clear_value_error() -> None:
    plant = control.ss([[1.0, 0.0], [0.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    with pytest.raises(ValueError, match=r"lqr\(rho=1.0\): the Riccati equation has no stabilising solution"):
        lqr(plant=plant, rho=1.0)
