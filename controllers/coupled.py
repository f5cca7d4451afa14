"""Coupled free-rig design: the LQ servo on pitch and travel, its Kalman filter and their DOFB (8 states).

On the free rig, roll is the only way to push travel (:math:`\\ddot\\psi \\approx 0.22\\,\\phi`), so
travel is controlled through roll and both voltages act on the one 8-state model, the
linearisation of the rig with travel free (coupling included). Everything here is
MIMO design on that model with python-control (:func:`control.lqr`, :func:`control.lqe`).

Vectors
-------
Plant state ``x`` (:data:`COUPLED_STATES`), input ``u`` (:data:`COUPLED_INPUTS`, deviations
from the hover trim), measured output ``y`` (:data:`COUPLED_OUTPUTS`, the three encoders):

=====  ===============  =====  ===========  ======  ==========  =====
index  state            unit   input        unit    output      unit
=====  ===============  =====  ===========  ======  ==========  =====
0      ``phi``          rad    ``V_cyc``    V       ``phi``     rad
1      ``theta``        rad    ``V_coll``   V       ``theta``   rad
2      ``psi``          rad                         ``psi``     rad
3      ``phi_dot``      rad/s
4      ``theta_dot``    rad/s
5      ``psi_dot``      rad/s
6      ``omega_cyc``    rad/s
7      ``omega_coll``   rad/s
=====  ===============  =====  ===========  ======  ==========  =====

The servo's augmented state is ``z = [x (8), xi_theta, xi_psi]`` (:data:`INTEGRATORS`,
rad s each) with :math:`\\dot\\xi = r - y_{tr}`, the reference ``r = [r_theta, r_psi]``
(rad) and the tracked outputs ``y_tr = [theta, psi]`` (:data:`TRACKED`). Gains:

==========  =======  =========================================================
gain        shape    entry ``[i, j]``
==========  =======  =========================================================
``K_x``     (2, 8)   input ``i`` per plant state ``j`` (V/rad, V/(rad/s))
``K_i``     (2, 2)   input ``i`` per integrator ``j`` (V/(rad s))
``L``       (8, 3)   state ``i`` per output ``j`` per second (1/s, 1/s^2)
==========  =======  =========================================================

The DOFB compensator's state is ``[x_hat (8), xi_theta, xi_psi]``, its inputs
``[r_theta, r_psi, y_phi, y_theta, y_psi]`` (rad) and its outputs ``[V_cyc, V_coll]`` (V).

Tuning rules: :mod:`controllers.weights` (Bryson scales, encoder noise), which explains the
shipped default.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen
from controllers.analysis import DEFAULT_TRAVEL_STEP, TravelStepMetrics, travel_step
from controllers.discrete import Signals
from controllers.errors import DesignInputError
from controllers.estimator import CoupledLqeDesign
from controllers.lq import (
    Margins,
    Plant,
    closed_around,
    disturbance_model,
    error_dynamics,
    kalman,
    loop_margins,
    named_plant,
)
from controllers.output_feedback import DofbDesign, dofb_design
from controllers.regulator import LqServoDesign, servo_design
from controllers.tuning import TravelTuning
from controllers.weights import COUPLED_STATES, servo_weights

__all__ = [
    "COMPENSATOR_REFERENCES",
    "COMPENSATOR_SENSED",
    "COUPLED_INPUTS",
    "COUPLED_OUTPUTS",
    "INTEGRATORS",
    "TRACKED",
    "CoupledAnalysis",
    "CoupledLqeDesign",
    "analyse_coupled",
    "coupled_closed_loop",
    "coupled_dofb",
    "coupled_lq_servo",
    "coupled_lqe",
    "coupled_plant",
]

#: Plant inputs (V, deviations from the hover trim).
COUPLED_INPUTS: Final = ("V_cyc", "V_coll")
#: Measured outputs, the three encoders (rad).
COUPLED_OUTPUTS: Final = ("phi", "theta", "psi")
#: The outputs with a reference and integral action (rad).
TRACKED: Final = ("theta", "psi")
#: The integrator states, ``xi_j' = r_j - y_j`` for ``j`` in :data:`TRACKED` (rad s).
INTEGRATORS: Final = ("xi_theta", "xi_psi")

_REFERENCES: Final = tuple(f"r_{o}" for o in TRACKED)
#: The coupled records' reference names (``r_theta``, ``r_psi``: the pitch and travel references, rad).
COMPENSATOR_REFERENCES: Final = ("pitch", "travel")
#: The coupled DOFB record's measurement names: the three encoders as sensed (rad).
COMPENSATOR_SENSED: Final = ("phi_meas", "theta_meas", "psi_meas")


# --------------------------------------------------------------------------- plant


def coupled_plant(
    plant: object,
    *,
    states: Sequence[str] = COUPLED_STATES,
    inputs: Sequence[str] = COUPLED_INPUTS,
    outputs: Sequence[str] = COUPLED_OUTPUTS,
) -> Plant:
    """Check a continuous MIMO ``StateSpace`` and take its matrices in the named order, tracking :data:`TRACKED`.

    The plant's state, input and output labels must be exactly ``states``, ``inputs`` and
    ``outputs`` (in any order; rows and columns are permuted into the order given), and
    ``outputs`` must include the tracked ``theta`` and ``psi`` (:func:`controllers.lq.named_plant`).

    Parameters
    ----------
    plant
        Continuous-time, strictly proper ``control.StateSpace`` (e.g. the free rig's
        ``linearize(travel="free").model.ss()``).
    states, inputs, outputs
        The names, in the order the design uses (defaults :data:`COUPLED_STATES`,
        :data:`COUPLED_INPUTS`, :data:`COUPLED_OUTPUTS`).

    Raises
    ------
    TypeError
        ``plant`` is not a ``control.StateSpace``.
    DesignInputError
        Discrete time, ``D != 0``, non-finite entries, labels that are not the names given,
        or no ``theta``/``psi`` output.
    """
    return named_plant(plant, states=states, inputs=inputs, outputs=outputs, tracked=TRACKED)


def _vector(name: str, value: ArrayLike, n: int, *, strict: bool | Sequence[bool]) -> NDArray[np.float64]:
    """A ``(n,)`` vector of finite weights, each ``> 0`` where ``strict`` else ``>= 0``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DesignInputError(f"{name}={value!r} is not valid; valid: {n} finite numbers") from exc
    if arr.shape != (n,):
        raise DesignInputError(f"{name}={arr.tolist()!r} is not valid; valid: {n} numbers (shape ({n},))")
    flags = np.broadcast_to(np.asarray(strict, dtype=bool), (n,))
    for i, (v, s) in enumerate(zip(arr.tolist(), flags.tolist(), strict=True)):
        if not math.isfinite(v) or v < 0.0 or (s and v == 0.0):
            raise DesignInputError(
                f"{name}[{i}]={v!r} is not valid; valid: a finite number {'> 0' if s else '>= 0'} "
                f"(all of {name}={arr.tolist()!r})"
            )
    return frozen(arr)


