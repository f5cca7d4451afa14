"""Designs scheduled on the expected pitch: one design per trim point across the pitch range, flown blended.

A design made at level hover holds only near level: the boom is a pendulum resting at
``theta_rest``, so the hover thrust, and with it the roll-to-travel gain, grows by 2.65x between -10 and
+20 deg of pitch, and the level travel design loses its damping away from level (unstable at +20 deg).
The scheduled controllers design the same law at each point of a pitch grid, each on the rig's own
trim and linearisation there (:func:`heli_mj.plant.trim.hover_trim`,
:func:`heli_mj.linear.linearize.linearize`), and fly the blend of the two designs around the expected
pitch (:class:`controllers.schedule.Schedule`), with the trim feed-forward of the current point.
The coupled travel designs keep the level design's travel loop at every point: Bryson's roll scales are
priced in the travel acceleration a roll buys there (:func:`controllers.weights.roll_scaled` with
:func:`roll_authority`, in :func:`heli_mj.sim.setup.design_controllers`); the per-axis designs use the
tuning as it is.

**Why the expected pitch.** The pitch reference through the level design's pitch loop, reduced to its
dominant modes (:func:`expected_pitch_model`, :mod:`controllers.smoothing`): where the boom is expected to
be, so the design flown follows the swing instead of jumping to the target point at the step. It is a
function of the reference alone: known ahead, noise-free (the encoders' noise and quantisation never
reach the gains), and it changes the point only when the user commands it; the measured or estimated
pitch would move the gains with every disturbance and close a second, nonlinear loop through them
(docs/scheduling.md has the runs).
A point change is bumpless: the integrators are re-solved so the output does not jump
(:mod:`controllers.schedule`).

Names (:data:`SCHEDULED`): ``<base>-scheduled`` for each base design with integral action, e.g.
``travel-dofb-scheduled``. The grid (:func:`pitch_grid`): every :data:`GRID_STEP_DEG` of pitch from the
lower stop plus :data:`STOP_MARGIN_DEG` to the upper stop less it (report rig: -20 ... +30 deg, 11
points); a reference outside it flies the nearest end's design.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from controllers.analysis import travel_step
from controllers.coupled import coupled_closed_loop
from controllers.errors import DesignInputError
from controllers.lq import Design
from controllers.output_feedback import DofbDesign
from controllers.schedule import OperatingPoint, ScheduledDesign
from controllers.smoothing import MODEL_TOLERANCE, dominant_modes
from heli_mj.errors import InputError
from heli_mj.plant.params import Params
from heli_mj.plant.trim import TrimPoint
from heli_mj.sim.scenario import CONTROLLERS

__all__ = [
    "GRID_STEP_DEG",
    "SCHEDULED",
    "STOP_MARGIN_DEG",
    "VARIABLE",
    "base_controller",
    "expected_pitch_model",
    "operating_point",
    "pitch_grid",
    "point_rows",
    "point_table",
    "roll_authority",
    "scheduled_designs",
]

#: Each scheduled controller and the design it schedules (the designs with integral action: the integrators
#: carry a point change without a bump; an LQR with N-bar has none), from the one list of controller names.
SCHEDULED: dict[str, str] = {c: c.removesuffix("-scheduled") for c in CONTROLLERS if c.endswith("-scheduled")}
#: The reference the designs are scheduled on.
VARIABLE = "pitch"
#: The grid's spacing, deg of pitch.
GRID_STEP_DEG = 5.0
#: How far inside each pitch stop the grid ends, deg (at the lower stop the boom rests: no thrust, no travel
#: authority, no design).
STOP_MARGIN_DEG = 5.0


def roll_authority(*, point: Any, level: Any) -> float:
    """``g / g_0``: the roll-to-travel gain ``A[psi_dot, phi]`` of the linear model ``point`` over ``level``'s."""
    gains = []
    for m in (point, level):
        states = tuple(m.states)
        gains.append(float(np.asarray(m.A)[states.index("psi_dot"), states.index("phi")]))
    return gains[0] / gains[1]


