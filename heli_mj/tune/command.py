"""``heli-mj tune``: its options and what it runs (``heli_mj.cli`` only wires it in).

``heli-mj tune`` searches (:func:`heli_mj.tune.search.search`) and writes into ``--out``:

=====================  ==============================================================================
file                   what
=====================  ==============================================================================
``log.jsonl``          every evaluation (header line first); ``--resume`` continues from it
``<name>.toml``        the winning tuning, the command and seed that made it in its comments
``scores.json``        baseline's and winner's scores, search facts, the map grid's pass counts
``heatmap.png``        before/after: Table 2 cases passed at each point of an ``n x n`` grid of the box
=====================  ==============================================================================

``heli-mj tune --validate NAME`` flies a tuning on the ``--grid`` grid and on ``--points``
random points the search never saw (seed ``--validation-seed``), prints the pass rates and,
with ``--out``, writes ``validate-<name>.json`` and ``validate-<name>.png``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from heli_mj.errors import InputError
from heli_mj.files import Interrupted, ensure_folder, folder_lock, folder_path
from heli_mj.progress import echo
from heli_mj.tune.defaults import (
    BUDGET,
    LINEAR_GRID,
    MAX_SPAN,
    POPSIZE,
    SAMPLE_POINTS,
    SAMPLE_SEED,
    SEED,
    SPAN,
    VALIDATION_GRID,
    VALIDATION_POINTS,
    VALIDATION_SEED,
)

if TYPE_CHECKING:
    from controllers.tuning import Tuning
    from heli_mj.tune.score import Plan  # deferred (start-up): the parser imports this module

__all__ = ["add_arguments", "run"]


def _range(name: str, text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"--{name} {text!r} is not valid; valid: LOW:HIGH, two numbers (N m s/rad)") from None
    return lo, hi


def _count(name: str, value: int, lo: int) -> int:
    if value < lo:
        raise InputError(f"--{name} {value} is not valid; valid: an integer >= {lo}")
    return value


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``tune`` subcommand's options."""
    p.add_argument(
        "--controller",
        default="dofb",
        help=(
            "design: dofb (default), lqservo, lqr (the [roll]/[pitch] weights) or travel-dofb, travel-dofb-scheduled "
            "(the [travel] table)"
        ),
    )
    p.add_argument(
        "--scenarios",
        nargs="*",
        default=None,
        metavar="NAME",
        help="scenario set (default: the six Table 2 cases; travel-dofb: travel+30)",
    )
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default locked; travel-dofb: free)")
    p.add_argument(
        "--rig",
        default="report",
        metavar="NAME|FILE",
        help="the rig the tuning is for: designed for it, its damping varied over the box (default report)",
    )
    p.add_argument("--lp", default="0.02:0.2", metavar="LOW:HIGH", help="L_p box, N m s/rad (default 0.02:0.2)")
    p.add_argument("--mq", default="0.1:0.9", metavar="LOW:HIGH", help="M_q box, N m s/rad (default 0.1:0.9)")
    p.add_argument("--baseline", default="table3", help="tuning the bounds are centred on (default table3)")
    p.add_argument("--budget", type=int, default=BUDGET, help=f"candidates to score (default {BUDGET})")
    p.add_argument("--seed", type=int, default=SEED, help=f"differential evolution's seed (default {SEED})")
    p.add_argument("--span", type=float, default=SPAN, help=f"log-bounds half-width, decades (default {SPAN:g})")
    p.add_argument("--popsize", type=int, default=POPSIZE, help=f"population multiplier (default {POPSIZE})")
    p.add_argument("--samples", type=int, default=SAMPLE_POINTS, help=f"Sobol points (default {SAMPLE_POINTS})")
    p.add_argument("--sample-seed", type=int, default=SAMPLE_SEED, help=f"Sobol seed (default {SAMPLE_SEED})")
    p.add_argument(
        "--linear-grid", type=int, default=LINEAR_GRID, help=f"linear screen grid per range (default {LINEAR_GRID})"
    )
    p.add_argument("--duration", type=float, default=None, help="seconds per run (default: each scenario's)")
    p.add_argument("--no-nominal", action="store_true", help="no nominal targets (settling, pitch overshoot)")
    p.add_argument("--map-grid", type=int, default=VALIDATION_GRID, help="heat maps' grid per range (default 9)")
    p.add_argument("--name", default="robust", help="name of the written tuning (default robust)")
    p.add_argument("--out", default=None, help="output folder (default ./tune; --validate: none, print only)")
    p.add_argument("--resume", action="store_true", help="continue the search logged in --out")
    p.add_argument("--validate", default=None, metavar="TUNING", help="check a tuning on unseen points instead")
    p.add_argument("--grid", type=int, default=VALIDATION_GRID, help="--validate: grid per range (default 9)")
    p.add_argument("--points", type=int, default=VALIDATION_POINTS, help="--validate: random points (default 500)")
    p.add_argument("--validation-seed", type=int, default=VALIDATION_SEED, help="--validate: their seed")


