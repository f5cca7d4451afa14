"""``identify``: fit rig parameters to a recorded run, check the fit against the sensors' noise, write the rig.

What the fit replays on comes from the run where the run can say it. A heli-mj run's sidecar
(``<stem>.json``, :mod:`heli_mj.sim.run_facts`) names the rig flown, its travel joint, its sample time and
its measurement model: those are used, and a flag that contradicts them is refused by name (exit 2). A
foreign log says none of it: ``--travel`` and ``--rig`` are then required (no default that can be wrong).

After the fit the residual is compared with the measurement noise (:mod:`heli_mj.plant.fit_check`): far
above it, the command says so with the likely causes, and exits 1 under ``--strict``. Library imports are
deferred into the command (MuJoCo, SciPy, matplotlib).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from heli_mj.cli.common import CliError, add_rig, print_json
from heli_mj.files import atomic_path
from heli_mj.progress import Task
from heli_mj.progress import task as progress_task

if TYPE_CHECKING:
    from collections.abc import Callable

    from heli_mj.plant.identify import Progress
    from heli_mj.plant.model import Travel

__all__ = ["cmd_identify", "fit_progress", "identify_options"]

#: The fields ``--lp``/``--mq`` set.
_FLAG_FIELDS = {"lp": "L_p", "mq": "M_q"}
_FLAG_OF = {field: flag for flag, field in _FLAG_FIELDS.items()}
#: Params fields a run's plant and a ``--rig`` are not compared on (names and switches, not the plant).
_NOT_COMPARED = ("rig", "allow_out_of_range")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v) or v <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
    return v


def identify_options(p: argparse.ArgumentParser) -> None:
    """``identify``'s arguments."""
    p.add_argument("run", help="a run log: a heli-mj run's CSV (its sidecar <stem>.json is read) or a rig's log")
    p.add_argument(
        "--fit",
        required=True,
        help="comma-separated fields to fit: Params fields, e.g. L_p,M_q; on a thrust-curve rig also its curves'"
        " (thrust.front.scale, thrust.back.lin_neg, ...: docs/identify.md), not K_f",
    )
    add_rig(
        p,
        default=None,
        help="the rig the log was recorded on (a heli-mj run's sidecar names it; required for other logs)",
    )
    p.add_argument(
        "--travel",
        choices=("free", "locked"),
        default=None,
        help="the travel joint the log was recorded with (a heli-mj run's sidecar names it; required otherwise)",
    )
    p.add_argument("--preset", choices=("nominal", "worst"), default=None, help="start the fit at a damping preset")
    p.add_argument(
        "--lp",
        type=_positive,
        default=None,
        help="L_p, N m s/rad: the fit's start if fitted, else the rig's value (a sidecar's must agree)",
    )
    p.add_argument(
        "--mq",
        type=_positive,
        default=None,
        help="M_q, N m s/rad: the fit's start if fitted, else the rig's value (a sidecar's must agree)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="fitted rig file (default RUN-fitted.toml); the residual figure is written beside it (.residual.png)",
    )
    p.add_argument(
        "--map",
        action="append",
        default=None,
        metavar="SIGNAL=COLUMN[,UNIT]|FILE.toml",
        help="the log's column for a signal (time, roll, pitch, V_front, V_back) and its unit (s, ms, rad, deg, V);"
        " repeatable; a leading - on COLUMN flips its sign; e.g. --map pitch=elevation,rad; or a TOML file's"
        " [columns] table",
    )
    p.add_argument("--strict", action="store_true", help="exit 1 when the residual is far above the sensors' noise")
    p.add_argument("--json", action="store_true", help="one JSON document on stdout (no progress on stderr)")


def fit_progress(bar: Task) -> Callable[[Progress], None]:
    """The fit's progress on ``bar`` (:func:`heli_mj.progress.task`): its horizon stage of the stages, the replays
    flown and the cost so far; called by :func:`~heli_mj.plant.identify.identify` after every replay."""

    def report(p: Progress) -> None:
        bar.update(completed=p.stage - 1, total=p.stages, note=f"{p.evaluations} replays, cost {p.cost:.4g} rad^2")

    return report


