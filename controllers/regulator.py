"""Full-state regulators on a SISO plant: LQR with a reference gain (q4.m) and the LQ servo (q5.m).

The plant is a continuous, strictly proper SISO ``control.StateSpace``
``x' = A x + B u``, ``y = C x`` with ``n`` states (for the report's roll axis:
``x = [phi, phi_dot, omega_cyc]`` in rad, rad/s, rad/s; ``u = V_cyc`` in V;
``y = phi`` in rad; see :mod:`controllers`). The Riccati equations are solved by
:func:`control.lqr`, whose cost convention is

.. math:: J = \\int_0^\\infty \\left(x^T Q x + u^T R u\\right) dt = x_0^T P x_0

(no factor 1/2). Both are the one-channel case of :func:`controllers.lq.servo` (the LQR without
integrators); each satisfies :class:`controllers.lq.Design`. :class:`LqServoDesign` is the one LQ servo
record, per axis and coupled (:func:`controllers.coupled.coupled_lq_servo`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen, positive
from controllers.compensator import Compensator
from controllers.discrete import Signals, discretise
from controllers.errors import DesignInputError
from controllers.lq import (
    FullState,
    Gains,
    Margins,
    Plant,
    channel_index,
    input_loop,
    loop_margins,
    one_channel_plant,
    servo,
    servo_closed_loop,
)
from controllers.tuning import AxisTuning

__all__ = ["INTEGRATOR", "LqServoDesign", "LqrDesign", "lq_servo", "lqr", "lqr_of", "servo_design", "servo_of"]

#: The per-axis integrator's state name (a tuning's ``Q`` weighs it by this name).
INTEGRATOR = "xi"


@dataclass(frozen=True, eq=False)
class LqrDesign(FullState):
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
    plant : Plant
        The plant's matrices and names.
    closed_loop : control.StateSpace
        State ``x`` (the plant's), input ``r``, outputs ``[y, u]`` (named as the
        plant's output and input).
    """

    K: NDArray[np.float64]
    Nbar: float
    P: NDArray[np.float64]
    Q: NDArray[np.float64]
    rho: float
    poles: NDArray[np.complex128]
    plant: Plant
    closed_loop: control.StateSpace

    @property
    def gains(self) -> Gains:
        """``K`` as ``(1, n)`` and ``Nbar`` as ``(1, 1)``."""
        return Gains(K=self.K[None, :], Nbar=np.array([[self.Nbar]]))

    def loop(self, channel: int) -> control.StateSpace:
        """The loop broken at the plant input (``channel`` 0, the one input),
        :math:`L(s) = K (sI - A)^{-1} B` (negative-feedback convention)."""
        channel_index(channel, self.plant.inputs)
        p = self.plant
        return control.ss(p.A, p.B, self.K[None, :], np.zeros((1, 1)), inputs=[p.input], outputs=["Kx"])

    def margins(self) -> tuple[Margins, ...]:
        """The margins of :meth:`loop` (one input)."""
        return (loop_margins(loop=self.loop(0)),)

    def discretise(self, *, period: float) -> Compensator:
        """:math:`u = \\bar N r - K x`: measures ``x0 .. x{n-1}``, no state, no bumpless start."""
        p = self.plant
        return discretise(plant=p, K=self.K[None, :], Nbar=[[self.Nbar]], period=period, signals=_signals(p))


def _signals(p: Plant) -> Signals:
    """A per-axis record's local names: ``r``, ``y``, ``x<i>``, ``x_hat[i]``, ``xi``, ``u``."""
    return Signals(
        references=("r",),
        sensed=("y",),
        states=tuple(f"x{i}" for i in range(p.n)),
        estimate=tuple(f"x_hat[{i}]" for i in range(p.n)),
        integrators=(INTEGRATOR,),
        outputs=("u",),
    )


def lqr(*, plant: control.StateSpace, rho: float, Q: ArrayLike | None = None) -> LqrDesign:
    """Design the report's full-state LQR with reference gain (q4.m).

    .. math:: u = \\bar N r - K x, \\quad Q = C^T C,\\ R = \\rho, \\quad
              \\bar N = -\\left(C (A - B K)^{-1} B\\right)^{-1}

    Parameters
    ----------
    plant
        Continuous SISO plant, ``D = 0`` (e.g. ``model.subsystem("roll").ss()``).
    rho
        Control weight, finite and ``> 0`` (the report's :math:`\\rho_e`).
    Q
        ``(n, n)`` state weight (symmetric, positive semi-definite) in the plant's state order; default
        :math:`C^T C` (a tuning's ``Q``: :meth:`controllers.tuning.AxisTuning.q_matrix`).

    Returns
    -------
    LqrDesign

    Raises
    ------
    ValueError
        Bad ``rho`` or plant, no stabilising Riccati solution, or a closed loop
        with a zero at ``s = 0`` (no finite :math:`\\bar N`).
    """
    p = one_channel_plant(plant)
    rho = positive("rho", rho)
    A, B, C = p.A, p.B, p.C
    Q = C.T @ C if Q is None else _weight("Q", Q, p.n)
    sv = servo(plant=p, Q=Q, R=rho, integral=False, what=f"lqr(rho={rho!r})")
    K, P, poles = sv.K.reshape(-1), sv.P, sv.poles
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
    return LqrDesign(
        K=frozen(K),
        Nbar=Nbar,
        P=frozen(P),
        Q=frozen(Q),
        rho=rho,
        poles=poles,
        plant=p,
        closed_loop=closed_loop,
    )