def _plan(args: argparse.Namespace) -> Plan:
    from heli_mj.tune.score import Box, Plan  # deferred (start-up): the parser imports this module

    box = Box(lp=_range("lp", args.lp), mq=_range("mq", args.mq))
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration {args.duration!r} is not valid; valid: seconds > 0")
    from heli_mj.plant.model import checked_rig  # deferred (start-up): the parser imports this module

    return Plan.make(
        base=None if args.rig == "report" else checked_rig(args.rig).params(),
        scenarios=args.scenarios,
        travel=args.travel,
        controller=args.controller,
        box=box,
        linear_n=_count("linear-grid", args.linear_grid, 2),
        samples=_count("samples", args.samples, 0),
        seed=_count("sample-seed", args.sample_seed, 0),
        duration=args.duration,
    )


#: A tuning's name as ``tune --name`` writes it (``<name>.toml``): no path, no hidden or dot-only name.
_STEM = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]*")


def _out(text: str) -> Path:
    return folder_path(text, label=f"--out {text!r}")


def run(args: argparse.Namespace) -> int:
    """``heli-mj tune``: every input checked first (``InputError``, exit 2), then the search or the check."""
    from controllers.tuning import load_tuning  # deferred (start-up): the parser imports this module
    from heli_mj.tune.score import grid_points  # deferred (start-up): the parser imports this module

    plan = _plan(args)
    if args.validate is not None:
        return _validate(args, plan, None if args.out is None else _out(args.out))
    out = _out("tune" if args.out is None else args.out)
    _count("budget", args.budget, 1)
    _count("seed", args.seed, 0)
    if args.seed >= 2**32:
        raise InputError(f"--seed {args.seed} is not valid; valid: an integer in [0, 2**32 - 1] (NumPy's seeds)")
    _count("popsize", args.popsize, 1)
    grid_points(box=plan.box, n=args.map_grid, name="--map-grid")  # its size too, before the search
    if not (math.isfinite(args.span) and 0 < args.span <= MAX_SPAN):
        raise InputError(f"--span {args.span!r} is not valid; valid: decades in (0, {MAX_SPAN:g}]")
    if not _STEM.fullmatch(args.name):
        raise InputError(
            f"--name {args.name!r} is not valid; valid: a file stem of letters, digits, '.', '_', '+' and '-' "
            "that starts with a letter or digit"
        )
    base = load_tuning(args.baseline)
    log = out / "log.jsonl"
    if args.resume and not log.is_file():
        raise InputError(f"--resume: no search log {log}; run without --resume first")
    created = not out.exists()
    folder = ensure_folder(out)
    try:
        with folder_lock(folder, command=args.command_line):  # one writer per folder, as sweep and run
            return _search(args, plan=plan, base=base, out=folder, log=log)
    except BaseException:
        if created:  # nothing left behind in a folder this call made (a refused rig, a stop before the log)
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: a kept log stays
        raise


