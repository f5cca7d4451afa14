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
from collections.abc import Callable, Sequence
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

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


#: Later command groups register themselves here (keeps this module a thin parser).
_EXTRA_COMMANDS: list[Callable[[Any], None]] = []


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
