"""Robustness of the Table 3 design over the report's damping ranges.

The controllers are designed once at nominal damping (L_p = 0.11, M_q = 0.5 N m s/rad)
and flown on plants whose damping varies over Table 1's ranges, L_p in [0.02, 0.2] and
M_q in [0.1, 0.9]. Each run is judged by the scenario's specs
(:func:`heli_mj.sim.metrics.compute_metrics`); a run that stops early (status
``"unstable: ..."``) or oscillates into the stops fails, and the reason is kept.
Besides the MuJoCo run, the nominal design's linear closed loop with the perturbed
plant's linearisation says whether the loop is linearly unstable there (its largest
pole real part), which explains a failure rather than only recording it.

Runs go through :func:`heli_mj.sim.sweep.sweep` when that module is importable, otherwise
through :func:`heli_mj.sim.cases.fly` one point at a time; both paths return the same
samples (see :func:`_robustness_runs`).
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.output_feedback import DofbDesign
from controllers.tuning import load_tuning
from heli_mj.linear.linearize import linearize
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, Params
from heli_mj.sim.cases import fly
from heli_mj.sim.scenario import load_scenario, table2_names
from heli_mj.sim.setup import design_controllers

__all__ = [
    "QUICK_CASES",
    "Robustness",
    "RobustnessRow",
    "corner_points",
    "grid_values",
    "linear_max_real",
    "robustness_study",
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


def _fly_point(scenario: str, travel: str, lp: float, mq: float, duration: float | None) -> Sample:
    """One run of the loop path (a module-level function, so an executor can pickle it)."""
    case = fly(
        scenario=scenario,
        travel=travel,
        params=Params(L_p=lp, M_q=mq),
        design_params=Params(),
        duration=duration,
    )
    return _sample(lp=lp, mq=mq, metrics=case.metrics.as_dict(), passed=case.metrics.passed)


def _robustness_runs(
    scenario: str,
    travel: str,
    lp_values: Sequence[float],
    mq_values: Sequence[float],
    duration: float | None,
    *,
    executor: Executor | None = None,
    use_sweep: bool = True,
) -> list[Sample]:
    """Fly ``scenario`` on every (L_p, M_q) of ``lp_values x mq_values``, designed at nominal.

    Parameters
    ----------
    scenario
        A shipped scenario name.
    travel
        ``"free"`` or ``"locked"``.
    lp_values, mq_values
        Damping values, N m s/rad; every pair is flown.
    duration
        Seconds per run; ``None`` for the scenario's.
    executor
        Optional executor for the runs (passed to the sweep engine, or used by the loop).
    use_sweep
        Use :func:`heli_mj.sim.sweep.sweep` if it is importable (default); ``False`` forces the loop.

    Returns
    -------
    list of dict
        One per point, sorted by ``(L_p, M_q)``:
        ``{"params": {"L_p": ..., "M_q": ...}, "metrics": Metrics.as_dict(), "passed": bool}``.
        The sweep engine's samples are reduced to exactly these keys; if it returned other
        points than the grid asked for, the loop flies the grid instead.
    """
    return _runs(scenario, travel, lp_values, mq_values, duration, executor=executor, use_sweep=use_sweep)[0]


def _runs(
    scenario: str,
    travel: str,
    lp_values: Sequence[float],
    mq_values: Sequence[float],
    duration: float | None,
    *,
    executor: Executor | None,
    use_sweep: bool,
) -> tuple[list[Sample], str]:
    """:func:`_robustness_runs` and the name of the engine that flew the points."""
    wanted = sorted(_key(float(lp), float(mq)) for lp in lp_values for mq in mq_values)
    if use_sweep:
        try:
            from heli_mj.sim.sweep import sweep  # written concurrently; optional
        except ImportError:
            sweep = None  # type: ignore[assignment]
        if sweep is not None:
            res = sweep(
                scenario=scenario,
                travel=travel,
                duration=duration,
                executor=executor,
                **_grid_kwargs(sweep, lp_values, mq_values),
            )
            got = [
                _sample(
                    lp=s["params"]["L_p"],
                    mq=s["params"]["M_q"],
                    metrics=dict(s["metrics"]),
                    passed=s["passed"],
                )
                for s in res.samples
            ]
            if sorted(_key(g["params"]["L_p"], g["params"]["M_q"]) for g in got) == wanted:
                return _sorted(got), "heli_mj.sim.sweep.sweep"
    args = [(scenario, travel, float(lp), float(mq), duration) for lp in lp_values for mq in mq_values]
    if executor is None:
        samples = [_fly_point(*a) for a in args]
    else:
        samples = list(executor.map(_fly_point, *zip(*args, strict=True)))
    return _sorted(samples), "heli_mj.sim.cases.fly"


def _grid_kwargs(sweep: Callable[..., Any], lp_values: Sequence[float], mq_values: Sequence[float]) -> dict[str, Any]:
    """The grid in the sweep engine's terms: ``points`` if taken, else ``(start, stop, n)``."""
    if "points" in inspect.signature(sweep).parameters:
        return {"points": [{"L_p": float(lp), "M_q": float(mq)} for lp in lp_values for mq in mq_values]}
    lps, mqs = sorted(set(lp_values)), sorted(set(mq_values))
    return {"lp": (lps[0], lps[-1], len(lps)), "mq": (mqs[0], mqs[-1], len(mqs))}


