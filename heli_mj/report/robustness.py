"""Robustness of the Table 3 design over the report's damping ranges.

The controllers are designed once at nominal damping (L_p = 0.11, M_q = 0.5 N m s/rad)
and flown on plants whose damping varies over Table 1's ranges, L_p in [0.02, 0.2] and
M_q in [0.1, 0.9]. Each run is judged by the scenario's specs
(:func:`heli_mj.sim.metrics.compute_metrics`); a run that stops early (status
``"unstable: ..."``) or oscillates into the stops fails, and the reason is kept.
Besides the MuJoCo run, the nominal design's linear closed loop with the perturbed
plant's linearisation says whether the loop is linearly unstable there (its largest
pole real part), which explains a failure rather than only recording it.

Runs go through :func:`heli_mj.sim.sweep.sweep` (see :func:`_robustness_runs`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.lq import closed_around, one_channel_plant
from controllers.output_feedback import DofbDesign
from controllers.tuning import load_tuning
from heli_mj.linear.linearize import linearize
from heli_mj.plant.model import Travel
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, Params
from heli_mj.sim.scenario import load_scenario, table2_names
from heli_mj.sim.setup import design_controllers
from heli_mj.sim.sweep import sweep

__all__ = [
    "QUICK_CASES",
    "Robustness",
    "RobustnessRow",
    "closed_loop_poles",
    "corner_points",
    "grid_values",
    "linear_max_real",
    "robustness_study",
    "unstable_pair_text",
]

#: Cases of ``heli-mj report --quick`` (one per commanded axis) and their shortened durations, s
#: (the scenarios' own are 20 s; the pitch case needs about 12 s for its integrator to meet the
#: 0.05 degree steady-state spec at nominal damping).
QUICK_CASES: dict[str, float] = {"roll+15": 8.0, "pitch+15": 12.0}
#: Points per damping range in the full study's grid.
GRID_N = 5

Sample = dict[str, Any]


def grid_values(*, n: int = GRID_N) -> tuple[list[float], list[float]]:
    """``n`` evenly spaced values over each of Table 1's ranges: ``(L_p values, M_q values)``."""
    return (
        [float(v) for v in np.linspace(*L_P_RANGE, n)],
        [float(v) for v in np.linspace(*M_Q_RANGE, n)],
    )


def corner_points() -> list[tuple[list[float], list[float]]]:
    """The four corners and the centre of the ranges, as two grids ``(L_p values, M_q values)``."""
    centre = ([sum(L_P_RANGE) / 2], [sum(M_Q_RANGE) / 2])
    return [(list(L_P_RANGE), list(M_Q_RANGE)), centre]


def _key(lp: float, mq: float) -> tuple[float, float]:
    return (round(lp, 9), round(mq, 9))


def _sample(*, lp: float, mq: float, metrics: dict[str, Any], passed: bool) -> Sample:
    return {
        "params": {"L_p": float(lp), "M_q": float(mq)},
        "metrics": metrics,
        "passed": bool(passed),
    }


def _robustness_runs(
    scenario: str,
    travel: Travel,
    lp_values: Sequence[float],
    mq_values: Sequence[float],
    duration: float | None,
    *,
    executor: Executor | None = None,
) -> list[Sample]:
    """Fly ``scenario`` on the ``travel`` rig at every ``(L_p, M_q)`` of the grid, nominal design.

    The points go through :func:`heli_mj.sim.sweep.sweep` (``points=``, design at nominal
    damping, ``executor`` passed on).

    Returns
    -------
    list of dict
        One per point, sorted by ``(L_p, M_q)``:
        ``{"params": {"L_p": ..., "M_q": ...}, "metrics": Metrics.as_dict(), "passed": bool}``.
    """
    points = [{"L_p": float(lp), "M_q": float(mq)} for lp in lp_values for mq in mq_values]
    res = sweep(scenario=scenario, travel=travel, duration=duration, executor=executor, points=points)
    got = [
        _sample(lp=s["params"]["L_p"], mq=s["params"]["M_q"], metrics=dict(s["metrics"]), passed=s["passed"])
        for s in res.samples
    ]
    flown = sorted(_key(g["params"]["L_p"], g["params"]["M_q"]) for g in got)
    assert flown == sorted(_key(p["L_p"], p["M_q"]) for p in points), "the sweep flew other points than asked"
    return _sorted(got)


