"""Tuning rules: Bryson's rule on a tuning's ``[travel]`` table and the encoders' noise intensity.

The coupled free-rig designs (:mod:`controllers.coupled`) take their weights from these rules.

Default tuning
--------------
The ``[travel]`` table of the tuning (:class:`controllers.tuning.TravelTuning`) holds Bryson
scales; :func:`bryson_weights` turns them into :math:`Q = \\mathrm{diag}(1/s_i^2)`,
:math:`R = \\mathrm{diag}(1/s_{u,j}^2)`. The shipped default (``table3.toml``, whose comments
give each number's origin) takes the scales from the spec: roll 20 deg (the largest roll
allowed), pitch error 1 deg, travel error the 30 deg step, |V| 5 V, rates the angle scale
covered in half a second, rotor speeds the deviation 5 V holds in steady state, and each
integral the error scale held for T_i = 2 s. Bryson's rule with these alone settles a 30 deg
travel step in 15.4 s (target 10 s): it prices a 30 deg travel error like a 20 deg roll,
though the travel error lasts seconds and the roll peak does not. The one adjustment is a
documented factor 2 on the travel scales (travel error 15 deg, its integral 30 deg s), which
meets the targets on the linear model with the roll at about half its limit
(:func:`analyse_coupled` reports the figures). Measurement noise: :func:`encoder_noise_intensity`
from the report's encoders (2 pi/4096 rad on roll and pitch, 2 pi/8192 rad on travel) plus
0.02 deg Gaussian noise, sampled at 1 kHz; process noise on both inputs
:math:`R_{ww} = 100\\,\\mathrm{V^2/rad^2} \\times R_{vv,\\phi}`, Table 3's roll noise ratio
(:math:`R_{ww}/R_{vv} = 1/0.01`) kept with the encoder's :math:`R_{vv}`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import NDArray

from controllers._checks import frozen, positive
from controllers.errors import DesignInputError
from controllers.tuning import TravelTuning

__all__ = [
    "COUPLED_STATES",
    "bryson_weights",
    "encoder_error_rms",
    "encoder_error_variance",
    "encoder_noise_intensity",
    "roll_scaled",
    "servo_weights",
]

#: Plant states, in the design's order (rad, rad, rad, rad/s, rad/s, rad/s, rad/s, rad/s).
COUPLED_STATES: Final = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "omega_cyc", "omega_coll")


def bryson_weights(
    tuning: TravelTuning, *, states: Sequence[str] = COUPLED_STATES
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bryson's rule on the ``[travel]`` table: the diagonals of the servo's ``Q`` and ``R``.

    .. math:: Q_{ii} = \\frac{1}{s_i^2}, \\qquad R_{jj} = \\frac{1}{s_{u_j}^2}

    with the scales converted to SI (deg to rad).

    Parameters
    ----------
    tuning
        The ``[travel]`` table.
    states
        The plant's states, in the design's order: :data:`COUPLED_STATES` or a subset of them (a
        static-thrust rig has no ``omega_cyc``, ``omega_coll``).

    Returns
    -------
    q : (len(states) + 2,) array
        Weights on ``z = [x, xi_theta, xi_psi]``, for the report's 8 states ``[phi, theta, psi, phi_dot,
        theta_dot, psi_dot, omega_cyc, omega_coll, xi_theta, xi_psi]``: 1/rad^2 (0-2), 1/(rad/s)^2 (3-7),
        1/(rad s)^2 (8, 9).
    r : (2,) array
        Weights on ``[V_cyc, V_coll]``, 1/V^2.
    """
    unknown = [s for s in states if s not in COUPLED_STATES]
    if unknown:
        raise DesignInputError(f"states {unknown!r} have no Bryson scale; valid: a subset of {COUPLED_STATES!r}")
    if not isinstance(tuning, TravelTuning):
        raise TypeError(f"tuning must be a TravelTuning (a tuning's [travel] table); got {type(tuning).__name__}")
    t = tuning
    scales = np.array(
        [
            math.radians(t.phi_max_deg),
            math.radians(t.theta_max_deg),
            math.radians(t.psi_max_deg),
            math.radians(t.phi_dot_max_deg_per_s),
            math.radians(t.theta_dot_max_deg_per_s),
            math.radians(t.psi_dot_max_deg_per_s),
            t.omega_cyc_max_rad_s,
            t.omega_coll_max_rad_s,
            math.radians(t.xi_theta_max_deg_s),
            math.radians(t.xi_psi_max_deg_s),
        ]
    )
    keep = [COUPLED_STATES.index(s) for s in states] + [len(COUPLED_STATES), len(COUPLED_STATES) + 1]
    return frozen(1.0 / scales[keep] ** 2), frozen(1.0 / np.array([t.V_cyc_max, t.V_coll_max]) ** 2)