def _fields(text: str) -> tuple[str, ...]:
    return tuple(f.strip() for f in text.split(",") if f.strip())


def _values(p: Any) -> dict[str, Any]:
    return {k: v for k, v in p.as_dict().items() if k not in _NOT_COMPARED}


def _differences(a: Any, b: Any, *, skip: tuple[str, ...]) -> list[str]:
    """The fields two ``Params`` disagree on (numbers to 1e-9 relative) but ``skip`` (the fitted ones), and the
    tables of their rigs' files that differ beyond what the fitted curve fields move."""
    from heli_mj.plant.curve_fields import is_curve_field, without_moved  # deferred (start-up): the rig (MuJoCo)

    va, vb = _values(a), _values(b)
    out = []
    if any(is_curve_field(f) for f in skip):
        skip = (*skip, "K_f")  # a curve rig's K_f is its curves' secant: it moves with them
    for k, x in sorted(va.items(), key=lambda kv: kv[0] != "thrust_model"):  # the thrust model first
        y = vb[k]
        if k in skip:
            continue
        same = math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) if isinstance(x, float) else x == y
        if not same:
            out.append(f"{k} {y!r} (the run: {x!r})")
    da = None if a.rig is None else without_moved(document=a.rig.as_record()["document"], fit=skip)
    db = None if b.rig is None else without_moved(document=b.rig.as_record()["document"], fit=skip)
    if da != db:
        tables = sorted({*(da or {}), *(db or {})})
        differ = [t for t in tables if (da or {}).get(t) != (db or {}).get(t)]
        if da is not None and db is not None:
            out.append(f"its rig file's {', '.join(f'[{t}]' for t in differ)} (beyond the fitted fields)")
        else:  # one of the two carries a rig file's bodies, the other the report's equations
            out.append("its bodies (masses, lengths, inertias; one of the two has a rig file, the other not)")
    return out


def _listed(items: list[str], *, most: int = 4) -> str:
    """``items`` joined, the first ``most`` of them, then how many more."""
    more = f"; and {len(items) - most} more" if len(items) > most else ""
    return "; ".join(items[:most]) + more


def _flag_params(args: argparse.Namespace) -> dict[str, float]:
    """The fields ``--preset``, ``--lp``, ``--mq`` set (only those given)."""
    from heli_mj.plant.params import PRESETS  # deferred (start-up): the parameters (NumPy)

    out = dict(PRESETS[args.preset]) if args.preset is not None else {}
    out.update({field: v for flag, field in _FLAG_FIELDS.items() if (v := getattr(args, flag)) is not None})
    return out


