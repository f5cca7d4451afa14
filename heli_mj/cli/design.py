"""``design``: the roll and pitch designs (or a coupled ``travel-*`` design) on the linear model, and ``--export``.

Library imports are deferred into the command: it loads python-control and SciPy only when it runs.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from heli_mj.cli.common import CliError, params_of, print_json
from heli_mj.cli.design_schedule import print_scheduled, scheduled_summary

__all__ = ["cmd_design"]


def cmd_design(args: argparse.Namespace) -> int:
    """``design``: gains, poles, margins and the linear step of the designs; ``--export`` writes the compensator."""
    from controllers.analysis import design_axis  # deferred (start-up): python-control, SciPy
    from controllers.tuning import load_tuning
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize
    from heli_mj.plant.rig import recommended_tuning
    from heli_mj.sim.scenario import is_coupled
    from heli_mj.tables import design_table

    p = params_of(args)
    if getattr(args, "gains", None) is not None:
        from heli_mj.cli.gains import check_gains  # deferred (start-up): python-control, SciPy

        return check_gains(args, params=p)
    if args.export is not None and not args.export.lower().endswith((".mat", ".json")):
        raise CliError(f"--export {args.export!r} must end in .mat or .json")
    if args.export is None and args.rate_hz is not None:
        raise CliError(f"--rate-hz {args.rate_hz:g} applies to --export only; add --export FILE.mat|FILE.json")
    rate_hz = args.rate_hz if args.rate_hz is not None else 1000.0
    tuning = load_tuning(args.tuning or recommended_tuning(params=p)).require(controller=args.controller)
    coupled = is_coupled(args.controller)
    if (coupled or args.controller.endswith("-scheduled")) and args.model != "mujoco":
        raise CliError(f"--controller {args.controller} is designed on the MuJoCo linearisation only (--model mujoco)")
    out: dict[str, Any] = {}
    scheduled = args.controller.endswith("-scheduled")
    if scheduled:
        out |= scheduled_summary(
            controller=args.controller, tuning=tuning, params=p, travel=args.travel, summary=_coupled_summary
        )
    elif coupled:
        from heli_mj.sim.setup import design_controllers

        design = design_controllers(controller=args.controller, tuning=tuning, params=p, travel=args.travel)["travel"]
        out["coupled"] = _coupled_summary(design)
    else:
        lm = linearize(params=p, travel=args.travel).model if args.model == "mujoco" else analytic_model(params=p)
        for axis in ("roll", "pitch"):
            d = design_axis(plant=lm.subsystem(axis).ss(), controller=args.controller, tuning=tuning.axis(axis))
            out[axis] = d.as_dict()
    meta = {
        "controller": args.controller,
        "tuning": tuning.name,
        "preset": args.preset,
        "model": args.model,
        "travel": args.travel,
        "rig": args.rig,
    }
    if args.export is not None:
        from heli_mj.export import export_compensator

        mat = args.export.lower().endswith(".mat")
        export_compensator(
            path=args.export,
            controller=args.controller,
            tuning=tuning,
            params=p,
            travel=args.travel,
            model=args.model,
            rate_hz=rate_hz,
        )
        # stderr under --json, so stdout stays one JSON document
        script = f" and {args.export[:-4]}.m (MATLAB/Octave: loads it, builds ss, runs a step)" if mat else ""
        chosen = "" if args.tuning else ", the rig's recommendation"
        print(
            f"wrote {args.export}{script} (discrete compensator at {rate_hz:g} Hz, tuning {tuning.name}{chosen})",
            file=sys.stderr if args.json else sys.stdout,
        )
    if args.json:
        print_json({**out, **meta})
        return 0
    if scheduled:
        print_scheduled(out, meta=meta, coupled=_print_coupled)
        return 0
    if coupled:
        _print_coupled(out["coupled"], meta=meta)
        return 0
    print(design_table(designs=out, meta=meta))
    return 0


def _coupled_summary(design: Any) -> dict[str, Any]:
    """Gains, poles, loop-at-a-time margins and the linear 30-deg travel step of a coupled design (JSON-ready)."""
    from controllers.analysis import travel_step

    gains, n = design.gains, design.plant.n
    margins = design.margins()
    step = travel_step(closed_loop=design.closed_loop)

    def finite(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    return {
        "states": list(design.plant.states),
        "K_x": gains.K[:, :n].tolist(),
        "K_i": gains.K[:, n:].tolist(),
        "L": None if gains.L is None else gains.L.tolist(),
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in design.poles],
        "margins": {
            ch: {"gain_margin_db": finite(m.gain_margin_db), "phase_margin_deg": finite(m.phase_margin_deg)}
            for ch, m in zip(("V_cyc", "V_coll"), margins, strict=True)
        },
        "step": {
            "travel_step_deg": math.degrees(step.step),
            "settling_time_s": finite(step.settling_time_s),
            "overshoot_pct": finite(step.overshoot_pct),
            "peak_roll_deg": math.degrees(step.peak_roll),
            "peak_V_cyc": step.peak_V_cyc,
            "peak_dV_coll": step.peak_dV_coll,
        },
    }


def _print_coupled(summary: dict[str, Any], *, meta: dict[str, Any]) -> None:
    """The coupled design as a person reads it."""
    print(
        f"{meta['controller']} (tuning {meta['tuning']}, preset {meta['preset']}, rig {meta['rig']}, {meta['travel']} "
        "travel, MuJoCo model)"
    )
    print(f"  gains u = -K_x x - K_i xi, x = ({', '.join(summary['states'])}), xi = (theta, psi) errors")
    for row, name in zip(summary["K_x"], ("V_cyc", "V_coll"), strict=True):
        print(f"    K_x[{name}] = " + ", ".join(f"{v:.4g}" for v in row))
    for row, name in zip(summary["K_i"], ("V_cyc", "V_coll"), strict=True):
        print(f"    K_i[{name}] = " + ", ".join(f"{v:.4g}" for v in row))
    slow = min(summary["closed_loop_poles"], key=lambda z: -z[0])
    print(f"  {len(summary['closed_loop_poles'])} closed-loop poles, slowest {slow[0]:.4g} {slow[1]:+.4g}j rad/s")
    for ch, m in summary["margins"].items():
        gm = "inf" if m["gain_margin_db"] is None else f"{m['gain_margin_db']:.1f} dB"
        pm = "inf" if m["phase_margin_deg"] is None else f"{m['phase_margin_deg']:.1f} deg"
        print(f"  loop broken at {ch} (the other closed): gain margin {gm}, phase margin {pm}")
    st = summary["step"]
    settle = "never" if st["settling_time_s"] is None else f"{st['settling_time_s']:.2f} s"
    print(
        f"  linear {st['travel_step_deg']:.0f}-deg travel step: settles (2 %) in {settle}, overshoot "
        f"{st['overshoot_pct']:.2f} %, peak roll {st['peak_roll_deg']:.2f} deg, |V_cyc| {st['peak_V_cyc']:.3f} V, "
        f"|dV_coll| {st['peak_dV_coll']:.4f} V"
    )