def _sorted(samples: list[Sample]) -> list[Sample]:
    return sorted(samples, key=lambda s: (s["params"]["L_p"], s["params"]["M_q"]))


@functools.lru_cache(maxsize=256)
def linear_max_real(*, lp: float, mq: float, travel: str, axis: str) -> float:
    """Largest pole real part (1/s) of the nominal Table 3 DOFB on the plant at ``(lp, mq)``.

    The compensator (designed on the rig's linearisation at nominal damping) is closed
    around the perturbed plant ``(A', B', C')``: state ``[x, z]`` with
    ``x' = A' x + B' C_c z``, ``z' = A_c z + B_{c,y} C' x`` (reference zero).
    """
    design = design_controllers(controller="dofb", tuning=load_tuning("table3"), params=Params(), travel=travel)[axis]  # type: ignore[arg-type]
    assert isinstance(design, DofbDesign)
    plant = linearize(params=Params(L_p=lp, M_q=mq), travel=travel).model.subsystem(axis)  # type: ignore[arg-type]
    comp = design.compensator
    Ac, Bcy, Cc = np.asarray(comp.A), np.asarray(comp.B)[:, 1:2], np.asarray(comp.C)
    A = np.block([[plant.A, plant.B @ Cc], [Bcy @ plant.C, Ac]])
    return float(np.max(np.linalg.eigvals(A).real))


@dataclass(frozen=True)
class RobustnessRow:
    """One case on one rig over its points (``samples`` as :func:`_robustness_runs` returns them).

    ``linear`` maps ``(L_p, M_q)`` (rounded to 1e-9) to the largest closed-loop pole real part
    of the nominal design on that plant's linearisation, 1/s, and the axis it belongs to.
    """

    scenario: str
    rig: str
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

    ``durations`` maps a case to its run duration, s (``None``: the scenario's own);
    ``engine`` names what flew the runs.
    """

    rows: list[RobustnessRow]
    quick: bool
    durations: dict[str, float | None]
    engine: str

    @property
    def all_passed(self) -> bool:
        """Whether every point of every row passed (:meth:`RobustnessRow.ok`)."""
        return all(r.n_passed == r.n for r in self.rows)


def _plan(quick: bool) -> list[tuple[str, str, list[tuple[list[float], list[float]]]]]:
    if quick:
        return [(name, "locked", corner_points()) for name in QUICK_CASES]
    grid = [grid_values()]
    plan = [(name, "locked", grid) for name in table2_names()]
    plan += [(name, "free", corner_points()) for name in table2_names()]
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
    engines: set[str] = set()
    rows = []
    for name, rig, grids in _plan(quick):
        duration = QUICK_CASES[name] if quick else None
        durations[name] = duration
        samples: list[Sample] = []
        for lp_values, mq_values in grids:
            got, engine = _runs(name, rig, lp_values, mq_values, duration, executor=executor, use_sweep=True)
            samples += got
            engines.add(engine)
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
    return Robustness(rows=rows, quick=quick, durations=durations, engine=" and ".join(sorted(engines)))