def _square(name: str, value: ArrayLike, n: int) -> NDArray[np.float64]:
    """A finite symmetric ``(n, n)`` weight (else a named error)."""
    W = np.asarray(value, dtype=np.float64)
    if W.shape != (n, n) or not np.isfinite(W).all() or not np.array_equal(W, W.T):
        raise DesignInputError(f"{name}={W.tolist()!r} is not valid; valid: a finite symmetric ({n}, {n}) matrix")
    return W


# --------------------------------------------------------------------------- LQ servo


def _signals(p: Plant) -> Signals:
    """The coupled records' names, for the rig from the start (each design's ``discretise(period=...)``).

    ===========  ===========================  ============================  =====================
    design       measures ``y``               state ``z`` (unit)            freeze
    ===========  ===========================  ============================  =====================
    servo        the 8 true states            ``xi_theta, xi_psi`` (rad s)  both, on either
                 (:data:`~controllers.weights.COUPLED_STATES`)              channel saturating
    DOFB         ``phi_meas, theta_meas,``    ``<state>_hat`` (8), then     the integrators, on
                 ``psi_meas`` (rad)           ``xi_theta, xi_psi``          either channel
    ===========  ===========================  ============================  =====================

    References ``pitch, travel`` (rad; :data:`COMPENSATOR_REFERENCES`), outputs ``V_cyc, V_coll``
    (V, deviations from trim). Both integrators hold while either channel saturates: through
    ``K_i`` each integrator drives both channels.
    """
    return Signals(
        references=COMPENSATOR_REFERENCES,
        sensed=tuple(COMPENSATOR_SENSED[COUPLED_OUTPUTS.index(o)] for o in p.outputs),
        states=tuple(p.states),
        estimate=tuple(f"{s}_hat" for s in p.states),
        integrators=INTEGRATORS,
        outputs=tuple(p.inputs),
        estimates=tuple(p.states),
    )


