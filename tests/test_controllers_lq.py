"""The one controller layer (controllers.lq): every design follows one protocol, per-axis is the one-channel case."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers import Design, dofb, load_tuning, lq_servo, lqe, lqr
from controllers.compensator import Compensator
from controllers.coupled import coupled_dofb, coupled_lq_servo
from controllers.discrete import Signals, discretise
from controllers.lq import Plant, kalman, one_channel_plant, servo
from controllers.weights import bryson_weights
from heli_mj.linear.analytic import analytic_model
from heli_mj.linear.linearize import linearize

TUNING = load_tuning("table3")


def _roll() -> control.StateSpace:
    return analytic_model().subsystem("roll").ss()


def _designs() -> dict[str, object]:
    plant, t = _roll(), TUNING.axis("roll")
    free = linearize(travel="free").model.ss()
    travel = TUNING.travel
    assert travel is not None
    q, r = bryson_weights(travel)
    return {
        "lqr": lqr(plant=plant, rho=t.rho),
        "lqservo": lq_servo(plant=plant, rho=t.rho, int_penalty=t.int_penalty),
        "dofb": dofb(plant=plant, tuning=t),
        "travel-lqservo": coupled_lq_servo(plant=free, q=q, r=r),
        "travel-dofb": coupled_dofb(plant=free, tuning=travel),
    }


def test_every_design_follows_the_protocol() -> None:
    for name, d in _designs().items():
        assert isinstance(d, Design), name
        g = d.gains
        nu = len(d.plant.inputs)
        assert g.K.shape[0] == nu, name
        assert len(d.margins()) == nu, name
        assert (g.L is not None) == (d.estimator_poles.size > 0), name
        assert len(d.poles) == len(d.regulator_poles) + len(d.estimator_poles), name
        comp = d.discretise(period=0.002)
        assert isinstance(comp, Compensator), name
        assert comp.nu == nu, name


def test_servo_is_the_hand_augmented_lqr() -> None:
    """``control.lqr(..., integral_action=-C)`` is the LQR on ``[[A, 0], [-C, 0]]``, ``[B; 0]`` (q5.m)."""
    p = one_channel_plant(_roll())
    n = p.n
    Q = np.diag([1.0, 0.0, 0.0, 3.0])
    s = servo(plant=p, Q=Q, R=0.5, what="test")
    A_aug = np.block([[p.A, np.zeros((n, 1))], [-p.C, np.zeros((1, 1))]])
    B_aug = np.vstack([p.B, np.zeros((1, 1))])
    K, _P, _E = control.lqr(A_aug, B_aug, Q, [[0.5]])
    np.testing.assert_allclose(s.K, K, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(s.A_aug, A_aug)


def test_per_axis_designs_are_the_one_channel_case() -> None:
    """The per-axis LQ servo, LQE and DOFB equal the MIMO layer on the plant with one channel."""
    plant, t = _roll(), TUNING.axis("roll")
    p: Plant = one_channel_plant(plant)
    n = p.n
    Q = np.zeros((n + 1, n + 1))
    Q[:n, :n], Q[n, n] = p.C.T @ p.C, t.int_penalty
    s = servo(plant=p, Q=Q, R=[[t.rho]], what="test")
    np.testing.assert_allclose(lq_servo(plant=plant, rho=t.rho, int_penalty=t.int_penalty).K, s.K, rtol=1e-12)
    L, _P, _QN, _poles = kalman(plant=p, r_ww=[t.r_ww], r_vv=[t.r_vv], what="test")
    np.testing.assert_allclose(lqe(plant=plant, r_ww=t.r_ww, r_vv=t.r_vv).L, L[:, 0], rtol=1e-12)
    d = dofb(plant=plant, tuning=t)
    comp = d.discretise(period=0.002)
    again = discretise(plant=p, K=s.K, L=L, period=0.002, signals=_local_signals(n))
    for field in ("Phi", "G", "H", "D", "Z0"):
        np.testing.assert_allclose(getattr(comp, field), getattr(again, field), rtol=1e-12, atol=1e-15)


def _local_signals(n: int) -> Signals:
    """A per-axis record's local names."""
    return Signals(
        references=("r",),
        sensed=("y",),
        states=tuple(f"x{i}" for i in range(n)),
        estimate=tuple(f"x_hat[{i}]" for i in range(n)),
        integrators=("xi",),
        outputs=("u",),
    )


@pytest.mark.parametrize("name", ["lqservo", "dofb", "travel-lqservo", "travel-dofb"])
def test_records_start_bumpless(name: str) -> None:
    """At an operating point the record's first output is the trim input it started from."""
    d = _designs()[name]
    assert isinstance(d, Design)
    comp = d.discretise(period=0.002)
    rng = np.random.default_rng(3)
    r, y, u = rng.normal(size=comp.nr), rng.normal(size=comp.ny), rng.normal(size=comp.nu)
    z = comp.initial_state(r=r, y=y, u=u)
    np.testing.assert_allclose(comp.output(z=z, r=r, y=y), u if comp.nu > 1 else u[0], rtol=1e-9, atol=1e-9)
