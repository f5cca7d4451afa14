"""The per-axis designs' records run in NumPy, batched: the controllers of the test oracle (tests/oracle_engine.py).

Each class runs one design's discrete record, ``design.discretise(period=T)`` (the
:class:`~controllers.compensator.Compensator` the kernel flies), on arrays of shape ``batch_shape``:

.. math::

    w = [r, y \\text{ or } x_i \\ldots], \\quad u_k = H z_k + D w_k, \\quad
    z_{k+1} = \\Phi z_k + G [w_k, u^{applied}_k] \\ (\\text{freeze states held where saturated})

Internal state vectors:

=================  =======================  ============================================
class              ``state[..., i]``        meaning (unit)
=================  =======================  ============================================
DiscreteLqr        (none, ``nstate = 0``)   LQR is static
DiscreteLqServo    0: ``xi``                integrated error ``r - y`` (output unit x s)
DiscreteDofb       0..n-1: ``x_hat``;       estimate (state units); integrated error
                   n: ``xi``                (output unit x s)
=================  =======================  ============================================

Test code: the product flies the same records in its compiled kernel (heli_mj.sim.tick); this is the
NumPy implementation it is checked against.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.compensator import Compensator
from controllers.discrete import _arg, _Base, _batch_shape
from controllers.errors import DesignInputError
from controllers.lq import Design
from controllers.output_feedback import DofbDesign
from controllers.regulator import LqrDesign, LqServoDesign

__all__ = ["DiscreteController", "DiscreteDofb", "DiscreteLqServo", "DiscreteLqr", "discrete_controller"]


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


def _used(M: NDArray[np.float64]) -> NDArray[np.intp]:
    """Columns of ``M`` with a non-zero entry: a signal a record's zero columns skip (no ``0 * NaN``)."""
    return np.flatnonzero(np.any(M != 0.0, axis=0))


class _Record(_Base):
    """A one-channel :class:`~controllers.compensator.Compensator` record run on batches.

    ``w = [r, <measures>]``, each measure ``y`` (the sensed output) or ``x<i>`` (true state
    ``i``); ``u = H z + D w``; ``z+ = Phi z + G [w, u_applied]``, the ``freeze`` states held where
    ``saturated``; bumpless ``z0 = Z0 [w, u]``. Columns of zeros are skipped, so a signal the
    record does not use (``y`` for the LQR, ``x`` for the DOFB) may be anything, even ``NaN``.
    """

    def __init__(self, *, comp: Compensator, batch_shape: tuple[int, ...]) -> None:
        super().__init__(period=comp.period, batch_shape=batch_shape, nstate=comp.nz)
        self.record = comp
        self._x_index = [int(m[1:]) if m != "y" else -1 for m in comp.measures]
        self._nx = sum(1 for i in self._x_index if i >= 0)
        self._xshape = (*self.batch_shape, self._nx)
        self._out = (_used(comp.D), _used(comp.H))
        self._upd = (_used(comp.G), _used(comp.Phi))
        self._ini = _used(comp.Z0)
        self._hold = comp.freeze.any(axis=1)

    def _w(self, r: ArrayLike, y: ArrayLike, x: ArrayLike | None, *, need_x: bool) -> NDArray[np.float64]:
        shape = self.batch_shape
        cols = [_arg("r", r, shape)]
        ys = _arg("y", y, shape)
        xs = _state("x", x, self._xshape) if need_x and self._nx else None
        for i in self._x_index:
            cols.append(ys if i < 0 else (xs[..., i] if xs is not None else np.zeros(shape)))
        return np.stack(cols, axis=-1)

    @staticmethod
    def _apply(M: NDArray[np.float64], v: NDArray[np.float64], used: NDArray[np.intp]) -> NDArray[np.float64]:
        return v[..., used] @ M[:, used].T

    def initialize(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None, u: ArrayLike) -> None:
        """Bumpless start at an operating point: :math:`z_0 = Z_0 [r_0; y_0; u_0]` (see the record)."""
        u = _arg("u", u, self.batch_shape)
        v = np.concatenate([self._w(r, y, x, need_x=True), u[..., None]], axis=-1)
        self._z = self._apply(self.record.Z0, v, self._ini)

    def output(self, *, r: ArrayLike, y: ArrayLike, x: ArrayLike | None = None) -> NDArray[np.float64]:
        """:math:`u_k = H z_k + D w_k`, shape ``batch_shape``."""
        D, H = self.record.D, self.record.H
        w = self._w(r, y, x, need_x=True)
        return (self._apply(D, w, self._out[0]) + self._apply(H, self._z, self._out[1]))[..., 0]

    def update(self, *, r: ArrayLike, y: ArrayLike, u_applied: ArrayLike, saturated: ArrayLike) -> None:
        """Advance one period with the held inputs and the applied ``u``; ``freeze`` states held where ``saturated``."""
        shape = self.batch_shape
        sat = _flag("saturated", saturated, shape)
        v = np.concatenate([self._w(r, y, None, need_x=False), _arg("u_applied", u_applied, shape)[..., None]], axis=-1)
        nxt = self._apply(self.record.G, v, self._upd[0]) + self._apply(self.record.Phi, self._z, self._upd[1])
        self._z = np.where(self._hold & sat[..., None], self._z, nxt)