def resolve_plant(*, args: argparse.Namespace, facts: Any, dt: float) -> tuple[Any, Travel]:
    """The plant to fit on (``Params``, the fitted fields at their start) and the travel joint, from the run's
    sidecar ``facts`` and the flags; :class:`CliError` naming a flag that contradicts the run, or one a
    foreign log needs and was not given."""
    from heli_mj.plant.curve_fields import is_curve_field  # deferred (start-up): the rig (MuJoCo)
    from heli_mj.plant.identify import fit_fields
    from heli_mj.plant.model import check_travel
    from heli_mj.plant.rig import load_rig

    fit, flags = _fields(args.fit), _flag_params(args)
    where = f"the run's sidecar {facts.path}" if facts is not None else ""
    if facts is None or facts.info is None:
        missing = [f for f in ("travel", "rig") if getattr(args, f) is None and (f == "rig" or facts is None)]
        if missing:
            said = f"{where} names only its travel" if facts is not None else "it has no sidecar (<stem>.json)"
            raise CliError(
                f"identify {args.run}: {' and '.join('--' + m for m in missing)} required: the log cannot say "
                f"({said}); give the rig it was recorded on (--rig NAME|FILE, --travel free|locked)"
            )
        travel = args.travel if args.travel is not None else facts.travel
        if facts is not None and args.travel is not None and args.travel != facts.travel:
            raise CliError(f"--travel {args.travel} contradicts {where}: the run was flown with travel {facts.travel}")
        base = load_rig(args.rig).params().replace(allow_out_of_range=True, **flags)
        return base, check_travel(travel)
    run_params = facts.params
    if args.travel is not None and args.travel != facts.travel:
        raise CliError(
            f"--travel {args.travel} contradicts {where}: the run was flown with travel {facts.travel} (drop the flag)"
        )
    if facts.sample_time_s is not None and abs(facts.sample_time_s - dt) > 1e-9 + 1e-6 * dt:
        raise CliError(
            f"{args.run}: its rows are {dt:g} s apart, but {where} says {facts.sample_time_s:g} s: "
            "the CSV is not that run's (resampled or edited?)"
        )
    if args.rig is not None:
        given = load_rig(args.rig).params().replace(allow_out_of_range=True, **flags)  # --rig with --lp/--mq
        fit_fields(base=given, fit=fit)  # a misspelt or unfittable field is named as such, not as a difference
        wrong = _differences(run_params, given, skip=fit)
        if wrong:
            raise CliError(
                f"--rig {args.rig} contradicts {where}: the rig differs in {_listed(wrong)}; drop --rig "
                "(the sidecar names the rig flown) or fit the fields that differ"
            )
        if any(is_curve_field(f) for f in fit):  # the fitted curves start at --rig's (the rest agrees)
            run_params = run_params.replace(rig=given.rig, K_f=given.K_f)
    clash = {f: v for f, v in flags.items() if f not in fit and not math.isclose(v, getattr(run_params, f))}
    if clash:
        named = ", ".join(f"{f} {v:g} (--{_FLAG_OF[f]} or --preset)" for f, v in clash.items())
        flown = ", ".join(f"{f} {getattr(run_params, f):g}" for f in clash)
        raise CliError(
            f"{named} contradicts {where}: the run flew {flown}; fit it (--fit) to start it there, or drop it"
        )
    # the fitted fields start at the rig file's values (not the run's, which a real rig does not tell)
    nominal = run_params.rig.params() if run_params.rig is not None else type(run_params)()
    start = {f: getattr(nominal, f) for f in fit if f in _values(nominal)} | {
        f: v for f, v in flags.items() if f in fit
    }
    return run_params.replace(allow_out_of_range=True, **start), facts.travel


