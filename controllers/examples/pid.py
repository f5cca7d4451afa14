"""A PID cascade as in Quanser's 3-DOF helicopter lab: elevation, pitch and travel loops on the encoders.

Quanser's lab controls the elevation (heli-mj's pitch θ) with a PID on the collective voltage, and travel
(ψ) with a PID whose output is the reference of the helicopter body's own pitch (heli-mj's roll φ), held by
a PD on the cyclic voltage (here a PID: the report's rig has a roll stiffness, −1.23 1/s², that a PD
leaves a steady error against). In heli-mj's names and signs, every control tick:

.. math::

    V_{coll} &= V_{coll,0} + k_{p\\theta} e_\\theta + k_{i\\theta} \\xi_\\theta - k_{d\\theta} \\dot\\theta,
    \\qquad e_\\theta = \\theta_r - \\theta, \\quad \\xi_\\theta = \\textstyle\\sum T e_\\theta

    \\phi_r &= \\mathrm{clip}\\big(k_{p\\psi} e_\\psi + k_{i\\psi} \\xi_\\psi - k_{d\\psi} \\dot\\psi,\\ \\pm\\phi_{max}\\big)
    \\quad \\text{(free rig; the scenario's roll reference on the locked rig)}

    V_{cyc} &= k_{p\\phi} e_\\phi + k_{i\\phi} \\xi_\\phi - k_{d\\phi} \\dot\\phi,
    \\qquad e_\\phi = \\phi_r - \\phi

with the rates from the encoders through :func:`~controllers.examples.signals.rate` (time constant
``tau``). Each channel is clipped to the report's design limit (``v_limit``, 5 V: |V_cyc| and
|V_coll − V_coll0|), and an integrator holds while its channel is clipped (anti-windup). The pitch
and roll integrators start at the trim's voltages (a bumpless start at rest); on the free rig the scenario's roll
reference is not followed (roll is the travel loop's inner variable, as the coupled designs have it).

The gains (:class:`Gains`) were chosen on the free rig's linearisation at nominal damping: with them the
linear closed loop (the 8 states and the two integrators, rates unfiltered) has every pole damped by at
least ζ = 0.5, the slowest at −0.53 ± 0.39j 1/s (travel). ``tests/test_examples.py`` flies them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from controllers.examples.signals import clip, encoder_rates, roll_loop, state_head
from controllers.protocol import Context

__all__ = ["Gains", "PidCascade"]


@dataclass(frozen=True)
class Gains:
    """The cascade's gains (SI: V/rad, V/(rad s), V/(rad/s); rad/rad, rad/(rad s), rad/(rad/s); s)."""

    kp_phi: float = 6.473
    ki_phi: float = 1.153
    kd_phi: float = 2.061
    kp_theta: float = 5.882
    ki_theta: float = 1.179
    kd_theta: float = 7.807
    kp_psi: float = 10.47
    ki_psi: float = 0.412
    kd_psi: float = 29.46
    #: The roll reference's limit, rad (the travel loop's output).
    phi_max: float = math.radians(9.5)
    #: The roll and pitch rate filters' time constant, s.
    tau: float = 0.03
    #: The travel rate filter's, s (slower: the travel loop is, and its derivative gain is large).
    tau_psi: float = 0.2
    #: Each channel's limit, V (|V_cyc|, |V_coll - V_coll0|).
    v_limit: float = 5.0


# The state array ``s`` (float64), by index: 0-12 the gains in :class:`Gains`' order; 13 the period T (s);
# 14 V_coll0 (V); 15 1 on the free rig (travel loop on), 0 locked; 16-18 the last encoders (rad); 19-21 their
# filtered rates (rad/s); 22 xi_theta, 23 xi_psi, 24 xi_phi (rad s); 25 1 once the first tick is done.
_T, _VC0, _FREE, _Y, _D, _XI_TH, _XI_PSI, _XI_PHI, _STARTED = 13, 14, 15, 16, 19, 22, 23, 24, 25
NSTATE = 26


@numba.njit(cache=True)
def pid_step(
    t: float, y: NDArray[np.float64], r: NDArray[np.float64], s: NDArray[np.float64], u: NDArray[np.float64]
) -> None:
    """One tick of the cascade (the law in :mod:`controllers.examples.pid`): ``u = (V_cyc, V_coll)``, V."""
    kp_phi, ki_phi, kd_phi, kp_th, ki_th, kd_th = s[0], s[1], s[2], s[3], s[4], s[5]
    kp_psi, ki_psi, kd_psi, phi_max, tau, tau_psi, vlim = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    T = s[_T]
    encoder_rates(y, s, _Y, _D, _STARTED, tau, tau_psi, T)
    e_th = r[1] - y[1]
    dv_coll = kp_th * e_th + ki_th * s[_XI_TH] - kd_th * s[_D + 1]
    if abs(dv_coll) < vlim:
        s[_XI_TH] += T * e_th
    if s[_FREE] != 0.0:
        e_psi = r[2] - y[2]
        phi_u = kp_psi * e_psi + ki_psi * s[_XI_PSI] - kd_psi * s[_D + 2]
        if abs(phi_u) < phi_max:
            s[_XI_PSI] += T * e_psi
        phi_r = clip(phi_u, phi_max)
    else:
        phi_r = r[0]
    u[0] = roll_loop(phi_r, y[0], s, _XI_PHI, _D, kp_phi, ki_phi, kd_phi, vlim, T)
    u[1] = s[_VC0] + clip(dv_coll, vlim)


class PidCascade:
    """Quanser's lab PID cascade on the encoders (compiled: :func:`pid_step` runs inside the kernel's tick).

    Parameters
    ----------
    gains
        The loop gains (default :class:`Gains`, tuned for the report's rig at nominal damping).
    """

    step = staticmethod(pid_step)

    def __init__(self, *, gains: Gains | None = None) -> None:
        self.gains = gains if gains is not None else Gains()

    def reset(self, *, context: Context) -> NDArray[np.float64]:
        """The state array for a run (layout in this module's source): gains, period, trim, no memory yet."""
        s = state_head(gains=self.gains, context=context, size=NSTATE)
        g = self.gains
        if g.ki_theta != 0.0:  # bumpless at rest: the integrators hold the trim's voltages
            s[_XI_TH] = (context.trim[1] - context.V_coll0) / g.ki_theta
        if g.ki_phi != 0.0:
            s[_XI_PHI] = context.trim[0] / g.ki_phi
        return s
