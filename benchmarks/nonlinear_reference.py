"""The report's nonlinear plant in python-control, closed with the continuous DOFB compensators.

This is what a Python user would write without heli-mj: the course report's
equations of motion (eqs. 1-8, in the form of its Appendix 1) as a
:func:`control.nlsys`, the two continuous DOFB compensators
(``DofbDesign.compensator`` of :mod:`controllers.output_feedback`, a
``control.StateSpace`` with inputs ``[r, y]`` and output ``u``), the mixer of
:mod:`heli_mj.plant.mixer` with the amplifier's saturation, and the ``V_coll0``
feed-forward, simulated with :func:`control.input_output_response` (its default
solver, ``RK45``). The benchmark (``benchmarks/bench.py``) times it against heli-mj
and checks that the two roll responses agree.

Plant (report state order, SI units, angles in rad)
---------------------------------------------------

=====  ==============  ======  ==========================================
index  name            unit    equation
=====  ==============  ======  ==========================================
0      ``phi``         rad     roll
1      ``theta``       rad     pitch (0 = boom level)
2      ``psi``         rad     travel
3      ``phi_dot``     rad/s   eq. (1), below
4      ``theta_dot``   rad/s   eq. (2)
5      ``psi_dot``     rad/s   eq. (3)
6      ``omega_cyc``   rad/s   eq. (7): ``-6 omega_cyc + 780 V_cyc``
7      ``omega_coll``  rad/s   eq. (8): ``-6 omega_coll + 540 V_coll``
=====  ==============  ======  ==========================================

.. math::

    I_{xx} \\ddot\\phi = K_\\tau l_h \\omega_{cyc} - K_v l_h \\dot\\psi
        - m g l_\\phi \\sin\\phi - L_p \\dot\\phi

    I_{yy} \\ddot\\theta = K_\\tau l_{boom} \\cos\\phi\\, \\omega_{coll}
        - K_v l_{boom} \\cos\\phi\\, \\dot\\psi - M g l_\\theta \\sin(\\theta - \\theta_{rest})
        - M_q \\dot\\theta

    I_{zz} \\ddot\\psi = K_\\tau l_{boom} \\sin\\phi\\, \\omega_{coll}
        - K_v l_{boom} \\sin\\phi\\, \\dot\\psi - K_D l_{boom} \\dot\\psi

with the rotor gyroscopic terms (``I_r omega_rotor``) neglected and ``K_D = 0``, as in the
report's linear model; the gravity term written ``sin(theta - theta_rest)`` and
``omega_coll0 = -M g l_theta sin(theta_rest) / (K_tau l_boom)`` with the report's sign slip
corrected (``docs/model.md``); the travel coupling with heli-mj's roll sign (positive
roll tilts the thrust towards positive travel, ``+K_tau l_boom sin(phi) omega_coll / I_zz``).
Every constant comes from :class:`heli_mj.plant.params.Params`.

Inputs ``V_cyc, V_coll`` (V) are the report's, *as applied*: the controller's
command goes through the mixer (``V_front,back = (V_coll +- (780/540) V_cyc) / 2``),
each rotor voltage is clipped at the amplifier's +-24 V, and the clipped pair is
mapped back (:func:`heli_mj.plant.mixer.unmix`); with two identical rotors of gain 540 this is
eqs. (7)-(8) exactly. Outputs: ``phi, theta, psi``.

Closed loop
-----------

Inputs ``phi_ref, theta_ref`` (rad); outputs ``phi, theta, psi`` (rad) and the applied
``V_cyc, V_coll`` (V). Each axis's compensator sees the deviation from the design point
(level hover): ``y = phi`` and ``u = V_cyc`` on roll, ``y = theta`` and
``u = V_coll - V_coll0`` on pitch. Two equivalent constructions:

* :func:`interconnected_loop`: ``control.interconnect`` of the plant, a static mixer
  block and the two compensators, connected by signal name (the idiomatic one);
* :func:`combined_loop`: one ``control.nlsys`` whose right-hand side evaluates all of
  them (fewer Python calls per solver stage).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

import control
import numpy as np
from numpy.typing import NDArray

from controllers.output_feedback import DofbDesign
from heli_mj.plant.mixer import mix, unmix
from heli_mj.plant.params import Params
from heli_mj.sim.scenario import Scenario, load_scenario

__all__ = [
    "PLANT_STATES",
    "combined_loop",
    "interconnected_loop",
    "reference_plant",
    "simulate_reference",
]

#: Plant state names, in the report's order.
PLANT_STATES: tuple[str, ...] = (
    "phi",
    "theta",
    "psi",
    "phi_dot",
    "theta_dot",
    "psi_dot",
    "omega_cyc",
    "omega_coll",
)
_OUTPUTS = ["phi", "theta", "psi", "V_cyc", "V_coll"]


def _plant_rhs(x: NDArray[np.float64], v_cyc: float, v_coll: float, p: Params) -> NDArray[np.float64]:
    """The report's nonlinear equations: ``dx/dt`` for applied ``V_cyc, V_coll`` (V)."""
    phi, theta, _psi, phi_dot, theta_dot, psi_dot, w_cyc, w_coll = x
    s_phi, c_phi = math.sin(phi), math.cos(phi)
    K_v = p.K_v
    phi_dd = (
        p.K_tau * p.l_h * w_cyc - K_v * p.l_h * psi_dot - p.m * p.g * p.l_phi * math.sin(phi) - p.L_p * phi_dot
    ) / p.I_xx
    theta_dd = (
        p.K_tau * p.l_boom * c_phi * w_coll
        - K_v * p.l_boom * c_phi * psi_dot
        - p.M * p.g * p.l_theta * math.sin(theta - p.theta_rest)
        - p.M_q * theta_dot
    ) / p.I_yy
    psi_dd = (
        p.K_tau * p.l_boom * s_phi * w_coll - K_v * p.l_boom * s_phi * psi_dot - p.K_D * p.l_boom * psi_dot
    ) / p.I_zz
    a = p.motor_pole
    return np.array(
        [
            phi_dot,
            theta_dot,
            psi_dot,
            phi_dd,
            theta_dd,
            psi_dd,
            -a * w_cyc + p.k_cyc * v_cyc,
            -a * w_coll + p.k_coll * v_coll,
        ]
    )