def coupled_lq_servo(
    *,
    plant: control.StateSpace,
    q: ArrayLike,
    r: ArrayLike,
    states: Sequence[str] = COUPLED_STATES,
    inputs: Sequence[str] = COUPLED_INPUTS,
    outputs: Sequence[str] = COUPLED_OUTPUTS,
) -> LqServoDesign:
    """Design the coupled LQ servo: ``control.lqr`` on the 10-state augmented model.

    .. math:: u = -K_x x - K_i \\xi, \\quad \\dot\\xi = r - [\\theta, \\psi]^T, \\quad
              Q = \\mathrm{diag}(q),\\ R = \\mathrm{diag}(r)

    Parameters
    ----------
    plant
        The 8-state free-rig model (see :func:`coupled_plant` for the names).
    q
        ``(10,)`` diagonal of ``Q`` on ``[x (8), xi_theta, xi_psi]`` (or the whole ``(10, 10)`` ``Q``, symmetric), finite, ``>= 0`` on the
        plant states and ``> 0`` on the integrators (with 0 the integrator mode at ``s = 0``
        is undetectable and the Riccati equation has no stabilising solution); e.g. from
        :func:`bryson_weights`.
    r
        ``(2,)`` diagonal of ``R`` on ``[V_cyc, V_coll]`` (or the whole ``(2, 2)`` ``R``), finite, ``> 0`` (1/V^2).
    states, inputs, outputs
        The plant's names, in the design's order.

    Returns
    -------
    LqServoDesign
        The two-channel record: ``K`` ``(2, 10)``, row ``i`` input ``i`` (``V_cyc``, ``V_coll``).

    Raises
    ------
    DesignInputError
        Bad plant or weights (the message names the entry), or no stabilising solution.
    """
    p = coupled_plant(plant, states=states, inputs=inputs, outputs=outputs)
    nz = p.n + len(TRACKED)
    if np.ndim(q) == 2:  # a full weight (a tuning's Q by name)
        Q = _square("q", q, nz)
    else:
        Q = np.diag(_vector("q", q, nz, strict=[False] * p.n + [True] * len(TRACKED)))
    R = _square("r", r, p.B.shape[1]) if np.ndim(r) == 2 else np.diag(_vector("r", r, p.B.shape[1], strict=True))
    return servo_design(
        plant=p,
        Q=Q,
        R=R,
        what=f"coupled_lq_servo(Q={Q.tolist()!r}, R={R.tolist()!r})",
        references=_REFERENCES,
        integrators=INTEGRATORS,
        signals=_signals(p),
        integrate_sensed=False,
    )


# --------------------------------------------------------------------------- Kalman filter


def coupled_lqe(
    *,
    plant: control.StateSpace,
    r_ww: ArrayLike,
    r_vv: ArrayLike,
    states: Sequence[str] = COUPLED_STATES,
    inputs: Sequence[str] = COUPLED_INPUTS,
    outputs: Sequence[str] = COUPLED_OUTPUTS,
    r_dd: ArrayLike = (0.0, 0.0),
) -> CoupledLqeDesign:
    """Design the coupled Kalman filter: ``control.lqe(A, I, C, Q_N, R_vv)``.

    .. math:: L = P C^T R_{vv}^{-1}, \\quad Q_N = B\\,\\mathrm{diag}(r_{ww})\\,B^T \\text{ (symmetrised)}

    Parameters
    ----------
    plant
        The 8-state free-rig model.
    r_ww
        ``(2,)`` process noise intensities on ``V_cyc``, ``V_coll``, V^2 s, finite ``> 0``
        (the free rig's travel mode at ``s = 0`` must be excited for a stabilising filter).
    r_vv
        ``(3,)`` measurement noise intensities of the ``phi``, ``theta``, ``psi`` encoders,
        rad^2 s, finite ``> 0`` (e.g. :func:`encoder_noise_intensity`).
    states, inputs, outputs
        The plant's names, in the design's order.
    r_dd
        ``(2,)`` intensities of a constant disturbance on ``V_cyc``, ``V_coll``, V^2/s (``>= 0``); any ``> 0``:
        the filter estimates both, on :func:`~controllers.lq.disturbance_model`'s plant (10 states, the last
        ``d_V_cyc``, ``d_V_coll``), so a steady thrust or trim error is not a steady innovation.

    Returns
    -------
    CoupledLqeDesign

    Raises
    ------
    DesignInputError
        Bad plant or intensities (the message names the entry), or no stabilising solution.
    """
    p = coupled_plant(plant, states=states, inputs=inputs, outputs=outputs)
    ww = _vector("r_ww", r_ww, p.B.shape[1], strict=True)
    vv = _vector("r_vv", r_vv, p.C.shape[0], strict=True)
    dd = _vector("r_dd", r_dd, p.B.shape[1], strict=False)
    if np.any(dd > 0.0):
        p = disturbance_model(p)
    what = f"coupled_lqe(r_ww={ww.tolist()!r}, r_vv={vv.tolist()!r}, r_dd={dd.tolist()!r})"
    L, P, qn, poles = kalman(plant=p, r_ww=ww, r_vv=vv, what=what, r_dd=dd if np.any(dd > 0.0) else [])
    return CoupledLqeDesign(
        L=L,
        P=P,
        QN=qn,
        RN=frozen(np.diag(vv)),
        r_ww=ww,
        r_vv=vv,
        poles=poles,
        plant=p,
        error_dynamics=error_dynamics(plant=p, L=L),
    )


