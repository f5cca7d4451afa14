"""Steady-state Kalman filters (LQE): the report's SISO filter (report q6.m) and its record for the coupled rig's
three encoders (:class:`CoupledLqeDesign`, made by :func:`controllers.coupled.coupled_lqe`).

The report computes the gain by duality, ``L = lqr(A', C', B Rww B', Rvv)'``;
here :func:`control.lqe` solves the same filter Riccati equation with the
process noise entering through the plant's input matrix ``B``: the one-channel case of
:func:`controllers.lq.kalman`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from controllers._checks import frozen, nonnegative, positive
from controllers.lq import Plant, disturbance_model, error_dynamics, kalman, one_channel_plant

__all__ = ["CoupledLqeDesign", "LqeDesign", "lqe"]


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
    plant : Plant
    error_dynamics : control.StateSpace
        ``e' = (A - L C) e`` with output ``C e`` (no input; for initial-condition responses).
    """

    L: NDArray[np.float64]
    P: NDArray[np.float64]
    r_ww: float
    r_vv: float
    poles: NDArray[np.complex128]
    plant: Plant
    error_dynamics: control.StateSpace


def lqe(*, plant: control.StateSpace, r_ww: float, r_vv: float, r_dd: float = 0.0) -> LqeDesign:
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
    r_dd
        ``> 0``: the filter also estimates a constant input disturbance ``d`` (a steady thrust or trim error,
        V), modelled as ``d' = w_d`` of intensity ``r_dd`` (V^2/s), on :func:`~controllers.lq.disturbance_model`'s
        plant (``n + 1`` states, the last ``d``); 0 (default): the report's filter.

    Returns
    -------
    LqeDesign

    Raises
    ------
    ValueError
        Bad intensities or plant, or no stabilising Riccati solution.
    """
    p = one_channel_plant(plant)
    r_ww = nonnegative("r_ww", r_ww)
    r_vv = positive("r_vv", r_vv)
    r_dd = nonnegative("r_dd", r_dd)
    if r_dd > 0.0:
        p = disturbance_model(p)
    what = f"lqe(r_ww={r_ww!r}, r_vv={r_vv!r}, r_dd={r_dd!r})"
    L, P, _qn, poles = kalman(plant=p, r_ww=[r_ww], r_vv=[r_vv], what=what, r_dd=[r_dd] if r_dd > 0.0 else [])
    return LqeDesign(
        L=frozen(L.reshape(-1)),
        P=P,
        r_ww=r_ww,
        r_vv=r_vv,
        poles=poles,
        plant=p,
        error_dynamics=error_dynamics(plant=p, L=L),
    )


@dataclass(frozen=True, eq=False)
class CoupledLqeDesign:
    """Steady-state Kalman filter of the 8 states from the three encoders.

    The three-output case of :func:`controllers.lq.kalman` (its docstring has the filter Riccati
    equation): :math:`\\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x)`, process noise
    :math:`R_{ww} = \\mathrm{diag}(r_{ww})` (V^2 s) on the two inputs, measurement noise
    :math:`R_{vv} = \\mathrm{diag}(r_{vv})` (rad^2 s) on the encoders.

    Attributes
    ----------
    L : (8, 3) array
        Estimator gain; ``L[i, j]`` feeds output error ``j`` into state ``i`` (state unit per
        rad per second).
    P : (8, 8) array
        Steady-state estimation error covariance (state units squared).
    QN : (8, 8) array
        Process noise intensity on the state, ``B R_ww B^T`` (symmetric).
    RN : (3, 3) array
        ``R_vv``, rad^2 s.
    r_ww : (2,) array
        V^2 s on ``V_cyc``, ``V_coll``.
    r_vv : (3,) array
        rad^2 s on ``phi``, ``theta``, ``psi``.
    poles : (8,) complex array
        ``eig(A - L C)``, rad/s, sorted.
    plant : Plant
    error_dynamics : control.StateSpace
        ``e' = (A - L C) e``, output ``C e`` (no input; for initial-condition responses).
    """

    L: NDArray[np.float64]
    P: NDArray[np.float64]
    QN: NDArray[np.float64]
    RN: NDArray[np.float64]
    r_ww: NDArray[np.float64]
    r_vv: NDArray[np.float64]
    poles: NDArray[np.complex128]
    plant: Plant
    error_dynamics: control.StateSpace