def _search(args: argparse.Namespace, *, plan: Plan, base: Tuning, out: Path, log: Path) -> int:
    """The search and its files (the folder locked by the caller)."""
    from controllers.tuning import load_tuning  # deferred (start-up): the parser imports this module
    from heli_mj.sim.scenario import is_coupled  # deferred (start-up): the parser imports this module
    from heli_mj.tune.score import grid_points  # deferred (start-up): the parser imports this module
    from heli_mj.tune.search import (  # deferred (start-up): the parser imports this module
        search,
        stderr_progress,
        to_tuning,
        tuning_toml,
        write_text,
    )
    from heli_mj.tune.validate import check_points, write_heatmaps  # deferred (start-up): the parser imports it

    t0 = time.perf_counter()
    echo(  # the status lines on stderr: above any progress display on a terminal
        f"heli-mj tune: {args.controller} on {len(plan.scenarios)} case(s), {plan.travel} rig, box "
        f"L_p {plan.box.lp[0]:g}..{plan.box.lp[1]:g}, M_q {plan.box.mq[0]:g}..{plan.box.mq[1]:g}; "
        f"linear screen {plan.linear_n}x{plan.linear_n}, {len(plan.points)} nonlinear points; budget {args.budget}",
        err=True,
    )

    try:
        res = search(
            plan=plan,
            baseline=base,
            budget=args.budget,
            seed=args.seed,
            span=args.span,
            popsize=args.popsize,
            log=log,
            resume=args.resume,
            nominal=not args.no_nominal,
            progress=stderr_progress,
        )
    except Interrupted as exc:
        kept = max(0, len(log.read_text().splitlines()) - 1) if log.is_file() else 0
        exc.note = f"kept {kept} evaluation(s) in {log} (continue with the same command and --resume)"
        raise
    t_search = time.perf_counter() - t0
    b = plan.base
    designed_for = (
        "the report's rig at nominal damping"
        if args.rig == "report"
        else f"rig {args.rig} at its own damping (L_p {b.L_p:g}, M_q {b.M_q:g})"
    )
    description = (
        f"Robust tuning found by `heli-mj tune` (differential evolution on the log-weights, seed {args.seed}, "
        f"{res.evaluations} candidates): the {args.controller} design for {designed_for} scored by its worst case "
        f"over L_p {plan.box.lp[0]:g}..{plan.box.lp[1]:g}, M_q {plan.box.mq[0]:g}..{plan.box.mq[1]:g} N m s/rad "
        f"on the {plan.travel} rig, cases {', '.join(s.name for s in plan.scenarios)}. "
        f"Made by: {args.command_line}"
    )
    winner = to_tuning(res.best_x, name=args.name, description=description, travel=base.travel, like=base, rig=args.rig)
    grid = grid_points(box=plan.box, n=args.map_grid, name="--map-grid")
    echo(f"heat maps: {args.map_grid}x{args.map_grid} grid, {base.name} and {args.name}", err=True)
    before = check_points(plan=plan, tuning=base, points=grid)
    after = check_points(plan=plan, tuning=winner, points=grid)
    comments = [
        f"Made by: {args.command_line}",
        (
            f"Seed {args.seed} (differential evolution), Sobol sample seed {args.sample_seed}, "
            f"budget {args.budget}, popsize {args.popsize}, span {args.span:g} decades around {base.name}; "
            f"stopped: {res.stopped}."
        ),
        (
            f"Score {res.best.value:.6g} ({res.best.failures} failure(s) on {res.best.runs} runs and the nominal "
            f"targets); {base.name}: {res.baseline.value:.6g}."
        ),
        (
            f"On the {args.map_grid}x{args.map_grid} grid of the box: {after.runs_passed}/{after.runs} runs pass "
            f"({base.name}: {before.runs_passed}/{before.runs})."
        ),
        (
            f"The [roll] and [pitch] tables are {base.name}'s, unchanged: this search tuned the [travel] table."
            if is_coupled(args.controller)
            else f"The [travel] table (if any) is {base.name}'s, unchanged: this search tuned [roll] and [pitch]."
        ),
    ]
    paths = [out / f"{args.name}.toml", out / "scores.json", out / "heatmap.png"]
    write_text(paths[0], tuning_toml(tuning=winner, comments=comments))
    load_tuning(paths[0])  # what was written reads back as a valid tuning
    scores: dict[str, Any] = {
        "command": args.command_line,
        "seed": args.seed,
        "plan": plan.as_dict(),
        "search": {
            "evaluations": res.evaluations,
            "flown": res.flown,
            "stopped": res.stopped,
            "wall_time_s": t_search,
            "best_log10_weights": res.best_x.tolist(),
        },
        "nominal_targets": None if res.targets is None else res.targets.as_dict(),
        "baseline": {"tuning": base.as_dict(), "score": res.baseline.as_dict(), "map": before.as_dict()},
        "winner": {"tuning": winner.as_dict(), "score": res.best.as_dict(), "map": after.as_dict()},
    }
    write_text(paths[1], json.dumps(scores, indent=2) + "\n")
    write_heatmaps(checks=[before, after], box=plan.box, n=args.map_grid, path=paths[2])
    print(f"search: {res.evaluations} candidates ({res.flown} flown now) in {t_search:.1f} s, stopped: {res.stopped}")
    print(f"{base.name}: score {res.baseline.value:.6g}; {args.name}: score {res.best.value:.6g}")
    print(f"{args.name}: {_weights(winner)}")
    for label, c in ((base.name, before), (args.name, after)):
        print(f"{label}: {c.runs_passed}/{c.runs} runs pass on the {args.map_grid}x{args.map_grid} grid")
    targets = res.targets
    for key, v in res.best.nominal.items():
        was_t = None if targets is None else targets.settling_s.get(key)
        was_o = None if targets is None else targets.baseline_overshoot_pct.get(key)
        print(
            f"nominal {key}: settling {_s(v['settling_s'])} s ({base.name} {_s(was_t)} s), overshoot "
            f"{_s(v['overshoot_pct'])} % ({base.name} {_s(was_o)} %)"
        )
    for path in paths:
        print(f"wrote {path}")
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0


