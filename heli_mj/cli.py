"""The ``heli-mj`` command line: a thin layer that parses arguments and calls pure functions.

Exit codes: 0 ran; 1 ran with ``--strict`` and a spec failed; 2 bad input (the
message on stderr names the bad value and what would be valid).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from typing import Any

from heli_mj import __version__

__all__ = ["main"]


class CliError(Exception):
    """Bad input from the command line (exit code 2)."""


def _params(args: argparse.Namespace) -> Any:
    from heli_mj.params import preset

    overrides = {}
    for flag, field in (("lp", "L_p"), ("mq", "M_q")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[field] = value
    return preset(args.preset, **overrides)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, default=_json_default))


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer):
        return obj.item()
    if isinstance(obj, np.bool_):
        return bool(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# ----- info ------------------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> int:
    import mujoco

    from heli_mj.model import build_model, model_path
    from heli_mj.params import describe_fields

    p = _params(args)
    model = build_model(params=p)
    if args.json:
        _print_json(
            {
                "params": p.as_dict(),
                "derived": p.derived(),
                "model": {
                    "path": str(model_path()),
                    "nq": model.nq, "nv": model.nv, "na": model.na, "nu": model.nu,
                    "timestep": model.opt.timestep,
                    "joints": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)],
                    "actuators": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)],
                    "sensors": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(model.nsensor)],
                    "cameras": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)],
                },
            }
        )
        return 0
    print(f"heli-mj parameters (preset {args.preset})")
    values = p.as_dict()
    for row in describe_fields():
        v = values[row["name"]]
        shown = f"{math.degrees(v):.4g} deg" if row["unit"] == "rad" else f"{v:.6g} {row['unit']}"
        print(f"  {row['name']:<13} {shown:<22} {row['description']}  [{row['source']}]")
    print("derived")
    units = {"omega_coll0": "rad/s", "V_coll0": "V", "K_v": "N s/rad", "rotor_speed_per_volt": "(rad/s)/V",
             "cyc_mix": "", "pitch_natural_frequency": "rad/s", "travel_coupling": "1/s^2"}
    for k, v in p.derived().items():
        print(f"  {k:<24} {v:.6g} {units[k]}")
    print(f"model {model_path()}")
    print(f"  nq={model.nq} nv={model.nv} na={model.na} nu={model.nu} timestep={model.opt.timestep:g} s "
          f"integrator={mujoco.mjtIntegrator(model.opt.integrator).name}")
    return 0


# ----- trim --------------------------------------------------------------------------------------


def cmd_trim(args: argparse.Namespace) -> int:
    from heli_mj.trim import hover_trim

    p = _params(args)
    t = hover_trim(pitch=math.radians(args.pitch_deg), roll=math.radians(args.roll_deg), params=p, travel=args.travel)
    out = {
        "V_cyc": t.V_cyc, "V_coll": t.V_coll, "V_front": t.V_front, "V_back": t.V_back,
        "omega_coll0": t.omega_coll0, "pitch_deg": args.pitch_deg, "roll_deg": args.roll_deg,
        "residual_qacc": t.residual_qacc, "travel_qacc": t.travel_qacc, "travel": args.travel,
    }
    if args.json:
        _print_json(out)
        return 0
    print(f"hover trim at pitch {args.pitch_deg:g} deg, roll {args.roll_deg:g} deg ({args.travel} travel)")
    for k in ("V_cyc", "V_coll", "V_front", "V_back"):
        print(f"  {k:<8} {out[k]: .6f} V")
    print(f"  omega_coll {t.omega_coll0:.4f} rad/s   residual |qacc| {t.residual_qacc:.2e} rad/s^2"
          f"   travel qacc {t.travel_qacc:.4g} rad/s^2")
    return 0


# ----- linearize ---------------------------------------------------------------------------------


def cmd_linearize(args: argparse.Namespace) -> int:
    import numpy as np

    from heli_mj.analysis import analyze_all
    from heli_mj.analytic import analytic_model
    from heli_mj.linearize import linearize

    p = _params(args)
    lin = linearize(params=p, travel=args.travel)
    an = analytic_model(params=p)
    keep = [an.state_index(s) for s in lin.model.states]
    A_an, B_an = an.A[np.ix_(keep, keep)], an.B[keep]
    analysis = {k: v.as_dict() for k, v in analyze_all(lin.model).items()}
    if args.json:
        _print_json(
            {
                "states": list(lin.model.states), "inputs": list(lin.model.inputs),
                "A": lin.model.A, "B": lin.model.B, "A_analytic": A_an, "B_analytic": B_an,
                "dt": lin.dt, "A_discrete": lin.A_discrete, "B_discrete": lin.B_discrete,
                "native_states": list(lin.native_states), "native_inputs": list(lin.native_inputs),
                "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.model.eigenvalues()],
                "analysis": analysis, "travel": lin.travel, "params": {"L_p": p.L_p, "M_q": p.M_q},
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
    from heli_mj.analytic import analytic_model
    from heli_mj.linearize import linearize
    from heli_mj.tables import design_table

    p = _params(args)
    tuning = load_tuning(args.tuning)
    lm = linearize(params=p, travel=args.travel).model if args.model == "mujoco" else analytic_model(params=p)
    out = {}
    for axis in ("roll", "pitch"):
        d = design_axis(plant=lm.subsystem(axis).ss(), controller=args.controller, tuning=tuning.axis(axis))
        out[axis] = d.as_dict()
    meta = {"controller": args.controller, "tuning": tuning.name, "preset": args.preset, "model": args.model,
            "travel": args.travel}
    if args.json:
        _print_json({**out, **meta})
        return 0
    print(design_table(designs=out, meta=meta))
    return 0


# ----- scenarios, simulate, run -------------------------------------------------------------------


def cmd_scenarios(args: argparse.Namespace) -> int:
    from heli_mj.scenario import load_scenario, scenario_names

    rows = [load_scenario(n).as_dict() for n in scenario_names()]
    if args.json:
        _print_json(rows)
        return 0
    from heli_mj.tables import format_table

    print(format_table(
        header=["name", "group", "controller", "tuning", "rig", "duration", "description"],
        rows=[[r["name"], r["group"], r["controller"], r["tuning"], r["travel"], f"{r['duration_s']:g} s",
               r["description"]] for r in rows],
        align="lllllrl",
    ))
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


def cmd_simulate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from heli_mj.runner import fly, write_outputs
    from heli_mj.tables import metrics_table

    _check_media_args(args)
    case = fly(scenario=args.scenario, travel=args.travel, **_sim_kwargs(args))
    written = []
    if args.out is not None:
        written = write_outputs(case=case, out_dir=Path(args.out))
    written += _write_media(args, case)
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
    """Hook for the recording and video options (validated before any simulation)."""


def _write_media(args: argparse.Namespace, case: Any, out_dir: Any = None) -> list[Any]:
    """Hook for the recording and video options."""
    return []


def cmd_run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from heli_mj.runner import fly, write_json, write_outputs
    from heli_mj.scenario import table2_names
    from heli_mj.tables import metrics_table

    out = Path(args.out)
    cases = []
    names_ = table2_names()
    total = len(names_) * len(args.travel)
    start = time.perf_counter()
    for rig in args.travel:
        for name in names_:
            k = len(cases) + 1
            print(f"[{k}/{total}] {name} ({rig} travel) ...", end="", flush=True)
            t0 = time.perf_counter()
            case = fly(scenario=name, travel=rig, **_sim_kwargs(args))
            write_outputs(case=case, out_dir=out)
            _write_media(args, case, out_dir=out)
            cases.append(case)
            verdict = "pass" if case.metrics.passed else "FAIL"
            print(f" {verdict} ({time.perf_counter() - t0:.1f} s)")
    summary = {
        "cases": [{"scenario": c.scenario.name, "travel": c.travel, **c.metrics.as_dict()} for c in cases],
        "passed": {rig: all(c.metrics.passed for c in cases if c.travel == rig) for rig in args.travel},
        "wall_time_s": time.perf_counter() - start,
    }
    write_json(obj=summary, path=out / "summary.json")
    print()
    print(metrics_table(cases=cases))
    print(f"\nwrote {out}/<scenario>-<travel>.{{csv,npz,json}} and {out / 'summary.json'}")
    return 1 if (args.strict and not all(c.metrics.passed for c in cases)) else 0


# ----- readme ------------------------------------------------------------------------------------


def cmd_readme(args: argparse.Namespace) -> int:
    from pathlib import Path

    from heli_mj.readme import update_readme

    path = Path(args.file)
    if not path.is_file():
        raise CliError(f"--file {args.file!r} does not exist; pass the project's README.md")
    done = update_readme(path=path, names=args.block or None)
    print(f"updated {', '.join(done)} in {path}")
    return 0


# ----- parser ------------------------------------------------------------------------------------


def _add_params(p: argparse.ArgumentParser, *, damping: bool = False) -> None:
    p.add_argument("--preset", choices=("nominal", "worst"), default="nominal", help="parameter preset (default nominal)")
    if damping:
        p.add_argument("--lp", type=_finite, default=None, help="roll damping L_p, N m s/rad (report range 0.02..0.2)")
        p.add_argument("--mq", type=_finite, default=None, help="pitch damping M_q, N m s/rad (report range 0.1..0.9)")


def build_parser() -> argparse.ArgumentParser:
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

    p = sub.add_parser("design", help="design roll and pitch controllers on the linear model")
    p.add_argument("--controller", choices=("lqr", "lqservo", "lqe", "dofb"), default="dofb")
    p.add_argument("--tuning", default="table3", help="a shipped tuning name or a TOML file (default table3)")
    p.add_argument("--model", choices=("mujoco", "analytic"), default="mujoco",
                   help="design on the MuJoCo linearisation (default) or the report's analytic model")
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    _add_params(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("simulate", help="fly one scenario in closed loop on the MuJoCo rig")
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    _add_sim_options(p)
    p.add_argument("--out", default=None, help="write <scenario>-<travel>.csv/.npz/.json into this folder")
    p.add_argument("--strict", action="store_true", help="exit 1 if a spec fails")
    p.add_argument("--json", action="store_true")
    _add_media_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("run", help="every Table 2 case on both rigs, with files under ./out/")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--travel", nargs="+", choices=("free", "locked"), default=["locked", "free"])
    _add_sim_options(p)
    p.add_argument("--strict", action="store_true", help="exit 1 if any spec fails")
    _add_run_media_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("readme", help="regenerate the README's measured blocks from the code")
    p.add_argument("--file", default="README.md")
    p.add_argument("--block", action="append", default=None, help="only this block (repeatable)")
    p.set_defaults(func=cmd_readme)
    return parser


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tuning", default=None, help="a shipped tuning name or a TOML file (default: the scenario's)")
    p.add_argument("--duration", type=_finite, default=None, help="seconds (default: the scenario's)")
    p.add_argument("--control-period", type=_finite, default=None, help="controller period, s (default 0.001)")
    p.add_argument("--quantize", action="store_true", help="quantise the sensors to the encoders' resolution")
    p.add_argument("--noise-deg", type=_finite, default=None, help="Gaussian sensor noise, standard deviation, deg")
    p.add_argument("--seed", type=int, default=None, help="noise seed")
    _add_params(p, damping=True)


def _add_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``simulate`` (added by the recording issue)."""


def _add_run_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``run``."""


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``heli-mj`` console script."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ValueError, KeyError, FileNotFoundError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"heli-mj {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
