"""Linear analysis of one axis: poles, step information, margins and Bode data.

:func:`design_axis` designs one of the report's controllers on a SISO plant and
analyses it on the linear model:

* poles: regulator ``eig(A - B K)`` (or ``eig(A_aug - B_aug K)``), estimator
  ``eig(A - L C)``, and the closed loop's;
* the step response from ``r`` to ``y`` (10-90 % rise time and overshoot from
  :func:`control.step_info`, 2 % settling time from :func:`settling_time`, the one
  definition the MuJoCo runs' metrics use too) and the peak ``|u|`` it needs;
* gain and phase margins with the loop broken at the plant input
  (:func:`control.stability_margins` on :math:`L(s)`, negative-feedback
  convention). LQR loops have guaranteed margins (phase >= 60 deg, gain
  reduction to 1/2); LQG (DOFB) loops have none, and what is computed is
  reported as is;
* Bode data of :math:`L(j\\omega)` for plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen, positive
from controllers.errors import DesignInputError
from controllers.estimator import LqeDesign, lqe
from controllers.lq import Margins, loop_margins, one_channel_plant
from controllers.output_feedback import DofbDesign, dofb
from controllers.regulator import LqrDesign, LqServoDesign, lqr_of, servo_of
from controllers.tuning import AxisTuning

__all__ = [
    "CONTROLLERS",
    "DEFAULT_STEP_SIZE",
    "DEFAULT_TRAVEL_STEP",
    "LOOP_CONTROLLERS",
    "SETTLING_THRESHOLD",
    "AxisDesign",
    "BodeData",
    "Margins",
    "StepMetrics",
    "TravelStepMetrics",
    "bode_data",
    "design_axis",
    "design_loop",
    "loop_margins",
    "settling_time",
    "step_metrics",
    "travel_step",
]

#: Controller names accepted by :func:`design_axis`.
CONTROLLERS: Final = ("lqr", "lqservo", "lqe", "dofb")
#: The controllers that close a loop (:func:`design_loop`): every one of :data:`CONTROLLERS` but ``lqe``.
LOOP_CONTROLLERS: Final = ("lqr", "lqservo", "dofb")

LoopDesign = LqrDesign | LqServoDesign | DofbDesign

#: The reference step of :func:`design_axis`: 20 degrees in rad (the report's q4.m/q5.m step).
DEFAULT_STEP_SIZE: Final = math.radians(20.0)

#: The travel step of the coupled design checks: 30 deg, in rad.
DEFAULT_TRAVEL_STEP: Final = math.radians(30.0)

#: Settling band (a fraction of the step) and rise-time limits of the step information.
SETTLING_THRESHOLD: Final = 0.02
RISE_TIME_LIMITS: Final = (0.1, 0.9)


@dataclass(frozen=True)
class StepMetrics:
    """Step response from ``r`` to ``y`` of the linear closed loop.

    Attributes
    ----------
    rise_time_s : float
        10 % to 90 % of the final value, s.
    settling_time_s : float
        Last entry into the 2 % band around the final value (:func:`settling_time`), s;
        ``nan`` if the response is outside the band at the end of the grid.
    overshoot_pct : float
        Peak above the final value, % of the final value.
    peak_input_V : float
        ``max |u(t)|`` for a step of :attr:`step_size` (the plant's input unit, V).
    step_size : float
        The reference step, in the plant's output unit (rad).
    """

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak_input_V: float
    step_size: float


@dataclass(frozen=True, eq=False)
class BodeData:
    """Frequency response of a SISO system.

    Attributes
    ----------
    omega_rad_s : (nfreq,) array
        Frequency, rad/s.
    magnitude_db : (nfreq,) array
        ``20 log10 |H(j omega)|``, dB.
    phase_deg : (nfreq,) array
        Unwrapped phase of ``H(j omega)``, deg.
    """

    omega_rad_s: NDArray[np.float64]
    magnitude_db: NDArray[np.float64]
    phase_deg: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class AxisDesign:
    """One controller designed and analysed on one axis's linear model.

    Attributes
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    tuning : AxisTuning
    design : LqrDesign | LqServoDesign | LqeDesign | DofbDesign
    K : (n,) or (n + 1,) array or None
        Regulator gain; for ``lqservo`` and ``dofb`` the last entry is the
        integrator gain; ``None`` for ``lqe``.
    Nbar : float or None
        Reference gain (``lqr`` only).
    L : (n,) array or None
        Estimator gain (``lqe`` and ``dofb``).
    regulator_poles, estimator_poles, closed_loop_poles : complex arrays
        Sorted by real part. ``estimator_poles`` is empty for ``lqr`` and
        ``lqservo``; ``regulator_poles`` is empty for ``lqe``; for ``lqe``
        ``closed_loop_poles`` are the poles of the estimation error dynamics
        ``eig(A - L C)`` (there is no loop).
    margins : Margins or None
        At the plant input; ``None`` for ``lqe``.
    step : StepMetrics or None
        ``None`` for ``lqe``.
    bode : BodeData or None
        Of the loop transfer function; ``None`` for ``lqe``.
    """

    controller: str
    tuning: AxisTuning
    design: LqrDesign | LqServoDesign | LqeDesign | DofbDesign
    K: NDArray[np.float64] | None
    Nbar: float | None
    L: NDArray[np.float64] | None
    regulator_poles: NDArray[np.complex128]
    estimator_poles: NDArray[np.complex128]
    closed_loop_poles: NDArray[np.complex128]
    margins: Margins | None
    step: StepMetrics | None
    bode: BodeData | None

    def as_dict(self) -> dict[str, object]:
        """JSON-ready summary with exactly the keys ``K, Nbar, L, closed_loop_poles,
        estimator_poles, gain_margin_db, phase_margin_deg, step, tuning``.

        Poles are lists of ``[re, im]``. Not-applicable values are ``null``
        (``None``), and so are infinite margins (a loop whose phase never
        crosses -180 deg has an infinite gain margin: reported as ``null``).
        ``step`` always has the keys ``rise_time_s, settling_time_s,
        overshoot_pct, peak_input_V`` (all ``null`` for ``lqe``).
        """
        step_keys = ("rise_time_s", "settling_time_s", "overshoot_pct", "peak_input_V")
        if self.step is None:
            step = dict.fromkeys(step_keys)
        else:
            step = {k: _finite_or_none(getattr(self.step, k)) for k in step_keys}
        return {
            "K": None if self.K is None else [float(k) for k in self.K],
            "Nbar": None if self.Nbar is None else float(self.Nbar),
            "L": None if self.L is None else [float(v) for v in self.L],
            "closed_loop_poles": _pole_list(self.closed_loop_poles),
            "estimator_poles": _pole_list(self.estimator_poles),
            "gain_margin_db": None if self.margins is None else _finite_or_none(self.margins.gain_margin_db),
            "phase_margin_deg": None if self.margins is None else _finite_or_none(self.margins.phase_margin_deg),
            "step": step,
            "tuning": self.tuning.as_dict(),
        }


def _finite_or_none(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def _pole_list(poles: NDArray[np.complex128]) -> list[list[float]]:
    return [[float(p.real), float(p.imag)] for p in poles]


def _step_time(poles: NDArray[np.complex128], n_points: int) -> NDArray[np.float64]:
    """A time grid long enough for the slowest pole to settle well inside 2 %."""
    slowest = float(np.min(np.abs(np.real(poles))))
    t_final = min(20.0 / max(slowest, 1e-3), 2.0e4)
    return np.linspace(0.0, t_final, n_points)


def settling_time(
    *, t: ArrayLike, y: ArrayLike, target: float, step: float, band: float = SETTLING_THRESHOLD
) -> float | None:
    """Settling time: the time from which ``|y - target| <= band * |step|`` holds until the end.

    The one definition of the project: the design-time step information
    (:func:`step_metrics`, band around the linear response's final value) and the MuJoCo
    runs' metrics (``heli_mj.sim.metrics``, band around the reference) both call it; only
    the band's centre ``target`` differs.

    Parameters
    ----------
    t
        ``(n,)`` sample times, s, increasing, measured from the step (the result is a time of ``t``).
    y
        ``(n,)`` response, measured from its value before the step (any unit, the unit of ``target``).
    target
        The band's centre: the response's final value or the reference.
    step
        The step size the band is a fraction of (same unit as ``y``), non-zero.
    band
        Half-width of the band as a fraction of ``|step|`` (default 0.02: the 2 % band).

    Returns
    -------
    float or None
        ``t`` of the first sample after the last one outside the band (``t[0]`` if none is
        outside), or ``None`` if the last sample is outside (not settled).
    """
    tt = np.asarray(t, dtype=np.float64).reshape(-1)
    yy = np.asarray(y, dtype=np.float64).reshape(-1)
    if tt.shape != yy.shape or tt.size == 0:
        raise DesignInputError(
            f"t and y must be two non-empty (n,) arrays of one length; got {tt.shape} and {yy.shape}"
        )
    if not (math.isfinite(step) and step != 0.0):
        raise DesignInputError(f"step={step!r} must be a finite non-zero number (the unit of y)")
    outside = np.abs(yy - target) > band * abs(step)
    if outside[-1]:
        return None
    if not outside.any():
        return float(tt[0])
    return float(tt[np.nonzero(outside)[0][-1] + 1])


def step_metrics(
    *, closed_loop: control.StateSpace, step_size: float = DEFAULT_STEP_SIZE, n_points: int = 20001
) -> StepMetrics:
    """Step information of a closed loop with input ``r`` and outputs ``[y, u]``.

    Rise time (10-90 %), settling time (2 %) and overshoot from
    ``control.step_info(..., SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))``
    on ``r -> y``; ``peak_input_V = step_size * max |u(t)|`` from the step
    response ``r -> u`` on the same grid.

    Parameters
    ----------
    closed_loop
        Continuous, stable, 1 input (``r``), 2 outputs (``y``, ``u``), e.g.
        ``LqrDesign.closed_loop``.
    step_size
        Reference step (plant output unit, rad), finite and non-zero.
    n_points
        Samples of the time grid (its length adapts to the slowest pole).
    """
    if (closed_loop.ninputs, closed_loop.noutputs) != (1, 2):
        raise DesignInputError(
            f"closed_loop must have 1 input (r) and 2 outputs (y, u); got "
            f"{closed_loop.ninputs} inputs and {closed_loop.noutputs} outputs"
        )
    step_size = float(step_size)
    if not math.isfinite(step_size) or step_size == 0.0:
        raise DesignInputError(f"step_size={step_size!r} must be a finite non-zero number (plant output unit)")
    poles = np.linalg.eigvals(np.asarray(closed_loop.A))
    if np.any(np.real(poles) >= 0.0):
        raise DesignInputError(f"closed loop is not asymptotically stable: poles {poles.tolist()!r}")
    t = _step_time(poles, n_points)
    info = control.step_info(
        closed_loop[0, 0],
        T=t,
        SettlingTimeThreshold=SETTLING_THRESHOLD,
        RiseTimeLimits=RISE_TIME_LIMITS,
    )
    response = control.step_response(closed_loop, T=t, squeeze=False)
    y, u = np.asarray(response.outputs)[0, 0, :], np.asarray(response.outputs)[1, 0, :]
    final = float(np.real(control.dcgain(closed_loop[0, 0])))  # step_info's final value
    settling = settling_time(t=t, y=y, target=final, step=final)
    return StepMetrics(
        rise_time_s=float(info["RiseTime"]),
        settling_time_s=math.nan if settling is None else settling,
        overshoot_pct=float(info["Overshoot"]),
        peak_input_V=float(abs(step_size) * np.max(np.abs(u))),
        step_size=step_size,
    )


def bode_data(*, system: control.StateSpace, omega: ArrayLike | None = None) -> BodeData:
    """Magnitude (dB) and unwrapped phase (deg) of a SISO system on a frequency grid.

    Parameters
    ----------
    system
        SISO LTI system.
    omega
        ``(nfreq,)`` frequencies in rad/s, > 0; default 500 points from 1e-2 to 1e3.
    """
    w = np.logspace(-2.0, 3.0, 500) if omega is None else np.asarray(omega, dtype=np.float64).reshape(-1)
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0.0):
        raise DesignInputError(f"omega must be finite frequencies > 0 rad/s; got {w.tolist()!r}")
    if (system.ninputs, system.noutputs) != (1, 1):
        raise DesignInputError(f"system must be SISO; got {system.ninputs} inputs and {system.noutputs} outputs")
    h = np.asarray(control.frequency_response(system, w).complex).reshape(-1)
    with np.errstate(divide="ignore"):
        mag_db = 20.0 * np.log10(np.abs(h))
    return BodeData(
        omega_rad_s=frozen(w),
        magnitude_db=frozen(mag_db),
        phase_deg=frozen(np.degrees(np.unwrap(np.angle(h)))),
    )


def design_loop(*, controller: str, plant: control.StateSpace, tuning: AxisTuning) -> LoopDesign:
    """The one controller dispatch: design ``controller`` (one of :data:`LOOP_CONTROLLERS`) on a SISO plant.

    ``lqr`` uses ``tuning.rho``; ``lqservo`` ``rho`` and ``int_penalty``; ``dofb`` all four weights; a tuning's
    full ``Q`` (by state name) replaces ``C^T C`` and ``int_penalty`` where set.
    Used by :func:`design_axis` and by the MuJoCo runs' set-up (``heli_mj.sim.setup``).

    Raises
    ------
    DesignInputError
        ``controller`` is not one of :data:`LOOP_CONTROLLERS` (the message lists them).
    """
    if controller == "lqr":
        return lqr_of(plant=plant, tuning=tuning)
    if controller == "lqservo":
        return servo_of(plant=plant, tuning=tuning)
    if controller == "dofb":
        return dofb(plant=plant, tuning=tuning)
    raise DesignInputError(f"controller={controller!r} does not close a loop; valid: {', '.join(LOOP_CONTROLLERS)}")


def design_axis(
    *,
    plant: control.StateSpace,
    controller: str,
    tuning: AxisTuning,
    step_size: float = DEFAULT_STEP_SIZE,
) -> AxisDesign:
    """Design ``controller`` on one axis with ``tuning`` and analyse it on the linear model.

    Parameters
    ----------
    plant
        Continuous SISO plant (e.g. ``analytic_model().subsystem("roll").ss()``).
    controller
        ``"lqr"`` (uses ``tuning.rho``), ``"lqservo"`` (``rho``,
        ``int_penalty``), ``"lqe"`` (``r_ww``, ``r_vv``) or ``"dofb"`` (all four).
    tuning
        The axis's weights.
    step_size
        Reference step for the step metrics (plant output unit, rad).

    Returns
    -------
    AxisDesign

    Raises
    ------
    DesignInputError
        Unknown controller (the message lists :data:`CONTROLLERS`), bad plant or
        no stabilising design.
    """
    if controller not in CONTROLLERS:
        raise DesignInputError(f"controller={controller!r} is unknown; valid: {', '.join(CONTROLLERS)}")
    if not isinstance(tuning, AxisTuning):
        raise TypeError(f"tuning must be an AxisTuning; got {type(tuning).__name__}")
    one_channel_plant(plant)
    empty = np.zeros(0, dtype=np.complex128)
    if controller == "lqe":
        est = lqe(plant=plant, r_ww=tuning.r_ww, r_vv=tuning.r_vv)
        return AxisDesign(
            controller=controller,
            tuning=tuning,
            design=est,
            K=None,
            Nbar=None,
            L=est.L,
            regulator_poles=empty,
            estimator_poles=est.poles,
            closed_loop_poles=est.poles,
            margins=None,
            step=None,
            bode=None,
        )
    design = design_loop(controller=controller, plant=plant, tuning=tuning)
    g = design.gains
    return AxisDesign(
        controller=controller,
        tuning=tuning,
        design=design,
        K=g.K[0],
        Nbar=None if g.Nbar is None else float(g.Nbar[0, 0]),
        L=None if g.L is None else g.L[:, 0],
        regulator_poles=design.regulator_poles,
        estimator_poles=design.estimator_poles,
        closed_loop_poles=design.poles,
        margins=design.margins()[0],
        step=step_metrics(closed_loop=design.closed_loop, step_size=step_size),
        bode=bode_data(system=design.loop(0)),
    )


@dataclass(frozen=True)
class TravelStepMetrics:
    """A linear closed loop's response to a travel step with the pitch reference held at 0.

    Attributes
    ----------
    step : float
        The travel step ``r_psi``, rad.
    settling_time_s : float
        From the step into the 2 % band around ``r_psi`` for good
        (:func:`controllers.analysis.settling_time`), s; ``nan`` if not settled on the grid.
    overshoot_pct : float
        ``100 (max psi - r_psi) / r_psi`` (0 if the response never passes the reference), %.
    peak_roll : float
        ``max |phi|``, rad.
    peak_pitch : float
        ``max |theta|`` (the pitch error, the reference being 0), rad.
    peak_V_cyc : float
        ``max |V_cyc|``, V.
    peak_dV_coll : float
        ``max |V_coll - V_coll0|``, V.
    final_error : float
        ``psi - r_psi`` at the end of the grid, rad.
    """

    step: float
    settling_time_s: float
    overshoot_pct: float
    peak_roll: float
    peak_pitch: float
    peak_V_cyc: float
    peak_dV_coll: float
    final_error: float


def travel_step(
    *, closed_loop: control.StateSpace, step: float = DEFAULT_TRAVEL_STEP, duration: float = 60.0, n_points: int = 6001
) -> TravelStepMetrics:
    """The travel-step figures of a coupled closed loop (``control.forced_response``).

    Parameters
    ----------
    closed_loop
        Inputs ``[r_theta, r_psi]``, outputs ``[phi, theta, psi, V_cyc, V_coll]``
        (a coupled design's ``closed_loop``: :func:`~controllers.coupled.coupled_lq_servo`'s or
        :func:`~controllers.coupled.coupled_dofb`'s record), stable.
    step
        Travel step, rad, finite and non-zero.
    duration
        Length of the grid from the step, s (> 0).
    n_points
        Samples of the grid (>= 2).
    """
    if (closed_loop.ninputs, closed_loop.noutputs) != (2, 5):
        raise DesignInputError(
            f"closed_loop must have 2 inputs (r_theta, r_psi) and 5 outputs (phi, theta, psi, V_cyc, V_coll); "
            f"got {closed_loop.ninputs} and {closed_loop.noutputs}"
        )
    step = float(step)
    if not math.isfinite(step) or step == 0.0:
        raise DesignInputError(f"step={step!r} must be a finite non-zero travel step in rad")
    duration = positive("duration", duration)
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise DesignInputError(f"n_points={n_points!r} must be an integer >= 2")
    poles = np.linalg.eigvals(np.asarray(closed_loop.A))
    if np.any(poles.real >= 0.0):
        raise DesignInputError(f"closed loop is not asymptotically stable: poles {poles.tolist()!r}")
    t = np.linspace(0.0, duration, n_points)
    u = np.vstack([np.zeros_like(t), np.full_like(t, step)])
    y = np.asarray(control.forced_response(closed_loop, T=t, U=u).outputs)
    phi, theta, psi, v_cyc, v_coll = y
    settled = settling_time(t=t, y=psi, target=step, step=step)
    return TravelStepMetrics(
        step=step,
        settling_time_s=math.nan if settled is None else settled,
        overshoot_pct=max(0.0, 100.0 * float(np.max((psi - step) * np.sign(step))) / abs(step)),
        peak_roll=float(np.max(np.abs(phi))),
        peak_pitch=float(np.max(np.abs(theta))),
        peak_V_cyc=float(np.max(np.abs(v_cyc))),
        peak_dV_coll=float(np.max(np.abs(v_coll))),
        final_error=float(psi[-1] - step),
    )
