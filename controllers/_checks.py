"""Argument checks shared by the design modules (private).

Every check raises a :class:`~controllers.errors.DesignInputError` (a ``ValueError``; ``TypeError``
for a wrong kind of object) whose message quotes the bad value and says what would be valid.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.errors import DesignInputError

__all__ = ["frozen", "nonnegative", "positive", "sorted_poles"]


def frozen(value: ArrayLike, *, dtype: type = np.float64) -> NDArray:
    """A read-only copy of ``value`` (so frozen dataclasses are frozen all the way down)."""
    arr: NDArray = np.array(value, dtype=dtype)
    arr.setflags(write=False)
    return arr


def sorted_poles(poles: ArrayLike) -> NDArray[np.complex128]:
    """Poles as a read-only complex array sorted by real part, then imaginary part."""
    arr = np.asarray(poles, dtype=np.complex128).reshape(-1)
    return frozen(arr[np.lexsort((arr.imag, arr.real))], dtype=np.complex128)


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