def _applied(u_roll: float, u_pitch: float, p: Params) -> tuple[float, float]:
    """Controller deviations -> applied ``(V_cyc, V_coll)``: feed-forward, mix, clip, unmix."""
    vf, vb = mix(V_cyc=u_roll, V_coll=p.V_coll0 + u_pitch, params=p)
    lim = p.V_amplifier
    return unmix(V_front=min(max(vf, -lim), lim), V_back=min(max(vb, -lim), lim), params=p)


def reference_plant(*, params: Params | None = None) -> control.NonlinearIOSystem:
    """The report's nonlinear plant as a ``control.nlsys``.

    Inputs ``V_cyc, V_coll`` (V, as applied to the rotors), states :data:`PLANT_STATES`,
    outputs ``phi, theta, psi`` (rad).
    """
    p = params if params is not None else Params()

    def updfcn(t: float, x: NDArray, u: NDArray, prm: Mapping[str, Any]) -> NDArray:
        return _plant_rhs(x, u[0], u[1], p)

    def outfcn(t: float, x: NDArray, u: NDArray, prm: Mapping[str, Any]) -> NDArray:
        return x[:3]

    return control.nlsys(
        updfcn,
        outfcn,
        inputs=["V_cyc", "V_coll"],
        outputs=["phi", "theta", "psi"],
        states=list(PLANT_STATES),
        name="heli_report",
    )


def _compensator(design: DofbDesign, *, ref: str, meas: str, out: str, name: str) -> control.StateSpace:
    c = design.compensator
    return control.ss(
        c.A,
        c.B,
        c.C,
        c.D,
        inputs=[ref, meas],
        outputs=[out],
        states=list(c.state_labels),
        name=name,
    )


def interconnected_loop(
    *, designs: Mapping[str, DofbDesign], params: Params | None = None
) -> control.InterconnectedSystem:
    """Plant, mixer and the two compensators joined with ``control.interconnect`` (by signal name).

    States: the plant's (:data:`PLANT_STATES`), then each compensator's ``[x_hat, xi]``
    (roll, then pitch). Inputs ``phi_ref, theta_ref``; outputs ``phi, theta, psi, V_cyc, V_coll``.
    """
    p = params if params is not None else Params()

    def mixer_out(t: float, x: NDArray, u: NDArray, prm: Mapping[str, Any]) -> NDArray:
        return np.array(_applied(u[0], u[1], p))

    mixer = control.nlsys(None, mixer_out, inputs=["u_roll", "u_pitch"], outputs=["V_cyc", "V_coll"], name="mixer")
    roll = _compensator(designs["roll"], ref="phi_ref", meas="phi", out="u_roll", name="dofb_roll")
    pitch = _compensator(designs["pitch"], ref="theta_ref", meas="theta", out="u_pitch", name="dofb_pitch")
    return control.interconnect(
        [reference_plant(params=p), mixer, roll, pitch],
        inputs=["phi_ref", "theta_ref"],
        outputs=_OUTPUTS,
        name="closed_loop",
    )


