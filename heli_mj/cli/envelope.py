"""``envelope``: travel steps at every pitch, on the nominal plant and the damping box's corners, judged.

Its options live beside it (:func:`add_arguments`, as ``tune``'s do); the flying and judging is
:mod:`heli_mj.envelope.grid`, the files :mod:`heli_mj.envelope.output`.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from heli_mj.cli.common import CliError, add_rig, holder, note_takeover, out_path, params_of, print_json
from heli_mj.progress import task as progress_task

__all__ = ["add_arguments", "cmd_envelope"]


def _numbers(text: str) -> tuple[float, ...]:
    """A comma-separated list of finite numbers (deg)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of numbers, deg") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of finite numbers, deg")
    return values


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``envelope`` subcommand's options."""
    from heli_mj.envelope.grid import PITCHES_DEG, PLAN_FROM_DEG, TRAVELS_DEG  # light: constants only

    p.add_argument(
        "--controller",
        default="travel-dofb",
        help="the design flown: a controller that follows travel (default travel-dofb; see 'heli-mj scenarios')",
    )
    p.add_argument("--tuning", default="table3", help="a shipped tuning name or a TOML file (default table3)")
    add_rig(p, help="the nominal plant (the corners vary its L_p, M_q); default report")
    p.add_argument("--quantize", action="store_true", help="quantise the encoders (output-feedback designs)")
    p.add_argument("--noise-deg", type=float, default=0.0, help="Gaussian encoder noise, standard deviation, deg")
    p.add_argument(
        "--pitches",
        type=_numbers,
        default=PITCHES_DEG,
        metavar="P1,P2,...",
        help=f"the pitches, deg (default {','.join(f'{v:g}' for v in PITCHES_DEG)})",
    )
    p.add_argument(
        "--travels",
        type=_numbers,
        default=TRAVELS_DEG,
        metavar="T1,T2,...",
        help=f"the travel steps, deg (default {','.join(f'{v:g}' for v in TRAVELS_DEG)})",
    )
    p.add_argument(
        "--plan-from-deg",
        type=float,
        default=PLAN_FROM_DEG,
        help=f"plan travel steps at least this large (plan = 'min-time'), deg (default {PLAN_FROM_DEG:g})",
    )
    p.add_argument("--out", default="envelope", help="output folder (default ./envelope)")
    p.add_argument("--json", action="store_true", help="print the cases as JSON instead of the table")


def cmd_envelope(args: argparse.Namespace) -> int:
    """``envelope``: fly the grid, print the table, write ``envelope.{md,csv,json,png}`` and ``summary.json``."""
    from heli_mj.envelope.grid import envelope_cases, fly_envelope  # deferred (start-up): the simulator
    from heli_mj.envelope.output import markdown_table, write_csv, write_figure, write_json
    from heli_mj.files import output_set
    from heli_mj.sim.setup import prepare_runs, resolve_options, timestep_of

    if not (math.isfinite(args.noise_deg) and args.noise_deg >= 0):
        raise CliError(f"--noise-deg {args.noise_deg!r} must be a non-negative number, deg")
    if not (math.isfinite(args.plan_from_deg) and args.plan_from_deg > 0):
        raise CliError(f"--plan-from-deg {args.plan_from_deg!r} must be a positive number, deg")
    if 0.0 in args.travels:
        raise CliError("--travels: 0 is not a travel step; valid: non-zero steps, deg")
    params = params_of(argparse.Namespace(rig=args.rig, preset="nominal"))
    out = out_path(args.out)
    cases = envelope_cases(
        controller=args.controller,
        tuning=args.tuning,
        pitches_deg=args.pitches,
        travels_deg=args.travels,
        quantize=args.quantize,
        noise_deg=args.noise_deg,
        plan_from_deg=args.plan_from_deg,
    )
    options = [resolve_options(scenario=sc, timestep=timestep_of(params)) for sc in cases]  # checked, none flown
    planned = [o for o in options if any(s.plan for s in o.scenario.steps)]
    if planned:  # a design that cannot fly a plan is refused now (its first plan is made, and kept, here)
        prepare_runs(opts=planned[0], params=[params], design_params=params, seeds=[0])
    start = time.perf_counter()

    with progress_task(f"envelope of {args.controller}", total=len(cases), unit="cases") as bar:

        def progress(done: int, total: int, case: object) -> None:
            bar.update(completed=done, total=total)

        results = fly_envelope(cases=cases, tuning=args.tuning, params=params, progress=progress)
    wall = time.perf_counter() - start
    sensors = f", quantised, noise {args.noise_deg:g}°" if args.quantize or args.noise_deg > 0 else ""
    title = f"Envelope of {args.controller} (tuning {args.tuning}, rig {args.rig}{sensors})"
    meta = {
        "controller": args.controller,
        "tuning": args.tuning,
        "rig": args.rig,
        "quantize": args.quantize,
        "noise_deg": args.noise_deg,
        "plan_from_deg": args.plan_from_deg,
        "wall_time_s": wall,
    }
    table = markdown_table(cases=results, title=title)
    with output_set(out, command=holder(args)) as outset:
        note_takeover(args, outset.lock)
        (outset.staging / "envelope.md").write_text(table + "\n")
        write_csv(cases=results, path=outset.staging / "envelope.csv")
        write_json(cases=results, meta=meta, path=outset.staging / "envelope.json")
        write_figure(cases=results, title=title, path=outset.staging / "envelope.png")
        files = outset.commit(summary={**meta, "passed": sum(c.passed for c in results), "cases": len(results)})
    if args.json:
        print_json({**meta, "cases": [c.as_dict() for c in results]})
    else:
        print(table)
        print(f"\n{len(results)} cases in {wall:.0f} s; wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    return 0
