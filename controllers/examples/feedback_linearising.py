"""A feedback-linearising travel controller: pitch and travel made linear by inverting the thrust geometry.

The literature's reduced model of the 3-DOF helicopter (the one Quanser's benchmark papers identify, and
course projects control by feedback linearisation), in heli-mj's names: the two rotors' total thrust ``F``
lifts the boom against gravity and, tilted by the roll ``φ``, turns the rig,

.. math::

    I_{yy} \\ddot\\theta &= l_{boom} F \\cos\\phi - M g l_\\theta \\sin(\\theta - \\theta_{rest}) - M_q \\dot\\theta,

    I_{zz} \\ddot\\psi &= l_{boom} \\cos\\theta \\; F \\sin\\phi .

Choosing the thrust and the roll so that both accelerations are what linear laws ask for,

.. math::

    v_\\theta &= -k_{p\\theta} e_\\theta - k_{d\\theta} \\dot\\theta - k_{i\\theta} \\textstyle\\int e_\\theta,
    \\qquad e_\\theta = \\theta - \\theta_r,

    F &= \\frac{M g l_\\theta \\sin(\\theta - \\theta_{rest}) + M_q \\dot\\theta + I_{yy} v_\\theta}{l_{boom} \\cos\\phi},
    \\qquad V_{coll} = F / K_F,

    v_\\psi &= -k_{p\\psi} e_\\psi - k_{d\\psi} \\dot\\psi - k_{i\\psi} \\textstyle\\int e_\\psi,
    \\qquad e_\\psi = \\psi - \\psi_r,

    \\phi_r &= \\mathrm{clip}\\Big(\\arctan \\frac{I_{zz} v_\\psi}{l_{boom} \\cos\\theta \\; F_v},\\ \\pm\\phi_{max}\\Big),
    \\qquad F_v = \\frac{M g l_\\theta \\sin(\\theta - \\theta_{rest})}{l_{boom}},

makes ``θ̈ = v_θ`` and ``ψ̈ = v_ψ`` (``F \\sin φ = F_v \\tan φ`` with the vertical share ``F cos φ`` holding the
boom), whatever the pitch: the travel loop's gain no longer changes with the elevation, as a linear design's
does (the roll → travel gain grows from 0.14 to 0.38 1/s² between −10° and +20° of pitch on the report's rig).
An inner PID on the cyclic voltage holds ``φ_r`` (:mod:`controllers.examples.pid`'s roll loop). ``K_F`` is the
steady thrust per collective volt (``hover_thrust / V_coll0`` of :attr:`controllers.protocol.Context.plant`).

**Assumptions** (what the inversion leaves out, so what the integrators and the inner loop absorb): the
rotors' first-order lag (``ω̇ = −a ω + k V``, 1/a = 0.17 s on the report's rig) is neglected, thrust taken to
follow the voltage at once; ``I_zz`` is the travel inertia at level (it falls as the boom tilts); the 3-D
rig's centrifugal and gyroscopic terms, the roll offset ``l_φ`` and the ``K_v`` thrust lost to the travel
rate are left out; the inner roll loop is taken as fast beside the travel loop. Rates come from the encoders
through :func:`~controllers.examples.signals.rate`. On the locked rig the travel law is off and the roll
loop follows the scenario's roll reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from controllers.examples import pid
from controllers.examples.signals import clip, encoder_rates, roll_loop, state_head
from controllers.protocol import Context

__all__ = ["FeedbackLinearisingTravel", "Gains"]

#: The cascade's gains, whose roll loop and filters this controller shares.
_CASCADE = pid.Gains()


@dataclass(frozen=True)
class Gains:
    """The linear laws' gains (1/s², 1/s, 1/s³ on pitch and travel; V/rad, V/(rad s), V/(rad/s) on roll)."""

    kp_theta: float = 21.85
    kd_theta: float = 10.39
    ki_theta: float = 3.946
    kp_psi: float = 2.3
    kd_psi: float = 6.5
    ki_psi: float = 0.09
    #: The inner roll loop's gains, the roll reference's limit (rad), the rate filters' time constants (s) and each
    #: channel's limit (V): the PID cascade's (:class:`controllers.examples.pid.Gains`), whose roll loop this is.
    kp_phi: float = _CASCADE.kp_phi
    ki_phi: float = _CASCADE.ki_phi
    kd_phi: float = _CASCADE.kd_phi
    phi_max: float = _CASCADE.phi_max
    tau: float = _CASCADE.tau
    tau_psi: float = _CASCADE.tau_psi
    v_limit: float = _CASCADE.v_limit


