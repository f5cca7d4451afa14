"""The LQE at a sampling period, batched (:class:`DiscreteEstimator`), and any design's record at a period.

The estimator alone (the report's q6.m, flown open loop beside the plant) is discretised exactly for
zero-order-held inputs (what a sampled estimator sees: ``y_k`` and ``u_k`` constant over ``[kT, (k+1)T)``):

.. math::

    \\hat x_{k+1} = \\Phi \\hat x_k + \\Gamma_u u_k + \\Gamma_y y_k, \\qquad
    \\Phi = e^{(A - L C) T}, \\quad
    [\\Gamma_u\\ \\Gamma_y] = \\int_0^T e^{(A - L C) s} ds\\, [B\\ L]

(:func:`controllers.lq.estimator_zoh`; as ``T -> 0`` it converges to the continuous estimator).
Its state is one array of shape ``batch_shape + (n,)`` (the estimate, in state units, deviations
from the operating point); ``y`` and ``u`` are arrays broadcastable to ``batch_shape``, so many
runs step at once.

A closed loop flies every design as its one discrete record, :func:`compensator`
(``design.discretise(period=T)``, :func:`controllers.lq.discretise`), in the compiled kernel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import positive
from controllers.compensator import Compensator
from controllers.errors import DesignInputError
from controllers.estimator import LqeDesign
from controllers.lq import Design, estimator_zoh, zoh

__all__ = ["DiscreteEstimator", "compensator", "zoh"]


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


class DiscreteEstimator(_Base):
    """The LQE at period ``T`` (:func:`controllers.lq.estimator_zoh`).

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
        Phi, Gu, Gy, Eu, Ey = estimator_zoh(plant=p, L=design.L[:, None], period=self.period)
        self.Phi, self.Gamma_u, self.Gamma_y = Phi, Gu[:, 0].copy(), Gy[:, 0].copy()
        self._PhiT = Phi.T.copy()
        self._eq_u, self._eq_y = Eu[:, 0].copy(), Ey[:, 0].copy()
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


def compensator(*, design: Design, period: float) -> Compensator:
    """``design.discretise(period=period)``: any design at period ``T`` as the record the kernel flies.

    Kept for the callers of the per-axis records; see :func:`controllers.lq.discretise` for
    the equations and each design's ``discretise`` for its record's names.
    """
    return design.discretise(period=period)
