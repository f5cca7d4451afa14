"""Table 3 beside the shipped ``robust`` tuning: the report's section on the nominal cost of robustness.

Both tunings are designed at nominal damping and flown on the six Table 2 cases on the locked
rig over a grid of the report's box (pass counts per point, :func:`heli_mj.tune.validate.check_points`)
and at the nominal plant (settling time and overshoot of each commanded axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.tuning import load_tuning
from heli_mj.plant.params import Params
from heli_mj.tune.score import Plan, fly_points, grid_points
from heli_mj.tune.validate import Check, check_points, write_heatmaps

__all__ = ["Comparison", "compare_tunings", "comparison_section"]

#: The tunings compared (before, after).
TUNINGS = ("table3", "robust")
#: Grid points per range: the full report's (the robustness study's 5 x 5) and ``--quick``'s.
GRID_FULL, GRID_QUICK = 5, 3
FIGURE = "robust-vs-table3.png"


@dataclass(frozen=True, kw_only=True)
class Comparison:
    """The two tunings over the grid and at nominal.

    ``checks[name]`` is the grid check; ``nominal[name]["<scenario>:<axis>"]`` holds
    ``(settling_s, overshoot_pct)`` at the nominal plant (``None``: never settled / no step).
    """

    grid_n: int
    checks: dict[str, Check]
    nominal: dict[str, dict[str, tuple[float | None, float | None]]]
    figure: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "grid_n": self.grid_n,
            "figure": self.figure,
            "pass": {k: [c.runs_passed, c.runs] for k, c in self.checks.items()},
            "nominal": {k: {c: list(v) for c, v in d.items()} for k, d in self.nominal.items()},
        }


def compare_tunings(*, out: Path, quick: bool = False) -> Comparison:
    """Fly both tunings (see module) and write the side-by-side heat map ``out/robust-vs-table3.png``."""
    plan = Plan.make()
    n = GRID_QUICK if quick else GRID_FULL
    grid = grid_points(box=plan.box, n=n)
    nom = Params()
    checks, nominal = {}, {}
    for name in TUNINGS:
        tuning = load_tuning(name)
        checks[name] = check_points(plan=plan, tuning=tuning, points=grid)
        runs = fly_points(plan=plan, tuning=tuning, points=[(nom.L_p, nom.M_q)])
        nominal[name] = {
            f"{r.scenario}:{axis}": (r.settling_s[axis], r.overshoot_pct[axis]) for r in runs for axis in r.settling_s
        }
    write_heatmaps(checks=[checks[t] for t in TUNINGS], box=plan.box, n=n, path=out / FIGURE)
    return Comparison(grid_n=n, checks=checks, nominal=nominal, figure=FIGURE)


def _v(x: float | None, unit: str) -> str:
    return "never" if x is None else f"{x:.3g}{unit}"


def comparison_section(*, comp: Comparison) -> str:
    """The report's markdown section: pass rates, nominal settling and overshoot side by side, the heat maps."""
    a, b = TUNINGS
    ca, cb = comp.checks[a], comp.checks[b]
    rows = []
    for key in comp.nominal[a]:
        (sa, oa), (sb, ob) = comp.nominal[a][key], comp.nominal[b].get(key, (None, None))
        cost = "" if sa is None or sb is None else f"{sb - sa:+.3g} s"
        rows.append(f"| {key} | {_v(sa, ' s')} | {_v(sb, ' s')} | {cost} | {_v(oa, ' %')} | {_v(ob, ' %')} |")
    return "\n\n".join(
        [
            "## Robust tuning against Table 3",
            (
                f"`{b}` (controllers/tunings/{b}.toml, made by `heli-mj tune`; its file records the command and "
                f"seed) beside `{a}`, both designed at nominal damping and flown on the six Table 2 cases on the "
                f"locked rig at every point of a {comp.grid_n} x {comp.grid_n} grid of L_p in [0.02, 0.2], "
                "M_q in [0.1, 0.9] N m s/rad (a point passes a case if every spec holds and both linear loops "
                f"are stable there). Passed: {a} {ca.runs_passed}/{ca.runs}, {b} {cb.runs_passed}/{cb.runs}."
            ),
            (
                "At the nominal plant, per case and commanded axis: 2 % settling time and overshoot; the "
                f"nominal cost of robustness is {b}'s settling time minus {a}'s (negative: faster)."
            ),
            "| case:axis | settling "
            + a
            + " | settling "
            + b
            + " | cost | overshoot "
            + a
            + " | overshoot "
            + b
            + " |\n|---|---|---|---|---|---|\n"
            + "\n".join(rows),
            f"![cases passed per point, {a} and {b}]({comp.figure})",
        ]
    )