# --------------------------------------------------------------------------- DOFB


def coupled_dofb(
    *,
    plant: control.StateSpace,
    tuning: TravelTuning,
    states: Sequence[str] = COUPLED_STATES,
    inputs: Sequence[str] = COUPLED_INPUTS,
    outputs: Sequence[str] = COUPLED_OUTPUTS,
) -> DofbDesign:
    """Design the coupled DOFB from a ``[travel]`` table: servo (:func:`~controllers.weights.servo_weights`) plus filter.

    .. math:: \\dot{\\hat x} = (A - B K_x - L C) \\hat x - B K_i \\xi + L y, \\quad
              \\dot\\xi = r - S y, \\quad u = -K_x \\hat x - K_i \\xi

    Parameters
    ----------
    plant
        The 8-state free-rig model.
    tuning
        The ``[travel]`` table (``load_tuning().travel``).
    states, inputs, outputs
        The plant's names, in the design's order.

    Returns
    -------
    DofbDesign
        The two-channel record: ``K`` ``(2, 10)``, ``L`` ``(8, 3)`` (``(10, 3)`` with the disturbance states).

    Raises
    ------
    TypeError
        ``tuning`` is not a :class:`~controllers.tuning.TravelTuning` (``None``: the tuning
        has no ``[travel]`` table).
    DesignInputError
        Bad plant, or no stabilising solution.
    """
    if not isinstance(tuning, TravelTuning):
        raise TypeError(
            f"tuning must be a TravelTuning (a tuning's [travel] table); got {type(tuning).__name__}"
            + (": this tuning has no [travel] table" if tuning is None else "")
        )
    names = {"states": states, "inputs": inputs, "outputs": outputs}
    p = coupled_plant(plant, **names)
    q, r = servo_weights(tuning, states=states, integrators=INTEGRATORS, inputs=inputs)
    servo = coupled_lq_servo(plant=plant, q=q, r=r, **names)
    est = coupled_lqe(
        plant=plant,
        r_ww=[tuning.r_ww_cyc, tuning.r_ww_coll],
        r_vv=[tuning.r_vv_phi, tuning.r_vv_theta, tuning.r_vv_psi],
        r_dd=[tuning.r_dd_cyc, tuning.r_dd_coll],
        **names,
    )
    return dofb_design(
        plant=p,
        servo=servo,
        estimator=est,
        tuning=tuning,
        references=_REFERENCES,
        measured=[f"y_{o}" for o in p.outputs],
        signals=dataclasses.replace(_signals(est.plant), estimates=tuple(p.states)),
    )


