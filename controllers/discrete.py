"""Discrete-time implementations of the designs, for a controller running at period ``T``.

Every piece is discretised exactly for zero-order-held inputs (what a sampled
controller sees: ``r_k``, ``y_k`` and ``u_k`` constant over ``[kT, (k+1)T)``):

.. math::

    \\hat x_{k+1} = \\Phi \\hat x_k + \\Gamma_u u_k + \\Gamma_y y_k, \\qquad
    \\Phi = e^{(A - L C) T}, \\quad
    [\\Gamma_u\\ \\Gamma_y] = \\int_0^T e^{(A - L C) s} ds\\, [B\\ L],

    \\xi_{k+1} = \\xi_k + T (r_k - y_k) \\quad (\\text{held where saturated}), \\qquad
    u_k = -K_x \\hat x_k - k_I \\xi_k

The output :math:`u_k` depends only on the internal state, which was advanced
at the end of the previous period: the discrete compensator is strictly
proper, so ``u_k`` is ready at the sampling instant with no computational
delay to add (``y_k`` acts on ``u`` from ``k + 1`` on, as in the sampled
continuous compensator). As ``T -> 0`` the discrete compensator converges to the
continuous one (:class:`~controllers.output_feedback.DofbDesign.compensator`),
with an error of order ``T``.

The estimator is driven by the *applied* input ``u_applied`` (after any
saturation), so the estimate stays consistent with the plant when the
actuator saturates; the integrator is frozen where ``saturated`` is true
(conditional-integration anti-windup).

All signals are deviations from the operating point the plant was linearised
at (``x``, ``y``, ``r`` and ``u``; e.g. ``u = V_coll - V_coll0`` on pitch); the
full-state designs take ``x``, the true deviation state.

Batches
-------
Each controller holds its internal state as one array of shape
``batch_shape + (nstate,)``; ``r``, ``y``, ``u``, ``u_applied`` and
``saturated`` are arrays broadcastable to ``batch_shape`` and full-state ``x``
to ``batch_shape + (n,)``. The per-step updates are plain NumPy on these
arrays (no python-control objects in the hot path), so many simulations step
at once.

Internal state vectors:

=================  =======================  ============================================
class              ``state[..., i]``        meaning (unit)
=================  =======================  ============================================
DiscreteLqr        (none, ``nstate = 0``)   LQR is static
DiscreteLqServo    0: ``xi``                integrated error ``r - y`` (output unit x s)
DiscreteEstimator  0..n-1: ``x_hat``        estimate of the plant state (state units)
DiscreteDofb       0..n-1: ``x_hat``;       estimate (state units); integrated error
                   n: ``xi``                (output unit x s)
=================  =======================  ============================================
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import positive
from controllers.compensator import Compensator
from controllers.errors import DesignInputError
from controllers.estimator import LqeDesign
from controllers.lq import Design, zoh
from controllers.output_feedback import DofbDesign
from controllers.regulator import LqrDesign, LqServoDesign

__all__ = [
    "DiscreteController",
    "DiscreteDofb",
    "DiscreteEstimator",
    "DiscreteLqServo",
    "DiscreteLqr",
    "compensator",
    "discrete_controller",
    "zoh",
]


def _batch_shape(batch_shape: tuple[int, ...]) -> tuple[int, ...]:
    try:
        shape = tuple(int(s) for s in batch_shape)
    except TypeError:
        raise DesignInputError(
            f"batch_shape={batch_shape!r} must be a tuple of non-negative ints, e.g. () or (8,)"
        ) from None
    if any(s < 0 for s in shape):
        raise DesignInputError(f"batch_shape={batch_shape!r} must be a tuple of non-negative ints")
    return shape


def _arg(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``value`` as a float array broadcast to ``shape`` (else ValueError naming the argument)."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == shape:
        return arr
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise DesignInputError(f"{name} has shape {arr.shape}, which does not broadcast to {shape}") from None


def _flag(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    arr = np.asarray(value)
    if arr.dtype != np.bool_:
        raise DesignInputError(f"{name} must be boolean (True where the actuator saturates); got dtype {arr.dtype}")
    if arr.shape == shape:
        return arr
    try:
        return np.broadcast_to(arr, shape)
    except ValueError:
        raise DesignInputError(f"{name} has shape {arr.shape}, which does not broadcast to {shape}") from None


def _state(name: str, x: ArrayLike | None, shape: tuple[int, ...]) -> NDArray[np.float64]:
    if x is None:
        raise DesignInputError(f"{name} is required: a full-state controller needs the plant state x of shape {shape}")
    return _arg(name, x, shape)


@runtime_checkable
class DiscreteController(Protocol):
    """What a sampled-data simulation needs from a controller (all arrays batched).

    One period ``k``: ``u = c.output(r=r, y=y, x=x)``; apply (and saturate)
    ``u``; ``c.update(r=r, y=y, u_applied=u_sat, saturated=u_sat != u)``.
    """

    period: float
    batch_shape: tuple[int, ...]

    @property
    def nstate(self) -> int:
        """Length of the internal state's last axis."""
        ...

    @property
    def state(self) -> NDArray[np.float64]:
        """Copy of the internal state, shape ``batch_shape + (nstate,)``."""
        ...

    def reset(self) -> None:
        """Zero the internal state."""
        ...

    def initialize(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None, u: ArrayLike) -> None:
        """Set the internal state for a bumpless start at an operating point."""
        ...

    def output(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None) -> NDArray[np.float64]:
        """The command ``u_k`` (shape ``batch_shape``) from the current internal state."""
        ...

    def update(self, *, r: ArrayLike, y: ArrayLike, u_applied: ArrayLike, saturated: ArrayLike) -> None:
        """Advance one period with zero-order-held inputs."""
        ...


