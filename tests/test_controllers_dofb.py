"""DOFB (q7.m/q9.m): separation principle, compensator structure, tracking."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers import AxisTuning, DofbDesign, dofb, load_tuning, tuning_names
from heli_mj.linear.analytic import analytic_model
from heli_mj.plant.params import Params, preset

AXES = ("roll", "pitch")


def axis_plant(axis: str, params: Params | None = None) -> control.StateSpace:
    return analytic_model(params=params or Params()).subsystem(axis).ss()


def assert_same_poles(actual: np.ndarray, expected: np.ndarray, *, rtol: float = 1e-7) -> None:
    """Match two multisets of complex numbers greedily (nearest first)."""
    assert len(actual) == len(expected)
    left = list(np.asarray(actual, dtype=complex))
    scale = max(1.0, float(np.max(np.abs(expected))))
    for p in expected:
        i = int(np.argmin([abs(p - q) for q in left]))
        assert abs(left[i] - p) <= rtol * scale, (p, left[i])
        left.pop(i)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("name", tuning_names())
def test_closed_loop_poles_are_regulator_and_estimator_poles(axis: str, name: str) -> None:
    d = dofb(plant=axis_plant(axis), tuning=load_tuning(name).axis(axis))
    assert len(d.poles) == 7 + (d.estimator.plant.n - d.plant.n)  # [x, x_hat, xi], and d_hat with r_dd
    assert_same_poles(d.poles, np.concatenate([d.regulator_poles, d.estimator_poles]))
    assert_same_poles(np.linalg.eigvals(d.closed_loop.A), d.poles)
    assert np.all(d.poles.real < 0)


@pytest.mark.parametrize("axis", AXES)
def test_compensator_matrices(axis: str) -> None:
    plant = axis_plant(axis)
    t = load_tuning().axis(axis)
    d = dofb(plant=plant, tuning=t)
    A, B, C = plant.A, plant.B, plant.C
    Kx, kI, L = d.servo.K_x, d.servo.K_i[0, 0], d.L
    assert (d.K.shape, d.L.shape) == ((1, 4), (3, 1))  # K is (inputs, states) on every design, L (states, outputs)
    comp = d.compensator
    np.testing.assert_allclose(comp.A[:3, :3], A - B @ Kx - L @ C)
    np.testing.assert_allclose(comp.A[:3, 3:], -B * kI)
    np.testing.assert_allclose(comp.A[3, :], 0.0)
    np.testing.assert_allclose(comp.B, np.block([[np.zeros((3, 1)), L], [1.0, -1.0]]))
    np.testing.assert_allclose(comp.C, np.hstack([-Kx, [[-kI]]]))
    np.testing.assert_allclose(comp.D, 0.0)
    assert comp.input_labels == ["r", plant.output_labels[0]]
    assert comp.output_labels == plant.input_labels
    # Same gains as the separate designs.
    np.testing.assert_array_equal(d.K, d.servo.K)
    np.testing.assert_array_equal(d.L[:, 0], d.estimator.L)
    assert d.tuning == t


@pytest.mark.parametrize("axis", AXES)
def test_closed_loop_is_plant_with_compensator(axis: str) -> None:
    """Close the loop from the compensator's own matrices: same system as DofbDesign.closed_loop."""
    plant = axis_plant(axis)
    d = dofb(plant=plant, tuning=load_tuning().axis(axis))
    c = d.compensator
    A, B, C = plant.A, plant.B, plant.C
    Bc_r, Bc_y = c.B[:, :1], c.B[:, 1:]
    Acl = np.block([[A, B @ c.C], [Bc_y @ C, c.A]])
    np.testing.assert_allclose(d.closed_loop.A, Acl, atol=1e-12)
    np.testing.assert_allclose(d.closed_loop.B, np.vstack([np.zeros((3, 1)), Bc_r]))
    np.testing.assert_allclose(d.closed_loop.C[0], np.concatenate([C[0], np.zeros(4)]))
    np.testing.assert_allclose(d.closed_loop.C[1], np.concatenate([np.zeros(3), c.C[0]]))
    # The loop broken at the plant input closes (1 + L) onto the same poles.
    lp = d.loop(0)
    assert_same_poles(np.linalg.eigvals(lp.A - lp.B @ lp.C), d.poles)


