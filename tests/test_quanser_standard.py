"""Quanser's standard rig: heli-mj's MuJoCo linearisation equals Quanser's own linear model (HELI3D).

Quanser's lab set-up for the 3-DOF helicopter (``setup_lab_heli_3d`` with ``HELI3D_ABCD_eqns``) models the
unit with states ``(eps, p, lambda, eps_dot, p_dot, lambda_dot)`` (elevation, pitch, travel; rad, rad/s) and
inputs ``(V_f, V_b)`` (V):

    eps_ddot    = (L_a K_f / J_e) (V_f + V_b),          J_e = m_w L_w^2 + 2 m_f L_a^2
    p_ddot      = (K_f / (2 m_f L_h)) (V_f - V_b)       (= L_h K_f / J_p, J_p = 2 m_f L_h^2)
    lambda_ddot = ((2 m_f L_a - m_w L_w) g / J_t) p,    J_t = J_e + 2 m_f L_h^2

and designs an LQR with integral action on ``(eps, lambda)``: Q = diag(100, 1, 10, 0, 0, 2, 10, 0.1),
R = 0.05 I. The gain matrix that set-up lists for these values is :data:`QUANSER_K`.

heli-mj's names: eps = pitch theta, p = roll phi, lambda = travel psi, all with the same sign (checked below
from the compiled model, not assumed). Differences that remain, each named and bounded here:

* MuJoCo's semi-implicit Euler step (``q+ = q + h v+``, h = 1 ms): the matrix logarithm of its transition
  shows each acceleration entry again, times h/2, in the position rows (and h^2/4-order terms in the travel
  row's rate column): 0.05 % of the row's scale;
* the travel inertia J_t: MuJoCo's includes the yoke (1e-6 kg on the axis) and the 1e-9 kg m^2 inertia floor
  of each body that MuJoCo needs (the rig file states both): 1e-8 relative;
* Quanser's model drops the cos(p) of the elevation thrust and gravity's elevation stiffness; at level hover
  both are exactly zero for this rig (point masses on the boom line), so they differ only away from the trim.
"""

import control
import mujoco
import numpy as np
import pytest

from heli_mj.linear.linearize import native_transition
from heli_mj.plant import names
from heli_mj.plant.model import build_model, indices
from heli_mj.plant.rig import load_rig, static_hover_voltage

# Quanser's manual values (the rig file's).
K_F, M_H, M_W, L_A, L_H, L_W, G = 0.1188, 1.15, 1.87, 0.660, 0.178, 0.470, 9.81
M_F = M_H / 2
J_E = M_W * L_W**2 + 2 * M_F * L_A**2
J_T = J_E + 2 * M_F * L_H**2
J_P = 2 * M_F * L_H**2

#: The LQR-I gains Quanser's set-up lists for this rig and weights (rows V_f, V_b; columns eps, p, lambda,
#: their rates, the integrals of eps and lambda), as printed there (two decimals).
QUANSER_K = np.array(
    [
        [37.67, 13.25, -11.50, 20.96, 4.78, -16.08, 10.00, -1.00],
        [37.67, -13.25, 11.50, 20.96, -4.78, 16.08, 10.00, 1.00],
    ]
)
Q_LQR = np.diag([100.0, 1.0, 10.0, 0.0, 0.0, 2.0, 10.0, 0.1])
R_LQR = 0.05 * np.eye(2)
H = 1e-3


def quanser_ab():
    """Quanser's HELI3D (A, B), states (eps, p, lambda, rates), inputs (V_f, V_b)."""
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[5, 1] = (2 * M_F * L_A - M_W * L_W) * G / J_T
    B = np.zeros((6, 2))
    B[3, :] = L_A * K_F / J_E
    B[4, 0] = K_F / (2 * M_F * L_H)
    B[4, 1] = -B[4, 0]
    return A, B


def with_integrators(A, B):
    Ai = np.zeros((8, 8))
    Ai[:6, :6] = A
    Ai[6, 0] = 1.0  # integral of elevation
    Ai[7, 2] = 1.0  # integral of travel
    return Ai, np.vstack([B, np.zeros((2, 2))])