class _Base:
    """Shared bookkeeping: period, batch shape and the state array."""

    def __init__(self, *, period: float, batch_shape: tuple[int, ...], nstate: int) -> None:
        self.period = positive("period", period)
        self.batch_shape = _batch_shape(batch_shape)
        self._z = np.zeros((*self.batch_shape, nstate))

    @property
    def nstate(self) -> int:
        """Length of the internal state's last axis."""
        return self._z.shape[-1]

    @property
    def state(self) -> NDArray[np.float64]:
        """Copy of the internal state, shape ``batch_shape + (nstate,)`` (see the module table)."""
        return self._z.copy()

    def set_state(self, *, state: ArrayLike) -> None:
        """Overwrite the internal state (broadcast to ``batch_shape + (nstate,)``)."""
        self._z = np.array(_arg("state", state, self._z.shape), dtype=np.float64)

    def reset(self) -> None:
        """Zero the internal state."""
        self._z = np.zeros_like(self._z)


class DiscreteLqr(_Base):
    """The LQR law :math:`u_k = \\bar N r_k - K x_k` (static: no internal state).

    :meth:`initialize` stores nothing: the LQR with :math:`\\bar N` is *not*
    bumpless unless the operating point already satisfies
    :math:`u = \\bar N r - K x`; its output is whatever the law gives.

    Parameters
    ----------
    design
        From :func:`controllers.regulator.lqr`.
    period
        ``T`` in seconds (> 0); kept for the protocol, unused by the static law.
    batch_shape
        Leading shape of the batched inputs.
    """

    def __init__(self, *, design: LqrDesign, period: float, batch_shape: tuple[int, ...] = ()) -> None:
        if not isinstance(design, LqrDesign):
            raise TypeError(f"design must be an LqrDesign; got {type(design).__name__}")
        super().__init__(period=period, batch_shape=batch_shape, nstate=0)
        self._K = np.array(design.K)
        self._Nbar = float(design.Nbar)
        self._xshape = (*self.batch_shape, self._K.size)

    def initialize(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None, u: ArrayLike) -> None:
        """Nothing to store (see the class notes); checks the argument shapes."""
        _arg("r", r, self.batch_shape)
        _arg("y", y, self.batch_shape)
        _arg("u", u, self.batch_shape)
        _state("x", x, self._xshape)

    def output(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None) -> NDArray[np.float64]:
        """:math:`u_k = \\bar N r_k - K x_k`, shape ``batch_shape`` (``y`` is unused)."""
        return self._Nbar * _arg("r", r, self.batch_shape) - _state("x", x, self._xshape) @ self._K

    def update(self, *, r: ArrayLike, y: ArrayLike, u_applied: ArrayLike, saturated: ArrayLike) -> None:
        """Nothing to advance (static law)."""