def _sorted(samples: list[Sample]) -> list[Sample]:
    return sorted(samples, key=lambda s: (s["params"]["L_p"], s["params"]["M_q"]))


@functools.lru_cache(maxsize=256)
def closed_loop_poles(*, lp: float, mq: float, travel: Travel, axis: str) -> tuple[complex, ...]:
    """Poles (1/s) of the nominal Table 3 DOFB on the plant at ``(lp, mq)``, by real part (largest last).

    The compensator (designed on the rig's linearisation at nominal damping) is closed
    around the perturbed plant ``(A', B', C')``: state ``[x, z]`` with
    ``x' = A' x + B' C_c z``, ``z' = A_c z + B_{c,y} C' x`` (reference zero).
    """
    design = design_controllers(controller="dofb", tuning=load_tuning("table3"), params=Params(), travel=travel)[axis]
    assert isinstance(design, DofbDesign)  # narrows setup's union to the family with a continuous compensator
    plant = one_channel_plant(linearize(params=Params(L_p=lp, M_q=mq), travel=travel).model.subsystem(axis).ss())
    A = np.asarray(closed_around(plant=plant, compensator=design.compensator).A)
    return tuple(complex(z) for z in sorted(np.linalg.eigvals(A), key=lambda z: (z.real, z.imag)))


def linear_max_real(*, lp: float, mq: float, travel: Travel, axis: str) -> float:
    """Largest pole real part (1/s) of :func:`closed_loop_poles`."""
    return max(z.real for z in closed_loop_poles(lp=lp, mq=mq, travel=travel, axis=axis))


def unstable_pair_text(*, travel: Travel = "locked", axis: str = "roll") -> str:
    """The least stable pole pair of the nominal design at the least damping (``L_p``, ``M_q`` minimal),
    as ``+0.449 +- 4.01j`` (the report's and the README's prose quote it)."""
    top = closed_loop_poles(lp=L_P_RANGE[0], mq=M_Q_RANGE[0], travel=travel, axis=axis)[-1]
    return f"{top.real:+.3f} +- {abs(top.imag):.3g}j"