@pytest.fixture(scope="module")
def mujoco_ab():
    """heli-mj's linearisation at level hover, in Quanser's coordinates (eps, p, lambda, rates)."""
    rig = load_rig("quanser-standard")
    model = build_model(rig=rig, scene=False)
    data = mujoco.MjData(model)
    idx = indices(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    mujoco.mj_forward(model, data)
    A_n, B_n = native_transition(model=model, data=data)
    nv = model.nv
    order = [idx.dof[names.JOINT_PITCH], idx.dof[names.JOINT_ROLL], idx.dof[names.JOINT_TRAVEL]]
    rows = order + [nv + i for i in order]
    return A_n[np.ix_(rows, rows)], B_n[rows, :], model, data


def test_rig_file_states_quansers_values_and_source():
    rig = load_rig("quanser-standard")
    assert "Quanser" in rig.source
    assert rig.thrust.model == "static"
    assert rig.thrust.K_f == K_F
    a = rig.aggregates()
    assert a["m"] == pytest.approx(M_H)
    assert a["M"] == pytest.approx(M_H + M_W)
    assert a["I_xx"] == pytest.approx(J_P, rel=1e-7)
    assert a["I_yy"] == pytest.approx(J_E, rel=1e-8)
    assert a["I_zz"] == pytest.approx(J_T, rel=1e-8)


def test_level_hover_trim_is_quansers_operating_voltage(mujoco_ab):
    _, _, model, _ = mujoco_ab
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, indices(model).key_hover)
    mujoco.mj_forward(model, data)
    v = static_hover_voltage(rig=load_rig("quanser-standard"))
    # Quanser's feed-forward Vop = g (L_w m_w - 2 L_a m_f) / (2 L_a K_f), with the thrust sign the model's.
    assert v == pytest.approx(-G * (L_W * M_W - 2 * L_A * M_F) / (2 * L_A * K_F), rel=1e-12)
    assert np.max(np.abs(data.qacc)) < 1e-9


def test_linearisation_equals_quansers_linear_model_entry_by_entry(mujoco_ab):
    A_mj, B_mj, _, _ = mujoco_ab
    A_q, B_q = quanser_ab()
    for name, mj, q in (("A", A_mj, A_q), ("B", B_mj, B_q)):
        for i in range(q.shape[0]):
            for j in range(q.shape[1]):
                if q[i, j] != 0.0:
                    assert mj[i, j] == pytest.approx(q[i, j], rel=5e-3), f"{name}[{i},{j}]"
                else:
                    # Quanser's zeros: within 0.5 % of the row's scale (the column's for an all-zero row).
                    scale = np.max(np.abs(q[i])) or np.max(np.abs(q[:, j]))
                    assert abs(mj[i, j]) <= 5e-3 * scale, f"{name}[{i},{j}]={mj[i, j]!r}"
    # The named differences, identified rather than tolerated:
    # semi-implicit Euler: position rows carry h/2 x the acceleration rows.
    np.testing.assert_allclose(A_mj[:3, :3], H / 2 * A_q[3:, :3], rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose(B_mj[:3], H / 2 * B_q[3:], rtol=1e-3, atol=1e-9)
    # and the travel entry itself is Quanser's to 1e-6 (J_t with the yoke and the inertia floor).
    assert A_mj[5, 1] == pytest.approx(A_q[5, 1], rel=1e-6)
    np.testing.assert_allclose(B_mj[3:], B_q[3:], rtol=1e-6, atol=1e-6)  # h-order: travel row 1.2e-7


def test_signs_match_quansers_conventions_in_the_compiled_model(mujoco_ab):
    # More collective raises the elevation; a stronger front motor raises p; positive p (with the rig's
    # negative hover thrust, its counterweight being the heavier side) turns travel as Quanser's A[5,1] says.
    A_mj, B_mj, _, _ = mujoco_ab
    A_q, B_q = quanser_ab()
    assert np.sign(B_mj[3, 0]) == np.sign(B_q[3, 0]) == 1.0
    assert np.sign(B_mj[4, 0]) == np.sign(B_q[4, 0]) == 1.0
    assert np.sign(A_mj[5, 1]) == np.sign(A_q[5, 1]) == -1.0


def test_lqr_with_integral_action_reproduces_quansers_gains(mujoco_ab):
    A_mj, B_mj, _, _ = mujoco_ab
    # Designed on heli-mj's linearisation with the kinematic rows exact (the h/2 terms are the integrator's,
    # not the plant's): Quanser's design is on the continuous model.
    A_c, B_c = A_mj.copy(), B_mj.copy()
    A_c[:3] = np.hstack([np.zeros((3, 3)), np.eye(3)])
    B_c[:3] = 0.0
    K_mj, _, _ = control.lqr(*with_integrators(A_c, B_c), Q_LQR, R_LQR)
    K_q, _, _ = control.lqr(*with_integrators(*quanser_ab()), Q_LQR, R_LQR)
    np.testing.assert_allclose(K_mj, K_q, rtol=1e-2)
    np.testing.assert_allclose(K_mj, QUANSER_K, rtol=1e-2, atol=5e-3)  # the listed gains, two decimals


def test_lqr_on_the_raw_linearisation_is_within_one_percent(mujoco_ab):
    A_mj, B_mj, _, _ = mujoco_ab
    K_mj, _, _ = control.lqr(*with_integrators(A_mj, B_mj), Q_LQR, R_LQR)
    np.testing.assert_allclose(K_mj, QUANSER_K, rtol=1e-2, atol=5e-3)