def _integrate(xi: NDArray[np.float64], *, T: float, r: NDArray, y: NDArray, saturated: NDArray) -> NDArray[np.float64]:
    """:math:`\\xi_{k+1} = \\xi_k + T (r_k - y_k)`, frozen where ``saturated``."""
    return np.where(saturated, xi, xi + T * (r - y))


class DiscreteLqServo(_Base):
    """The full-state LQ servo at period ``T``.

    .. math::

        u_k = -K_x x_k - k_I \\xi_k, \\qquad
        \\xi_{k+1} = \\begin{cases} \\xi_k & \\text{saturated} \\\\
                                   \\xi_k + T (r_k - y_k) & \\text{otherwise} \\end{cases}

    (exact for held ``r``, ``y``). State: ``[xi]``, shape ``batch_shape + (1,)``.

    Parameters
    ----------
    design
        From :func:`controllers.regulator.lq_servo`.
    period
        ``T`` in seconds, > 0.
    batch_shape
        Leading shape of the batched inputs.
    """

    def __init__(self, *, design: LqServoDesign, period: float, batch_shape: tuple[int, ...] = ()) -> None:
        if not isinstance(design, LqServoDesign):
            raise TypeError(f"design must be an LqServoDesign; got {type(design).__name__}")
        super().__init__(period=period, batch_shape=batch_shape, nstate=1)
        self._Kx = np.array(design.K_x)
        self._kI = design.k_I
        self._xshape = (*self.batch_shape, self._Kx.size)

    def initialize(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None, u: ArrayLike) -> None:
        """Bumpless start: :math:`\\xi` solving :math:`-K_x x - k_I \\xi = u`.

        The next :meth:`output` with this ``x`` returns ``u``; with ``r == y``
        the integrator then stays put (an equilibrium).
        """
        _arg("r", r, self.batch_shape)
        _arg("y", y, self.batch_shape)
        u = _arg("u", u, self.batch_shape)
        x = _state("x", x, self._xshape)
        self._z = (-(u + x @ self._Kx) / self._kI)[..., None].copy()

    def output(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None) -> NDArray[np.float64]:
        """:math:`u_k = -K_x x_k - k_I \\xi_k`, shape ``batch_shape`` (``r``, ``y`` unused)."""
        return -(_state("x", x, self._xshape) @ self._Kx) - self._kI * self._z[..., 0]

    def update(self, *, r: ArrayLike, y: ArrayLike, u_applied: ArrayLike, saturated: ArrayLike) -> None:
        """Integrate ``r - y`` over one period, except where ``saturated``."""
        shape = self.batch_shape
        xi = _integrate(
            self._z[..., 0],
            T=self.period,
            r=_arg("r", r, shape),
            y=_arg("y", y, shape),
            saturated=_flag("saturated", saturated, shape),
        )
        self._z = xi[..., None]