def _s(v: float | None) -> str:
    return "never" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _weights(t: Any) -> str:
    return "; ".join(
        f"{a} " + ", ".join(f"{k}={getattr(t.axis(a), k):.4g}" for k in ("rho", "r_ww", "r_vv", "int_penalty"))
        for a in ("roll", "pitch")
    )


def _validate(args: argparse.Namespace, plan: Plan, out: Path | None) -> int:
    from controllers.tuning import load_tuning  # deferred (start-up): the parser imports this module
    from heli_mj.tune.score import grid_points  # deferred (start-up): the parser imports this module
    from heli_mj.tune.search import write_text  # deferred (start-up): the parser imports this module
    from heli_mj.tune.validate import (  # deferred (start-up): the parser imports this module
        check_points,
        random_points,
        write_heatmaps,
    )

    tuning = load_tuning(args.validate)
    _count("grid", args.grid, 2)
    _count("points", args.points, 1)
    _count("validation-seed", args.validation_seed, 0)
    if args.validation_seed == args.sample_seed:
        raise InputError(
            f"--validation-seed {args.validation_seed} is the search's sample seed; unseen points need another"
        )
    t0 = time.perf_counter()
    grid = grid_points(box=plan.box, n=args.grid, name="--grid")
    unseen = random_points(box=plan.box, n=args.points, seed=args.validation_seed)
    if out is not None:
        ensure_folder(out)  # writable, before the runs (and after every size check)
    echo(
        f"heli-mj tune --validate {tuning.name}: {len(plan.scenarios)} case(s), {plan.travel} rig; "
        f"{args.grid}x{args.grid} grid and {args.points} unseen random points (seed {args.validation_seed})",
        err=True,
    )
    g = check_points(plan=plan, tuning=tuning, points=grid)
    u = check_points(plan=plan, tuning=tuning, points=unseen)
    for label, c in ((f"{args.grid}x{args.grid} grid", g), (f"{args.points} unseen points", u)):
        print(f"{tuning.name}: {label}: {c.runs_passed}/{c.runs} runs pass ({c.pass_rate:.1%})")
        for s, lp, mq, why in c.failures[:10]:
            print(f"  failed {s} at L_p={lp:.4g}, M_q={mq:.4g}: {why}")
        if len(c.failures) > 10:
            print(f"  ... and {len(c.failures) - 10} more")
    if out is not None:
        jpath, ppath = out / f"validate-{tuning.name}.json", out / f"validate-{tuning.name}.png"
        with folder_lock(ensure_folder(out), command=args.command_line):
            write_text(jpath, json.dumps({"grid": g.as_dict(), "unseen": u.as_dict()}, indent=2) + "\n")
            write_heatmaps(checks=[g], box=plan.box, n=args.grid, path=ppath)
        print(f"wrote {jpath}\nwrote {ppath}")
    print(f"total {time.perf_counter() - t0:.1f} s")
    return 0 if g.runs_passed == g.runs and u.runs_passed == u.runs else 1