def cmd_identify(args: argparse.Namespace) -> int:
    """``identify``: fit rig parameters to a recorded run, check the residual, write the fitted rig file."""
    from heli_mj.logs import parse_map, read_log  # deferred (start-up): NumPy, SciPy, pyarrow
    from heli_mj.plant.curve_fields import curve_document, is_curve_field
    from heli_mj.plant.fit_check import known_floor
    from heli_mj.plant.fit_plots import residual_figure
    from heli_mj.plant.identify import identify
    from heli_mj.plant.model import build_model
    from heli_mj.plant.rig_edit import dump_rig, rig_document, with_values
    from heli_mj.sim.run_facts import read_facts

    fit = _fields(args.fit)
    out = Path(args.out) if args.out is not None else Path(args.run).with_name(Path(args.run).stem + "-fitted.toml")
    if out.resolve() == Path(args.run).resolve():
        raise CliError(f"--out {out} is the log itself; the fitted rig file needs another path")
    if not out.parent.is_dir():
        raise CliError(f"--out {out}: its folder {out.parent} does not exist; make it first or choose another")
    column_map = parse_map(args.map)
    raw = read_log(args.run, column_map=column_map)
    facts = read_facts(args.run) if Path(args.run).suffix.lower() == ".csv" else None
    base, travel = resolve_plant(args=args, facts=facts, dt=raw.median_dt)
    log = raw.on_grid(step=float(build_model(params=base, travel=travel, scene=False).opt.timestep))
    run = log.run
    doc = _rig_doc(args=args, base=base, rig_document=rig_document)
    noise = facts.noise() if facts is not None else None
    floor = None  # estimated from the log by identify
    if facts is not None and noise is not None:
        floor = known_floor(step=noise[0], sigma=noise[1], source=f"the run's sidecar {facts.path.name}")
    with progress_task(f"identify: fitting {', '.join(fit)}", unit="horizon stages") as bar:
        result = identify(run=run, base=base, fit=fit, travel=travel, progress=fit_progress(bar), floor=floor)
    check = result.check
    assert check is not None  # identify always checks its fit
    source = f"heli-mj identify {Path(args.run).name} (least squares; rms residual {result.residual_rms:.3g} rad)"
    curves = {k: v for k, v in result.estimate.items() if is_curve_field(k)}
    own = {k: v for k, v in result.estimate.items() if k not in curves}
    fitted = curve_document(document=with_values(doc, values=own, source=source), values=curves, source=source)
    fitted["rig"]["name"] = f"{fitted['rig']['name']}-fitted"
    with atomic_path(out) as tmp:
        tmp.write_text(dump_rig(fitted), encoding="utf-8")
    figure = residual_figure(
        path=out.with_suffix(".residual.png"), time=run.time, residual=result.residual, check=check
    )
    if check.mismatch:
        print(f"heli-mj identify: {check.message()}", file=sys.stderr)
    if args.json:
        print_json(
            {
                **fit_json(result),
                "travel": travel,
                "check": check.as_dict(),
                "log": {"read_as": log.read_as, "resampled": log.resampled},
                "rig_file": str(out),
                "residual_figure": str(figure),
            }
        )
    else:
        print(f"read {args.run}: " + ", ".join(f"{k} <- {v}" for k, v in log.read_as.items()))
        if log.resampled:
            print(f"  {log.resampled}")
        width = max(12, *(len(name) for name in result.estimate))
        for name, value in result.estimate.items():
            white = result.ci95_white[name]
            print(
                f"  {name:<{width}} {value:.6g} +- {result.ci95[name]:.2g} (95 %; white-noise interval +- {white:.2g})"
            )
        roll0, pitch0 = (math.degrees(a) for a in result.initial)
        print(f"  initial roll {roll0:.4f} deg, pitch {pitch0:.4f} deg (estimated with them)")
        print(
            f"rms residual {math.degrees(result.residual_rms):.4g} deg over {run.time.size} samples ({travel} travel)"
        )
        if not check.mismatch:
            print(check.message())
        print(f"{result.iterations} iterations, {result.evaluations} replays in {result.seconds:.1f} s")
        print(f"fitted rig file {out}\nresidual figure {figure}")
    return 1 if (args.strict and check.mismatch) else 0


def _rig_doc(*, args: argparse.Namespace, base: Any, rig_document: Any) -> dict[str, Any]:
    """The rig file document the fitted values are written into: the run's own rig's, or ``--rig``'s, with
    every value of the plant replayed that differs from the document's (the run's damping, a field fitted
    before) written in, so the fitted rig file is the plant the fit was made on."""
    from heli_mj.plant.rig import parse_rig  # deferred (start-up): MuJoCo
    from heli_mj.plant.rig_edit import PARAM_KEYS, with_values

    doc = dict(base.rig.as_record()["document"]) if base.rig is not None else rig_document(args.rig or "report")
    own = parse_rig(doc).params()
    source = f"the run {Path(args.run).name} (its sidecar, or the command line)"
    for name in PARAM_KEYS:
        value, was = getattr(base, name), getattr(own, name)
        if isinstance(value, float) and not math.isclose(value, was, rel_tol=1e-12, abs_tol=0.0):
            doc = with_values(doc, values={name: value}, source=source)
    return doc


def fit_json(result: Any) -> dict[str, Any]:
    """An identification result as JSON-ready values (estimates, 95 % half-widths, residual in rad)."""
    return {
        "estimate": result.estimate,
        "ci95": result.ci95,
        "ci95_white": result.ci95_white,
        "ci95_sandwich": result.ci95_sandwich,
        "correlation_window_samples": result.window,
        "residual_rms": result.residual_rms,
        "evaluations": result.evaluations,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "initial_deg": {"roll": math.degrees(result.initial[0]), "pitch": math.degrees(result.initial[1])},
    }