class DiscreteEstimator(_Base):
    """The LQE at period ``T``.

    .. math:: \\hat x_{k+1} = \\Phi \\hat x_k + \\Gamma_u u_k + \\Gamma_y y_k

    with :math:`\\Phi = e^{(A - L C) T}` and
    :math:`[\\Gamma_u\\ \\Gamma_y] = \\int_0^T e^{(A - L C)s} ds\\, [B\\ L]`: the
    continuous estimator :math:`\\dot{\\hat x} = (A - LC)\\hat x + B u + L y`
    integrated exactly with ``u`` and ``y`` held. State: ``x_hat``, shape
    ``batch_shape + (n,)``.

    Parameters
    ----------
    design
        From :func:`controllers.estimator.lqe` (or ``DofbDesign.estimator``).
    period
        ``T`` in seconds, > 0.
    batch_shape
        Leading shape of the batched inputs.

    Attributes
    ----------
    Phi : (n, n) array
    Gamma_u, Gamma_y : (n,) arrays
    """

    def __init__(self, *, design: LqeDesign, period: float, batch_shape: tuple[int, ...] = ()) -> None:
        if not isinstance(design, LqeDesign):
            raise TypeError(f"design must be an LqeDesign; got {type(design).__name__}")
        p = design.plant
        super().__init__(period=period, batch_shape=batch_shape, nstate=p.n)
        L = np.array(design.L)[:, None]
        F = p.A - L @ p.C
        Phi, Gamma = zoh(a=F, b=np.hstack([p.B, L]), period=period)
        self.Phi = Phi
        self.Gamma_u = Gamma[:, 0].copy()
        self.Gamma_y = Gamma[:, 1].copy()
        self._PhiT = Phi.T.copy()
        # Equilibrium x_hat = -(A - L C)^-1 (B u + L y), per unit u and per unit y.
        eq = -np.linalg.solve(F, np.hstack([p.B, L]))
        self._eq_u = eq[:, 0].copy()
        self._eq_y = eq[:, 1].copy()
        self._C = np.array(p.C[0])

    @property
    def estimate(self) -> NDArray[np.float64]:
        """Copy of :math:`\\hat x`, shape ``batch_shape + (n,)``."""
        return self._z.copy()

    def output_estimate(self) -> NDArray[np.float64]:
        """:math:`C \\hat x`, shape ``batch_shape``."""
        return self._z @ self._C

    def initialize(self, *, y: ArrayLike, u: ArrayLike) -> None:
        """The estimator's own equilibrium for constant ``u`` and ``y``.

        .. math:: \\hat x = -(A - L C)^{-1} (B u + L y)
        """
        u = _arg("u", u, self.batch_shape)
        y = _arg("y", y, self.batch_shape)
        self._z = u[..., None] * self._eq_u + y[..., None] * self._eq_y

    def update(self, *, y: ArrayLike, u_applied: ArrayLike) -> None:
        """Advance one period with ``y_k`` and the applied input ``u_k`` held."""
        u = _arg("u_applied", u_applied, self.batch_shape)
        y = _arg("y", y, self.batch_shape)
        self._z = self._z @ self._PhiT + u[..., None] * self.Gamma_u + y[..., None] * self.Gamma_y