@dataclass(frozen=True, eq=False)
class LqServoDesign(FullState):
    """The LQ servo, per axis (report q5.m) or coupled: LQR on the plant augmented with the integrated errors.

    The one record of the law (:func:`lq_servo` makes the one-channel case, one input and one tracked
    output; :func:`controllers.coupled.coupled_lq_servo` the free rig's two-channel case on the 8-state
    model). With :math:`C_{tr}` the tracked rows of ``C`` (per axis: ``C``) and :math:`z = [x, \\xi]`:

    .. math::

        \\dot\\xi = r - C_{tr} x, \\qquad
        \\dot z
          = \\underbrace{\\begin{bmatrix} A & 0 \\\\ -C_{tr} & 0 \\end{bmatrix}}_{A_{aug}} z
          + \\underbrace{\\begin{bmatrix} B \\\\ 0 \\end{bmatrix}}_{B_{aug}} u
          + \\underbrace{\\begin{bmatrix} 0 \\\\ I_m \\end{bmatrix}}_{B_r} r,

        u = -K z = -K_x x - K_i \\xi, \\qquad K = R^{-1} B_{aug}^T P

    (:func:`controllers.lq.servo` has the Riccati equation). The integrators give zero steady-state
    error to constant references on any plant the loop still stabilises. Per axis
    :math:`Q = \\mathrm{diag}(C^T C, q_I)`, :math:`R = \\rho`, and on a plant without a zero at ``s = 0``
    the integrator gain satisfies :math:`k_I^2 = q_I / \\rho`.

    Attributes
    ----------
    K : (nu, n + m) array
        ``[K_x, K_i]``; row ``i`` is plant input ``i``, column ``j < n`` plant state ``j`` (input unit per
        state unit, e.g. V/rad, V/(rad/s)), column ``n + j`` integrator ``j`` (V/(rad s)). Per axis
        ``(1, n + 1)``: the axis's one row is ``K[0]``, its integrator gain ``K[0, -1]``.
    P : (n + m, n + m) array
        Riccati solution of the augmented problem.
    Q : (n + m, n + m) array
        Weight on ``z`` (per axis ``diag(C^T C, int_penalty)``, so ``Q[-1, -1]`` is :math:`q_I`).
    R : (nu, nu) array
        Weight on ``u`` (per axis ``[[rho]]``).
    A_aug : (n + m, n + m) array
    B_aug : (n + m, nu) array
    B_ref : (n + m, m) array
        How ``r`` enters ``z'`` (``[0; I]``).
    poles : (n + m,) complex array
        ``eig(A_aug - B_aug K)``, rad/s, sorted by real then imaginary part.
    plant : Plant
    closed_loop : control.StateSpace
        State ``z`` (the plant's state names, then the integrators'), inputs ``r``, outputs ``[y, u]``
        (named as the plant's outputs and inputs).
    signals : Signals
        The discrete record's names (per axis the local ``r``, ``y``, ``x<i>``, ``xi``, ``u``; coupled the rig's).
    integrate_sensed : bool
        The record integrates the sensed outputs (per axis) or the true states' tracked rows (coupled).
    """

    K: NDArray[np.float64]
    P: NDArray[np.float64]
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    A_aug: NDArray[np.float64]
    B_aug: NDArray[np.float64]
    B_ref: NDArray[np.float64]
    poles: NDArray[np.complex128]
    plant: Plant
    closed_loop: control.StateSpace
    signals: Signals
    integrate_sensed: bool

    @property
    def K_x(self) -> NDArray[np.float64]:
        """``(nu, n)`` state part of :attr:`K`."""
        return self.K[:, : self.plant.n]

    @property
    def K_i(self) -> NDArray[np.float64]:
        """``(nu, m)`` integrator part of :attr:`K` (per axis ``(1, 1)``: :math:`k_I` is ``K_i[0, 0]``)."""
        return self.K[:, self.plant.n :]

    @property
    def gains(self) -> Gains:
        """``K`` ``(nu, n + m)``."""
        return Gains(K=self.K)

    def loop(self, channel: int) -> control.StateSpace:
        """The loop broken at plant input ``channel``, the others closed (per axis: ``0``, the one input).

        .. math:: L_i(s) = K_i \\left(sI - A_{aug} + \\textstyle\\sum_{j \\ne i} B_{aug,j} K_j\\right)^{-1} B_{aug,i}

        (row ``i`` of ``K``, column ``i`` of ``B_aug``; negative-feedback convention;
        :func:`controllers.lq.input_loop`); per axis :math:`L(s) = K (sI - A_{aug})^{-1} B_{aug}`.
        """
        i = channel_index(channel, self.plant.inputs)
        return input_loop(A=self.A_aug, B=self.B_aug, K=self.K, channel=i, name=self.plant.inputs[i])

    def margins(self) -> tuple[Margins, ...]:
        """Loop-at-a-time margins at each plant input (:meth:`loop`)."""
        return tuple(loop_margins(loop=self.loop(i)) for i in range(len(self.plant.inputs)))

    def discretise(self, *, period: float) -> Compensator:
        """:math:`u = -K_x x - K_i \\xi`, :math:`\\xi^+ = \\xi + T (r - y_{tr})`: measures the states (per axis also
        ``y``, whose error it integrates), state ``xi`` (names: :attr:`signals`)."""
        return discretise(
            plant=self.plant, K=self.K, period=period, signals=self.signals, integrate_sensed=self.integrate_sensed
        )


