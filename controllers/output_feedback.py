"""Dynamic output feedback (DOFB): the LQ servo driven by the LQE's estimate (report q7.m, q9.m).

The regulator and the estimator are designed separately
(:func:`controllers.regulator.lq_servo`, :func:`controllers.estimator.lqe`)
and combined; by the separation principle the closed loop's poles are the
union of the regulator poles ``eig(A_aug - B_aug K)`` and the estimator poles
``eig(A - L C)``. :class:`DofbDesign` is the one DOFB record, per axis (:func:`dofb`, the one-channel
case of :func:`controllers.lq.dofb_system`) and coupled (:func:`controllers.coupled.coupled_dofb`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import NDArray

from controllers._checks import sorted_poles
from controllers.compensator import Compensator
from controllers.discrete import Signals, discretise
from controllers.estimator import CoupledLqeDesign, LqeDesign, lqe
from controllers.lq import (
    Gains,
    Margins,
    Plant,
    ServoAndFilter,
    channel_index,
    compensator_loop,
    dofb_system,
    loop_margins,
    one_channel_plant,
)
from controllers.regulator import LqServoDesign, _signals, servo_of
from controllers.tuning import AxisTuning, TravelTuning

__all__ = ["DofbDesign", "dofb", "dofb_design"]


@dataclass(frozen=True, eq=False)
class DofbDesign(ServoAndFilter):
    """LQ servo + LQE, per axis (report q7.m) or coupled: the DOFB compensator and its closed loop with the plant.

    The one record of the law (:func:`dofb` makes the one-channel case, :func:`controllers.coupled.coupled_dofb`
    the free rig's two-channel case; :func:`controllers.lq.dofb_system` has the block algebra). Compensator
    (state :math:`[\\hat x, \\xi]`, inputs :math:`[r, y]`, output :math:`u`; ``S`` selects the tracked
    outputs from ``y``, per axis ``S = 1``):

    .. math::

        \\dot{\\hat x} = (A - B K_x - L C) \\hat x - B K_i \\xi + L y, \\qquad
        \\dot\\xi = r - S y, \\qquad
        u = -K_x \\hat x - K_i \\xi

    (equivalently :math:`\\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x)`). Its closed loop with the
    plant (state :math:`[x, \\hat x, \\xi]`, the matrix in :func:`controllers.lq.dofb_system`) has the servo's
    and the filter's poles (separation).

    Attributes
    ----------
    servo : LqServoDesign
        The regulator (``servo.K = [K_x, K_i]``, ``(nu, n + m)``).
    estimator : LqeDesign or CoupledLqeDesign
        The filter (its ``plant`` is the estimator's model: with a disturbance model, ``n + nu`` states).
    tuning : AxisTuning or TravelTuning
        The weights used (an axis's table, or the ``[travel]`` table).
    compensator : control.StateSpace
        States ``[<state>_hat (n), *integrators]``, inputs ``[*references, *measured]`` (rad),
        outputs the plant's inputs (V, deviations from trim).
    closed_loop : control.StateSpace
        States ``[x (n), x_hat, xi (m)]``, inputs the references, outputs ``[*plant.outputs, *plant.inputs]``.
    poles : complex array
        Closed-loop poles, rad/s, sorted.
    plant : Plant
    signals : Signals
        The discrete record's names, on the estimator's model (per axis local ``r``, ``y``, ``x_hat[i]``,
        ``xi``, ``u``; coupled the rig's).
    """

    servo: LqServoDesign
    estimator: LqeDesign | CoupledLqeDesign
    tuning: AxisTuning | TravelTuning
    compensator: control.StateSpace
    closed_loop: control.StateSpace
    poles: NDArray[np.complex128]
    plant: Plant
    signals: Signals

    @property
    def K(self) -> NDArray[np.float64]:
        """``(nu, n + m)`` regulator gain ``[K_x, K_i]`` (the servo's; ``servo.K_x``, ``servo.K_i`` are its parts)."""
        return self.servo.K

    @property
    def L(self) -> NDArray[np.float64]:
        """``(n_e, ny)`` estimator gain (``n_e`` the estimator model's states; per axis ``(n, 1)``)."""
        return np.reshape(self.estimator.L, (self.estimator.plant.n, -1))

    @property
    def gains(self) -> Gains:
        """``K`` ``(nu, n + m)``, ``L`` ``(n_e, ny)``."""
        return Gains(K=self.K, L=self.L)

    def loop(self, channel: int) -> control.StateSpace:
        """The loop broken at plant input ``channel``, the others closed, ``r = 0`` (per axis: ``0``).

        State ``[x, x_hat, xi]``; input ``v`` into plant input ``channel``; output ``-u_channel``
        as the compensator computes it, so closing ``v = u_channel`` is negative feedback on
        :math:`L_i(s)`: the plant's other inputs are the compensator's own (per axis
        :math:`L(s) = -C_y(s) P(s)`, :math:`u = C_y(s) y` the compensator from ``y`` to ``u``).
        """
        i = channel_index(channel, self.plant.inputs)
        name = f"-{self.plant.inputs[i]}"
        return compensator_loop(plant=self.plant, compensator=self.compensator, channel=i, name=name)

    def margins(self) -> tuple[Margins, ...]:
        """Loop-at-a-time margins at each plant input (:meth:`loop`)."""
        return tuple(loop_margins(loop=self.loop(i)) for i in range(len(self.plant.inputs)))

    def discretise(self, *, period: float) -> Compensator:
        """The DOFB at period ``T`` (:func:`controllers.discrete.discretise`): measures ``y``, state ``[x_hat, xi]``
        (with the disturbance states, ``x_hat`` ends in the estimated input disturbances, not the rig's)."""
        e = self.estimator.plant
        nd = e.n - self.plant.n
        return discretise(
            plant=e,
            K=_padded(self.K, n=self.plant.n, nd=nd),
            L=self.L,
            period=period,
            signals=self.signals,
            disturbances=nd,
        )


def dofb_design(
    *,
    plant: Plant,
    servo: LqServoDesign,
    estimator: LqeDesign | CoupledLqeDesign,
    tuning: AxisTuning | TravelTuning,
    references: Sequence[str],
    measured: Sequence[str],
    signals: Signals,
) -> DofbDesign:
    """The :class:`DofbDesign` of ``servo`` and ``estimator`` on ``plant`` (:func:`controllers.lq.dofb_system`);
    ``references`` and ``measured`` name the compensator's inputs, ``signals`` the discrete record's."""
    nd = estimator.plant.n - plant.n
    compensator, closed_loop = dofb_system(
        plant=plant,
        model=estimator.plant,
        K=_padded(servo.K, n=plant.n, nd=nd),
        L=np.reshape(estimator.L, (estimator.plant.n, -1)),
        references=references,
        integrators=servo.closed_loop.state_labels[plant.n :],
        measured=measured,
    )
    return DofbDesign(
        servo=servo,
        estimator=estimator,
        tuning=tuning,
        compensator=compensator,
        closed_loop=closed_loop,
        poles=sorted_poles(np.linalg.eigvals(np.asarray(closed_loop.A))),
        plant=plant,
        signals=signals,
    )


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
    p = one_channel_plant(plant)
    servo = servo_of(plant=plant, tuning=tuning)
    est = lqe(plant=plant, r_ww=tuning.r_ww, r_vv=tuning.r_vv, r_dd=tuning.r_dd)
    nd = est.plant.n - p.n
    signals = dataclasses.replace(_signals(est.plant), estimate=(*_signals(p).estimate, *("d_hat",) * nd))
    return dofb_design(
        plant=p, servo=servo, estimator=est, tuning=tuning, references=["r"], measured=[p.output], signals=signals
    )


def _padded(K: NDArray[np.float64], *, n: int, nd: int) -> NDArray[np.float64]:
    """``K = [K_x, K_i]`` ``(nu, n + m)`` with ``nd`` zero columns after ``K_x``: the disturbance estimates are not
    fed back (the integrators already cancel a steady input error)."""
    return np.hstack([K[:, :n], np.zeros((K.shape[0], nd)), K[:, n:]])