class DiscreteDofb(_Base):
    """The DOFB compensator at period ``T`` (output feedback: uses ``y``, never ``x``).

    .. math::

        u_k = -K_x \\hat x_k - k_I \\xi_k, \\qquad
        \\hat x_{k+1} = \\Phi \\hat x_k + \\Gamma_u u^{applied}_k + \\Gamma_y y_k,

        \\xi_{k+1} = \\xi_k + T (r_k - y_k) \\ \\text{(frozen where saturated)}

    State: ``[x_hat (n), xi]``, shape ``batch_shape + (n + 1,)``. The estimator
    part is a :class:`DiscreteEstimator`.

    Parameters
    ----------
    design
        From :func:`controllers.output_feedback.dofb`.
    period
        ``T`` in seconds, > 0.
    batch_shape
        Leading shape of the batched inputs.
    """

    def __init__(self, *, design: DofbDesign, period: float, batch_shape: tuple[int, ...] = ()) -> None:
        if not isinstance(design, DofbDesign):
            raise TypeError(f"design must be a DofbDesign; got {type(design).__name__}")
        self.estimator = DiscreteEstimator(design=design.estimator, period=period, batch_shape=batch_shape)
        super().__init__(period=period, batch_shape=batch_shape, nstate=design.plant.n + 1)
        self._Kx = np.array(design.servo.K_x)
        self._kI = design.servo.k_I
        self._xi = np.zeros(self.batch_shape)

    @property
    def state(self) -> NDArray[np.float64]:
        """Copy of ``[x_hat, xi]``, shape ``batch_shape + (n + 1,)``."""
        return np.concatenate([self.estimator.estimate, self._xi[..., None]], axis=-1)

    def set_state(self, *, state: ArrayLike) -> None:
        """Overwrite ``[x_hat, xi]`` (broadcast to ``batch_shape + (n + 1,)``)."""
        z = np.array(_arg("state", state, (*self.batch_shape, self.nstate)), dtype=np.float64)
        self.estimator.set_state(state=z[..., :-1])
        self._xi = z[..., -1].copy()

    def reset(self) -> None:
        """Zero the estimate and the integrator."""
        self.estimator.reset()
        self._xi = np.zeros(self.batch_shape)

    def initialize(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None, u: ArrayLike) -> None:
        """Bumpless start at a trimmed operating point (``x`` is ignored).

        .. math:: \\hat x = -(A - L C)^{-1} (B u + L y), \\qquad
                  \\xi = -(u + K_x \\hat x) / k_I

        so the next :meth:`output` is ``u``; with constant ``u``, ``y`` and
        ``r == y`` the compensator stays at this equilibrium.
        """
        _arg("r", r, self.batch_shape)
        u = _arg("u", u, self.batch_shape)
        self.estimator.initialize(y=y, u=u)
        self._xi = -(u + self.estimator._z @ self._Kx) / self._kI

    def output(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None) -> NDArray[np.float64]:
        """:math:`u_k = -K_x \\hat x_k - k_I \\xi_k`, shape ``batch_shape``.

        ``r``, ``y`` and ``x`` are accepted so that every controller shares one
        call signature; the output depends on the internal state only.
        """
        return -(self.estimator._z @ self._Kx) - self._kI * self._xi

    def update(self, *, r: ArrayLike, y: ArrayLike, u_applied: ArrayLike, saturated: ArrayLike) -> None:
        """Advance the estimator (with ``u_applied``) and the integrator (unless ``saturated``)."""
        shape = self.batch_shape
        r = _arg("r", r, shape)
        y = _arg("y", y, shape)
        self.estimator.update(y=y, u_applied=u_applied)
        self._xi = _integrate(self._xi, T=self.period, r=r, y=y, saturated=_flag("saturated", saturated, shape))


def discrete_controller(
    *,
    design: LqrDesign | LqServoDesign | DofbDesign,
    period: float,
    batch_shape: tuple[int, ...] = (),
) -> DiscreteLqr | DiscreteLqServo | DiscreteDofb:
    """The discrete implementation matching a design's type (``lqr``, ``lq_servo`` or ``dofb``)."""
    if isinstance(design, LqrDesign):
        return DiscreteLqr(design=design, period=period, batch_shape=batch_shape)
    if isinstance(design, LqServoDesign):
        return DiscreteLqServo(design=design, period=period, batch_shape=batch_shape)
    if isinstance(design, DofbDesign):
        return DiscreteDofb(design=design, period=period, batch_shape=batch_shape)
    raise TypeError(f"design must be an LqrDesign, LqServoDesign or DofbDesign; got {type(design).__name__}")


def compensator(*, design: Design, period: float) -> Compensator:
    """``design.discretise(period=period)``: any design at period ``T`` as the record the kernel flies.

    Kept for the callers of the per-axis records; see :func:`controllers.lq.discretise` for
    the equations and each design's ``discretise`` for its record's names.
    """
    return design.discretise(period=period)