def base_controller(controller: str) -> str:
    """The design ``controller`` (one of :data:`SCHEDULED`) schedules."""
    if controller not in SCHEDULED:
        raise InputError(f"controller={controller!r} is not a scheduled design; valid: {', '.join(SCHEDULED)}")
    return SCHEDULED[controller]


def pitch_grid(*, params: Params) -> NDArray[np.float64]:
    """The grid's pitch values (rad): multiples of :data:`GRID_STEP_DEG` within the stops less :data:`STOP_MARGIN_DEG`."""
    lo = math.degrees(params.pitch_min) + STOP_MARGIN_DEG
    hi = math.degrees(params.pitch_max) - STOP_MARGIN_DEG
    first, last = math.ceil(lo / GRID_STEP_DEG - 1e-9), math.floor(hi / GRID_STEP_DEG + 1e-9)
    if last <= first:
        raise InputError(
            f"the rig's pitch stops ({math.degrees(params.pitch_min):g}, {math.degrees(params.pitch_max):g} deg) leave "
            f"fewer than two grid points {STOP_MARGIN_DEG:g} deg inside them; a scheduled design needs a wider range"
        )
    return np.radians(np.arange(first, last + 1) * GRID_STEP_DEG)


def operating_point(
    *, trim: TrimPoint, params: Params, u_design: Mapping[str, float], omega0: Mapping[str, float]
) -> OperatingPoint:
    """``trim`` in the loop's coordinates (deviations from the design point the kernel runs about).

    ``u_design`` and ``omega0`` are the loop's design point per channel (keys ``roll``: ``V_cyc`` and
    ``omega_cyc``; ``pitch``: ``V_coll`` and ``omega_coll``; V and rad/s; :func:`heli_mj.sim.setup.design_point`).
    Measured and true signals: the encoders and angles at the trim's attitude (travel 0: the designs are
    travel-invariant), rates 0, the rotor speeds ``w (V_front -+ V_back)`` less the loop's; references: the
    attitude; outputs: the trim voltages less the loop's (the point's feed-forward).
    """
    w = params.rotor_speed_per_volt
    signals = {
        "phi_meas": trim.roll,
        "theta_meas": trim.pitch,
        "psi_meas": 0.0,
        "phi": trim.roll,
        "theta": trim.pitch,
        "psi": 0.0,
        "phi_dot": 0.0,
        "theta_dot": 0.0,
        "psi_dot": 0.0,
        "omega_cyc": w * (trim.V_front - trim.V_back) - omega0["roll"],
        "omega_coll": w * (trim.V_front + trim.V_back) - omega0["pitch"],
    }
    return OperatingPoint(
        references={"roll": trim.roll, "pitch": trim.pitch, "travel": 0.0},
        signals=signals,
        outputs={"V_cyc": trim.V_cyc - u_design["roll"], "V_coll": trim.V_coll - u_design["pitch"]},
    )


