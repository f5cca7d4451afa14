"""Steady-state Kalman filter (LQE) for a SISO plant (report q6.m).

The report computes the gain by duality, ``L = lqr(A', C', B Rww B', Rvv)'``;
here :func:`control.lqe` solves the same filter Riccati equation with the
process noise entering through the plant's input matrix ``B``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from controllers._checks import SisoPlant, frozen, nonnegative, positive, siso_plant, sorted_poles
from controllers.errors import DesignInputError

__all__ = ["LqeDesign", "lqe"]


@dataclass(frozen=True, eq=False)
class LqeDesign:
    """Steady-state Kalman filter for ``x' = A x + B (u + w)``, ``y = C x + v``.

    .. math::

        \\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x), \\qquad
        L = P C^T R_{vv}^{-1},

        A P + P A^T - P C^T R_{vv}^{-1} C P + B R_{ww} B^T = 0,

        \\dot e = (A - L C) e \\quad (e = x - \\hat x)

    with :math:`w` of intensity :math:`R_{ww}` and :math:`v` of intensity :math:`R_{vv}`.

    Attributes
    ----------
    L : (n,) array
        Estimator gain; ``L[i]`` feeds the output error into state ``i`` (state
        unit per output unit per second, e.g. 1/s, 1/s^2, 1/s^2 on roll).
    P : (n, n) array
        Steady-state estimation error covariance.
    r_ww, r_vv : float
        Process and measurement noise intensities used.
    poles : (n,) complex array
        Estimator (error dynamics) poles ``eig(A - L C)``, sorted.
    plant : SisoPlant
    error_dynamics : control.StateSpace
        ``e' = (A - L C) e`` with output ``C e`` (no input; for initial-condition responses).
    """

    L: NDArray[np.float64]
    P: NDArray[np.float64]
    r_ww: float
    r_vv: float
    poles: NDArray[np.complex128]
    plant: SisoPlant
    error_dynamics: control.StateSpace


def lqe(*, plant: control.StateSpace, r_ww: float, r_vv: float) -> LqeDesign:
    """Design the report's LQE (q6.m): ``control.lqe(A, B, C, R_ww, R_vv)``.

    .. math:: L = P C^T R_{vv}^{-1}, \\quad
              A P + P A^T - P C^T R_{vv}^{-1} C P + B R_{ww} B^T = 0

    Parameters
    ----------
    plant
        Continuous SISO plant, ``D = 0``.
    r_ww
        Process noise intensity on the plant input, finite and ``>= 0``.
    r_vv
        Measurement noise intensity, finite and ``> 0``.

    Returns
    -------
    LqeDesign

    Raises
    ------
    ValueError
        Bad intensities or plant, or no stabilising Riccati solution.
    """
    p: SisoPlant = siso_plant(plant)
    r_ww = nonnegative("r_ww", r_ww)
    r_vv = positive("r_vv", r_vv)
    A, B, C = p.A, p.B, p.C
    try:
        # B R_ww B^T as an outer product, so it is symmetric to the last bit by construction
        # (python-control forms G QN G^T with two matrix products, which may round the two
        # triangles differently and then refuses the result as asymmetric). G = I keeps it exact.
        b = B[:, 0]
        qn = r_ww * np.outer(b, b)
        L, P, poles = control.lqe(A, np.eye(p.n), C, qn, np.array([[r_vv]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignInputError(
            f"lqe(r_ww={r_ww!r}, r_vv={r_vv!r}): the filter Riccati equation has no stabilising solution ({exc})"
        ) from exc
    L = np.asarray(L, dtype=np.float64).reshape(-1)
    error_dynamics = control.ss(
        A - np.outer(L, C[0]),
        np.zeros((p.n, 1)),
        C,
        np.zeros((1, 1)),
        states=[f"e_{s}" for s in p.states],
        inputs=["none"],
        outputs=[f"e_{p.output}"],
    )
    return LqeDesign(
        L=frozen(L),
        P=frozen(P),
        r_ww=r_ww,
        r_vv=r_vv,
        poles=sorted_poles(poles),
        plant=p,
        error_dynamics=error_dynamics,
    )