def coupled_closed_loop(
    *,
    plant: control.StateSpace,
    design: DofbDesign,
    states: Sequence[str] = COUPLED_STATES,
    inputs: Sequence[str] = COUPLED_INPUTS,
    outputs: Sequence[str] = COUPLED_OUTPUTS,
) -> control.StateSpace:
    """A design's compensator closed around another plant (e.g. designed on nominal, flown on worst).

    .. math::

        \\frac{d}{dt}\\begin{bmatrix} x \\\\ z \\end{bmatrix} =
        \\begin{bmatrix} A_p & B_p C_c \\\\ B_{cy} C_p & A_c \\end{bmatrix}
        \\begin{bmatrix} x \\\\ z \\end{bmatrix} +
        \\begin{bmatrix} 0 \\\\ B_{cr} \\end{bmatrix} r

    (the compensator is strictly proper; ``B_cr``, ``B_cy`` are its reference and measurement
    columns). With ``plant`` the design's own it equals
    :attr:`DofbDesign.closed_loop`.

    Parameters
    ----------
    plant
        An 8-state model with the design's names (:func:`coupled_plant`).
    design
        From :func:`coupled_dofb`.
    states, inputs, outputs
        The plant's names, in the design's order.

    Returns
    -------
    control.StateSpace
        States ``[x (8), x_hat (8), xi (2)]``, inputs ``[r_theta, r_psi]``, outputs ``[phi,
        theta, psi, V_cyc, V_coll]``.
    """
    if not isinstance(design, DofbDesign):
        raise TypeError(f"design must be a DofbDesign (from coupled_dofb); got {type(design).__name__}")
    p = coupled_plant(plant, states=states, inputs=inputs, outputs=outputs)
    return closed_around(plant=p, compensator=design.compensator)


# --------------------------------------------------------------------------- analysis


@dataclass(frozen=True, eq=False)
class CoupledAnalysis:
    """A coupled DOFB design analysed on the linear model.

    Attributes
    ----------
    design : DofbDesign
    servo_poles : (10,) complex array
        State feedback ``eig(A_aug - B_aug K)``, rad/s.
    estimator_poles : (8,) complex array
        ``eig(A - L C)``, rad/s.
    dofb_poles : (18,) complex array
        The DOFB closed loop's, rad/s.
    servo_margins, dofb_margins : tuple of Margins
        Loop-at-a-time margins at plant input 0 (``V_cyc``) and 1 (``V_coll``): each channel
        broken in turn with the other closed (:meth:`LqServoDesign.loop`,
        :meth:`DofbDesign.loop`), :func:`controllers.analysis.loop_margins` on the
        SISO loop. They bound one channel's gain or phase change at a time, not simultaneous ones.
    servo_step, dofb_step : TravelStepMetrics
        The travel step of the two closed loops (equal on the linear model: the reference
        does not excite the estimation error).
    """

    design: DofbDesign
    servo_poles: NDArray[np.complex128]
    estimator_poles: NDArray[np.complex128]
    dofb_poles: NDArray[np.complex128]
    servo_margins: tuple[Margins, Margins]
    dofb_margins: tuple[Margins, Margins]
    servo_step: TravelStepMetrics
    dofb_step: TravelStepMetrics


def analyse_coupled(
    *, design: DofbDesign, step: float = DEFAULT_TRAVEL_STEP, duration: float = 60.0
) -> CoupledAnalysis:
    """Poles, loop-at-a-time margins and the travel step of a coupled DOFB design.

    Margins: each plant input is broken in turn with the other loop closed, and
    ``control.stability_margins`` is taken of that SISO loop (negative feedback):

    .. math:: GM_i = \\frac{1}{|L_i(j\\omega_{pc})|},\\ \\angle L_i(j\\omega_{pc}) = -180^\\circ;
              \\qquad PM_i = 180^\\circ + \\angle L_i(j\\omega_{gc}),\\ |L_i(j\\omega_{gc})| = 1

    Parameters
    ----------
    design
        From :func:`coupled_dofb`.
    step
        Travel step, rad (default 30 deg).
    duration
        Length of the step's grid, s.
    """
    if not isinstance(design, DofbDesign):
        raise TypeError(f"design must be a DofbDesign (from coupled_dofb); got {type(design).__name__}")
    servo = design.servo
    return CoupledAnalysis(
        design=design,
        servo_poles=servo.poles,
        estimator_poles=design.estimator.poles,
        dofb_poles=design.poles,
        servo_margins=(loop_margins(loop=servo.loop(0)), loop_margins(loop=servo.loop(1))),
        dofb_margins=(loop_margins(loop=design.loop(0)), loop_margins(loop=design.loop(1))),
        servo_step=travel_step(closed_loop=servo.closed_loop, step=step, duration=duration),
        dofb_step=travel_step(closed_loop=design.closed_loop, step=step, duration=duration),
    )
