"""``design --controller <base>-scheduled``: the schedule's grid, and per trim point its poles, damping and margins.

Library imports are deferred into the functions (start-up: python-control, SciPy, MuJoCo).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from heli_mj.progress import task as progress_task

if TYPE_CHECKING:
    from controllers.tuning import Tuning
    from heli_mj.plant.model import Travel
    from heli_mj.plant.params import Params

__all__ = ["print_scheduled", "scheduled_summary"]


def scheduled_summary(
    *, controller: str, tuning: Tuning, params: Params, travel: Travel, summary: Callable[[Any], dict[str, Any]]
) -> dict[str, Any]:
    """JSON-ready: per block the grid (deg) and :func:`heli_mj.sim.schedule.point_table`; a coupled one also the home
    point's summary (``coupled``, by ``summary``, the ``design`` command's) and, per point, the level design closed
    around that point's plant."""
    from heli_mj.sim.schedule import base_controller, point_table  # deferred (start-up): python-control, SciPy
    from heli_mj.sim.setup import design_controllers

    with progress_task(f"designing {controller} at every trim point of its grid") as bar:
        designs: dict[str, Any] = dict(
            design_controllers(controller=controller, tuning=tuning, params=params, travel=travel)
        )
        bar.update(note="the level design, closed around each point's plant")
        base = base_controller(controller)
        level = design_controllers(controller=base, tuning=tuning, params=params, travel=travel)
        out: dict[str, Any] = {"scheduled_on": "expected pitch", "blocks": {}}
        for block, d in designs.items():
            poles, residues = d.smoothing_model
            out["blocks"][block] = {
                "grid_deg": [math.degrees(float(g)) for g in d.grid],
                "points": point_table(design=d, level=level[block]),
                "expected_pitch": {  # the pitch reference through these modes (controllers.smoothing)
                    "poles_re": [p.real for p in poles],
                    "poles_im": [p.imag for p in poles],
                    "residues_re": [r.real for r in residues],
                    "residues_im": [r.imag for r in residues],
                },
            }
    if "travel" in designs:
        out["coupled"] = summary(designs["travel"])
    return out


def print_scheduled(out: dict[str, Any], *, meta: dict[str, Any], coupled: Callable[..., None]) -> None:
    """The schedule as a person reads it: per block a row per grid point (``coupled`` prints the home point)."""
    from heli_mj.sim.schedule import point_rows  # deferred (start-up): python-control, SciPy

    if "coupled" in out:
        coupled(out["coupled"], meta={**meta, "controller": f"{meta['controller']} at level (its home point)"})
    for block, b in out["blocks"].items():
        grid = ", ".join(f"{g:+.0f}" for g in b["grid_deg"])
        e = b["expected_pitch"]
        modes = ", ".join(
            f"{pr:.3f}{pi:+.3f}j (residue {rr:.3f}{ri:+.3f}j)"
            for pr, pi, rr, ri in zip(e["poles_re"], e["poles_im"], e["residues_re"], e["residues_im"], strict=True)
        )
        print(
            f"\n{block}: {len(b['grid_deg'])} designs on a pitch grid ({grid} deg), blended linearly at the expected pitch"
        )
        print(f"  expected pitch: the pitch reference through {modes or 'nothing (the reference itself)'}")
        head, body = point_rows(points=b["points"])
        lines = [head, *body]
        widths = [max(len(str(row[i])) for row in lines) for i in range(len(head))]
        for row in lines:
            print("  " + "  ".join(str(v).ljust(w) for v, w in zip(row, widths, strict=True)))
