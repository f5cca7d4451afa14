"""A discrete compensator as data: what a compiled closed loop needs from any controller design.

Every controller family (LQR with N-bar, LQ servo, DOFB, and whatever comes next)
reduces, at its sampling period ``T``, to one linear discrete system with a
saturation-dependent hold on some of its states. A simulation loop that runs
:class:`Compensator` records never needs to know which design produced them:

.. math::

    w_k = \\begin{bmatrix} r_k \\\\ y_k \\end{bmatrix}, \\qquad
    u_k = H z_k + D w_k,

    z_{k+1, i} = \\begin{cases}
        z_{k, i} & \\text{if } f_i \\text{ and the channel saturated at } k \\\\
        \\left(\\Phi z_k + G \\begin{bmatrix} w_k \\\\ u^{applied}_k \\end{bmatrix}\\right)_i
        & \\text{otherwise}
    \\end{cases}

    z_0 = Z_0 \\begin{bmatrix} r_0 \\\\ y_0 \\\\ u_0 \\end{bmatrix}
    \\quad \\text{(bumpless start at an operating point)}

where ``f`` is :attr:`Compensator.freeze` (conditional-integration anti-windup),
``u_applied`` the input as the actuator applied it (after saturation) and a channel
counts as saturated where the applied input differs from ``u_k``.

A zero entry of ``Phi``, ``G``, ``H``, ``D`` or ``Z0`` means "no dependence": an implementation
skips it, so a signal the design does not use (say a non-finite reading the DOFB's
strictly proper output never sees) cannot reach ``u`` through ``0 * NaN``.

All signals are deviations from the operating point the design was made about
(the caller adds the trim's input to ``u`` and subtracts the design point from
the states it measures).

Vectors
-------
``w = [r, y_0, ..., y_{ny-1}]`` (length ``1 + ny``), and the update's input
``[w, u_applied]`` (length ``ny + 2``):

=====================  ===============  ==========================================================
index                  name             meaning (unit)
=====================  ===============  ==========================================================
0                      ``r``            the reference for the plant's output (output unit, e.g. rad)
1 ... ny               ``y_j``          what the compensator measures, :attr:`Compensator.measures`
ny + 1 (update only)   ``u_applied``    the input as applied (input unit, e.g. V)
=====================  ===============  ==========================================================

:attr:`Compensator.measures` names each ``y_j`` (:data:`MEASURES`):

=========  =================================================================================
name       meaning (unit)
=========  =================================================================================
``y``      the plant's output as the sensor reads it (after any quantisation and noise)
``x0``...  the plant's true state component ``i`` (its unit), a deviation from the design
           point; a full-state design measures these (on the report's axes ``x0`` is the
           angle in rad, ``x1`` its rate in rad/s, ``x2`` the rotor speed in rad/s)
=========  =================================================================================

The state ``z`` is named entry by entry in :attr:`Compensator.states`; see
:func:`controllers.discrete.compensator` for each design's.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen
from controllers.errors import DesignInputError

__all__ = ["MEASURES", "Compensator"]

#: The kinds of measurement a compensator can read: the sensed output, or a true state component ``x<i>``.
MEASURES = ("y", "x<i>")

_STATE_MEASURE = re.compile(r"x(0|[1-9][0-9]*)")


def _matrix(name: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0 and math.prod(shape) == 0:
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise DesignInputError(f"{name} has shape {arr.shape}; expected {shape}")
    if not np.isfinite(arr).all():
        raise DesignInputError(f"{name} has non-finite entries: {arr.tolist()!r}")
    return frozen(arr)


@dataclass(frozen=True, eq=False)
class Compensator:
    """One axis's discrete compensator at period ``T`` (see the module notes for the equations).

    Attributes
    ----------
    period : float
        ``T``, s: the compensator runs once per period, inputs zero-order held.
    measures : tuple of str
        ``ny`` names, one per measured signal ``y_j``: ``"y"`` (the sensed output) or
        ``"x<i>"`` (true state component ``i``).
    Phi : (nz, nz) array
        State transition.
    G : (nz, ny + 2) array
        Input matrix on ``[r, y_0 .. y_{ny-1}, u_applied]``.
    H : (nz,) array
        Output row on the state.
    D : (ny + 1,) array
        Feedthrough on ``[r, y_0 .. y_{ny-1}]``.
    freeze : (nz,) bool array
        States held (not advanced) in a period where the channel saturated.
    Z0 : (nz, ny + 2) array
        Bumpless initial state from ``[r0, y0_0 .. y0_{ny-1}, u0]``: the state whose next output
        is ``u0`` at the operating point ``(r0, y0)``.
    states : tuple of str
        Name of each entry of ``z`` (e.g. ``"x_hat[0]"``, ``"xi"``).
    estimate : tuple of int
        Indices into ``z`` of the estimate of the plant's state, in the plant's state order
        (empty where the design does not estimate the state).
    """

    period: float
    measures: tuple[str, ...]
    Phi: NDArray[np.float64]
    G: NDArray[np.float64]
    H: NDArray[np.float64]
    D: NDArray[np.float64]
    freeze: NDArray[np.bool_]
    Z0: NDArray[np.float64]
    states: tuple[str, ...]
    estimate: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not (isinstance(self.period, float | int) and math.isfinite(self.period) and self.period > 0):
            raise DesignInputError(f"period={self.period!r} must be a finite number of seconds > 0")
        measures = tuple(self.measures)
        for m in measures:
            if m != "y" and not _STATE_MEASURE.fullmatch(m):
                raise DesignInputError(f"measure {m!r} is not valid; valid: 'y' or 'x<i>' (e.g. 'x0')")
        nz, ny = len(self.states), len(measures)
        object.__setattr__(self, "measures", measures)
        object.__setattr__(self, "states", tuple(self.states))
        object.__setattr__(self, "Phi", _matrix("Phi", self.Phi, (nz, nz)))
        object.__setattr__(self, "G", _matrix("G", self.G, (nz, ny + 2)))
        object.__setattr__(self, "H", _matrix("H", self.H, (nz,)))
        object.__setattr__(self, "D", _matrix("D", self.D, (ny + 1,)))
        object.__setattr__(self, "Z0", _matrix("Z0", self.Z0, (nz, ny + 2)))
        freeze = np.asarray(self.freeze)
        if freeze.size == 0 and nz == 0:
            freeze = freeze.reshape(0).astype(np.bool_)
        if freeze.dtype != np.bool_ or freeze.shape != (nz,):
            raise DesignInputError(f"freeze must be a boolean array of shape ({nz},); got {freeze!r}")
        object.__setattr__(self, "freeze", frozen(freeze, dtype=np.bool_))
        est = tuple(int(i) for i in self.estimate)
        if any(not 0 <= i < nz for i in est):
            raise DesignInputError(f"estimate={est!r} must index the state (0 .. {nz - 1})")
        object.__setattr__(self, "estimate", est)

    @property
    def nz(self) -> int:
        """Length of the state ``z``."""
        return len(self.states)

    @property
    def ny(self) -> int:
        """Number of measured signals."""
        return len(self.measures)

    def initial_state(self, *, r: float, y: ArrayLike, u: float) -> NDArray[np.float64]:
        """:math:`z_0 = Z_0 [r_0; y_0; u_0]`, shape ``(nz,)`` (``y`` has ``ny`` entries)."""
        return self.Z0 @ np.concatenate([[r], np.asarray(y, dtype=np.float64).reshape(self.ny), [u]])

    def output(self, *, z: ArrayLike, r: float, y: ArrayLike) -> float:
        """:math:`u_k = H z_k + D [r_k; y_k]`."""
        w = np.concatenate([[r], np.asarray(y, dtype=np.float64).reshape(self.ny)])
        return float(self.H @ np.asarray(z, dtype=np.float64) + self.D @ w)

    def update(self, *, z: ArrayLike, r: float, y: ArrayLike, u_applied: float, saturated: bool) -> NDArray[np.float64]:
        """:math:`z_{k+1}`: ``Phi z + G [r; y; u_applied]``, with the :attr:`freeze` states held if ``saturated``."""
        z = np.asarray(z, dtype=np.float64)
        v = np.concatenate([[r], np.asarray(y, dtype=np.float64).reshape(self.ny), [u_applied]])
        nxt = self.Phi @ z + self.G @ v
        return np.where(self.freeze & bool(saturated), z, nxt)
