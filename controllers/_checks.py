"""Argument checks shared by the design modules (private).

Every check raises a :class:`~controllers.errors.DesignInputError` (a ``ValueError``; ``TypeError``
for a wrong kind of object) whose message quotes the bad value and says what would be valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.errors import DesignInputError

__all__ = ["SisoPlant", "frozen", "nonnegative", "positive", "siso_plant", "sorted_poles"]


@dataclass(frozen=True, eq=False)
class SisoPlant:
    """The matrices and signal names of a continuous SISO plant ``x' = A x + B u, y = C x``.

    Attributes
    ----------
    A : (n, n) array
    B : (n, 1) array
    C : (1, n) array
    states : tuple of str
        The plant's state names, in order.
    input, output : str
        The plant's input and output names.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    states: tuple[str, ...]
    input: str
    output: str

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]


def frozen(value: ArrayLike, *, dtype: type = np.float64) -> NDArray:
    """A read-only copy of ``value`` (so frozen dataclasses are frozen all the way down)."""
    arr: NDArray = np.array(value, dtype=dtype)
    arr.setflags(write=False)
    return arr


def sorted_poles(poles: ArrayLike) -> NDArray[np.complex128]:
    """Poles as a read-only complex array sorted by real part, then imaginary part."""
    arr = np.asarray(poles, dtype=np.complex128).reshape(-1)
    return frozen(arr[np.lexsort((arr.imag, arr.real))], dtype=np.complex128)


def siso_plant(plant: object) -> SisoPlant:
    """Check that ``plant`` is a continuous-time, strictly proper SISO ``StateSpace``.

    Raises
    ------
    TypeError
        ``plant`` is not a ``control.StateSpace``.
    ValueError
        It is discrete-time, has more than one input or output, no states, a
        non-zero ``D`` or non-finite entries.
    """
    if not isinstance(plant, control.StateSpace):
        raise TypeError(f"plant must be a control.StateSpace (e.g. control.ss(A, B, C, 0)); got {type(plant).__name__}")
    if not control.isctime(plant, strict=True):
        raise DesignInputError(f"plant must be continuous-time (dt=0); got dt={plant.dt!r}")
    if (plant.ninputs, plant.noutputs) != (1, 1):
        raise DesignInputError(
            f"plant must be SISO (1 input, 1 output); got {plant.ninputs} inputs and "
            f"{plant.noutputs} outputs: take one axis, e.g. model.subsystem('roll').ss()"
        )
    if plant.nstates < 1:
        raise DesignInputError(f"plant must have at least one state; got nstates={plant.nstates}")
    A, B, C, D = (np.array(m, dtype=np.float64) for m in (plant.A, plant.B, plant.C, plant.D))
    if np.any(D != 0.0):
        raise DesignInputError(f"plant must be strictly proper (D = 0); got D={D.tolist()!r}")
    for label, mat in (("A", A), ("B", B), ("C", C)):
        if not np.all(np.isfinite(mat)):
            raise DesignInputError(f"plant.{label} has non-finite entries: {mat.tolist()!r}")
    return SisoPlant(
        A=frozen(A),
        B=frozen(B),
        C=frozen(C),
        states=tuple(plant.state_labels),
        input=plant.input_labels[0],
        output=plant.output_labels[0],
    )


def _real(name: str, value: object, valid: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name}={value!r} is not a real number; valid: {valid}")
    out = float(value)
    if not math.isfinite(out):
        raise DesignInputError(f"{name}={value!r} is not finite; valid: {valid}")
    return out


def positive(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real ``> 0``.

    ``TypeError`` if it is not a real number, ``ValueError`` if it is not finite or ``<= 0``.
    """
    out = _real(name, value, "a finite number > 0")
    if out <= 0.0:
        raise DesignInputError(f"{name}={value!r} must be > 0 (a finite positive number)")
    return out


def nonnegative(name: str, value: object) -> float:
    """``value`` as a float if it is a finite real ``>= 0``.

    ``TypeError`` if it is not a real number, ``ValueError`` if it is not finite or ``< 0``.
    """
    out = _real(name, value, "a finite number >= 0")
    if out < 0.0:
        raise DesignInputError(f"{name}={value!r} must be >= 0 (a finite non-negative number)")
    return out