class DiscreteLqr(_Record):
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
        super().__init__(comp=design.discretise(period=period), batch_shape=_batch_shape(batch_shape))


class DiscreteLqServo(_Record):
    """The full-state LQ servo at period ``T``.

    .. math::

        u_k = -K_x x_k - k_I \\xi_k, \\qquad
        \\xi_{k+1} = \\begin{cases} \\xi_k & \\text{saturated} \\\\
                                   \\xi_k + T (r_k - y_k) & \\text{otherwise} \\end{cases}

    (exact for held ``r``, ``y``). State: ``[xi]``, shape ``batch_shape + (1,)``. Bumpless start:
    :math:`\\xi_0 = -(u_0 + K_x x_0) / k_I`, so the next output is ``u_0``.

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
        super().__init__(comp=design.discretise(period=period), batch_shape=_batch_shape(batch_shape))


class _Estimate:
    """The estimate part of a :class:`DiscreteDofb`'s state (``ctrl.estimator.estimate``)."""

    def __init__(self, owner: DiscreteDofb, n: int) -> None:
        self._owner, self._n = owner, n

    @property
    def estimate(self) -> NDArray[np.float64]:
        """Copy of :math:`\\hat x`, shape ``batch_shape + (n,)``."""
        return self._owner._z[..., : self._n].copy()


class DiscreteDofb(_Record):
    """The DOFB compensator at period ``T`` (output feedback: uses ``y``, never ``x``).

    .. math::

        u_k = -K_x \\hat x_k - k_I \\xi_k, \\qquad
        \\hat x_{k+1} = \\Phi \\hat x_k + \\Gamma_u u^{applied}_k + \\Gamma_y y_k,

        \\xi_{k+1} = \\xi_k + T (r_k - y_k) \\ \\text{(frozen where saturated)}

    State: ``[x_hat (n), xi]``, shape ``batch_shape + (n + 1,)``; :attr:`estimator` ``.estimate``
    reads ``x_hat``. Bumpless start: :math:`\\hat x_0 = -(A - L C)^{-1} (B u_0 + L y_0)`,
    :math:`\\xi_0 = -(u_0 + K_x \\hat x_0) / k_I`.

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
        super().__init__(comp=design.discretise(period=period), batch_shape=_batch_shape(batch_shape))
        self.estimator = _Estimate(self, design.plant.n)


def discrete_controller(
    *,
    design: Design,
    period: float,
    batch_shape: tuple[int, ...] = (),
) -> DiscreteLqr | DiscreteLqServo | DiscreteDofb:
    """The batched runner of a per-axis design's record: DOFB if it has an ``L``, LQR if an ``N-bar``, else the servo.

    Raises
    ------
    DesignInputError
        A design with more than one input (a coupled one: fly ``design.discretise(period=...)``).
    TypeError
        Not one of the per-axis designs (``lqr``, ``lq_servo``, ``dofb``).
    """
    g = design.gains
    if g.K.shape[0] != 1:
        raise DesignInputError(
            f"{type(design).__name__} drives {g.K.shape[0]} inputs; the discrete runners fly one-channel designs "
            "(fly its record, design.discretise(period=...))"
        )
    cls = DiscreteDofb if g.L is not None else DiscreteLqr if g.Nbar is not None else DiscreteLqServo
    return cls(design=design, period=period, batch_shape=batch_shape)  # type: ignore[arg-type]
