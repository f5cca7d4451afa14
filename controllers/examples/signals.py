"""Small compiled pieces the example controllers share: a filtered derivative, a clip, the encoders' rates, the
inner roll loop, the head of a state array, the Python twin.

Each is a ``numba.njit`` function (inlined where a compiled ``step`` calls it) or a plain adapter. The PID
cascade (:mod:`controllers.examples.pid`) and the feedback-linearising controller
(:mod:`controllers.examples.feedback_linearising`) keep their memory in one float64 array ``s`` whose head is
:func:`state_head`'s and whose offsets each module names; :func:`encoder_rates` and :func:`roll_loop` read and
write it at the offsets they are given.
"""

from __future__ import annotations

from dataclasses import astuple
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from controllers.protocol import CompiledController, Context

__all__ = ["as_python", "clip", "encoder_rates", "rate", "roll_loop", "state_head"]


@numba.njit(cache=True, inline="always")
def rate(y: float, y_prev: float, d_prev: float, tau: float, period: float) -> float:
    """The encoder's rate through a first-order filter ``s / (tau s + 1)``, backward Euler at ``period``.

    .. math:: d_k = \\frac{\\tau\\, d_{k-1} + (y_k - y_{k-1})}{\\tau + T}

    ``y`` in rad, the result in rad/s; ``tau`` (s) trades lag for the encoder's quantisation noise (a
    0.088 deg count read 1 ms apart is a 1.5 rad/s jump unfiltered, ``0.0015 / (tau + T)`` filtered).
    """
    return (tau * d_prev + (y - y_prev)) / (tau + period)


@numba.njit(cache=True, inline="always")
def clip(x: float, lim: float) -> float:
    """``x`` clipped to ``[-lim, lim]``."""
    return min(max(x, -lim), lim)


@numba.njit(cache=True, inline="always")
def encoder_rates(
    y: NDArray[np.float64],
    s: NDArray[np.float64],
    y_at: int,
    d_at: int,
    started_at: int,
    tau: float,
    tau_psi: float,
    period: float,
) -> None:
    """The three encoders' filtered rates (:func:`rate`), kept in the state array ``s``.

    ``y`` the encoders (0 roll, 1 pitch, 2 travel; rad); ``s[y_at + j]`` the last reading (rad),
    ``s[d_at + j]`` its rate (rad/s), filtered with ``tau`` (roll, pitch) or ``tau_psi`` (travel), s;
    ``s[started_at]`` is 0 until the first tick, which takes its reading as the last and starts the rates at 0.
    """
    if s[started_at] == 0.0:
        for j in range(3):
            s[y_at + j] = y[j]
            s[d_at + j] = 0.0
        s[started_at] = 1.0
    for j in range(3):
        s[d_at + j] = rate(y[j], s[y_at + j], s[d_at + j], tau if j < 2 else tau_psi, period)
        s[y_at + j] = y[j]


@numba.njit(cache=True, inline="always")
def roll_loop(
    phi_r: float,
    phi: float,
    s: NDArray[np.float64],
    xi_at: int,
    d_at: int,
    kp: float,
    ki: float,
    kd: float,
    v_limit: float,
    period: float,
) -> float:
    """The inner roll loop: a PID on the cyclic voltage holding the roll reference, with anti-windup.

    .. math::

        V_{cyc} = \\mathrm{clip}\\big(k_p e_\\phi + k_i \\xi_\\phi - k_d \\dot\\phi,\\ \\pm V_{lim}\\big),
        \\qquad e_\\phi = \\phi_r - \\phi, \\quad \\xi_\\phi \\mathrel{+}= T e_\\phi
        \\ \\text{while unclipped}

    ``phi_r``, ``phi`` in rad; ``s[xi_at]`` the integral (rad s), ``s[d_at]`` the roll rate (rad/s,
    :func:`encoder_rates`); gains V/rad, V/(rad s), V/(rad/s); ``v_limit`` V; ``period`` s. Returns V_cyc, V.
    """
    e_phi = phi_r - phi
    v_cyc = kp * e_phi + ki * s[xi_at] - kd * s[d_at]
    if abs(v_cyc) < v_limit:
        s[xi_at] += period * e_phi
    return clip(v_cyc, v_limit)


def state_head(*, gains: Any, context: Context, size: int) -> NDArray[np.float64]:
    """A zero state array of ``size`` floats with the examples' shared head: ``gains`` (a dataclass) in its fields'
    order at 0..n-1, then the period T (s) at n, the trim's V_coll0 (V) at n + 1 and 1.0 on the free rig (0.0
    locked) at n + 2, ``n`` the number of gains."""
    s = np.zeros(size)
    values = astuple(gains)
    n = len(values)
    s[:n] = values
    s[n] = context.period
    s[n + 1] = context.V_coll0
    s[n + 2] = 1.0 if context.travel == "free" else 0.0
    return s


class _PythonTwin:
    """A compiled controller flown as a Python one: its ``step`` called from Python each tick."""

    def __init__(self, compiled: CompiledController) -> None:
        self.compiled = compiled
        self._s: NDArray[np.float64] = np.zeros(0)
        self._u = np.zeros(2)

    def reset(self, *, context: Context) -> None:
        self._s = np.array(self.compiled.reset(context=context), dtype=np.float64)

    def step(self, t: float, y: NDArray[np.float64], r: NDArray[np.float64]) -> tuple[float, float]:
        self.compiled.step(t, y, r, self._s, self._u)
        return float(self._u[0]), float(self._u[1])


def as_python(controller: CompiledController) -> Any:
    """``controller`` as a Python controller (:class:`controllers.protocol.Controller`): the same law, one
    kernel call per tick. A compiled and a Python path then fly the same run (a check of either)."""
    return _PythonTwin(controller)
