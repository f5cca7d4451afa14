"""The ``heli-mj`` command line: a thin layer that parses arguments and calls pure functions.

Exit codes: 0 ran; 1 ran with ``--strict`` and a spec failed; 2 bad input (the
message on stderr names the bad value and what would be valid), or the output folder
is being written by another process (the message names it); 130 / 143 stopped by
SIGINT (Ctrl-C) / SIGTERM (one line on stderr, no temporary file left).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from collections.abc import Sequence
from typing import Any

from heli_mj import __version__
from heli_mj.errors import INPUT_ERRORS, InputError

__all__ = ["main"]


class CliError(InputError):
    """Bad input from the command line (exit code 2)."""


def _params(args: argparse.Namespace) -> Any:
    from heli_mj.plant.params import preset

    overrides = {}
    for flag, field in (("lp", "L_p"), ("mq", "M_q")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[field] = value
    rig_name = getattr(args, "rig", "report")
    if rig_name != "report":  # --rig: that rig's Params (the report's presets and --lp/--mq applied on top)
        from heli_mj.plant.params import PRESETS
        from heli_mj.plant.rig import load_rig

        return load_rig(rig_name).params().replace(**{**PRESETS[args.preset], **overrides})
    return preset(args.preset, **overrides)


def _any_rig(args: argparse.Namespace) -> Any:
    """The ``--rig`` when it is not the report's model (static thrust, or bodies of its own), else ``None``.

    ``info``, ``trim`` and ``linearize`` show such a rig in MuJoCo-native terms (the report's equations, which
    ``linearize`` compares with, do not describe it); every command designs for and flies any rig.
    """
    from heli_mj.plant.rig import DEFAULT_RIG, load_rig

    name = getattr(args, "rig", DEFAULT_RIG)
    if name == DEFAULT_RIG:
        return None
    p = _params(args)  # the rig's parameters with --preset, --lp and --mq applied
    if not (p.static or p.rig is not None):
        return None
    import dataclasses

    return dataclasses.replace(load_rig(name), damping_roll=p.L_p, damping_pitch=p.M_q)


def _cmd_any_rig(args: argparse.Namespace, rig: Any) -> int:
    """info / trim / linearize of any rig, in MuJoCo-native coordinates (heli_mj.plant.rig)."""
    import dataclasses

    import numpy as np

    from heli_mj.plant.model import build_model, check_travel
    from heli_mj.plant.rig import native_linearization, native_trim

    travel = check_travel(getattr(args, "travel", "free"))
    if args.command == "info":
        model = build_model(rig=rig, scene=False)
        out: dict[str, Any] = {
            "rig": rig.name,
            "description": rig.description,
            "source": rig.source,
            "thrust": rig.thrust.model,
            "values": {k: {"value": q.value, "unit": q.unit, "source": q.source} for k, q in rig.quantities.items()},
            "aggregates": rig.aggregates(),
            "damping_used": {"roll": rig.damping_roll, "pitch": rig.damping_pitch, "travel": rig.damping_travel},
            "model": {"nq": model.nq, "nv": model.nv, "na": model.na, "nu": model.nu},
        }
        if args.json:
            _print_json(out)
            return 0
        print(f"rig {rig.name}: {rig.description}\n  source: {rig.source}")
        for k, q in rig.quantities.items():
            value = np.degrees(q.value) if q.unit == "deg" else q.value
            print(f"  {k:<36} {np.array2string(np.asarray(value), precision=6)} {q.unit}  [{q.source}]")
        print("aggregates (rad, kg, m, kg m^2): " + ", ".join(f"{k}={v:.6g}" for k, v in out["aggregates"].items()))
        used = out["damping_used"]
        print(
            f"damping used (the file's, or --preset/--lp/--mq): roll {used['roll']:g}, pitch {used['pitch']:g} N m s/rad"
        )
        print(f"model nq={model.nq} nv={model.nv} na={model.na} nu={model.nu} (thrust {rig.thrust.model})")
        return 0
    pitch, roll = math.radians(getattr(args, "pitch_deg", 0.0)), math.radians(getattr(args, "roll_deg", 0.0))
    if args.command == "trim":
        trim, _ = native_trim(model=build_model(rig=rig, travel=travel, scene=False), pitch=pitch, roll=roll)
        t = {"rig": rig.name, "travel": travel, **dataclasses.asdict(trim)}
        if args.json:
            _print_json(t)
            return 0
        print(f"hover trim of rig {rig.name} at pitch {math.degrees(pitch):g} deg, roll {math.degrees(roll):g} deg")
        print(f"  V_front {trim.V_front: .6f} V\n  V_back  {trim.V_back: .6f} V")
        print(f"  residual |qacc| {trim.residual_qacc:.2e} rad/s^2   travel qacc {trim.travel_qacc:.4g} rad/s^2")
        return 0
    lin = native_linearization(rig=rig, travel=travel)
    if args.json:
        _print_json({"rig": rig.name, "states": lin.states, "inputs": lin.inputs, "A": lin.A, "B": lin.B})
        return 0
    print(f"linear model of rig {rig.name} at level hover (MuJoCo-native states; inputs V_front, V_back)")
    width = max(len(s) for s in lin.states)
    for i, s in enumerate(lin.states):
        row = " ".join(f"{v:10.4g}" for v in lin.A[i])
        print(f"  {s:<{width}}  A: {row}   B: {lin.B[i, 0]:10.4g} {lin.B[i, 1]:10.4g}")
    return 0


# Argument types: each checks its value when the command line is parsed, before any work, so a bad
# value exits 2 with argparse's "argument --flag: ..." message naming the flag and the value.


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _named_number(name: str, text: str) -> float:
    """``text`` as a finite float; the message names the value as the API does (``name=value``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{name}={text!r} is not a finite number")
    return value


def _positive(name: str, unit: str = "") -> Any:
    """A finite number > 0."""

    def parse(text: str) -> float:
        value = _named_number(name, text)
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name}={value!r} must be a positive number{unit}")
        return value

    return parse


def _nonnegative(name: str) -> Any:
    """A finite number >= 0."""

    def parse(text: str) -> float:
        value = _named_number(name, text)
        if value < 0:
            raise argparse.ArgumentTypeError(f"{name}={value!r} must be a non-negative number (>= 0)")
        return value

    return parse


def _seconds(name: str) -> Any:
    """A run length or period, s: > 0 and at most the longest run (time and memory scale with it)."""

    def parse(text: str) -> float:
        from heli_mj.sim.setup import MAX_DURATION

        value = _positive(name, " of seconds")(text)
        if value > MAX_DURATION:
            raise argparse.ArgumentTypeError(f"{name}={value!r} s is longer than the {MAX_DURATION:g} s a run may last")
        return value

    return parse