def scheduled_designs(
    *,
    controller: str,
    params: Params,
    design_at: Callable[[float], Mapping[str, Design]],
    trim_at: Callable[[float], TrimPoint],
    u_design: Mapping[str, float],
    omega0: Mapping[str, float],
    names: Mapping[str, Mapping[str, Mapping[str, str]]] | None = None,
    smoothed: bool = True,
) -> dict[str, ScheduledDesign]:
    """``controller``'s base design made at every grid point, per block (``travel``, or ``roll`` and ``pitch``).

    Parameters
    ----------
    controller
        One of :data:`SCHEDULED`.
    params
        The plant the designs are made for (its stops set the grid).
    design_at
        The base design's blocks at a pitch (rad): designed on the linearisation at that pitch's trim.
    trim_at
        The hover trim at a pitch (rad), the one ``design_at`` linearises about.
    u_design, omega0
        The loop's design point, see :func:`operating_point`.
    names
        Per block, the renames binding a per-axis record to the rig's signals (``Compensator.named``).
    smoothed
        Blend at the expected pitch (the pitch reference through the level design's dominant pitch mode,
        :func:`expected_pitch_model`); False: at the reference itself.
    """
    base_controller(controller)
    grid = pitch_grid(params=params)
    per_point: list[Mapping[str, Design]] = []
    points: list[OperatingPoint] = []
    for theta in grid:
        try:
            per_point.append(design_at(float(theta)))
            trim = trim_at(float(theta))
            points.append(operating_point(trim=trim, params=params, u_design=u_design, omega0=omega0))
        except (InputError, DesignInputError) as exc:  # which grid point failed is what the user needs to know
            raise InputError(
                f"{controller}: no design at the grid point pitch {math.degrees(theta):g} deg: {exc}"
            ) from exc
    home = int(np.argmin(np.abs(grid)))
    model = expected_pitch_model(designs=per_point[home]) if smoothed else ((), ())
    out: dict[str, ScheduledDesign] = {}
    for block in per_point[0]:
        out[block] = ScheduledDesign(
            variable=VARIABLE,
            grid=grid,
            designs=tuple(d[block] for d in per_point),
            points=tuple(points),
            names=dict((names or {}).get(block, {})),
            smoothing_model=model,
        )
    return out


def expected_pitch_model(*, designs: Mapping[str, Design]) -> tuple[tuple[complex, ...], tuple[complex, ...]]:
    """The pitch loop's reduced model among ``designs``' blocks: poles (rad/s) and residues
    (:func:`controllers.smoothing.dominant_modes`); none (``((), ())``, the reference itself) where no two-pole
    model comes within :data:`~controllers.smoothing.MODEL_TOLERANCE` of the loop's step (the per-axis
    designs: their pitch step needs three modes).

    The block whose linear closed loop has the output ``theta`` and the pitch reference as an input (``r_theta``
    of a coupled design, ``r`` of the per-axis pitch design): its transfer from that reference to ``theta``.
    """
    for d in designs.values():
        cl = getattr(d, "closed_loop", None)
        if cl is None or "theta" not in cl.output_labels:
            continue
        ins = list(cl.input_labels)
        name = "r_theta" if "r_theta" in ins else ("r" if ins == ["r"] else None)
        if name is None:
            continue
        i, o = ins.index(name), list(cl.output_labels).index("theta")
        a, b, c = np.asarray(cl.A), np.asarray(cl.B)[:, i], np.asarray(cl.C)[o]
        return dominant_modes(A=a, b=b, c=c, tolerance=MODEL_TOLERANCE)
    raise InputError(
        "no block of the design closes the pitch loop (output theta, a pitch reference): no expected pitch"
    )


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _slowest(poles: NDArray[np.complex128]) -> dict[str, float]:
    """The slowest pole (largest real part, rad/s) and its damping ratio ``-Re/|p|``, and the least damping of all."""
    p = complex(max(poles, key=lambda z: z.real))
    zeta = [-z.real / abs(z) if abs(z) > 0 else 1.0 for z in poles]
    return {
        "slowest_re": p.real,
        "slowest_im": abs(p.imag),
        "slowest_zeta": -p.real / abs(p) if abs(p) > 0 else 1.0,
        "least_zeta": float(min(zeta)),
    }