def _true_closed_loop(d: DofbDesign, true: control.StateSpace) -> tuple[np.ndarray, ...]:
    """The compensator designed on one plant, closed around another: (Acl, Bcl, Ccl) for r -> y."""
    c = d.compensator
    A, B, C = true.A, true.B, true.C
    Acl = np.block([[A, B @ c.C], [c.B[:, 1:] @ C, c.A]])
    Bcl = np.vstack([np.zeros((3, 1)), c.B[:, :1]])
    Ccl = np.hstack([C, np.zeros((1, 4))])
    return Acl, Bcl, Ccl


@pytest.mark.parametrize(
    ("axis", "params"),
    [
        ("roll", Params()),
        ("roll", Params(L_p=0.2)),
        ("pitch", Params()),
        ("pitch", Params(M_q=0.9)),
        ("pitch", preset("worst")),
    ],
    ids=["roll-nominal", "roll-Lp0.2", "pitch-nominal", "pitch-Mq0.9", "pitch-worst"],
)
def test_dofb_tracks_a_step_without_error(axis: str, params: Params) -> None:
    """Designed on nominal damping (Table 3), run on another damping: DC gain r -> y is one."""
    d = dofb(plant=axis_plant(axis), tuning=load_tuning().axis(axis))
    Acl, Bcl, Ccl = _true_closed_loop(d, axis_plant(axis, params))
    assert np.all(np.linalg.eigvals(Acl).real < 0)
    assert float((-Ccl @ np.linalg.solve(Acl, Bcl))[0, 0]) == pytest.approx(1.0, abs=1e-12)


def test_table3_roll_dofb_loses_stability_at_worst_case_damping() -> None:
    """A measured finding, not a design goal: LQG loops have no guaranteed margins.

    The Table 3 roll DOFB designed at nominal L_p = 0.11 (GM 5.2 dB, PM 26 deg) is
    unstable on the plant with L_p = 0.02, the low end of the report's range
    (closed-loop pair at about +0.45 +- 4.0j; stable down to L_p ~ 0.05). The
    first DOFB tuning (report-dofb-first) stays stable there.
    """
    worst = axis_plant("roll", preset("worst"))
    table3 = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    Acl, _, _ = _true_closed_loop(table3, worst)
    assert np.max(np.linalg.eigvals(Acl).real) == pytest.approx(0.449, abs=0.01)
    first = dofb(plant=axis_plant("roll"), tuning=load_tuning("report-dofb-first").roll)
    Acl, _, _ = _true_closed_loop(first, worst)
    assert np.max(np.linalg.eigvals(Acl).real) < 0


def test_dofb_rejects_a_non_tuning() -> None:
    with pytest.raises(TypeError, match="AxisTuning"):
        dofb(plant=axis_plant("roll"), tuning={"rho": 0.1})  # type: ignore[arg-type]


def test_dofb_step_equals_lq_servo_step() -> None:
    """r enters only through xi, so the estimation error is never excited: same r -> y as the servo."""
    t = AxisTuning(rho=0.1, r_ww=1.0, r_vv=0.01, int_penalty=100.0)
    d = dofb(plant=axis_plant("roll"), tuning=t)
    tt = np.linspace(0.0, 5.0, 501)
    y_dofb = control.step_response(d.closed_loop, T=tt, squeeze=False).outputs
    y_servo = control.step_response(d.servo.closed_loop, T=tt, squeeze=False).outputs
    np.testing.assert_allclose(y_dofb, y_servo, atol=1e-9)