def _whole(name: str, lo: int, hi: int | None = None) -> Any:
    """An integer type in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is not a whole number") from None
        if value < lo or (hi is not None and value > hi):
            valid = f"between {lo} and {hi}" if hi is not None else f"at least {lo}"
            raise argparse.ArgumentTypeError(f"{name}={value!r} must be {valid}")
        return value

    return parse


def _damping(field: str) -> Any:
    """``--lp``/``--mq``: a damping inside the report's range (the CLI has no way past it)."""

    def parse(text: str) -> float:
        from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE

        lo, hi = {"L_p": L_P_RANGE, "M_q": M_Q_RANGE}[field]
        value = _finite(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{field}={text} N m s/rad is outside the report's range [{lo:g}, {hi:g}]")
        return value

    return parse


def _rerun_url(text: str) -> str:
    """``--connect``: a rerun viewer's gRPC URL, ``rerun+http://host:port/proxy`` (or rerun://, rerun+https://)."""
    from urllib.parse import urlsplit

    schemes = ("rerun", "rerun+http", "rerun+https")
    example = "e.g. rerun+http://127.0.0.1:9876/proxy"
    try:
        url = urlsplit(text)
        port = url.port
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a URL ({exc}); {example}") from None
    if url.scheme not in schemes:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a rerun URL; valid schemes: {', '.join(s + '://' for s in schemes)}; {example}"
        )
    if not url.hostname or port is None:
        raise argparse.ArgumentTypeError(f"{text!r} must name a host and a port; {example}")
    return text