@dataclass(frozen=True)
class RobustnessRow:
    """One case on one rig over its points (``samples`` as :func:`_robustness_runs` returns them).

    ``linear`` maps ``(L_p, M_q)`` (rounded to 1e-9) to the largest closed-loop pole real part
    of the nominal design on that plant's linearisation, 1/s, and the axis it belongs to.
    """

    scenario: str
    rig: Travel
    axis: str
    samples: list[Sample]
    linear: dict[tuple[float, float], tuple[float, str]]

    @property
    def n(self) -> int:
        """Number of points flown."""
        return len(self.samples)

    @property
    def n_passed(self) -> int:
        """Number of points that pass (:meth:`ok`)."""
        return sum(self.ok(s) for s in self.samples)

    def linearly_stable(self, s: Sample) -> bool:
        """Whether the nominal design's linear loops are stable on this point's plant."""
        lin = self.linear.get(_key(s["params"]["L_p"], s["params"]["M_q"]))
        return lin is None or lin[0] < 0.0

    def ok(self, s: Sample) -> bool:
        """A point passes if its MuJoCo run met every spec *and* the linear loops are stable there.

        A run can meet its specs on an unstable loop when nothing excites the unstable mode
        (a held roll at exactly 0 on the locked rig); any disturbance would grow, so it fails.
        """
        return bool(s["passed"]) and self.linearly_stable(s)

    def _axis(self, s: Sample) -> dict[str, Any]:
        return s["metrics"]["axes"][self.axis]

    @property
    def worst_settling_s(self) -> float | None:
        """Largest 2 % settling time, s (``math.inf``: a run never settled; ``None``: no runs)."""
        if not self.samples:
            return None
        vals = [self._axis(s)["settling_time_s"] for s in self.samples]
        return math.inf if any(v is None for v in vals) else max(vals)

    @property
    def worst_overshoot_pct(self) -> float | None:
        """Largest overshoot, %."""
        vals = [self._axis(s)["overshoot_pct"] for s in self.samples if self._axis(s)["overshoot_pct"] is not None]
        return max(vals) if vals else None

    @property
    def peak_V_cyc(self) -> float:
        """Largest |V_cyc| over the points, V."""
        return max(float(s["metrics"]["peak_V_cyc"]) for s in self.samples)

    @property
    def peak_dV_coll(self) -> float:
        """Largest |V_coll - V_coll0| over the points, V."""
        return max(float(s["metrics"]["peak_dV_coll"]) for s in self.samples)

    def reason(self, s: Sample) -> str:
        """Why a point failed: the run's status, the failed specs, the linear loop's stability."""
        m = s["metrics"]
        parts = []
        if m["status"] != "ok":
            parts.append(m["status"])
        failed = [k for k, v in m["specs"].items() if not v["passed"]]
        if failed:
            parts.append("failed " + ", ".join(failed))
        lin = self.linear.get(_key(s["params"]["L_p"], s["params"]["M_q"]))
        if lin is not None and lin[0] >= 0.0:
            if s["passed"]:
                parts.append("MuJoCo run met its specs (the unstable mode was not excited), but")
            parts.append(f"linear {lin[1]} loop unstable (max Re = {lin[0]:+.3f} 1/s)")
        return "; ".join(parts).replace("but; ", "but ")

    def failures(self) -> list[tuple[float, float, str]]:
        """``(L_p, M_q, reason)`` of every failed point."""
        return [(s["params"]["L_p"], s["params"]["M_q"], self.reason(s)) for s in self.samples if not self.ok(s)]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (without the per-point metrics)."""
        return {
            "scenario": self.scenario,
            "rig": self.rig,
            "axis": self.axis,
            "points": self.n,
            "passed": self.n_passed,
            "worst_settling_s": self.worst_settling_s,
            "worst_overshoot_pct": self.worst_overshoot_pct,
            "peak_V_cyc": self.peak_V_cyc,
            "peak_dV_coll": self.peak_dV_coll,
            "failures": [{"L_p": lp, "M_q": mq, "reason": r} for lp, mq, r in self.failures()],
            "linear_max_real": [
                {"L_p": k[0], "M_q": k[1], "max_real": v[0], "axis": v[1]} for k, v in sorted(self.linear.items())
            ],
        }


@dataclass(frozen=True)
class Robustness:
    """The whole study: one row per (case, rig); ``quick`` says which plan was flown.

    ``durations`` maps a case to its run duration, s (``None``: the scenario's own).
    """

    rows: list[RobustnessRow]
    quick: bool
    durations: dict[str, float | None]


def _plan(quick: bool) -> list[tuple[str, Travel, list[tuple[list[float], list[float]]]]]:
    locked: Travel = "locked"
    free: Travel = "free"
    if quick:
        return [(name, locked, corner_points()) for name in QUICK_CASES]
    grid = [grid_values()]
    plan = [(name, locked, grid) for name in table2_names()]
    plan += [(name, free, corner_points()) for name in table2_names()]
    return plan


def robustness_study(
    *,
    quick: bool = False,
    executor: Executor | None = None,
    progress: Callable[[str], None] | None = None,
) -> Robustness:
    """Fly the Table 3 design (designed at nominal) over the damping ranges.

    Parameters
    ----------
    quick
        ``True``: the four corners and the centre, the cases of :data:`QUICK_CASES` with
        their shortened durations, locked rig. ``False``: a 5 x 5 grid on all six Table 2 cases
        on the locked rig, and the corners and the centre on the free rig.
    executor
        Optional executor for the runs.
    progress
        Called with a line of text per (case, rig).
    """
    durations: dict[str, float | None] = {}
    rows = []
    for name, rig, grids in _plan(quick):
        duration = QUICK_CASES[name] if quick else None
        durations[name] = duration
        samples: list[Sample] = []
        for lp_values, mq_values in grids:
            samples += _robustness_runs(name, rig, lp_values, mq_values, duration, executor=executor)
        axis = load_scenario(name).commanded_axes[0]
        linear = {}
        for s in samples:
            lp, mq = s["params"]["L_p"], s["params"]["M_q"]
            linear[_key(lp, mq)] = max(
                (linear_max_real(lp=lp, mq=mq, travel=rig, axis=a), a) for a in ("roll", "pitch")
            )
        row = RobustnessRow(scenario=name, rig=rig, axis=axis, samples=_sorted(samples), linear=linear)
        rows.append(row)
        if progress is not None:
            progress(f"  robustness {name} ({rig}): {row.n_passed}/{row.n} pass")
    return Robustness(rows=rows, quick=quick, durations=durations)
