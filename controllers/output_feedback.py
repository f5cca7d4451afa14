"""Dynamic output feedback (DOFB): the LQ servo driven by the LQE's estimate (report q7.m, q9.m).

The regulator and the estimator are designed separately
(:func:`controllers.regulator.lq_servo`, :func:`controllers.estimator.lqe`)
and combined; by the separation principle the closed loop's poles are the
union of the regulator poles ``eig(A_aug - B_aug K)`` and the estimator poles
``eig(A - L C)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from controllers._checks import SisoPlant, siso_plant, sorted_poles
from controllers.estimator import LqeDesign, lqe
from controllers.regulator import LqServoDesign, lq_servo
from controllers.tuning import AxisTuning

__all__ = ["DofbDesign", "dofb"]


@dataclass(frozen=True, eq=False)
class DofbDesign:
    """LQ servo + LQE: the report's DOFB compensator and its closed loop with the plant.

    Compensator (state :math:`[\\hat x, \\xi]`, inputs :math:`[r, y]`, output :math:`u`):

    .. math::

        \\dot{\\hat x} = (A - B K_x - L C) \\hat x - B k_I \\xi + L y, \\qquad
        \\dot\\xi = r - y, \\qquad
        u = -K_x \\hat x - k_I \\xi

    (equivalently :math:`\\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x)`).
    Closed loop with the plant, state :math:`[x, \\hat x, \\xi]`:

    .. math::

        \\frac{d}{dt}\\begin{bmatrix} x \\\\ \\hat x \\\\ \\xi \\end{bmatrix} =
        \\begin{bmatrix} A & -B K_x & -B k_I \\\\
                         L C & A - B K_x - L C & -B k_I \\\\
                         -C & 0 & 0 \\end{bmatrix}
        \\begin{bmatrix} x \\\\ \\hat x \\\\ \\xi \\end{bmatrix} +
        \\begin{bmatrix} 0 \\\\ 0 \\\\ 1 \\end{bmatrix} r

    Attributes
    ----------
    servo : LqServoDesign
        The regulator (``servo.K = [K_x, k_I]``).
    estimator : LqeDesign
        The estimator (``estimator.L``).
    tuning : AxisTuning
        The weights used.
    compensator : control.StateSpace
        States ``[x_hat (n), xi]`` (named ``<state>_hat`` and ``xi``), inputs
        ``[r, y]`` (``r`` and the plant's output name), output ``u`` (the
        plant's input name).
    closed_loop : control.StateSpace
        States ``[x (n), x_hat (n), xi]``, input ``r``, outputs ``[y, u]``.
    loop : control.StateSpace
        Loop broken at the plant input (``r = 0``):
        :math:`L(s) = -C_y(s) P(s)` where :math:`u = C_y(s) y` is the
        compensator from ``y`` to ``u`` (negative-feedback convention).
    poles : (2n + 1,) complex array
        Closed-loop poles ``eig`` of the matrix above, sorted.
    plant : SisoPlant
    """

    servo: LqServoDesign
    estimator: LqeDesign
    tuning: AxisTuning
    compensator: control.StateSpace
    closed_loop: control.StateSpace
    loop: control.StateSpace
    poles: NDArray[np.complex128]
    plant: SisoPlant

    @property
    def K(self) -> NDArray[np.float64]:
        """``(n + 1,)`` regulator gain ``[K_x, k_I]`` (the last entry is the integrator gain)."""
        return self.servo.K

    @property
    def L(self) -> NDArray[np.float64]:
        """``(n,)`` estimator gain."""
        return self.estimator.L

    @property
    def regulator_poles(self) -> NDArray[np.complex128]:
        """``(n + 1,)`` ``eig(A_aug - B_aug K)``."""
        return self.servo.poles

    @property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """``(n,)`` ``eig(A - L C)``."""
        return self.estimator.poles


def dofb(*, plant: control.StateSpace, tuning: AxisTuning) -> DofbDesign:
    """Design the report's DOFB compensator (q7.m/q9.m) for one axis.

    .. math:: \\dot{\\hat x} = (A - B K_x - L C) \\hat x - B k_I \\xi + L y, \\quad
              \\dot\\xi = r - y, \\quad u = -K_x \\hat x - k_I \\xi

    with ``K = [K_x, k_I]`` from :func:`~controllers.regulator.lq_servo`
    (``tuning.rho``, ``tuning.int_penalty``) and ``L`` from
    :func:`~controllers.estimator.lqe` (``tuning.r_ww``, ``tuning.r_vv``).

    Parameters
    ----------
    plant
        Continuous SISO plant, ``D = 0``.
    tuning
        The axis's weights.

    Returns
    -------
    DofbDesign

    Raises
    ------
    ValueError
        Bad plant, or no stabilising Riccati solution.
    """
    if not isinstance(tuning, AxisTuning):
        raise TypeError(f"tuning must be an AxisTuning; got {type(tuning).__name__}")
    p = siso_plant(plant)
    servo = lq_servo(plant=plant, rho=tuning.rho, int_penalty=tuning.int_penalty)
    est = lqe(plant=plant, r_ww=tuning.r_ww, r_vv=tuning.r_vv)
    n = p.n
    A, B, C = p.A, p.B, p.C
    Kx = servo.K_x[None, :]
    kI = servo.k_I
    L = est.L[:, None]
    zeros_n1 = np.zeros((n, 1))

    # Compensator: z = [x_hat, xi], inputs [r, y].
    Ac = np.block([[A - B @ Kx - L @ C, -B * kI], [np.zeros((1, n)), np.zeros((1, 1))]])
    Bc = np.block([[zeros_n1, L], [np.ones((1, 1)), -np.ones((1, 1))]])
    Cc = np.hstack([-Kx, [[-kI]]])
    comp_states = [*(f"{s}_hat" for s in p.states), "xi"]
    compensator = control.ss(
        Ac, Bc, Cc, np.zeros((1, 2)), states=comp_states, inputs=["r", p.output], outputs=[p.input]
    )

    # Closed loop: [x, x_hat, xi], input r, outputs [y, u].
    Acl = np.block(
        [
            [A, -B @ Kx, -B * kI],
            [L @ C, A - B @ Kx - L @ C, -B * kI],
            [-C, np.zeros((1, n)), np.zeros((1, 1))],
        ]
    )
    Bcl = np.zeros((2 * n + 1, 1))
    Bcl[-1, 0] = 1.0
    Ccl = np.vstack([np.hstack([C, np.zeros((1, n + 1))]), np.hstack([np.zeros((1, n)), Cc])])
    closed_loop = control.ss(
        Acl,
        Bcl,
        Ccl,
        np.zeros((2, 1)),
        states=[*p.states, *comp_states],
        inputs=["r"],
        outputs=[p.output, p.input],
    )

    # Loop broken at the plant input: v -> plant -> y -> compensator (r = 0) -> -u.
    Bcy = Bc[:, 1:2]
    Aloop = np.block([[A, np.zeros((n, n + 1))], [Bcy @ C, Ac]])
    Bloop = np.vstack([B, np.zeros((n + 1, 1))])
    Cloop = np.hstack([np.zeros((1, n)), -Cc])
    loop = control.ss(Aloop, Bloop, Cloop, np.zeros((1, 1)), inputs=[p.input], outputs=["-u"])

    return DofbDesign(
        servo=servo,
        estimator=est,
        tuning=tuning,
        compensator=compensator,
        closed_loop=closed_loop,
        loop=loop,
        poles=sorted_poles(np.linalg.eigvals(Acl)),
        plant=p,
    )
