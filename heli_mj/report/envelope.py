"""The report's flight envelope: the level and the scheduled travel design flown over pitch x travel.

:func:`envelope_experiment` flies each design of :data:`DESIGNS` through the ``heli-mj envelope``
command's engine (:func:`heli_mj.envelope.grid.fly_envelope`, nominal plant and the damping box's
four corners); :func:`schedule_experiment` makes the scheduled design and its per-trim-point table
(:func:`heli_mj.sim.schedule.point_table`, what ``heli-mj design --controller travel-dofb-scheduled``
prints); :func:`envelope_figures` draws the envelope's pass/fail figures
(:func:`heli_mj.envelope.output.write_figure`) and :func:`envelope_section` writes both tables and the figures
into ``report.md``.

Planning: both designs fly with the envelope's defaults (steps of
:data:`~heli_mj.envelope.grid.PLAN_FROM_DEG` and up planned, ``plan = "min-time"``; the scheduled design's
plan is made on the record it flies at the step's pitch). :data:`NO_PLAN_DEG` is the threshold no step
reaches (``heli-mj envelope --plan-from-deg 1000``: every step taken at once).

The grid: the full report flies the envelope's own (pitch :data:`~heli_mj.envelope.grid.PITCHES_DEG`
x travel :data:`~heli_mj.envelope.grid.TRAVELS_DEG`); ``--quick`` flies :data:`QUICK_PITCHES_DEG`
x :data:`QUICK_TRAVELS_DEG` (no planned step).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from controllers.schedule import ScheduledDesign
from controllers.tuning import load_tuning
from heli_mj.envelope.grid import PITCHES_DEG, PLAN_FROM_DEG, TRAVELS_DEG, CaseResult, envelope_cases, fly_envelope
from heli_mj.envelope.output import markdown_table, write_figure
from heli_mj.errors import InputError
from heli_mj.plant.params import Params
from heli_mj.report.sections import FigureRef, md_table
from heli_mj.sim.schedule import base_controller, point_rows, point_table
from heli_mj.sim.setup import design_controllers

__all__ = [
    "DESIGNS",
    "NO_PLAN_DEG",
    "QUICK_PITCHES_DEG",
    "QUICK_TRAVELS_DEG",
    "EnvelopeRun",
    "ScheduleTable",
    "envelope_experiment",
    "envelope_figures",
    "envelope_section",
    "schedule_experiment",
]

#: A travel step never reaches this, deg: no step is planned.
NO_PLAN_DEG: Final = 1000.0
#: The designs flown, with the step size from which each plans: the level coupled DOFB and the scheduled one,
#: both with the envelope's default planning.
DESIGNS: Final = (("travel-dofb", PLAN_FROM_DEG), ("travel-dofb-scheduled", PLAN_FROM_DEG))
#: ``--quick``'s pitches, deg: below level, level, the top of the issue's range.
QUICK_PITCHES_DEG: Final = (-10.0, 0.0, 20.0)
#: ``--quick``'s travel steps, deg (below the planning threshold: nothing is planned in quick mode).
QUICK_TRAVELS_DEG: Final = (15.0, 45.0)
#: The tuning every design is made with.
TUNING: Final = "table3"


@dataclass(frozen=True)
class EnvelopeRun:
    """One design's envelope: the design, its tuning, the planning threshold (deg), the cases and the wall time (s)."""

    controller: str
    tuning: str
    plan_from_deg: float
    cases: list[CaseResult]
    wall_s: float

    @property
    def title(self) -> str:
        """The table's and the figure's title."""
        plan = (
            f"steps of {self.plan_from_deg:g}° and up planned"
            if self.plan_from_deg < NO_PLAN_DEG
            else "no step planned"
        )
        return f"Envelope of {self.controller} (tuning {self.tuning}, {plan})"

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {
            "controller": self.controller,
            "tuning": self.tuning,
            "plan_from_deg": self.plan_from_deg,
            "passed": sum(c.passed for c in self.cases),
            "cases": [c.as_dict() for c in self.cases],
            "wall_s": self.wall_s,
        }