def _path_text(text: str) -> str:
    """A file or folder path: not empty (an empty path would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not a path; give a file or folder name")
    return text


def _out_folder(text: str) -> Any:
    """``--out`` as a writable folder, created now (before any work) so a bad path fails first."""
    from pathlib import Path

    from heli_mj.files import ensure_folder

    if not text.strip():
        raise CliError(f"--out {text!r} is not a folder name; give a folder (it is created if missing)")
    try:
        return ensure_folder(Path(text))
    except ValueError as exc:
        raise CliError(f"--out: {exc}") from None


def _out_path(text: str) -> Any:
    """``--out`` checked as a folder name (not empty, not a file) without creating it yet."""
    from pathlib import Path

    if not text.strip():
        raise CliError(f"--out {text!r} is not a folder name; give a folder (it is created if missing)")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise CliError(f"--out: {text!r} is a file, not a folder; give a folder (it is created if missing)")
    return path


def _print_json(obj: Any) -> None:
    from heli_mj.sim.cases import json_default

    print(json.dumps(obj, indent=2, default=json_default))


# ----- info ------------------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> int:
    if (rig := _any_rig(args)) is not None:
        return _cmd_any_rig(args, rig)
    import mujoco

    from heli_mj.plant.model import build_model, model_path
    from heli_mj.plant.params import describe_fields

    p = _params(args)
    model = build_model(params=p)
    if args.json:
        _print_json(
            {
                "params": p.as_dict(),
                "derived": p.derived(),
                "model": {
                    "path": str(model_path()),
                    "nq": model.nq,
                    "nv": model.nv,
                    "na": model.na,
                    "nu": model.nu,
                    "timestep": model.opt.timestep,
                    "joints": [model.joint(i).name for i in range(model.njnt)],
                    "actuators": [model.actuator(i).name for i in range(model.nu)],
                    "sensors": [model.sensor(i).name for i in range(model.nsensor)],
                    "cameras": [model.camera(i).name for i in range(model.ncam)],
                },
            }
        )
        return 0
    print(f"heli-mj parameters (preset {args.preset})")
    values = p.as_dict()
    for row in describe_fields():
        v = values[row["name"]]
        if isinstance(v, str):
            shown = f"{v} ({row['range']})"
        else:
            shown = f"{math.degrees(v):.4g} deg" if row["unit"] == "rad" else f"{v:.6g} {row['unit']}"
        print(f"  {row['name']:<13} {shown:<22} {row['description']}  [{row['source']}]")
    print("derived")
    units = {
        "hover_thrust": "N",
        "omega_coll0": "rad/s",
        "V_coll0": "V",
        "K_v": "N s/rad",
        "rotor_speed_per_volt": "(rad/s)/V",
        "cyc_mix": "",
        "pitch_natural_frequency": "rad/s",
        "travel_coupling": "1/s^2",
    }
    for k, v in p.derived().items():
        print(f"  {k:<24} {v:.6g} {units[k]}")
    print(f"model {model_path()}")
    print(
        f"  nq={model.nq} nv={model.nv} na={model.na} nu={model.nu} timestep={model.opt.timestep:g} s "
        f"integrator={mujoco.mjtIntegrator(model.opt.integrator).name}"
    )
    return 0


# ----- trim --------------------------------------------------------------------------------------


def cmd_trim(args: argparse.Namespace) -> int:
    if (rig := _any_rig(args)) is not None:
        return _cmd_any_rig(args, rig)
    from heli_mj.plant.trim import hover_trim

    p = _params(args)
    t = hover_trim(pitch=math.radians(args.pitch_deg), roll=math.radians(args.roll_deg), params=p, travel=args.travel)
    out = {
        "V_cyc": t.V_cyc,
        "V_coll": t.V_coll,
        "V_front": t.V_front,
        "V_back": t.V_back,
        "omega_coll0": t.omega_coll,
        "pitch_deg": args.pitch_deg,
        "roll_deg": args.roll_deg,
        "residual_qacc": t.residual_qacc,
        "travel_qacc": t.travel_qacc,
        "travel": args.travel,
    }
    if args.json:
        _print_json(out)
        return 0
    print(f"hover trim at pitch {args.pitch_deg:g} deg, roll {args.roll_deg:g} deg ({args.travel} travel)")
    for k in ("V_cyc", "V_coll", "V_front", "V_back"):
        print(f"  {k:<8} {out[k]: .6f} V")
    print(
        f"  omega_coll {t.omega_coll:.4f} rad/s   residual |qacc| {t.residual_qacc:.2e} rad/s^2"
        f"   travel qacc {t.travel_qacc:.4g} rad/s^2"
    )
    return 0


# ----- linearize ---------------------------------------------------------------------------------


def cmd_linearize(args: argparse.Namespace) -> int:
    if (rig := _any_rig(args)) is not None:
        return _cmd_any_rig(args, rig)
    import numpy as np

    from heli_mj.linear.analysis import analyze_all
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize

    p = _params(args)
    lin = linearize(params=p, travel=args.travel)
    an = analytic_model(params=p)
    keep = [an.state_index(s) for s in lin.model.states]
    A_an, B_an = an.A[np.ix_(keep, keep)], an.B[keep]
    analysis = {k: v.as_dict() for k, v in analyze_all(model=lin.model).items()}
    if args.json:
        _print_json(
            {
                "states": list(lin.model.states),
                "inputs": list(lin.model.inputs),
                "A": lin.model.A,
                "B": lin.model.B,
                "A_analytic": A_an,
                "B_analytic": B_an,
                "dt": lin.dt,
                "A_discrete": lin.A_discrete,
                "B_discrete": lin.B_discrete,
                "native_states": list(lin.native_states),
                "native_inputs": list(lin.native_inputs),
                "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.model.eigenvalues()],
                "analysis": analysis,
                "travel": lin.travel,
                "params": {"L_p": p.L_p, "M_q": p.M_q},
            }
        )
        return 0
    from heli_mj.tables import linearization_table

    print(linearization_table(lin=lin, A_analytic=A_an, B_analytic=B_an, analysis=analysis))
    return 0


# ----- design ------------------------------------------------------------------------------------


def cmd_design(args: argparse.Namespace) -> int:
    from controllers.analysis import design_axis
    from controllers.tuning import load_tuning
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize
    from heli_mj.tables import design_table

    p = _params(args)
    if args.export is not None and not args.export.lower().endswith((".mat", ".json")):
        raise CliError(f"--export {args.export!r} must end in .mat or .json")
    if args.export is None and args.rate_hz is not None:
        raise CliError(f"--rate-hz {args.rate_hz:g} applies to --export only; add --export FILE.mat|FILE.json")
    rate_hz = args.rate_hz if args.rate_hz is not None else 1000.0
    tuning = load_tuning(args.tuning).require(controller=args.controller)
    coupled = args.controller.startswith("travel-")
    if coupled and args.model != "mujoco":
        raise CliError(f"--controller {args.controller} is designed on the MuJoCo linearisation only (--model mujoco)")
    out: dict[str, Any] = {}
    if coupled:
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
        print(
            f"wrote {args.export} (discrete compensator at {rate_hz:g} Hz)",
            file=sys.stderr if args.json else sys.stdout,
        )
    if args.json:
        _print_json({**out, **meta})
        return 0
    if coupled:
        _print_coupled(out["coupled"], meta=meta)
        return 0
    print(design_table(designs=out, meta=meta))
    return 0


def _coupled_summary(design: Any) -> dict[str, Any]:
    """Gains, poles, loop-at-a-time margins and the linear 30-deg travel step of a coupled design (JSON-ready)."""
    import math as _math

    from controllers.analysis import loop_margins
    from controllers.coupled import CoupledDofbDesign, travel_step

    servo = design.servo if isinstance(design, CoupledDofbDesign) else design
    margins = [loop_margins(loop=design.loop(channel)) for channel in (0, 1)]
    step = travel_step(closed_loop=design.closed_loop)

    def finite(x: float) -> float | None:
        return float(x) if _math.isfinite(x) else None

    return {
        "K_x": servo.K_x.tolist(),
        "K_i": servo.K_i.tolist(),
        "L": design.estimator.L.tolist() if isinstance(design, CoupledDofbDesign) else None,
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in design.poles],
        "margins": {
            ch: {"gain_margin_db": finite(m.gain_margin_db), "phase_margin_deg": finite(m.phase_margin_deg)}
            for ch, m in zip(("V_cyc", "V_coll"), margins, strict=True)
        },
        "step": {
            "travel_step_deg": _math.degrees(step.step),
            "settling_time_s": finite(step.settling_time_s),
            "overshoot_pct": finite(step.overshoot_pct),
            "peak_roll_deg": _math.degrees(step.peak_roll),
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
    print("  gains u = -K_x x - K_i xi, x = (phi, theta, psi, rates, omega_cyc, omega_coll), xi = (theta, psi) errors")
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


# ----- scenarios, simulate, run -------------------------------------------------------------------


def _controllers_epilog() -> str:
    """The controllers a scenario can fly (``controller = "..."``, ``simulate --controller``), one a line."""
    from heli_mj.sim.scenario import CONTROLLER_HELP

    lines = ["controllers a scenario flies (scenario 'controller = ...', 'heli-mj simulate --controller NAME'):"]
    lines += [f"  {name:<15} {text}" for name, text in CONTROLLER_HELP.items()]
    return "\n".join(lines)


def cmd_scenarios(args: argparse.Namespace) -> int:
    from heli_mj.sim.scenario import load_scenario, scenario_names

    rows = [load_scenario(n).as_dict() for n in scenario_names()]
    if args.json:
        _print_json(rows)
        return 0
    from heli_mj.tables import format_table

    print(
        format_table(
            header=["name", "group", "controller", "tuning", "rig", "duration", "description"],
            rows=[
                [
                    r["name"],
                    r["group"],
                    r["controller"],
                    r["tuning"],
                    r["travel"],
                    f"{r['duration_s']:g} s",
                    r["description"],
                ]
                for r in rows
            ],
            align="lllllrl",
        )
    )
    print()
    print(_controllers_epilog())
    return 0


def _sim_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kw: dict[str, Any] = {"params": _params(args)}
    for name in ("tuning", "duration", "control_period", "seed"):
        value = getattr(args, name, None)
        if value is not None:
            kw[name] = value
    if getattr(args, "quantize", False):
        kw["quantize"] = True
    if getattr(args, "noise_deg", None) is not None:
        kw["noise_deg"] = args.noise_deg
    return kw


def _check_run(*, scenario: str, travel: str | None, kwargs: dict[str, Any]) -> None:
    """Resolve a run's options (scenario, rig, tuning, duration, period, sensors) now, before any work."""
    from heli_mj.sim.setup import resolve_options, timestep_of

    options = {k: v for k, v in kwargs.items() if k != "params"}
    resolve_options(scenario=scenario, travel=travel, timestep=timestep_of(kwargs["params"]), **options)


