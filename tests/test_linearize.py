"""mjd_transitionFD against the report's Appendix 1 model, and the 3-D coupling that separates them."""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from heli_mj.linear.analysis import analyze, analyze_all
from heli_mj.linear.analytic import analytic_model, coupled_model
from heli_mj.linear.linearize import continuous_from_discrete, discrete_from_continuous, linearize
from heli_mj.linear.statespace import LinearModel
from heli_mj.plant.model import build_spec
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, Params, preset

#: Entries the report's planar model lacks but the 3-D rig has, with the reason
#: (README, "Linearisation"): the travel-roll product of inertia -m l_boom l_phi makes
#: travel feel the roll damping torque.
EXPLAINED_BY_COUPLING = {("psi_dot", "phi_dot")}


def _draws():
    rng = np.random.default_rng(7)
    draws = [("nominal", preset("nominal")), ("worst", preset("worst"))]
    for k in range(20):
        draws.append((f"random{k}", Params(L_p=float(rng.uniform(*L_P_RANGE)), M_q=float(rng.uniform(*M_Q_RANGE)))))
    return draws


DRAWS = _draws()


def _row_scale(lm: LinearModel) -> np.ndarray:
    return np.max(np.abs(np.hstack([lm.A, lm.B])), axis=1)


def _match_eigenvalues(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return a[i], b[j]


@pytest.mark.parametrize(("label", "params"), DRAWS, ids=[d[0] for d in DRAWS])
def test_fd_matches_report_model(label, params):
    fd = linearize(params=params).model
    an = analytic_model(params=params)
    assert fd.states == an.states
    scale = _row_scale(fd)
    for M_fd, M_an, cols in ((fd.A, an.A, fd.states), (fd.B, an.B, fd.inputs)):
        for i, row in enumerate(fd.states):
            for j, col in enumerate(cols):
                if M_an[i, j] != 0.0:
                    assert M_fd[i, j] == pytest.approx(M_an[i, j], rel=0.03), (row, col)
                elif (row, col) not in EXPLAINED_BY_COUPLING:
                    assert abs(M_fd[i, j]) < 0.05 * scale[i], (row, col, M_fd[i, j])
    assert fd.entry("omega_cyc", "V_cyc") == pytest.approx(780.0, rel=0.005)
    assert fd.entry("omega_coll", "V_coll") == pytest.approx(540.0, rel=0.005)
    ev_fd, ev_an = _match_eigenvalues(fd.eigenvalues(), an.eigenvalues())
    for x, y in zip(ev_fd, ev_an, strict=True):
        assert abs(x - y) <= 0.03 * abs(y) + 1e-6, (x, y)


@pytest.mark.parametrize(("label", "params"), DRAWS[:6], ids=[d[0] for d in DRAWS[:6]])
def test_fd_matches_coupled_model_closely(label, params):
    """With the travel-roll product of inertia added, every entry of A agrees to 0.5 % of its row.

    B differs only where MuJoCo's actuation delays the input by one step (the force uses the
    activation at the start of the step): the matrix logarithm turns that half-step delay into
    a small direct term ``-(h/2) A[rate, omega] B[omega, V]`` on the rate rows.
    """
    lin = linearize(params=params)
    fd, co = lin.model, coupled_model(params=params)
    scale = _row_scale(fd)
    diff = np.abs(fd.A - co.A)
    assert np.all(diff.max(axis=1) < 0.005 * scale), diff.max(axis=1) / scale
    omegas = [fd.state_index("omega_cyc"), fd.state_index("omega_coll")]
    delay_term = -(lin.dt / 2) * co.A[:, omegas] @ co.B[omegas]
    np.testing.assert_allclose(fd.B, co.B + delay_term, rtol=0.05, atol=1e-6 * np.max(np.abs(co.B)))


def test_coupling_explains_the_differences():
    """Removing the coupling (l_phi = 0 puts the heli's centre of mass on the roll axis) removes
    the differences: then the report's planar model is what MuJoCo linearises to."""
    params = Params(l_phi=0.0)
    fd = linearize(params=params).model
    an = analytic_model(params=params)
    scale = _row_scale(fd)
    diff = np.abs(fd.A - an.A)
    assert np.all(diff.max(axis=1) < 0.005 * scale)
    nominal = linearize().model
    i, j = nominal.state_index("psi_dot"), nominal.state_index("phi_dot")
    assert abs(nominal.A[i, j]) > 0.01 * _row_scale(nominal)[i]  # present with l_phi > 0
    assert abs(fd.A[i, j]) < 0.02 * abs(nominal.A[i, j])  # 50x smaller: what is left is O(h)


def test_remaining_differences_are_order_h():
    """What is left against the coupled model shrinks with the timestep (semi-implicit Euler)."""
    errors = []
    for h in (1e-3, 1e-4):
        spec = build_spec(scene=False)
        spec.option.timestep = h
        fd = linearize(model=spec.compile()).model
        errors.append(np.max(np.abs(fd.A - coupled_model().A)))
    assert errors[1] < 0.2 * errors[0]


def test_reference_values_from_guide():
    fd = linearize().model
    for (row, col), ref in {
        ("phi_dot", "phi"): -1.2535,
        ("phi_dot", "phi_dot"): -3.0556,
        ("phi_dot", "psi_dot"): -0.012735,
        ("phi_dot", "omega_cyc"): 0.020896,
        ("theta_dot", "theta"): -0.47781,
        ("theta_dot", "theta_dot"): -0.53763,
        ("theta_dot", "psi_dot"): -0.0018382,
        ("theta_dot", "omega_coll"): 0.0030161,
    }.items():
        assert fd.entry(row, col) == pytest.approx(ref, rel=0.03), (row, col)
    assert abs(fd.entry("psi_dot", "phi")) == pytest.approx(0.22281, rel=0.03)
    assert np.sqrt(-fd.entry("theta_dot", "theta")) == pytest.approx(0.69124, rel=0.03)


def test_continuous_conversion_round_trips():
    lin = linearize()
    A_d, B_d = discrete_from_continuous(A=lin.A_native, B=lin.B_native, dt=lin.dt)
    np.testing.assert_allclose(A_d, lin.A_discrete, atol=1e-11)
    np.testing.assert_allclose(B_d, lin.B_discrete, atol=1e-11)
    A_c, _B_c = continuous_from_discrete(A_d=A_d, B_d=B_d, dt=lin.dt)
    np.testing.assert_allclose(A_c, lin.A_native, atol=1e-8)


def test_report_coordinates_transform():
    lin = linearize()
    np.testing.assert_allclose(lin.model.A, lin.T @ lin.A_native @ np.linalg.inv(lin.T), atol=1e-12)
    assert lin.native_inputs == ("V_front", "V_back")
    assert lin.model.inputs == ("V_cyc", "V_coll")


def test_locked_rig_linearisation_has_no_travel():
    lm = linearize(travel="locked").model
    assert lm.states == ("phi", "theta", "phi_dot", "theta_dot", "omega_cyc", "omega_coll")
    an = analytic_model().subsystem("roll")
    assert lm.subsystem("roll").A[1, 0] == pytest.approx(an.A[1, 0], rel=0.02)


def test_subsystems_by_name():
    an = analytic_model()
    roll = an.subsystem("roll")
    assert roll.states == ("phi", "phi_dot", "omega_cyc")
    assert roll.inputs == ("V_cyc",)
    assert roll.B[2, 0] == 780.0
    pitch = an.subsystem("pitch")
    assert pitch.A[1, 0] == an.entry("theta_dot", "theta")
    with pytest.raises(KeyError, match="subsystem 'yaw' unknown"):
        an.subsystem("yaw")


def test_analysis_verdicts():
    for lm in (linearize().model, analytic_model()):
        res = analyze_all(model=lm)
        # Travel adds an eigenvalue at 0 (and one near it): the full model is not asymptotically stable.
        assert not res["full"].stable
        assert not res["travel"].stable
        assert res["roll"].stable
        assert res["pitch"].stable
        for a in res.values():
            assert a.controllable
            assert a.observable
            assert a.stabilizable
            assert a.detectable
        ev = lm.eigenvalues()
        assert np.min(np.abs(ev)) < 1e-9
        # The report says all eigenvalues are negative real; the pitch pair is complex.
        pitch_pair = [e for e in ev if abs(e.imag) > 1e-6]
        assert len(pitch_pair) == 2
        assert pitch_pair[0].real == pytest.approx(-0.269, rel=0.03)
        assert abs(pitch_pair[0].imag) == pytest.approx(0.637, rel=0.03)


def test_analysis_catches_a_missing_rotor():
    """With only the front rotor driven, the back rotor's lag mode is uncontrollable (still stable)."""
    lin = linearize()
    one_rotor = LinearModel(
        A=lin.A_native,
        B=lin.B_native[:, [0]],
        C=lin.T[:3],
        states=lin.native_states,
        inputs=("V_front",),
        outputs=("phi", "theta", "psi"),
        source="mujoco",
    )
    a = analyze(model=one_rotor)
    assert not a.controllable
    assert a.stabilizable
    assert a.uncontrollable == [[pytest.approx(-6.0, rel=1e-6), 0.0]]
    no_angle = LinearModel(
        A=lin.model.A,
        B=lin.model.B,
        C=np.zeros((1, 8)),
        states=lin.model.states,
        inputs=lin.model.inputs,
        outputs=("none",),
        source="mujoco",
    )
    b = analyze(model=no_angle)
    assert not b.observable
    assert not b.detectable


def test_rk4_refused():
    import mujoco

    spec = build_spec(scene=False)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ValueError, match="RK4"):
        linearize(model=spec.compile())