def envelope_experiment(
    *,
    quick: bool = False,
    pitches_deg: Sequence[float] | None = None,
    travels_deg: Sequence[float] | None = None,
    designs: Sequence[tuple[str, float]] = DESIGNS,
    params: Params | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[EnvelopeRun]:
    """Fly the envelope of each of ``designs`` (name, planning threshold in deg) through :func:`fly_envelope`.

    Parameters
    ----------
    quick
        The quick grid (:data:`QUICK_PITCHES_DEG` x :data:`QUICK_TRAVELS_DEG`) instead of the envelope's own.
    pitches_deg, travels_deg
        A grid of one's own (deg; overrides ``quick``'s).
    designs
        The designs and their planning thresholds (default :data:`DESIGNS`).
    params
        The nominal plant (default the report's).
    progress
        Called with one line per design flown.
    """
    pitches = tuple(pitches_deg) if pitches_deg is not None else (QUICK_PITCHES_DEG if quick else PITCHES_DEG)
    travels = tuple(travels_deg) if travels_deg is not None else (QUICK_TRAVELS_DEG if quick else TRAVELS_DEG)
    out = []
    for controller, plan_from in designs:
        cases = envelope_cases(
            controller=controller, tuning=TUNING, pitches_deg=pitches, travels_deg=travels, plan_from_deg=plan_from
        )
        t0 = time.perf_counter()
        flown = fly_envelope(cases=cases, tuning=TUNING, params=params)
        run = EnvelopeRun(
            controller=controller, tuning=TUNING, plan_from_deg=plan_from, cases=flown, wall_s=time.perf_counter() - t0
        )
        out.append(run)
        if progress is not None:
            progress(f"envelope of {controller}: {sum(c.passed for c in flown)} of {len(flown)} pass")
    return out


@dataclass(frozen=True)
class ScheduleTable:
    """The scheduled design's travel block: its grid (deg) and :func:`~heli_mj.sim.schedule.point_table`'s rows."""

    controller: str
    grid_deg: list[float]
    points: list[dict[str, Any]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"controller": self.controller, "grid_deg": self.grid_deg, "points": self.points}


def schedule_experiment(*, controller: str = "travel-dofb-scheduled", params: Params | None = None) -> ScheduleTable:
    """Make ``controller`` (a scheduled coupled design, on the free rig) and tabulate its trim points.

    Each row also carries the level design (the schedule's base, made at level hover) closed around that
    point's plant: what the schedule replaces.
    """
    tuning = load_tuning(TUNING)
    p = params if params is not None else Params()
    design = design_controllers(controller=controller, tuning=tuning, params=p, travel="free").get("travel")
    if not isinstance(design, ScheduledDesign):
        raise InputError(f"controller {controller!r} is not a scheduled travel design; valid: travel-*-scheduled")
    level = design_controllers(controller=base_controller(controller), tuning=tuning, params=p, travel="free")
    return ScheduleTable(
        controller=controller,
        grid_deg=[math.degrees(float(g)) for g in design.grid],
        points=point_table(design=design, level=level["travel"]),
    )


def _degs(values: Sequence[float], *, signed: bool = False) -> str:
    return ", ".join(f"{v:+g}" if signed else f"{v:g}" for v in values) + "°"


def envelope_figures(*, runs: Sequence[EnvelopeRun], out: Path) -> list[FigureRef]:
    """Each run's pass/fail figure (:func:`heli_mj.envelope.output.write_figure`), ``envelope-<controller>.png`` in
    ``out``, in the order of ``runs``."""
    refs = []
    for run in runs:
        path = out / f"envelope-{run.controller}.png"
        write_figure(cases=run.cases, title=run.title, path=path)
        refs.append(FigureRef(file=path.name, title=run.title))
    return refs


def envelope_section(
    *, runs: Sequence[EnvelopeRun], schedule: ScheduleTable, figs: Sequence[FigureRef], quick: bool
) -> str:
    """The envelope section: per design its table and pass/fail figure (``figs``, :func:`envelope_figures`'s, one a
    run); the scheduled design's table per trim point."""
    pitches = sorted({c.pitch_deg for run in runs for c in run.cases})
    travels = sorted({c.travel_deg for run in runs for c in run.cases})
    parts = [
        "## Beyond the report: the flight envelope",
        (
            "Travel steps at every pitch the stops allow, flown by `heli-mj envelope`'s engine "
            "(`heli_mj.envelope.grid`): the pitch reference stepped at 1 s, the travel step at 8 s, 40-s runs, each "
            "case on the nominal plant and at the damping box's four corners (L_p 0.02/0.2 × M_q 0.1/0.9 N m s/rad, "
            "designed at nominal). Green: the case passes (nominal and every corner); orange: the nominal plant "
            "passes and a corner does not; red: the nominal plant fails. Both designs fly the envelope's "
            f'defaults (steps of {PLAN_FROM_DEG:g}° and up planned, `plan = "min-time"`; the scheduled design\'s '
            "plan is made on the record it flies at the step's pitch)."
            + f" This run flies pitch {_degs(pitches, signed=True)} × travel {_degs(travels)}"
            + (" (nothing planned)" if max(travels) < PLAN_FROM_DEG else "")
            + (
                f", `--quick`'s grid; the full report flies pitch {_degs(PITCHES_DEG, signed=True)} × travel "
                f"{_degs(TRAVELS_DEG)}."
                if quick
                else "."
            )
        ),
    ]
    for run, fig in zip(runs, figs, strict=True):
        table = markdown_table(cases=run.cases, title=f"**{run.title}** ({run.wall_s:.0f} s of flying)")
        parts += [table, f"![{fig.title}]({fig.file})"]
    header, rows = point_rows(points=schedule.points)
    grid = ", ".join(f"{g:+.0f}" for g in schedule.grid_deg)
    parts += [
        (
            f"**{schedule.controller}: the design at each trim point** ({len(schedule.grid_deg)} points, {grid}°, "
            "blended linearly on the pitch reference; `heli-mj design --controller "
            f"{schedule.controller}` prints the same). The slowest closed-loop pole and its damping ratio, the least "
            "damping ratio of any pole, the loop-at-a-time margins per input, the roll-to-travel gain of the point's "
            "plant, the linear 30° travel step, and the level design closed around the same plant:"
        ),
        md_table(header=header, rows=rows),
    ]
    return "\n\n".join(parts)