def cmd_simulate(args: argparse.Namespace) -> int:
    import contextlib

    from heli_mj.files import output_set
    from heli_mj.sim.cases import fly, write_outputs
    from heli_mj.tables import metrics_table

    kwargs = _sim_kwargs(args)
    if args.controller is not None:
        kwargs["controller"] = args.controller
    _check_run(scenario=args.scenario, travel=args.travel, kwargs=kwargs)
    _check_media_args(args)
    out_dir = _out_folder(args.out) if args.out is not None else None
    with contextlib.ExitStack() as stack:  # --out: locked before flying; its three files moved in together
        outset = stack.enter_context(output_set(out_dir, command=_holder(args))) if out_dir is not None else None
        if outset is not None:
            _note_takeover(args, outset.lock)
        case = fly(scenario=args.scenario, travel=args.travel, **kwargs)
        written = []
        if outset is not None:
            write_outputs(case=case, out_dir=outset.staging)
            written = outset.commit()
        written += _write_media(args, case)  # --rrd / --video may point into --out: still locked
    if args.json:
        _print_json(case.metrics.as_dict())
    else:
        print(metrics_table(cases=[case]))
        if case.result.status != "ok":
            print(f"run stopped early: {case.result.status}")
        for path in written:
            print(f"wrote {path}")
    return 1 if (args.strict and not case.metrics.passed) else 0