def combined_loop(*, designs: Mapping[str, DofbDesign], params: Params | None = None) -> control.NonlinearIOSystem:
    """The same closed loop as one ``control.nlsys`` (same states, inputs and outputs)."""
    p = params if params is not None else Params()
    mats = {}
    for axis in ("roll", "pitch"):
        c = designs[axis].compensator
        mats[axis] = (np.asarray(c.A), np.asarray(c.B), np.asarray(c.C)[0])
    (Ar, Br, Cr), (Ap, Bp, Cp) = mats["roll"], mats["pitch"]
    nr, npi = Ar.shape[0], Ap.shape[0]
    sl_r, sl_p = slice(8, 8 + nr), slice(8 + nr, 8 + nr + npi)

    def applied(x: NDArray) -> tuple[float, float]:
        return _applied(float(Cr @ x[sl_r]), float(Cp @ x[sl_p]), p)

    def updfcn(t: float, x: NDArray, u: NDArray, prm: Mapping[str, Any]) -> NDArray:
        v_cyc, v_coll = applied(x)
        dz_r = Ar @ x[sl_r] + Br @ np.array([u[0], x[0]])
        dz_p = Ap @ x[sl_p] + Bp @ np.array([u[1], x[1]])
        return np.concatenate([_plant_rhs(x[:8], v_cyc, v_coll, p), dz_r, dz_p])

    def outfcn(t: float, x: NDArray, u: NDArray, prm: Mapping[str, Any]) -> NDArray:
        v_cyc, v_coll = applied(x)
        return np.array([x[0], x[1], x[2], v_cyc, v_coll])

    states = [
        *PLANT_STATES,
        *(f"dofb_roll_{s}" for s in designs["roll"].compensator.state_labels),
        *(f"dofb_pitch_{s}" for s in designs["pitch"].compensator.state_labels),
    ]
    return control.nlsys(
        updfcn,
        outfcn,
        inputs=["phi_ref", "theta_ref"],
        outputs=_OUTPUTS,
        states=states,
        name="closed_loop_combined",
    )


def _compensator_equilibrium(design: DofbDesign, *, y: float, u: float) -> NDArray[np.float64]:
    """Compensator state ``[x_hat, xi]`` at rest with ``r = y`` and output ``u`` (bumpless)."""
    pl = design.plant
    L = design.L
    x_hat = -np.linalg.solve(pl.A - L @ pl.C, pl.B[:, 0] * u + L[:, 0] * y)
    xi = -(u + float(design.servo.K_x[0] @ x_hat)) / design.servo.K_i[0, 0]
    return np.append(x_hat, xi)


def _initial_state(sc: Scenario, designs: Mapping[str, DofbDesign], p: Params) -> NDArray[np.float64]:
    """Trimmed at the scenario's initial angles in the report's model (rotor speeds at rest)."""
    phi0, theta0 = sc.initial_roll, sc.initial_pitch
    w_cyc = p.m * p.g * p.l_phi * math.sin(phi0) / (p.K_tau * p.l_h)
    w_coll = p.M * p.g * p.l_theta * math.sin(theta0 - p.theta_rest) / (p.K_tau * p.l_boom * math.cos(phi0))
    v_cyc = p.motor_pole * w_cyc / p.k_cyc
    v_coll = p.motor_pole * w_coll / p.k_coll
    plant = np.array([phi0, theta0, 0.0, 0.0, 0.0, 0.0, w_cyc, w_coll])
    z_r = _compensator_equilibrium(designs["roll"], y=phi0, u=v_cyc)
    z_p = _compensator_equilibrium(designs["pitch"], y=theta0, u=v_coll - p.V_coll0)
    return np.concatenate([plant, z_r, z_p])


def simulate_reference(
    *,
    designs: Mapping[str, DofbDesign],
    scenario: Scenario | str = "roll+15",
    params: Params | None = None,
    duration: float | None = None,
    timestep: float = 0.001,
    loop: Literal["interconnect", "combined"] = "interconnect",
    system: control.NonlinearIOSystem | None = None,
) -> control.TimeResponseData:
    """Fly ``scenario`` on the report's nonlinear plant with ``input_output_response``.

    Parameters
    ----------
    designs
        ``{"roll": DofbDesign, "pitch": DofbDesign}``, e.g. from
        ``heli_mj.sim.simulate.design_controllers(controller="dofb", ...)``.
    scenario
        A scenario or a shipped name; its initial angles and reference steps are used.
    params
        The plant's parameters (default nominal); the compensators are ``designs``.
    duration
        Seconds (default the scenario's).
    timestep
        Spacing of the output time grid (and of the reference samples), s.
    loop
        Which construction to simulate (see the module docstring).
    system
        A closed loop already built for these ``designs`` and ``params`` (skips building).

    Returns
    -------
    control.TimeResponseData
        ``outputs`` rows ``phi, theta, psi, V_cyc, V_coll`` on ``time`` (the grid).
    """
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    p = params if params is not None else Params()
    if loop not in ("interconnect", "combined"):
        raise ValueError(f"loop={loop!r} is not valid; valid: interconnect, combined")
    T_end = float(duration if duration is not None else sc.duration)
    n = round(T_end / timestep)
    T = np.linspace(0.0, n * timestep, n + 1)
    refs = np.array([[sc.reference(axis, float(t)) for t in T] for axis in ("roll", "pitch")])
    if system is None:
        build = interconnected_loop if loop == "interconnect" else combined_loop
        system = build(designs=designs, params=p)
    x0 = _initial_state(sc, designs, p)
    return control.input_output_response(system, timepts=T, inputs=refs, initial_state=x0)
