"""``score``: a controller flown on the standard set (or ``--suite FILE``), one table and one number.

Library imports are deferred into the command: it loads the simulator only when it runs.
"""

from __future__ import annotations

import argparse
from typing import Any

from heli_mj.cli.common import add_rig, params_of, print_json
from heli_mj.progress import task as progress_task
from heli_mj.sim.scenario import CONTROLLERS

__all__ = ["add_arguments", "cmd_score"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``score``'s arguments (beside what it runs, as ``tune``'s are)."""
    p.add_argument(
        "controller",
        metavar="CONTROLLER",
        help=f"a shipped design ({', '.join(CONTROLLERS)}), a tuning (name or .toml, flown with --controller), "
        "a gains file (.json/.mat as 'design --export' writes) or module:object",
    )
    p.add_argument("--tuning", default=None, help="the shipped design's tuning (default: each scenario's, table3)")
    p.add_argument("--controller", dest="design", default=None, help="the design a tuning is flown with (default dofb)")
    p.add_argument("--suite", default=None, metavar="FILE", help="a suite file (TOML) instead of the standard set")
    add_rig(p)
    p.add_argument("--json", action="store_true", help="the score card as one JSON document (every run)")


def cmd_score(args: argparse.Namespace) -> int:
    """``score``: every case flown, the table printed (or ``--json``); bad input exits 2 before any run."""
    from heli_mj.score.card import contender, score  # deferred (start-up): the simulator
    from heli_mj.score.suite import load_suite, standard_suite

    vars(args).setdefault("preset", "nominal")  # the rig's nominal plant: the damping group varies it
    params = params_of(args)
    who = contender(args.controller, tuning=args.tuning, controller=args.design)
    suite = load_suite(args.suite) if args.suite is not None else standard_suite()

    # The one progress display (heli_mj.progress): drawn on a terminal only, never under --json.
    with progress_task(f"score: {who.label}", total=len(suite.groups), unit="groups") as bar:
        started: list[str] = []

        def note(group: str) -> None:
            if started:
                bar.advance(note=f"flying {group}")
            else:
                bar.update(note=f"flying {group}")
            started.append(group)

        card = score(contender=who, suite=suite, params=params, rig=args.rig, progress=note)
        bar.update(completed=len(suite.groups), note="done")
    if args.json:
        print_json(card.as_dict())
        return 0
    print(score_table(card))
    return 0


def _f(v: float | None, fmt: str = ".3f") -> str:
    return "-" if v is None else format(v, fmt)


def score_table(card: Any) -> str:
    """The score card as a person reads it: per group, then the score and the worst run."""
    rows = [
        "| group | runs | passed | pass rate | mean J (ITAE) | mean E (energy) | group score |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in card.groups:
        rows.append(
            f"| {g.name} | {g.runs} | {g.passed} | {100 * g.pass_rate:.0f} % | {_f(g.itae)} | {_f(g.energy)} "
            f"| {g.score:.3f} |"
        )
    runs = len(card.runs)
    passed = sum(r.passed for r in card.runs)
    w = card.worst
    return "\n".join(
        [
            f"{card.controller} on the {card.suite} set ({card.rig} rig): {passed}/{runs} runs pass",
            "",
            *rows,
            "",
            f"score: {card.score:.1f} / 100 (100 x the mean of the group scores; see heli_mj/score/card.py)",
            f"worst: {w.group} {w.where}: {w.why or 'passed'} (value {w.value:.3f})",
            f"wall time: {card.wall_s:.1f} s",
        ]
    )