def _check_media_args(args: argparse.Namespace) -> None:
    """Validate the recording and video options before any simulation (bad values: exit 2)."""
    from pathlib import Path

    from heli_mj.files import check_writable

    if getattr(args, "rrd", None):
        path = Path(args.rrd)
        if path.suffix != ".rrd":
            raise CliError(f"--rrd {args.rrd!r} must end in .rrd")
        check_writable(path)
    if getattr(args, "video", None) or getattr(args, "videos", True):
        from heli_mj.media.gl import check_backend, fallback_note
        from heli_mj.media.video import VIDEO_SUFFIXES, check_video
        from heli_mj.plant.model import build_model
        from heli_mj.sim.scenario import load_scenario, table2_names

        if getattr(args, "video", None):
            path = Path(args.video)
            if path.suffix.lower() not in VIDEO_SUFFIXES:
                raise CliError(f"--video {args.video!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
            check_writable(path)
        # The longest video asked for: --duration, else the scenario's (run: the longest Table 2 case).
        scenarios = [args.scenario] if getattr(args, "scenario", None) is not None else table2_names()
        duration = getattr(args, "duration", None)
        if duration is None:
            duration = max(load_scenario(name).duration for name in scenarios)
        video_options = {"fps": args.fps, "width": args.width, "height": args.height, "camera": args.camera}
        check_video(model=build_model(), quality=args.quality, duration_s=duration, **video_options)
        check_backend()  # MUJOCO_GL's value and a probe context: refused (exit 2) before any simulation
        if fallback_note():
            print(f"heli-mj {args.command}: note: {fallback_note()}", file=sys.stderr)


def _write_media(args: argparse.Namespace, case: Any, out_dir: Any = None) -> list[Any]:
    """Write the recording and the video asked for (``simulate``: --rrd/--video; ``run``: both per case)."""
    from pathlib import Path

    from heli_mj.plant.model import build_model

    written: list[Any] = []
    result = case.result
    rrd = Path(out_dir) / f"{case.stem}.rrd" if out_dir is not None and args.rrds else getattr(args, "rrd", None)
    video = Path(out_dir) / f"{case.stem}.mp4" if out_dir is not None and args.videos else getattr(args, "video", None)
    spawn, connect = getattr(args, "spawn", False), getattr(args, "connect", None)
    scene = None
    if rrd or spawn or connect or video:
        scene = build_model(params=result.info.params, travel=case.travel)
    if rrd or spawn or connect:
        from heli_mj.media.recording import record

        out = record(result=result, path=rrd, model=scene, spawn=spawn, connect=connect, specs=case.metrics.specs)
        if out is not None:
            written.append(out)
    if video:
        from heli_mj.media.video import render_video

        written.append(
            render_video(
                result=result,
                path=video,
                model=scene,
                fps=args.fps,
                width=args.width,
                height=args.height,
                camera=args.camera,
                overlay=not args.no_overlay,
                quality=args.quality,
            )
        )
    return written


def cmd_fly(args: argparse.Namespace) -> int:
    """``fly SCENARIO --live``: the closed loop in MuJoCo's viewer, in real time (:mod:`heli_mj.live`)."""
    from pathlib import Path

    from heli_mj.live import require_display

    if not args.live:
        raise CliError("fly needs --live (MuJoCo's viewer, in real time); to fly a scenario offline use 'simulate'")
    require_display()  # before any work: one line naming DISPLAY, exit 2
    from heli_mj.files import check_writable
    from heli_mj.live import fly_live, live_loop

    for flag, value, suffix in (("--rrd", args.rrd, ".rrd"), ("--screenshot", args.screenshot, ".png")):
        if value is not None:
            if Path(value).suffix != suffix:
                raise CliError(f"{flag} {value!r} must end in {suffix}")
            check_writable(Path(value))
    kwargs = {k: v for k, v in _sim_kwargs(args).items() if k != "duration"}
    loop = live_loop(scenario=args.scenario, travel=args.travel, controller=args.controller, **kwargs)
    summary = fly_live(
        loop=loop,
        duration=args.duration,
        rrd=args.rrd,
        spawn=args.spawn,
        connect=args.connect,
        screenshot=args.screenshot,
    )
    roll, pitch, travel = summary.final_deg
    print(
        f"flew {summary.sim_time_s:.2f} s in {summary.wall_time_s:.2f} s of wall time ({summary.frames} frames, "
        f"largest lag {summary.max_lag_s * 1e3:.0f} ms): roll {roll:.2f} deg, pitch {pitch:.2f} deg, "
        f"travel {travel:.2f} deg; {summary.status}"
    )
    for path in (summary.rrd, args.screenshot):
        if path is not None:
            print(f"wrote {path}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    import shutil
    import subprocess
    from pathlib import Path

    path = Path(args.file)
    if not path.is_file() or path.suffix != ".rrd":
        raise CliError(f"{args.file!r} is not an .rrd file")
    viewer = shutil.which("rerun")
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if viewer is None or not has_display or args.print_only:
        where = viewer or "the 'rerun' command (installed with rerun-sdk)"
        print(
            f"no display here: to inspect {path}, run on a machine with a screen:\n  rerun {path}\n"
            f"(the viewer is {where}; the web viewer: rerun --web-viewer {path})"
        )
        return 0
    return subprocess.call([viewer, str(path)])


def cmd_picture(args: argparse.Namespace) -> int:
    from pathlib import Path

    from heli_mj.media.picture import render_picture
    from heli_mj.plant.rig import load_rig

    target = Path(args.out)
    render_picture(
        path=target,
        params=None if args.rig == "report" else load_rig(args.rig).params(),
        camera=args.camera,
        width=args.width,
        height=args.height,
        pitch_deg=args.pitch_deg,
        roll_deg=args.roll_deg,
    )
    print(f"wrote {target}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    import time

    from heli_mj.files import output_set
    from heli_mj.sim.cases import fly, json_default, write_outputs
    from heli_mj.sim.scenario import table2_names, travel_names
    from heli_mj.tables import metrics_table, not_applicable

    names_ = table2_names()
    # Table 2 on each rig, then (free rig) the coupled design's travel cases.
    runs = [(name, rig) for rig in args.travel for name in names_]
    runs += [(name, "free") for name in travel_names() if "free" in args.travel]
    for name, rig in runs:  # every case's options and the media options checked before the folder exists
        _check_run(scenario=name, travel=rig, kwargs=_sim_kwargs(args))
    _check_media_args(args)
    out = _out_folder(args.out)
    cases: list[Any] = []
    total = len(runs)
    start = time.perf_counter()
    # One set: every file is staged in a hidden folder of `out` and moved into place with
    # summary.json at the end; an interrupted run leaves `out` as it was. Locked against a
    # second writer before any work.
    with output_set(out, command=_holder(args)) as outset:
        _note_takeover(args, outset.lock)
        videos = args.videos
        args.videos = False  # videos are rendered below, once every case has flown
        try:
            for name, rig in runs:
                k = len(cases) + 1
                print(f"[{k}/{total}] {name} ({rig} travel) ...", end="", flush=True)
                t0 = time.perf_counter()
                case = fly(scenario=name, travel=rig, **_sim_kwargs(args))
                write_outputs(case=case, out_dir=outset.staging)
                _write_media(args, case, out_dir=outset.staging)
                cases.append(case)
                verdict = "pass" if case.metrics.passed else (not_applicable(case) or "FAIL")
                print(f" {verdict} ({time.perf_counter() - t0:.1f} s)")
        finally:
            args.videos = videos
        filmed = _video_cases(args, cases) if videos else []
        if filmed:
            _render_videos(args, filmed, outset.staging)
        summary = {
            "rig": args.rig,
            "cases": [{"scenario": c.scenario.name, "travel": c.travel, **c.metrics.as_dict()} for c in cases],
            "passed": {rig: all(c.metrics.passed for c in cases if c.travel == rig) for rig in args.travel},
            "videos": [f"{c.stem}.mp4" for c in filmed],
            "wall_time_s": time.perf_counter() - start,
        }
        outset.commit(summary=summary, summary_name="summary.json", json_default=json_default)
    print()
    print(metrics_table(cases=cases))
    kinds = ["csv", "npz", "json"] + (["rrd"] if args.rrds else [])
    shown = "".join(f", {out / f'{c.stem}.mp4'}" for c in filmed) if len(filmed) < len(cases) else ""
    if filmed and not shown:
        kinds.append("mp4")
    print(
        f"\nwrote {out}/<scenario>-<travel>.{{{','.join(kinds)}}}{shown} and {out / 'summary.json'} "
        f"in {time.perf_counter() - start:.0f} s"
    )
    return 1 if (args.strict and not all(c.metrics.passed for c in cases)) else 0


#: The case ``heli-mj run`` films by default (``--all-videos``: every case): a pitch step with
#: roll held at 20 deg on the free rig, where the tilted thrust also swings the travel axis, so
#: all three joints move: the case that shows the most.
DEFAULT_VIDEO_CASE = ("pitch+15-roll20", "free")


def _video_cases(args: argparse.Namespace, cases: list[Any]) -> list[Any]:
    """The cases to film: all with ``--all-videos``, else :data:`DEFAULT_VIDEO_CASE` (on the rig flown)."""
    if getattr(args, "all_videos", False):
        return list(cases)
    name, rig = DEFAULT_VIDEO_CASE
    rig = rig if rig in args.travel else args.travel[0]
    chosen = [c for c in cases if c.scenario.name == name and c.travel == rig]
    return chosen or cases[:1]


def _holder(args: argparse.Namespace) -> str:
    """How the lock file of an output folder describes this command."""
    return getattr(args, "command_line", None) or f"heli-mj {args.command}"


def _note_takeover(args: argparse.Namespace, lock: Any) -> None:
    """Say so on stderr when a lock left by a process that died was taken over."""
    if lock.took_over:
        old = lock.took_over
        print(
            f"heli-mj {args.command}: note: took over the lock of {str(lock.folder)!r} left by pid {old.get('pid')} "
            f"({old.get('command', '?')!r}, started {old.get('started', '?')}), which is no longer running",
            file=sys.stderr,
        )


def _render_one(job: dict[str, Any]) -> str:
    """Render one case's video (here, or in a worker process: module-level, so it pickles)."""
    from heli_mj.media.video import render_video
    from heli_mj.plant.model import build_model

    result = job["result"]
    scene = build_model(params=result.info.params, travel=job["travel"])
    render_video(result=result, path=job["path"], model=scene, **job["options"])
    return str(job["path"])


def _render_in_worker(job: dict[str, Any]) -> str:
    """:func:`_render_one` in a render worker: SIGTERM unwinds it (no partial video left) and ends the worker."""
    from heli_mj.files import worker_job

    with worker_job():
        return _render_one(job)


def _render_videos(args: argparse.Namespace, cases: list[Any], out: Any) -> None:
    """Render the cases' videos: one here, several on all cores (one EGL context per worker process).

    The workers die with this process (``PR_SET_PDEATHSIG`` on Linux) and are stopped
    (SIGTERM, then SIGKILL) if the rendering is interrupted or fails; none is left behind.
    """
    import concurrent.futures
    import functools
    import multiprocessing

    from heli_mj.files import init_worker, signals_deferred, stop_processes

    options = {
        "fps": args.fps,
        "width": args.width,
        "height": args.height,
        "camera": args.camera,
        "overlay": not args.no_overlay,
        "quality": args.quality,
    }
    jobs = [{"result": c.result, "travel": c.travel, "path": out / f"{c.stem}.mp4", "options": options} for c in cases]
    workers = max(1, min(len(jobs), os.cpu_count() or 1))
    if workers == 1:
        for k, job in enumerate(jobs, start=1):
            print(f"rendering {job['path'].name} ({k}/{len(jobs)}) ...", flush=True)
            _render_one(job)
        return
    print(f"rendering {len(jobs)} videos on {workers} processes ...", flush=True)
    ctx = multiprocessing.get_context("spawn")
    before = set(multiprocessing.active_children())
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=functools.partial(init_worker, parent_pid=os.getpid())
    )
    try:
        with signals_deferred():  # the workers start with stop signals blocked until init_worker has run
            rendered = pool.map(_render_in_worker, jobs)
        for k, done in enumerate(rendered, start=1):
            print(f"  [{k}/{len(jobs)}] {done}", flush=True)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        stop_processes([p for p in multiprocessing.active_children() if p not in before])
        raise
    pool.shutdown()


# ----- sweep -------------------------------------------------------------------------------------


def cmd_sweep(args: argparse.Namespace) -> int:
    import sys as _sys

    from heli_mj.files import Interrupted
    from heli_mj.plant.rig import load_rig
    from heli_mj.sim.sweep import MAX_SWEEP_POINTS, parse_range, sweep

    grid = args.lp is not None or args.mq is not None
    if grid and args.samples is not None:
        raise CliError("give either a grid (--lp/--mq) or --samples, not both")
    if not grid and args.samples is None:
        raise CliError("give a grid (--lp A:B:N and/or --mq A:B:N) or --samples N")
    if args.samples is not None and not 1 <= args.samples <= MAX_SWEEP_POINTS:
        raise CliError(f"--samples {args.samples} must be between 1 and {MAX_SWEEP_POINTS}")
    if args.seed < 0:
        raise CliError(f"--seed {args.seed} must be a non-negative integer")
    if args.chunk_size < 1:
        raise CliError(f"--chunk-size {args.chunk_size} must be at least 1")
    lp = parse_range(text=args.lp, name="lp") if args.lp else None
    mq = parse_range(text=args.mq, name="mq") if args.mq else None
    # --out is created by the sweep itself once every argument has been checked (bad input leaves nothing).
    out = _out_path(args.out) if args.out is not None else None
    if args.resume and out is None:
        raise CliError("--resume needs --out DIR, the folder holding the partial sweep")
    state = {"done": 0, "total": 0}

    def progress(done: int, total: int) -> None:
        state.update(done=done, total=total)
        width = 30
        filled = int(width * done / total)
        print(f"\rsweep [{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="", file=_sys.stderr, flush=True)
        if done == total:
            print(file=_sys.stderr)

    try:
        # the sweep locks `out` (naming this command line) once its arguments are checked
        res = sweep(
            scenario=args.scenario,
            params=None if args.rig == "report" else load_rig(args.rig).params(),
            travel=args.travel,
            tuning=args.tuning,
            lp=lp,
            mq=mq,
            samples=args.samples,
            seed=args.seed,
            duration=args.duration,
            metric=args.metric,
            chunk_size=args.chunk_size,
            progress=progress,
            out=out,
            resume=args.resume,
            holder=_holder(args),
            scheduler=args.scheduler,
            scheduler_timeout=args.scheduler_timeout,
        )
    except Interrupted as exc:
        if state["total"] and state["done"] < state["total"]:
            print(file=_sys.stderr)  # end the progress line
        if out is not None:
            exc.note = f"kept {state['done']} of {state['total'] or '?'} samples in {out}/ (continue with --resume)"
        raise
    if args.json:
        _print_json(res.as_dict())
        return 0
    w = res.as_dict()["worst"]
    value = "never settled / stopped early" if w["value"] is None else f"{w['value']:.4g}"
    print(
        f"{res.scenario} ({res.travel} travel{'' if args.rig == 'report' else ', rig ' + args.rig}): "
        f"{res.n_samples} samples in {res.wall_time_s:.1f} s, "
        f"pass rate {res.pass_rate:.1%}"
    )
    print(f"worst {w['axis']} {w['metric']}: {value} at L_p={w['params']['L_p']:.4g}, M_q={w['params']['M_q']:.4g}")
    for path in res.files:
        print(f"wrote {path}")
    return 0


# ----- report ------------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:

    from heli_mj.files import folder_lock
    from heli_mj.report import build_report

    out = _out_folder(args.out)
    print(f"heli-mj report{' --quick' if args.quick else ''} -> {out}/")
    with folder_lock(out, command=_holder(args)) as lock:  # one writer per folder
        _note_takeover(args, lock)
        report = build_report(out=out, quick=args.quick, progress=print)
    print("\nclaims of the course report, checked\n")
    print(report.claims_table())
    print("\nrobustness of the Table 3 design (designed at nominal damping)\n")
    print(report.robustness_table())
    print(
        f"\nwrote {len(report.figures)} figures, {out / 'report.md'} and {out / 'report.json'} "
        f"in {report.timings['total']:.1f} s"
    )
    return 0


# ----- tune --------------------------------------------------------------------------------------


def cmd_identify(args: argparse.Namespace) -> int:
    from pathlib import Path

    from heli_mj.plant.identify import identify, read_run
    from heli_mj.plant.rig import dump_rig, rig_document, with_values

    fit = tuple(f.strip() for f in args.fit.split(",") if f.strip())
    run = read_run(args.run)
    result = identify(run=run, base=_params(args), fit=fit, travel=args.travel)
    out = Path(args.out) if args.out is not None else Path(args.run).with_name(Path(args.run).stem + "-fitted.toml")
    source = f"heli-mj identify {Path(args.run).name} (least squares; rms residual {result.residual_rms:.3g} rad)"
    doc = with_values(rig_document(args.rig), values=result.estimate, source=source)
    doc["rig"]["name"] = f"{doc['rig']['name']}-fitted"
    from heli_mj.files import atomic_path

    with atomic_path(out) as tmp:
        tmp.write_text(dump_rig(doc), encoding="utf-8")
    if args.json:
        _print_json({**_fit_json(result), "rig_file": str(out)})
        return 0
    for name, value in result.estimate.items():
        print(f"  {name:<12} {value:.6g} +- {result.ci95[name]:.2g} (95 %)")
    roll0, pitch0 = (math.degrees(a) for a in result.initial)
    print(f"  initial roll {roll0:.4f} deg, pitch {pitch0:.4f} deg (estimated with them)")
    print(f"rms residual {math.degrees(result.residual_rms):.4g} deg over {run.time.size} samples")
    print(f"fitted rig file {out}")
    return 0


def _fit_json(result: Any) -> dict[str, Any]:
    """An identification result as JSON-ready values (estimates, 95 % half-widths, residual in rad)."""
    return {
        "estimate": result.estimate,
        "ci95": result.ci95,
        "residual_rms": result.residual_rms,
        "evaluations": result.evaluations,
        "initial_deg": {"roll": math.degrees(result.initial[0]), "pitch": math.degrees(result.initial[1])},
    }


def cmd_tune(args: argparse.Namespace) -> int:
    from heli_mj.tune.command import run

    return run(args)


# ----- parser ------------------------------------------------------------------------------------


def _add_rig(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rig",
        type=_path_text,
        default="report",
        metavar="NAME|FILE",
        help="a shipped rig (report, quanser-standard) or a rig file (.toml); default report",
    )


def _add_params(p: argparse.ArgumentParser, *, damping: bool = False) -> None:
    p.add_argument(
        "--preset", choices=("nominal", "worst"), default="nominal", help="parameter preset (default nominal)"
    )
    _add_rig(p)
    if damping:
        p.add_argument(
            "--lp", type=_damping("L_p"), default=None, help="roll damping L_p, N m s/rad (report range 0.02..0.2)"
        )
        p.add_argument(
            "--mq", type=_damping("M_q"), default=None, help="pitch damping M_q, N m s/rad (report range 0.1..0.9)"
        )


def build_parser() -> argparse.ArgumentParser:
    from heli_mj.sim.scenario import CONTROLLER_HELP

    parser = argparse.ArgumentParser(prog="heli-mj", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"heli-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="parameters, derived values and a model summary")
    _add_params(p, damping=True)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("trim", help="hover trim voltages at a pitch and roll")
    p.add_argument("--pitch-deg", type=_finite, default=0.0)
    p.add_argument("--roll-deg", type=_finite, default=0.0)
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    _add_params(p, damping=True)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("linearize", help="linear model from mjd_transitionFD beside the report's")
    _add_params(p, damping=True)
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser(
        "design",
        help="design roll and pitch controllers on the linear model",
        epilog=_controllers_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--controller", choices=("lqr", "lqservo", "lqe", "dofb", "travel-lqservo", "travel-dofb"), default="dofb"
    )
    p.add_argument("--tuning", default="table3", help="a shipped tuning name or a TOML file (default table3)")
    p.add_argument(
        "--model",
        choices=("mujoco", "analytic"),
        default="mujoco",
        help="design on the MuJoCo linearisation (default) or the report's analytic model",
    )
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    _add_params(p)
    p.add_argument(
        "--export",
        type=_path_text,
        default=None,
        metavar="FILE",
        help="write the discrete compensator for the real rig to FILE.mat (MATLAB/Simulink) or FILE.json",
    )
    p.add_argument(
        "--rate-hz",
        type=_positive("rate_hz", " of samples per second"),
        default=None,
        help="the exported compensator's sample rate (with --export; default 1000 Hz)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("simulate", help="fly one scenario in closed loop on the MuJoCo rig")
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    p.add_argument(
        "--controller",
        choices=tuple(CONTROLLER_HELP),
        default=None,
        help="fly with this design instead of the scenario's (travel-*: the free rig's coupled designs)",
    )
    _add_sim_options(p)
    p.add_argument(
        "--out", type=_path_text, default=None, help="write <scenario>-<travel>.csv/.npz/.json into this folder"
    )
    p.add_argument("--strict", action="store_true", help="exit 1 if a spec fails")
    p.add_argument("--json", action="store_true")
    _add_media_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("fly", help="fly a scenario live in MuJoCo's viewer, in real time (keys step the references)")
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--live", action="store_true", help="open MuJoCo's interactive viewer (needs a display)")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    p.add_argument(
        "--controller", default=None, help="fly with another design, e.g. travel-dofb (default: the scenario's)"
    )
    _add_sim_options(p)
    p._option_string_actions["--duration"].help = "simulated seconds to fly (default: until the window is closed)"
    p.add_argument("--rrd", type=_path_text, default=None, help="also stream the flight to a rerun recording (.rrd)")
    p.add_argument("--spawn", action="store_true", help="also stream the flight to a new rerun viewer")
    p.add_argument("--connect", type=_rerun_url, default=None, metavar="URL", help="also stream to a running viewer")
    p.add_argument("--screenshot", type=_path_text, default=None, help="save the viewer's last frame (.png)")
    p.set_defaults(func=cmd_fly)

    p = sub.add_parser("run", help="every Table 2 case on both rigs, with files under ./out/")
    p.add_argument("--out", type=_path_text, default="out", help="output folder (default ./out)")
    p.add_argument("--travel", nargs="+", choices=("free", "locked"), default=["locked", "free"])
    _add_sim_options(p)
    p.add_argument("--strict", action="store_true", help="exit 1 if any spec fails")
    _add_run_media_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="fly a scenario over a grid or random samples of the damping ranges")
    p.add_argument("scenario")
    _add_rig(p)
    p.add_argument("--travel", choices=("free", "locked"), default=None)
    p.add_argument("--tuning", default=None)
    # --lp/--mq (parse_range) and --samples are checked by cmd_sweep, first thing, before any work.
    p.add_argument("--lp", default=None, metavar="A:B:N", help="grid over L_p (report range 0.02:0.2)")
    p.add_argument("--mq", default=None, metavar="A:B:N", help="grid over M_q (report range 0.1:0.9)")
    p.add_argument("--samples", type=int, default=None, help="random samples over both ranges instead of a grid")
    p.add_argument("--seed", type=_whole("seed", 0), default=0, help="sampling and noise seed (default 0)")
    p.add_argument("--duration", type=_seconds("duration"), default=None, help="seconds (default: the scenario's)")
    p.add_argument("--metric", default="settling_time_s", help="ranking metric of the commanded axis")
    p.add_argument(
        "--chunk-size",
        type=_whole("chunk_size", 1),
        default=64,
        help="samples per batch (default 64; memory scales with it)",
    )
    p.add_argument(
        "--out",
        type=_path_text,
        default=None,
        help="keep the sweep here as it runs (CSV, sample journal, summary JSON; Parquet and heat map at the end)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the partial sweep in --out (same scenario, rig, tuning, duration, points and seed)",
    )
    p.add_argument(
        "--scheduler",
        type=_path_text,
        default=None,
        metavar="ADDRESS",
        help="fly the chunks on the Dask distributed cluster of this scheduler (tcp://HOST:8786; "
        "needs the distributed extra here and heli-mj on every worker)",
    )
    p.add_argument(
        "--scheduler-timeout",
        type=_positive("scheduler_timeout", " of seconds"),
        default=10.0,
        metavar="SECONDS",
        help="how long to wait for the scheduler and a first worker (default 10 s)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("view", help="open a recording in the rerun viewer (or say how, without a display)")
    p.add_argument("file", help="an .rrd file")
    p.add_argument("--print-only", action="store_true", help="only print how to open it")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("picture", help="render the model README's picture (a still of the rig, PNG)")
    p.add_argument(
        "--out",
        type=_path_text,
        default="quanser_3dof.png",
        help="PNG path (default ./quanser_3dof.png; the model README's is models/quanser_3dof/quanser_3dof.png)",
    )
    p.add_argument("--camera", default="overview")
    p.add_argument("--width", type=_whole("width", 1), default=960)
    p.add_argument("--height", type=_whole("height", 1), default=540)
    p.add_argument("--pitch-deg", type=_finite, default=10.0)
    p.add_argument("--roll-deg", type=_finite, default=15.0)
    _add_rig(p)
    p.set_defaults(func=cmd_picture)

    p = sub.add_parser("report", help="the course report's figures, tables and claims, recomputed (PNG + report.md)")
    p.add_argument("--out", type=_path_text, default="report", help="output folder (default ./report)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer MuJoCo runs and a 5-point robustness study on two cases (well under a minute)",
    )
    p.set_defaults(func=cmd_report)

    from heli_mj.tune.command import add_arguments as add_tune_arguments  # light: no MuJoCo

    p = sub.add_parser("tune", help="search tuning weights that pass every spec over the damping box (or --validate)")
    add_tune_arguments(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("identify", help="fit rig parameters to a recorded run (CSV) and write the fitted rig file")
    p.add_argument("run", type=_path_text, help="a run CSV (time_s, roll_meas_deg, pitch_meas_deg, V_front, V_back)")
    p.add_argument("--fit", required=True, help="comma-separated Params fields to fit, e.g. L_p,M_q")
    p.add_argument("--out", type=_path_text, default=None, help="fitted rig file (default RUN-fitted.toml)")
    p.add_argument(
        "--travel", choices=("free", "locked"), default="free", help="the rig the run was recorded on (default free)"
    )
    _add_params(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_identify)
    for command in (parser, *sub.choices.values()):
        # argparse (before Python 3.13) reads "-1e-5", "-inf" as an option, so "--mq -1e-5" failed with
        # "expected one argument" instead of naming the value; take every negative number as a value.
        command._negative_number_matcher = _NEGATIVE_NUMBER
    return parser


#: A value starting with a negative number as typed: -5, -0.5, -.5, -1e-5, -1.5E+3, -inf, -nan, and a
#: sweep axis -0.1:0.2:5 (no command option looks like one).
_NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)(:\S*)?$", re.IGNORECASE)


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tuning", default=None, help="a shipped tuning name or a TOML file (default: the scenario's)")
    p.add_argument("--duration", type=_seconds("duration"), default=None, help="seconds (default: the scenario's)")
    p.add_argument(
        "--control-period", type=_seconds("control_period"), default=None, help="controller period, s (default 0.001)"
    )
    p.add_argument("--quantize", action="store_true", help="quantise the sensors to the encoders' resolution")
    p.add_argument(
        "--noise-deg",
        type=_nonnegative("noise_deg"),
        default=None,
        help="Gaussian sensor noise, standard deviation, deg",
    )
    p.add_argument("--seed", type=_whole("seed", 0), default=None, help="noise seed")
    _add_params(p, damping=True)


def _add_video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--fps",
        type=_positive("fps", " of frames per second"),
        default=30.0,
        help="video frames per second, 1 to 240 (default 30)",
    )
    p.add_argument("--width", type=_whole("width", 1), default=640, help="video width, px (default 640)")
    p.add_argument("--height", type=_whole("height", 1), default=480, help="video height, px (default 480)")
    p.add_argument("--camera", default="tracking", help="camera: tracking (default, follows travel) or overview")
    p.add_argument(
        "--quality",
        choices=("fast", "high"),
        default="fast",
        help="fast: no shadows, reflections or anti-aliasing (default); high: all three, 10-20x slower per frame",
    )
    p.add_argument("--no-overlay", action="store_true", help="no time and angle text on the video")


def _add_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``simulate``."""
    p.add_argument("--rrd", type=_path_text, default=None, help="write a rerun recording (.rrd) of the run")
    p.add_argument("--spawn", action="store_true", help="stream the recording to a new rerun viewer")
    p.add_argument(
        "--connect",
        type=_rerun_url,
        default=None,
        metavar="URL",
        help="stream the recording to a running rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy)",
    )
    p.add_argument("--video", type=_path_text, default=None, help="render the run offscreen to a video (.mp4)")
    _add_video_options(p)
    p.set_defaults(videos=False, rrds=False)


def _add_run_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``run`` (both on by default)."""
    p.add_argument("--no-rrd", dest="rrds", action="store_false", help="skip the .rrd recordings")
    p.add_argument("--no-video", dest="videos", action="store_false", help="skip the .mp4 video(s)")
    p.add_argument(
        "--all-videos",
        action="store_true",
        help="a video of every case (default: only pitch+15-roll20 on the free rig)",
    )
    _add_video_options(p)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``heli-mj`` console script."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    # The matrices here are at most 8 x 8: a multi-threaded BLAS only adds overhead (and fights
    # mujoco.batch's threads). Takes effect when numpy is first imported, i.e. below.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import shlex

    from heli_mj.media.gl import prepare_environment

    prepare_environment()  # before anything imports mujoco: an unknown MUJOCO_GL would make that raise

    from heli_mj.files import Interrupted, raise_on_signals

    # SIGINT and SIGTERM raise Interrupted: every with-block unwinds (temporary files, staged
    # output sets, locks, render workers) and the command ends with one line, exit 128 + signal.
    name = "heli-mj"
    try:
        with raise_on_signals():
            parser = build_parser()
            try:
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help / --version (0) or a usage error (2, argparse printed why)
                return exc.code if isinstance(exc.code, int) else int(exc.code is not None and 2)
            name = f"heli-mj {args.command}"
            args.command_line = shlex.join(["heli-mj", *(sys.argv[1:] if argv is None else argv)])
            try:
                return int(args.func(args))
            except INPUT_ERRORS as exc:  # bad input only: any other exception is a bug and surfaces as one
                print(f"heli-mj {args.command}: error: {exc}", file=sys.stderr)
                return 2
    except Interrupted as exc:
        print(f"{name}: interrupted ({exc.signame}){'; ' + exc.note if exc.note else ''}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:  # before the handlers were in place
        print(f"{name}: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`heli-mj info | head`): stop quietly, as a shell tool does
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so the interpreter's final flush cannot raise again
        return 141


if __name__ == "__main__":
    sys.exit(main())
