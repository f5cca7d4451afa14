"""The report's analytic linear model (Appendix 1), from the same parameters as the MJCF.

Linearised about level hover, rotor gyroscopic terms neglected, with the sign
fix of the report's eq. 11 (``omega_coll0 > 0``, ``docs/model.md``) and heli-mj's roll convention
(a positive roll tilts the thrust towards positive travel, so the travel
coupling is positive). State order and units:
:mod:`heli_mj.plant.names`.

.. math::

    \\ddot\\phi = \\frac{1}{I_{xx}}\\left(-m g l_\\phi \\phi - L_p \\dot\\phi - K_v l_h \\dot\\psi
                 + K_\\tau l_h \\omega_{cyc}\\right)

    \\ddot\\theta = \\frac{1}{I_{yy}}\\left(-M g l_\\theta \\cos\\theta_{rest}\\,\\theta - M_q \\dot\\theta
                  - K_v l_{boom} \\dot\\psi + K_\\tau l_{boom} \\omega_{coll}\\right)

    \\ddot\\psi = \\frac{1}{I_{zz}}\\left(K_\\tau l_{boom} \\omega_{coll,0}\\,\\phi - K_D l_{boom} \\dot\\psi\\right)

    \\dot\\omega_{cyc} = -a \\omega_{cyc} + k_{cyc} V_{cyc}, \\qquad
    \\dot\\omega_{coll} = -a \\omega_{coll} + k_{coll} V_{coll}
"""

from __future__ import annotations

import math

import numpy as np

from heli_mj.errors import InputError
from heli_mj.linear.statespace import LinearModel
from heli_mj.plant import names
from heli_mj.plant.params import Params

__all__ = ["analytic_model", "coupled_model", "output_matrix", "travel_roll_inertia"]


def output_matrix(states: tuple[str, ...]) -> np.ndarray:
    """``C`` measuring the angles (phi, theta and psi where present) of a state vector."""
    outputs = tuple(o for o in ("phi", "theta", "psi") if o in states)
    C = np.zeros((len(outputs), len(states)))
    for i, out in enumerate(outputs):
        C[i, states.index(out)] = 1.0
    return C


def analytic_model(*, params: Params | None = None) -> LinearModel:
    """The report's Appendix 1 linear model (continuous time) at level hover.

    Parameters
    ----------
    params
        Physical parameters; default nominal.

    Returns
    -------
    LinearModel
        8 states (:data:`heli_mj.plant.names.STATES`), inputs ``V_cyc, V_coll``,
        outputs ``phi, theta, psi``.
    """
    p = params if params is not None else Params()
    if not p.report_equations:
        raise InputError(
            f"model='analytic' is the report's equations of the report's rig; rig {p.rig_name!r} "
            f"({p.thrust_model} thrust) is designed on its MuJoCo linearisation: use model='mujoco'"
        )
    s = {n: i for i, n in enumerate(names.STATES)}
    A = np.zeros((8, 8))
    B = np.zeros((8, 2))
    for angle, rate in (("phi", "phi_dot"), ("theta", "theta_dot"), ("psi", "psi_dot")):
        A[s[angle], s[rate]] = 1.0
    r = s["phi_dot"]
    A[r, s["phi"]] = -p.m * p.g * p.l_phi / p.I_xx
    A[r, s["phi_dot"]] = -p.L_p / p.I_xx
    A[r, s["psi_dot"]] = -p.K_v * p.l_h / p.I_xx
    A[r, s["omega_cyc"]] = p.K_tau * p.l_h / p.I_xx
    r = s["theta_dot"]
    A[r, s["theta"]] = -p.M * p.g * p.l_theta * math.cos(p.theta_rest) / p.I_yy
    A[r, s["theta_dot"]] = -p.M_q / p.I_yy
    A[r, s["psi_dot"]] = -p.K_v * p.l_boom / p.I_yy
    A[r, s["omega_coll"]] = p.K_tau * p.l_boom / p.I_yy
    r = s["psi_dot"]
    A[r, s["phi"]] = p.travel_coupling
    A[r, s["psi_dot"]] = -p.K_D * p.l_boom / p.I_zz
    A[s["omega_cyc"], s["omega_cyc"]] = -p.motor_pole
    A[s["omega_coll"], s["omega_coll"]] = -p.motor_pole
    B[s["omega_cyc"], 0] = p.k_cyc
    B[s["omega_coll"], 1] = p.k_coll
    return LinearModel(
        A=A,
        B=B,
        C=output_matrix(names.STATES),
        states=names.STATES,
        inputs=names.INPUTS,
        outputs=("phi", "theta", "psi"),
        source="analytic",
    )


def travel_roll_inertia(*, params: Params | None = None) -> float:
    """The travel-roll product of inertia of the 3-D rig at level hover, kg m^2.

    The heli's centre of mass sits ``l_phi`` below the roll axis and ``l_boom``
    from the travel axis, so a roll rate moves it sideways while travel moves it
    along the same line: ``M_joint[travel, roll] = -m l_boom l_phi`` (negative
    with heli-mj's roll axis). The report's planar equations leave it out.
    """
    p = params if params is not None else Params()
    return -p.m * p.l_boom * p.l_phi


def coupled_model(*, params: Params | None = None) -> LinearModel:
    """The report's model with the rigid body's full joint-space inertia at hover.

    Same generalised forces as :func:`analytic_model`, but the accelerations
    solve ``M_joint q_ddot = tau`` with the travel-roll product of inertia
    (:func:`travel_roll_inertia`). This is what the MuJoCo rig linearises to
    (up to the integrator's O(h) terms); its difference from the report's model
    is the 3-D coupling, measured and explained in the README.
    """
    p = params if params is not None else Params()
    planar = analytic_model(params=p)
    s = {n: i for i, n in enumerate(names.STATES)}
    rates = [s["phi_dot"], s["theta_dot"], s["psi_dot"]]
    inertia_diag = np.array([p.I_xx, p.I_yy, p.I_zz])
    forces = planar.A[rates] * inertia_diag[:, None]
    force_inputs = planar.B[rates] * inertia_diag[:, None]
    c = travel_roll_inertia(params=p)
    mass = np.diag(inertia_diag)
    mass[0, 2] = mass[2, 0] = c
    A = planar.A.copy()
    B = planar.B.copy()
    A[rates] = np.linalg.solve(mass, forces)
    B[rates] = np.linalg.solve(mass, force_inputs)
    return LinearModel(
        A=A, B=B, C=planar.C, states=planar.states, inputs=planar.inputs, outputs=planar.outputs, source="coupled"
    )