# The state array ``s`` (float64), by index: 0-12 the gains in :class:`Gains`' order; 13 T (s); 14 V_coll0 (V);
# 15 1 on the free rig; 16 M g l_theta (N m); 17 theta_rest (rad); 18 l_boom (m); 19 I_yy, 20 I_zz (kg m^2);
# 21 M_q (N m s/rad); 22 K_F (N/V); 23-25 the last encoders (rad); 26-28 their rates (rad/s); 29 the integral of
# e_theta, 30 of e_psi, 31 of the roll error (rad s); 32 1 once started.
_T, _VC0, _FREE, _MGL, _REST, _LB, _IYY, _IZZ, _MQ, _KF = 13, 14, 15, 16, 17, 18, 19, 20, 21, 22
_Y, _D, _I_TH, _I_PSI, _I_PHI, _STARTED = 23, 26, 29, 30, 31, 32
NSTATE = 33


@numba.njit(cache=True)
def fl_step(
    t: float, y: NDArray[np.float64], r: NDArray[np.float64], s: NDArray[np.float64], u: NDArray[np.float64]
) -> None:
    """One tick of the law in :mod:`controllers.examples.feedback_linearising`: ``u = (V_cyc, V_coll)``, V."""
    kp_th, kd_th, ki_th, kp_psi, kd_psi, ki_psi = s[0], s[1], s[2], s[3], s[4], s[5]
    kp_phi, ki_phi, kd_phi, phi_max, tau, tau_psi, vlim = s[6], s[7], s[8], s[9], s[10], s[11], s[12]
    T = s[_T]
    encoder_rates(y, s, _Y, _D, _STARTED, tau, tau_psi, T)
    phi, theta = y[0], y[1]
    # pitch: the thrust that makes theta'' = v_theta
    e_th = theta - r[1]
    v_th = -kp_th * e_th - kd_th * s[_D + 1] - ki_th * s[_I_TH]
    hold = s[_MGL] * math.sin(theta - s[_REST])
    force = (hold + s[_MQ] * s[_D + 1] + s[_IYY] * v_th) / (s[_LB] * math.cos(phi))
    dv_coll = force / s[_KF] - s[_VC0]
    if abs(dv_coll) < vlim:
        s[_I_TH] += T * e_th
    # travel: the roll that makes psi'' = v_psi
    if s[_FREE] != 0.0:
        e_psi = y[2] - r[2]
        v_psi = -kp_psi * e_psi - kd_psi * s[_D + 2] - ki_psi * s[_I_PSI]
        lift = max(hold / s[_LB], 1e-9) * math.cos(theta)
        phi_u = math.atan(s[_IZZ] * v_psi / (s[_LB] * lift))
        if abs(phi_u) < phi_max:
            s[_I_PSI] += T * e_psi
        phi_r = clip(phi_u, phi_max)
    else:
        phi_r = r[0]
    # roll: the inner loop
    u[0] = roll_loop(phi_r, phi, s, _I_PHI, _D, kp_phi, ki_phi, kd_phi, vlim, T)
    u[1] = s[_VC0] + clip(dv_coll, vlim)


class FeedbackLinearisingTravel:
    """The feedback-linearising travel and pitch controller (compiled: :func:`fl_step` runs in the tick).

    Parameters
    ----------
    gains
        The linear laws' gains (default :class:`Gains`).
    """

    step = staticmethod(fl_step)

    def __init__(self, *, gains: Gains | None = None) -> None:
        self.gains = gains if gains is not None else Gains()

    def reset(self, *, context: Context) -> NDArray[np.float64]:
        """The state array for a run: gains, period, the plant's constants, no memory yet (bumpless roll)."""
        p = context.plant
        s = state_head(gains=self.gains, context=context, size=NSTATE)
        s[_MGL] = p["M"] * p["g"] * p["l_theta"]
        s[_REST] = p["theta_rest"]
        s[_LB] = p["l_boom"]
        s[_IYY] = p["I_yy"]
        s[_IZZ] = p["I_zz"]
        s[_MQ] = p["M_q"]
        s[_KF] = p["hover_thrust"] / p["V_coll0"]
        if self.gains.ki_phi != 0.0:
            s[_I_PHI] = context.trim[0] / self.gains.ki_phi
        return s
