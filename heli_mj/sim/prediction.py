"""The linear closed-loop prediction of a scenario: what the design promises on its linear model.

Each axis's design has a linear closed loop from reference to ``(y, u)``
(:attr:`~controllers.output_feedback.DofbDesign.closed_loop` and its LQR / LQ
servo counterparts). Starting from the equilibrium at the initial angle, the
prediction is the initial value plus the closed loop's response to the
reference's steps (superposition), sampled at the run's times:

.. math:: y_{lin}(t) = y_0 + \\sum_i \\Delta_i\\, s(t - t_i), \\qquad
          u_{lin}(t) = u_0 + \\sum_i \\Delta_i\\, s_u(t - t_i)

with ``s`` and ``s_u`` the unit-step responses to ``y`` and ``u``.

A coupled free-rig design (key ``travel``: the two-channel :class:`~controllers.output_feedback.DofbDesign` or
:class:`~controllers.regulator.LqServoDesign`) has one MIMO closed loop from
``[r_theta, r_psi]`` to ``[phi, theta, psi, V_cyc, V_coll]``; its prediction is that loop's
forced response to the pitch and travel references (less their initial values), roll
included (roll is how the design pushes travel, through the linearisation's coupling).
"""

from __future__ import annotations

from collections.abc import Mapping

import control
import numpy as np
from numpy.typing import NDArray

from heli_mj.plant import names
from heli_mj.sim.scenario import Scenario
from heli_mj.sim.setup import Design

__all__ = ["linear_prediction", "rms_difference"]


def linear_prediction(
    *, scenario: Scenario, designs: Mapping[str, Design], t: NDArray[np.float64], u0: dict[str, float] | None = None
) -> dict[str, dict[str, NDArray[np.float64]]]:
    """Predicted angle (rad) and deviation input (V) per axis at times ``t``.

    Parameters
    ----------
    scenario
        Initial angles and steps.
    designs
        Per-axis designs (:func:`heli_mj.sim.setup.design_controllers`).
    t
        Sample times, s (increasing, from 0).
    u0
        Per-axis deviation input at the initial equilibrium (V); default 0.

    Returns
    -------
    dict
        ``{axis: {"y": (n,), "u": (n,)}}`` (roll ``u`` is ``V_cyc``, pitch's ``V_coll - V_coll0``);
        for a coupled design also ``"travel": {"y": (n,)}``.
    """
    out: dict[str, dict[str, NDArray[np.float64]]] = {}
    if "travel" in designs:
        cl = designs["travel"].closed_loop
        refs = np.array(
            [[scenario.reference(a, float(tk)) - scenario.initial(a) for tk in t] for a in ("pitch", "travel")]
        )
        if np.any(refs != 0.0):
            y = np.asarray(control.forced_response(cl, T=t, U=refs).outputs)
        else:
            y = np.zeros((5, t.size))
        u0 = u0 or {}
        return {
            "roll": {"y": scenario.initial("roll") + y[0], "u": u0.get("roll", 0.0) + y[3]},
            "pitch": {"y": scenario.initial("pitch") + y[1], "u": u0.get("pitch", 0.0) + y[4]},
            "travel": {"y": scenario.initial("travel") + y[2], "u": np.zeros_like(t)},
        }
    for axis in names.AXES:
        cl = designs[axis].closed_loop
        r = np.array([scenario.reference(axis, float(tk)) for tk in t]) - scenario.initial(axis)
        if np.any(r != 0.0):
            resp = control.forced_response(cl, T=t, U=r)
            y_dev, u_dev = np.asarray(resp.outputs[0]), np.asarray(resp.outputs[1])
        else:
            y_dev = u_dev = np.zeros_like(t)
        out[axis] = {
            "y": scenario.initial(axis) + y_dev,
            "u": (u0 or {}).get(axis, 0.0) + u_dev,
        }
    return out


def rms_difference(*, a: NDArray[np.float64], b: NDArray[np.float64], scale: float) -> float:
    """RMS of ``a - b`` divided by ``|scale|`` (e.g. the step size)."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)) / abs(scale))