def point_table(*, design: ScheduledDesign, level: Design | None = None) -> list[dict[str, Any]]:
    """Per grid point of ``design``: its pitch, trim feed-forward, poles, damping and margins (JSON-ready).

    Each row: ``pitch_deg``; ``feedforward_V`` (the point's trim inputs less the loop's, by channel); the
    closed loop's slowest pole (``slowest_re``, ``slowest_im``, rad/s) with its damping ratio
    ``slowest_zeta`` and the least damping ratio of every pole ``least_zeta``; ``margins`` per plant input
    (loop-at-a-time, dB and deg; None: infinite). A coupled design adds the roll-to-travel gain of the
    point's plant ``dpsi_ddot_dphi`` (``A[psi_dot, phi]``, 1/s^2), the linear 30-deg travel step (``settling_s``,
    ``overshoot_pct``) and, with ``level`` (the level design, a coupled DOFB), the slowest pole and damping of
    the level design closed around this point's plant (``level_*``: what the schedule replaces).
    """
    rows = []
    for theta, d, pt in zip(design.grid, design.designs, design.points, strict=True):
        row: dict[str, Any] = {"pitch_deg": math.degrees(float(theta)), "feedforward_V": dict(pt.outputs)}
        row |= _slowest(d.poles)
        row["margins"] = {
            name: {"gain_margin_db": _finite(m.gain_margin_db), "phase_margin_deg": _finite(m.phase_margin_deg)}
            for name, m in zip(d.plant.inputs, d.margins(), strict=True)
        }
        cl = getattr(d, "closed_loop", None)
        states = tuple(d.plant.states)
        if "psi" in states and cl is not None:
            row["dpsi_ddot_dphi"] = float(d.plant.A[states.index("psi_dot"), states.index("phi")])
            st = travel_step(closed_loop=cl)
            row["settling_s"], row["overshoot_pct"] = _finite(st.settling_time_s), _finite(st.overshoot_pct)
            if isinstance(level, DofbDesign) and isinstance(d, DofbDesign):
                plant = control_ss(d)
                lp = np.linalg.eigvals(np.asarray(coupled_closed_loop(plant=plant, design=level, states=states).A))
                row |= {f"level_{k}": v for k, v in _slowest(lp).items()}
        rows.append(row)
    return rows


def _margin(m: Mapping[str, float | None]) -> str:
    gm, pm = m["gain_margin_db"], m["phase_margin_deg"]
    return f"{'inf' if gm is None else format(gm, '.1f')} dB/{'inf' if pm is None else format(pm, '.0f')}°"


def point_rows(*, points: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """:func:`point_table`'s rows as text: the header and a row per grid point (the ``design`` command's table).

    Columns: pitch (deg), the point's ``V_coll`` feed-forward (V), the slowest pole (rad/s), its damping ratio,
    the least damping ratio, gain/phase margin per input (dB/deg); a coupled design adds the roll-to-travel
    gain (1/s^2), the linear 30-deg step's settling time (s) and overshoot (%), and the level design's slowest
    pole and damping ratio at that point.
    """
    chans = list(points[0]["margins"])
    travel = "dpsi_ddot_dphi" in points[0]
    head = ["pitch", "ff V_coll", "slowest pole", "zeta", "min zeta", *(f"GM/PM {c}" for c in chans)]
    if travel:
        head += ["dpsi''/dphi", "30° step", "OS %", "level design here: slowest pole, zeta"]
    rows = []
    for r in points:
        line = [
            f"{r['pitch_deg']:+.0f}°",
            f"{r['feedforward_V'].get('V_coll', 0.0):+.3f}",
            f"{r['slowest_re']:.3f}±{r['slowest_im']:.3f}j",
            f"{r['slowest_zeta']:.3f}",
            f"{r['least_zeta']:.3f}",
            *(_margin(r["margins"][c]) for c in chans),
        ]
        if travel:
            st = "never" if r["settling_s"] is None else f"{r['settling_s']:.2f} s"
            level = (
                f"{r['level_slowest_re']:+.3f}±{r['level_slowest_im']:.3f}j, {r['level_slowest_zeta']:.3f}"
                if "level_slowest_re" in r
                else "-"
            )
            line += [f"{r['dpsi_ddot_dphi']:.3f}", st, f"{r['overshoot_pct'] or 0.0:.2f}", level]
        rows.append(line)
    return head, rows


def control_ss(design: Any) -> control.StateSpace:
    """A design's plant as the labelled ``control.StateSpace`` the coupled functions take."""
    p = design.plant
    zero = np.zeros((p.C.shape[0], p.B.shape[1]))
    return control.ss(p.A, p.B, p.C, zero, states=list(p.states), inputs=list(p.inputs), outputs=list(p.outputs))
