"""LQE (q6.m): closed form, the report's dual-LQR formulation, and error decay."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg

from controllers import DiscreteEstimator, load_tuning, lqe
from heli_mj.linear.analytic import analytic_model
from heli_mj.plant.params import Params, preset

AXES = ("roll", "pitch")


def axis_plant(axis: str, params: Params | None = None) -> control.StateSpace:
    return analytic_model(params=params or Params()).subsystem(axis).ss()


@pytest.mark.parametrize(
    ("a", "b", "c", "r_ww", "r_vv"),
    [(-1.0, 2.0, 1.0, 1.0, 0.1), (0.5, 1.0, 3.0, 0.2, 2.0), (-6.0, 780.0, 1.0, 10.0, 0.4)],
)
def test_lqe_scalar_closed_form(a: float, b: float, c: float, r_ww: float, r_vv: float) -> None:
    """2 a P - c^2 P^2 / r_vv + b^2 r_ww = 0: P = r_vv (a + sqrt(a^2 + c^2 b^2 r_ww / r_vv)) / c^2."""
    d = lqe(plant=control.ss([[a]], [[b]], [[c]], [[0.0]]), r_ww=r_ww, r_vv=r_vv)
    P = r_vv * (a + math.sqrt(a * a + c * c * b * b * r_ww / r_vv)) / (c * c)
    assert d.P[0, 0] == pytest.approx(P, rel=1e-10)
    assert d.L[0] == pytest.approx(P * c / r_vv, rel=1e-10)
    assert d.poles[0].real == pytest.approx(a - d.L[0] * c, rel=1e-10)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("name", ["table3", "report-lqe", "report-dofb-first"])
def test_lqe_matches_q6_dual_lqr_and_scipy(axis: str, name: str) -> None:
    """q6.m: L = lqr(A', C', B Rww B', Rvv)'; the same from the filter CARE solved directly."""
    t = load_tuning(name).axis(axis)
    plant = axis_plant(axis)
    A, B, C = plant.A, plant.B, plant.C
    d = lqe(plant=plant, r_ww=t.r_ww, r_vv=t.r_vv)
    K_dual, _, _ = control.lqr(A.T, C.T, B * t.r_ww @ B.T, np.array([[t.r_vv]]))
    np.testing.assert_allclose(d.L, np.asarray(K_dual).ravel(), rtol=1e-8)
    P = scipy.linalg.solve_continuous_are(A.T, C.T, B * t.r_ww @ B.T, np.array([[t.r_vv]]))
    np.testing.assert_allclose(d.P, P, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(d.L, (P @ C.T / t.r_vv).ravel(), rtol=1e-8)
    np.testing.assert_allclose(
        np.sort_complex(d.poles),
        np.sort_complex(np.linalg.eigvals(A - np.outer(d.L, C[0]))),
        rtol=1e-9,
    )


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("params", [Params(), preset("worst")], ids=["nominal", "worst"])
def test_estimation_error_decays_from_random_initial_errors(axis: str, params: Params) -> None:
    """Plant and estimator run together under a step input; the error e = x - x_hat dies out."""
    t = load_tuning("report-lqe").axis(axis)
    plant = axis_plant(axis, params)
    A, B, C = plant.A, plant.B, plant.C
    d = lqe(plant=plant, r_ww=t.r_ww, r_vv=t.r_vv)
    L = d.L[:, None]
    # [x, x_hat]' = [[A, 0], [L C, A - L C]] [x, x_hat] + [B; B] u
    big = control.ss(np.block([[A, np.zeros((3, 3))], [L @ C, A - L @ C]]), np.vstack([B, B]), np.eye(6), 0.0)
    slowest = float(np.min(np.abs(d.poles.real)))
    tt = np.linspace(0.0, 25.0 / slowest, 5001)
    u = np.full_like(tt, math.radians(10.0) / float(np.real(plant.dcgain())))  # steps y by ~10 deg
    rng = np.random.default_rng(3)
    for _ in range(5):
        x0 = rng.normal(size=3) * np.array([0.3, 0.5, 20.0])
        xhat0 = rng.normal(size=3) * np.array([0.3, 0.5, 20.0])
        resp = control.forced_response(big, T=tt, U=u, X0=np.concatenate([x0, xhat0]))
        e = resp.states[:3] - resp.states[3:]
        e_norm = np.linalg.norm(e, axis=0)
        assert e_norm[-1] < 1e-8 * e_norm[0]
        # and it follows the error dynamics e' = (A - L C) e exactly
        free = control.initial_response(d.error_dynamics, T=tt, X0=x0 - xhat0)
        np.testing.assert_allclose(e, free.states, atol=1e-9 * e_norm[0])


def test_discrete_estimator_error_decays() -> None:
    """Sampled estimator on the exactly discretised plant (u = 0, random x and x_hat).

    With y held over each period the error carries an O(T) term while the plant
    moves; it dies out with the (stable) plant's own motion.
    """
    t = load_tuning("report-lqe").roll
    plant = axis_plant("roll")
    d = lqe(plant=plant, r_ww=t.r_ww, r_vv=t.r_vv)
    T = 0.005
    M = scipy.linalg.expm(np.block([[plant.A, plant.B], [np.zeros((1, 4))]]) * T)
    Phi, Gam = M[:3, :3], M[:3, 3]
    rng = np.random.default_rng(11)
    est = DiscreteEstimator(design=d, period=T, batch_shape=(4,))
    x = rng.normal(size=(4, 3)) * np.array([0.3, 0.5, 20.0])
    est.set_state(state=rng.normal(size=(4, 3)) * np.array([0.3, 0.5, 20.0]))
    e0 = np.linalg.norm(x - est.estimate, axis=-1)
    for _ in range(int(40.0 / T)):
        y = x @ plant.C[0]
        est.update(y=y, u_applied=0.0)
        x = x @ Phi.T + 0.0 * Gam
    e = np.linalg.norm(x - est.estimate, axis=-1)
    assert np.all(e < 1e-6 * e0)
    np.testing.assert_allclose(est.output_estimate(), est.estimate @ plant.C[0])


def test_r_ww_zero_is_the_open_loop_estimator() -> None:
    d = lqe(plant=axis_plant("pitch"), r_ww=0.0, r_vv=1.0)
    np.testing.assert_allclose(d.L, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("r_ww", "r_vv", "match"),
    [
        (-1.0, 1.0, "r_ww=-1.0"),
        (1.0, 0.0, "r_vv=0.0"),
        (1.0, math.inf, "r_vv=inf"),
        (math.nan, 1.0, "r_ww=nan"),
    ],
)
def test_bad_noise_intensities(r_ww: float, r_vv: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        lqe(plant=axis_plant("roll"), r_ww=r_ww, r_vv=r_vv)
