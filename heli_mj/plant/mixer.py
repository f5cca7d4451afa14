"""The mixer between the report's (V_cyc, V_coll) and the two rotor voltages.

The report's inputs drive a cyclic and a collective rotor speed with gains 780
and 540 (eqs. 7-8). heli-mj's rig has two identical rotors, each with the lag
``omega_dot = -a omega + k V`` (``a = 6 /s``, ``k = k_coll = 540``) and thrust
``F = K_tau omega``. With ``r = k_cyc / k_coll``:

.. math::

    V_{front} = \\tfrac12 (V_{coll} + r V_{cyc}), \\qquad
    V_{back}  = \\tfrac12 (V_{coll} - r V_{cyc})

so that ``omega_coll = omega_front + omega_back`` obeys eq. 8 and
``omega_cyc = omega_front - omega_back`` obeys eq. 7 exactly.

Rotor voltage vector: index 0 ``V_front`` (V), index 1 ``V_back`` (V).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from heli_mj.plant.params import Params

__all__ = [
    "mix",
    "mix_matrix",
    "mix_ratio",
    "rotor_speed_matrix",
    "rotor_speeds",
    "unmix",
    "unmix_matrix",
    "unmix_ratio",
]


def mix_matrix(*, params: Params) -> NDArray[np.float64]:
    """``[V_front, V_back] = T @ [V_cyc, V_coll]`` (2 x 2)."""
    r = params.cyc_mix
    return np.array([[0.5 * r, 0.5], [-0.5 * r, 0.5]])


def unmix_matrix(*, params: Params) -> NDArray[np.float64]:
    """``[V_cyc, V_coll] = T_inv @ [V_front, V_back]`` (2 x 2)."""
    r = params.cyc_mix
    return np.array([[1.0 / r, -1.0 / r], [1.0, 1.0]])


Voltage = float | NDArray[np.float64]


def mix_ratio(*, V_cyc: Voltage, V_coll: Voltage, ratio: float | NDArray[np.float64]) -> tuple[Voltage, Voltage]:
    """:func:`mix` with the ratio ``r = k_cyc / k_coll`` given (scalar or one per simulation)."""
    return 0.5 * (V_coll + ratio * V_cyc), 0.5 * (V_coll - ratio * V_cyc)


def unmix_ratio(*, V_front: Voltage, V_back: Voltage, ratio: float | NDArray[np.float64]) -> tuple[Voltage, Voltage]:
    """:func:`unmix` with the ratio ``r = k_cyc / k_coll`` given."""
    return (V_front - V_back) / ratio, V_front + V_back


def mix(*, V_cyc: Voltage, V_coll: Voltage, params: Params) -> tuple[Voltage, Voltage]:
    """Rotor voltages ``(V_front, V_back)`` in V for the report's inputs (scalars or arrays)."""
    return mix_ratio(V_cyc=V_cyc, V_coll=V_coll, ratio=params.cyc_mix)


def unmix(*, V_front: Voltage, V_back: Voltage, params: Params) -> tuple[Voltage, Voltage]:
    """The report's inputs ``(V_cyc, V_coll)`` in V for the rotor voltages."""
    return unmix_ratio(V_front=V_front, V_back=V_back, ratio=params.cyc_mix)


def rotor_speed_matrix(*, per_volt: float) -> NDArray[np.float64]:
    """``[omega_cyc, omega_coll] = W @ [act_front, act_back]`` (2 x 2, (rad/s)/V).

    Each rotor's actuator state ``act`` (V) is the lag ``act_dot = a (V - act)``, so its speed
    is ``omega = (k / a) act`` with ``per_volt = k / a`` (:attr:`Params.rotor_speed_per_volt`).
    """
    return per_volt * np.array([[1.0, -1.0], [1.0, 1.0]])


def rotor_speeds(
    *, act_front: Voltage, act_back: Voltage, per_volt: float | NDArray[np.float64]
) -> tuple[Voltage, Voltage]:
    """The cyclic and collective rotor speeds ``(omega_cyc, omega_coll)``, rad/s, from the activations.

    ``act_front``, ``act_back``: the rotor actuators' states (V, scalars or arrays);
    ``per_volt``: :attr:`Params.rotor_speed_per_volt`, (rad/s)/V (scalar or one per simulation).
    The one place heli-mj turns activations into rotor speeds (:func:`rotor_speed_matrix` in matrix form).
    """
    return per_volt * (act_front - act_back), per_volt * (act_front + act_back)
