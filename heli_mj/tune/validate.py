"""Checking a tuning on plants the search never saw, and heat maps of pass counts over the box.

A point passes a scenario when its MuJoCo run meets every spec *and* both axes' linear loops
are stable on that plant (the report's rule, :meth:`heli_mj.report.robustness.RobustnessRow.ok`:
a run can meet its specs on an unstable loop that nothing excited). The unseen points are
uniform random draws over the box (:class:`numpy.random.Generator`, seed :data:`VALIDATION_SEED`,
not the search's Sobol sample) and an ``n x n`` grid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.tuning import Tuning
from heli_mj import progress
from heli_mj.budget import check_count
from heli_mj.errors import InputError
from heli_mj.files import atomic_path
from heli_mj.tune.defaults import VALIDATION_GRID, VALIDATION_POINTS, VALIDATION_SEED
from heli_mj.tune.score import Box, Plan, Point, fly_points, grid_points, linearly_stable

__all__ = [
    "CHUNK_POINTS",
    "VALIDATION_GRID",
    "VALIDATION_POINTS",
    "VALIDATION_SEED",
    "Check",
    "check_points",
    "random_points",
    "write_heatmaps",
]


def random_points(*, box: Box, n: int, seed: int = VALIDATION_SEED) -> list[Point]:
    """``n`` uniform random points over ``box`` (``n >= 1``, generator seeded with ``seed``)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"points={n!r} is not valid; valid: an integer >= 1")
    check_count(count=n, what=f"points={n}: a random sample")
    rng = np.random.default_rng(seed)
    return box.scale(rng.random((n, 2)))


@dataclass(frozen=True, kw_only=True)
class Check:
    """A tuning flown at ``points``: per point, how many of the plan's scenarios pass.

    ``passes[k]`` counts the scenarios passing at ``points[k]`` (of :attr:`n_scenarios`);
    ``failures`` lists ``(scenario, L_p, M_q, reason)`` of every failed run.
    """

    tuning: str
    points: list[Point]
    n_scenarios: int
    passes: list[int]
    failures: list[tuple[str, float, float, str]]

    @property
    def runs(self) -> int:
        return len(self.points) * self.n_scenarios

    @property
    def runs_passed(self) -> int:
        return int(sum(self.passes))

    @property
    def pass_rate(self) -> float:
        return self.runs_passed / self.runs if self.runs else 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "tuning": self.tuning,
            "runs": self.runs,
            "runs_passed": self.runs_passed,
            "pass_rate": self.pass_rate,
            "points": [list(p) for p in self.points],
            "passes": self.passes,
            "failures": [{"scenario": s, "L_p": a, "M_q": b, "reason": r} for s, a, b, r in self.failures],
        }


#: Points flown per batch by :func:`check_points`: memory holds one chunk's runs (a 20-s run at 1 kHz
#: records about 5 MB), not the whole grid's, and the progress line moves once per chunk.
CHUNK_POINTS = 32


def check_points(
    *, plan: Plan, tuning: Tuning, points: Sequence[Point], nthread: int = 0, chunk: int = CHUNK_POINTS
) -> Check:
    """Fly every scenario of ``plan`` with ``tuning`` at ``points`` and count the passes (see module).

    The points are flown ``chunk`` at a time (every scenario on a chunk, then the next chunk), each
    run reduced to its outcome before the next chunk flies.
    """
    pts = list(points)
    stable = linearly_stable(plan=plan, tuning=tuning, points=pts)
    runs = []
    total = len(pts) * len(plan.scenarios)
    with progress.task(f"checking {tuning.name}", total=total, unit="runs") as bar:
        for start in range(0, len(pts), chunk):
            part = pts[start : start + chunk]
            runs += fly_points(plan=plan, tuning=tuning, points=part, nthread=nthread)
            bar.advance(len(part) * len(plan.scenarios), note=f"{sum(r.passed for r in runs)} meet the specs")
    passes = [0] * len(pts)
    failures = []
    index = {p: k for k, p in enumerate(pts)}
    order = {sc.name: j for j, sc in enumerate(plan.scenarios)}
    for r in sorted(runs, key=lambda r: (order[r.scenario], index[r.point])):  # scenario major, as one batch
        k = index[r.point]
        if r.passed and stable[k]:
            passes[k] += 1
        else:
            why = ", ".join(r.failed) if r.failed else ""
            if not stable[k]:
                why = (why + "; " if why else "") + "linear loop unstable"
            failures.append((r.scenario, r.point[0], r.point[1], why))
    return Check(tuning=tuning.name, points=pts, n_scenarios=len(plan.scenarios), passes=passes, failures=failures)


def write_heatmaps(*, checks: Sequence[Check], box: Box, n: int, path: Path) -> None:
    """Side-by-side heat maps of scenarios passed per grid point (one panel per check), PNG.

    Every check must be on :func:`~heli_mj.tune.score.grid_points` ``(box, n)``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = grid_points(box=box, n=n)
    lps = np.linspace(*box.lp, n)
    mqs = np.linspace(*box.mq, n)
    fig, axes = plt.subplots(1, len(checks), figsize=(5.2 * len(checks), 4.4), squeeze=False)
    mesh = None
    for ax, check in zip(axes[0], checks, strict=True):
        if check.points != grid:
            raise ValueError(f"check of {check.tuning!r} is not on the {n} x {n} grid of the box")
        values = np.array(check.passes, dtype=float).reshape(n, n).T  # rows: M_q, columns: L_p
        mesh = ax.pcolormesh(lps, mqs, values, shading="nearest", cmap="RdYlGn", vmin=0, vmax=check.n_scenarios)
        for i, mq in enumerate(mqs):
            for j, lp in enumerate(lps):
                ax.text(lp, mq, f"{int(values[i, j])}", ha="center", va="center", fontsize=7)
        ax.set_xlabel("roll damping L_p [N m s/rad]")
        ax.set_ylabel("pitch damping M_q [N m s/rad]")
        ax.set_title(
            f"{check.tuning}: {check.runs_passed}/{check.runs} runs pass ({check.n_scenarios} cases per point)",
            fontsize=9,
        )
    if mesh is not None:
        fig.colorbar(mesh, ax=axes[0].tolist(), label="cases passed at the point")
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
