"""The expected pitch a schedule blends at: the reduced model of the pitch loop, its filter, the pass-through."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers.errors import DesignInputError
from controllers.schedule import Schedule
from controllers.smoothing import PASS_THROUGH, dominant_modes, expected, smoothing_filter
from controllers.tuning import load_tuning
from heli_mj.plant.params import Params
from heli_mj.sim.schedule import expected_pitch_model
from heli_mj.sim.setup import design_controllers

PERIOD = 0.002


def _pitch_loop(controller: str) -> tuple[control.StateSpace, int, int]:
    d = design_controllers(controller=controller, tuning=load_tuning("table3"), params=Params(), travel="free")
    block = "travel" if "travel" in d else "pitch"
    cl = d[block].closed_loop
    ins = list(cl.input_labels)
    return cl, ins.index("r_theta" if "r_theta" in ins else "r"), list(cl.output_labels).index("theta")


@pytest.mark.parametrize("controller", ["travel-dofb", "dofb"])
def test_the_filter_follows_the_pitch_loops_step(controller: str) -> None:
    """The reduced model, discretised, tracks the full linear closed loop's pitch step: within 1 % of the step
    for the coupled DOFB (its two real modes: 0.65 %), and nearer than the raw reference (1.0 at the step) for the
    per-axis DOFB, whose step needs three modes (a real one and a complex pair: the two-pole model misses by
    0.58); unit DC gain, at rest at the start."""
    cl, i, o = _pitch_loop(controller)
    poles, res = dominant_modes(A=np.asarray(cl.A), b=np.asarray(cl.B)[:, i], c=np.asarray(cl.C)[o])
    t = np.arange(0.0, 15.0, PERIOD)
    y = control.step_response(cl[o, i], t).outputs.ravel()
    ref = np.ones_like(t)
    ref[0] = 0.0
    pk = smoothing_filter(poles=poles, residues=res, period=PERIOD)
    e = expected(smoothing=pk, references=ref)
    assert e[0] == 0.0
    err = float(np.max(np.abs(e[1:] - y[:-1])))  # e_k responds to the reference applied at tick k
    assert err <= (0.01 if controller == "travel-dofb" else 0.6), err
    rest = np.linalg.solve(np.eye(2) - pk[:4].reshape(2, 2), pk[4:6])  # the filter's fixed point at r = 1
    np.testing.assert_allclose(rest, pk[6:8], rtol=1e-9, atol=1e-12)
    assert abs(rest[0] - 1.0) < 1e-9
    assert len(poles) == 2


def test_pass_through_is_the_reference_and_a_bad_filter_is_refused() -> None:
    r = np.radians([0.0, 5.0, 5.0, -3.0, 12.5])
    assert np.array_equal(expected(smoothing=PASS_THROUGH, references=r), r)
    assert np.array_equal(smoothing_filter(poles=(), residues=(), period=PERIOD), PASS_THROUGH)
    with pytest.raises(DesignInputError, match="stable"):
        smoothing_filter(poles=(0.5 + 0j,), residues=(1.0 + 0j,), period=PERIOD)
    with pytest.raises(DesignInputError, match="no expected pitch"):
        dominant_modes(A=[[0.1]], b=[1.0], c=[1.0])


def test_a_schedule_refuses_an_unstable_or_misshapen_smoothing() -> None:
    d = design_controllers(controller="travel-dofb-scheduled", tuning=load_tuning("table3"), params=Params())
    s = d["travel"].discretise(period=PERIOD)
    assert isinstance(s, Schedule)
    for bad in ([1.0] * 3, [1.5, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1e-9]):
        with pytest.raises(DesignInputError, match="smoothing"):
            Schedule(
                variable=s.variable,
                grid=s.grid,
                points=s.points,
                bumpless=s.bumpless,
                feedforward=s.feedforward,
                smoothing=np.asarray(bad),
            )


def test_only_a_loop_its_model_reproduces_is_scheduled_on_the_expected_pitch() -> None:
    """The coupled designs (model within 0.65 % of the step) blend at the expected pitch; the per-axis ones (the
    nearest two-pole model misses by 0.58) at the reference itself, every block alike."""
    tun = load_tuning("table3")
    d = design_controllers(controller="travel-dofb-scheduled", tuning=tun, params=Params())
    assert len(d["travel"].smoothing_model[0]) == 2
    level = design_controllers(controller="travel-dofb", tuning=tun, params=Params())
    assert expected_pitch_model(designs=level) == d["travel"].smoothing_model
    for c in ("dofb-scheduled", "lqservo-scheduled"):
        per_axis = design_controllers(controller=c, tuning=tun, params=Params())
        assert all(v.smoothing_model == ((), ()) for v in per_axis.values()), c
        assert all(np.array_equal(v.discretise(period=PERIOD).smoothing, PASS_THROUGH) for v in per_axis.values())
