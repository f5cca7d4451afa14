"""Full-state regulators on a SISO plant: LQR with a reference gain (q4.m) and the LQ servo (q5.m).

The plant is a continuous, strictly proper SISO ``control.StateSpace``
``x' = A x + B u``, ``y = C x`` with ``n`` states (for the report's roll axis:
``x = [phi, phi_dot, omega_cyc]`` in rad, rad/s, rad/s; ``u = V_cyc`` in V;
``y = phi`` in rad; see :mod:`controllers`). The Riccati equations are solved by
:func:`control.lqr`, whose cost convention is

.. math:: J = \\int_0^\\infty \\left(x^T Q x + u^T R u\\right) dt = x_0^T P x_0

(no factor 1/2).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from controllers._checks import SisoPlant, frozen, positive, siso_plant, sorted_poles
from controllers.errors import DesignInputError

__all__ = ["LqServoDesign", "LqrDesign", "lq_servo", "lqr"]


def _solve_lqr(
    *, A: NDArray[np.float64], B: NDArray[np.float64], Q: NDArray[np.float64], R: float, what: str
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """``control.lqr`` for a single input, returning ``K`` as a 1-D ``(n,)`` array, ``P`` and poles.

    ``what`` names the design in the error raised when the Riccati equation has no
    stabilising solution.
    """
    try:
        K, P, poles = control.lqr(A, B, Q, np.array([[R]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignInputError(f"{what}: the Riccati equation has no stabilising solution ({exc})") from exc
    return (
        np.asarray(K, dtype=np.float64).reshape(-1),
        np.asarray(P, dtype=np.float64),
        np.asarray(poles),
    )


@dataclass(frozen=True, eq=False)
class LqrDesign:
    """Full-state LQR with the reference gain :math:`\\bar N` (report q4.m).

    .. math::

        u = \\bar N r - K x, \\qquad K = R^{-1} B^T P, \\qquad
        A^T P + P A - P B R^{-1} B^T P + Q = 0,

        Q = C^T C, \\qquad R = \\rho, \\qquad
        \\bar N = -\\left(C (A - B K)^{-1} B\\right)^{-1}

    :math:`K` minimises :math:`J = \\int (y^2 + \\rho u^2) dt` for
    :math:`r = 0`, with :math:`J^* = x_0^T P x_0`. :math:`\\bar N` makes the DC
    gain from :math:`r` to :math:`y` one on the nominal plant (it is not robust to
    model error: see :class:`LqServoDesign`).

    Attributes
    ----------
    K : (n,) array
        State-feedback gain; ``K[i]`` multiplies plant state ``i`` (unit: input
        unit per state unit, e.g. V/rad, V/(rad/s), V/(rad/s) on roll).
    Nbar : float
        Reference gain (input unit per output unit, e.g. V/rad).
    P : (n, n) array
        Riccati solution (cost per state unit squared).
    Q : (n, n) array
        State weight ``C^T C``.
    rho : float
        Control weight ``R``.
    poles : (n,) complex array
        Closed-loop poles ``eig(A - B K)`` in rad/s, sorted by real then imaginary part.
    plant : SisoPlant
        The plant's matrices and names.
    closed_loop : control.StateSpace
        State ``x`` (the plant's), input ``r``, outputs ``[y, u]`` (named as the
        plant's output and input).
    loop : control.StateSpace
        Loop transfer function broken at the plant input,
        :math:`L(s) = K (sI - A)^{-1} B` (negative-feedback convention).
    """

    K: NDArray[np.float64]
    Nbar: float
    P: NDArray[np.float64]
    Q: NDArray[np.float64]
    rho: float
    poles: NDArray[np.complex128]
    plant: SisoPlant
    closed_loop: control.StateSpace
    loop: control.StateSpace


def lqr(*, plant: control.StateSpace, rho: float) -> LqrDesign:
    """Design the report's full-state LQR with reference gain (q4.m).

    .. math:: u = \\bar N r - K x, \\quad Q = C^T C,\\ R = \\rho, \\quad
              \\bar N = -\\left(C (A - B K)^{-1} B\\right)^{-1}

    Parameters
    ----------
    plant
        Continuous SISO plant, ``D = 0`` (e.g. ``model.subsystem("roll").ss()``).
    rho
        Control weight, finite and ``> 0`` (the report's :math:`\\rho_e`).

    Returns
    -------
    LqrDesign

    Raises
    ------
    ValueError
        Bad ``rho`` or plant, no stabilising Riccati solution, or a closed loop
        with a zero at ``s = 0`` (no finite :math:`\\bar N`).
    """
    p = siso_plant(plant)
    rho = positive("rho", rho)
    A, B, C = p.A, p.B, p.C
    Q = C.T @ C
    K, P, poles = _solve_lqr(A=A, B=B, Q=Q, R=rho, what=f"lqr(rho={rho!r})")
    Acl = A - B @ K[None, :]
    # Hand-written on purpose, for teaching (the report's q4.m): N-bar scales the reference so the
    # closed loop's DC gain r -> y is one, Nbar = -1 / (C (A - B K)^-1 B); python-control has no N-bar.
    dc = float((C @ np.linalg.solve(Acl, B))[0, 0])
    if dc == 0.0 or not np.isfinite(dc):
        raise DesignInputError(f"lqr(rho={rho!r}): C (A - B K)^-1 B = {dc!r}, so Nbar is undefined")
    Nbar = -1.0 / dc
    closed_loop = control.ss(
        Acl,
        B * Nbar,
        np.vstack([C, -K[None, :]]),
        np.array([[0.0], [Nbar]]),
        states=list(p.states),
        inputs=["r"],
        outputs=[p.output, p.input],
    )
    loop = control.ss(A, B, K[None, :], np.zeros((1, 1)), inputs=[p.input], outputs=["Kx"])
    return LqrDesign(
        K=frozen(K),
        Nbar=Nbar,
        P=frozen(P),
        Q=frozen(Q),
        rho=rho,
        poles=sorted_poles(poles),
        plant=p,
        closed_loop=closed_loop,
        loop=loop,
    )


def _augment(p: SisoPlant) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The LQ-servo augmented plant: ``A_aug = [[A, 0], [-C, 0]]``, ``B_aug = [B; 0]``."""
    # Hand-written on purpose, for teaching (the report's q5.m): the integrator state xi' = r - y
    # appended to the plant is the LQ servo's idea; control.lqr then solves the augmented problem
    # (python-control's create_statefbk_iosystem(integral_action=...) would hide the augmentation).
    n = p.n
    A_aug = np.block([[p.A, np.zeros((n, 1))], [-p.C, np.zeros((1, 1))]])
    B_aug = np.vstack([p.B, np.zeros((1, 1))])
    return A_aug, B_aug


@dataclass(frozen=True, eq=False)
class LqServoDesign:
    """LQ servo: LQR on the plant augmented with the integrated output error (report q5.m).

    .. math::

        \\dot\\xi = r - y, \\qquad
        \\frac{d}{dt}\\begin{bmatrix} x \\\\ \\xi \\end{bmatrix}
          = \\underbrace{\\begin{bmatrix} A & 0 \\\\ -C & 0 \\end{bmatrix}}_{A_{aug}}
            \\begin{bmatrix} x \\\\ \\xi \\end{bmatrix}
          + \\underbrace{\\begin{bmatrix} B \\\\ 0 \\end{bmatrix}}_{B_{aug}} u
          + \\begin{bmatrix} 0 \\\\ 1 \\end{bmatrix} r,

        u = -K \\begin{bmatrix} x \\\\ \\xi \\end{bmatrix} = -K_x x - k_I \\xi, \\qquad
        Q = \\begin{bmatrix} C^T C & 0 \\\\ 0 & q_I \\end{bmatrix}, \\qquad R = \\rho

    The integrator gives zero steady-state error to a constant reference for any
    plant the loop still stabilises. On a plant without a zero at ``s = 0`` the
    integrator gain satisfies :math:`k_I^2 = q_I / \\rho`.

    Attributes
    ----------
    K : (n + 1,) array
        ``[K_x, k_I]``: index ``i < n`` multiplies plant state ``i``; index ``n``
        (the last) multiplies the integrator state :math:`\\xi` (input unit per
        output unit-second, e.g. V/(rad s)).
    P : (n + 1, n + 1) array
        Riccati solution of the augmented problem.
    Q : (n + 1, n + 1) array
        ``diag(C^T C, int_penalty)``.
    rho, int_penalty : float
        The weights used.
    A_aug : (n + 1, n + 1) array
    B_aug : (n + 1, 1) array
    poles : (n + 1,) complex array
        ``eig(A_aug - B_aug K)``, sorted.
    plant : SisoPlant
    closed_loop : control.StateSpace
        State ``[x, xi]``, input ``r``, outputs ``[y, u]``.
    loop : control.StateSpace
        Loop broken at the plant input, :math:`L(s) = K (sI - A_{aug})^{-1} B_{aug}`.
    """

    K: NDArray[np.float64]
    P: NDArray[np.float64]
    Q: NDArray[np.float64]
    rho: float
    int_penalty: float
    A_aug: NDArray[np.float64]
    B_aug: NDArray[np.float64]
    poles: NDArray[np.complex128]
    plant: SisoPlant
    closed_loop: control.StateSpace
    loop: control.StateSpace

    @property
    def K_x(self) -> NDArray[np.float64]:
        """``(n,)`` state part of :attr:`K`."""
        return self.K[:-1]

    @property
    def k_I(self) -> float:
        """Integrator gain, the last entry of :attr:`K`."""
        return float(self.K[-1])


def lq_servo(*, plant: control.StateSpace, rho: float, int_penalty: float) -> LqServoDesign:
    """Design the report's LQ servo (q5.m): LQR on ``[x, xi]`` with ``xi' = r - y``.

    .. math:: u = -K_x x - k_I \\xi, \\quad \\dot\\xi = r - y, \\quad
              Q = \\mathrm{diag}(C^T C, q_I),\\ R = \\rho

    Parameters
    ----------
    plant
        Continuous SISO plant, ``D = 0``.
    rho
        Control weight, finite and ``> 0``.
    int_penalty
        Weight :math:`q_I` on :math:`\\xi`, finite and ``> 0`` (with 0 the
        integrator mode is undetectable and the Riccati equation has no
        stabilising solution).

    Returns
    -------
    LqServoDesign

    Raises
    ------
    ValueError
        Bad weights or plant, or no stabilising Riccati solution.
    """
    p = siso_plant(plant)
    rho = positive("rho", rho)
    int_penalty = positive("int_penalty", int_penalty)
    n = p.n
    A_aug, B_aug = _augment(p)
    Q = np.zeros((n + 1, n + 1))
    Q[:n, :n] = p.C.T @ p.C
    Q[n, n] = int_penalty
    K, P, poles = _solve_lqr(A=A_aug, B=B_aug, Q=Q, R=rho, what=f"lq_servo(rho={rho!r}, int_penalty={int_penalty!r})")
    states = [*p.states, "xi"]
    r_in = np.zeros((n + 1, 1))
    r_in[n, 0] = 1.0
    closed_loop = control.ss(
        A_aug - B_aug @ K[None, :],
        r_in,
        np.vstack([np.hstack([p.C, np.zeros((1, 1))]), -K[None, :]]),
        np.zeros((2, 1)),
        states=states,
        inputs=["r"],
        outputs=[p.output, p.input],
    )
    loop = control.ss(A_aug, B_aug, K[None, :], np.zeros((1, 1)), states=states, inputs=[p.input], outputs=["Kz"])
    return LqServoDesign(
        K=frozen(K),
        P=frozen(P),
        Q=frozen(Q),
        rho=rho,
        int_penalty=int_penalty,
        A_aug=frozen(A_aug),
        B_aug=frozen(B_aug),
        poles=sorted_poles(poles),
        plant=p,
        closed_loop=closed_loop,
        loop=loop,
    )