def servo_design(
    *,
    plant: Plant,
    Q: NDArray[np.float64],
    R: ArrayLike,
    what: str,
    references: Sequence[str],
    integrators: Sequence[str],
    signals: Signals,
    integrate_sensed: bool,
) -> LqServoDesign:
    """The :class:`LqServoDesign` of checked weights ``Q`` ``(n + m, n + m)`` and ``R`` ``(nu, nu)`` on ``plant``
    (:func:`controllers.lq.servo`); ``what`` names the design in its errors, ``references`` and ``integrators``
    name the closed loop's inputs and integrator states, ``signals`` the discrete record's."""
    sv = servo(plant=plant, Q=Q, R=R, what=what)
    return LqServoDesign(
        K=sv.K,
        P=sv.P,
        Q=frozen(Q),
        R=frozen(np.atleast_2d(np.asarray(R, dtype=np.float64))),
        A_aug=sv.A_aug,
        B_aug=sv.B_aug,
        B_ref=sv.B_ref,
        poles=sv.poles,
        plant=plant,
        closed_loop=servo_closed_loop(plant=plant, servo=sv, references=references, integrators=integrators),
        signals=signals,
        integrate_sensed=integrate_sensed,
    )


def _weight(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A finite, symmetric ``(n, n)`` weight (else a named error)."""
    Q = np.asarray(value, dtype=np.float64)
    if Q.shape != (n, n) or not np.isfinite(Q).all() or not np.allclose(Q, Q.T, rtol=0.0, atol=0.0):
        raise DesignInputError(f"{name}={Q.tolist()!r} is not valid; valid: a finite symmetric ({n}, {n}) matrix")
    return frozen(Q)


def lq_servo(
    *, plant: control.StateSpace, rho: float, int_penalty: float | None = None, Q: ArrayLike | None = None
) -> LqServoDesign:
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
        stabilising solution); not used with ``Q``.
    Q
        ``(n + 1, n + 1)`` weight on ``[x, xi]`` (symmetric, positive semi-definite), instead of
        :math:`\\mathrm{diag}(C^T C, q_I)`.

    Returns
    -------
    LqServoDesign

    Raises
    ------
    ValueError
        Bad weights or plant, or no stabilising Riccati solution.
    """
    p = one_channel_plant(plant)
    rho = positive("rho", rho)
    n = p.n
    if Q is None:
        int_penalty = positive("int_penalty", int_penalty)
        Qm = np.zeros((n + 1, n + 1))
        Qm[:n, :n] = p.C.T @ p.C
        Qm[n, n] = int_penalty
    else:
        Qm = _weight("Q", Q, n + 1)
        int_penalty = float(Qm[n, n])
    return servo_design(
        plant=p,
        Q=Qm,
        R=rho,
        what=f"lq_servo(rho={rho!r}, int_penalty={int_penalty!r})",
        references=["r"],
        integrators=[INTEGRATOR],
        signals=_signals(p),
        integrate_sensed=True,
    )


def lqr_of(*, plant: control.StateSpace, tuning: AxisTuning) -> LqrDesign:
    """:func:`lqr` with an axis tuning's weights: ``rho``, and its ``Q`` by state name where set (else ``C^T C``)."""
    p = one_channel_plant(plant)
    return lqr(plant=plant, rho=tuning.rho, Q=tuning.q_matrix(states=p.states))


def servo_of(*, plant: control.StateSpace, tuning: AxisTuning) -> LqServoDesign:
    """:func:`lq_servo` with an axis tuning's weights: ``rho``, and its ``Q`` on ``[x, xi]`` by state name where set
    (else ``int_penalty``)."""
    p = one_channel_plant(plant)
    Q = tuning.q_matrix(states=(*p.states, INTEGRATOR))
    if Q is not None:
        return lq_servo(plant=plant, rho=tuning.rho, Q=Q)
    return lq_servo(plant=plant, rho=tuning.rho, int_penalty=tuning.int_penalty)