def roll_scaled(tuning: TravelTuning, *, authority: float) -> TravelTuning:
    """The ``[travel]`` table for a trim where roll moves travel ``authority`` times as hard as at level.

    On the free rig travel is pushed by roll alone, :math:`\\ddot\\psi \\approx g\\,\\phi`, and ``g`` (the hover
    thrust's lever) changes with the trim. Bryson's roll scales priced in the travel acceleration a roll buys
    keep the level design's travel loop at every trim:

    .. math:: \\phi_{max}' = \\phi_{max} / a, \\qquad \\dot\\phi_{max}' = \\dot\\phi_{max} / a, \\qquad a = g / g_0

    (every other scale unchanged). Where roll buys less (``a < 1``, below level) the design may roll further for
    the same travel; where it buys more, less. A table with its own ``Q`` (:meth:`TravelTuning.q_matrix`) is
    returned as it is: its weights are the user's at every trim.

    Raises
    ------
    DesignInputError
        ``authority`` not a finite number > 0 (no roll-to-travel gain: travel cannot be steered there).
    """
    a = float(authority)
    if not (math.isfinite(a) and a > 0.0):
        raise DesignInputError(
            f"authority={authority!r} is not valid; valid: a finite ratio > 0 of the roll-to-travel gain to level's"
        )
    if tuning.Q is not None:
        return tuning
    return dataclasses.replace(
        tuning, phi_max_deg=tuning.phi_max_deg / a, phi_dot_max_deg_per_s=tuning.phi_dot_max_deg_per_s / a
    )


def servo_weights(
    tuning: TravelTuning, *, states: Sequence[str], integrators: Sequence[str], inputs: Sequence[str]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The coupled servo's ``Q`` on ``[x, xi]`` and ``R`` on ``u``: the ``[travel]`` table's own, else Bryson's rule.

    .. math:: Q = Q_{table} \\text{ or } \\mathrm{diag}(1/s_i^2), \\qquad R = R_{table} \\text{ or }
              \\mathrm{diag}(1/s_{u_j}^2)

    ``Q`` and ``R`` by name (:meth:`controllers.tuning.TravelTuning.q_matrix`: ``states`` then
    ``integrators``; ``r_matrix``: ``inputs``), each independently of the other.

    Returns
    -------
    Q : (n + 2, n + 2) array
    R : (2, 2) array
    """
    q, r = bryson_weights(tuning, states=states)
    Q = tuning.q_matrix(states=(*states, *integrators))
    R = tuning.r_matrix(inputs=tuple(inputs))
    return (frozen(np.diag(q)) if Q is None else frozen(Q)), (frozen(np.diag(r)) if R is None else frozen(R))


def encoder_error_variance(*, step: float, noise: float) -> float:
    """The variance of an encoder reading's error, rad^2: a quantisation step and added Gaussian noise.

    .. math:: \\sigma_e^2 = \\frac{\\Delta^2}{12} + \\sigma^2

    The error of rounding to a step :math:`\\Delta` is uniform over one step (variance :math:`\\Delta^2/12`);
    independent Gaussian noise of standard deviation :math:`\\sigma` adds :math:`\\sigma^2`.

    Parameters
    ----------
    step
        The encoder's step :math:`\\Delta`, rad (0: not quantised).
    noise
        The added noise's standard deviation :math:`\\sigma`, rad.
    """
    return step**2 / 12.0 + noise**2


def encoder_error_rms(*, step: float, noise: float) -> float:
    """The rms of an encoder reading's error, rad: :math:`\\sqrt{\\Delta^2/12 + \\sigma^2}`
    (:func:`encoder_error_variance`'s square root; ``step`` and ``noise`` as there, rad)."""
    return math.sqrt(encoder_error_variance(step=step, noise=noise))


def encoder_noise_intensity(*, counts: float, noise_std: float, period: float) -> float:
    """Measurement noise intensity of an encoder read every ``period``: the tuning rule for ``R_vv``.

    .. math:: R_{vv} = \\left(\\frac{\\Delta^2}{12} + \\sigma^2\\right) T, \\qquad \\Delta = \\frac{2\\pi}{N}

    The quantisation error of a step :math:`\\Delta` is uniform, variance :math:`\\Delta^2/12`;
    independent Gaussian noise adds :math:`\\sigma^2`. A white sequence of variance
    :math:`\\sigma_v^2` sampled every :math:`T` has the continuous-time intensity (the spectral
    density a Kalman filter's :math:`R_{vv}` is) :math:`\\sigma_v^2 T`.

    Parameters
    ----------
    counts
        Encoder counts per revolution ``N`` (> 0).
    noise_std
        Standard deviation of the added noise :math:`\\sigma`, rad (>= 0).
    period
        Sampling period ``T``, s (> 0).

    Returns
    -------
    float
        :math:`R_{vv}`, rad^2 s.
    """
    n = positive("counts", counts)
    if isinstance(noise_std, bool) or not isinstance(noise_std, int | float) or not math.isfinite(noise_std):
        raise DesignInputError(f"noise_std={noise_std!r} is not valid; valid: a finite number of rad >= 0")
    if noise_std < 0.0:
        raise DesignInputError(f"noise_std={noise_std!r} is not valid; valid: a finite number of rad >= 0")
    T = positive("period", period)
    step = 2.0 * math.pi / n
    return encoder_error_variance(step=step, noise=float(noise_std)) * T
