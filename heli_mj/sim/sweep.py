"""Parameter sweeps: a grid or random samples of the damping ranges, in chunks, through an Executor.

A sweep flies one scenario on many plants (the controllers designed once at
nominal). Its unit of work, :func:`run_chunk`, is a pure function of a
:class:`ChunkTask` (picklable inputs in, plain dicts out), mapped through any
``concurrent.futures.Executor``: by default chunks run one after the other in
this process, each a :func:`heli_mj.sim.batch.simulate_batch` on all cores. On a
cluster pass e.g. Dask distributed's ``Client(...).get_executor()`` (or a Ray
executor) and the chunks spread over its workers unchanged.

Per-sample metrics are those of :func:`heli_mj.sim.metrics.compute_metrics`. The
*worst* sample is the one with the largest ``metric`` on the commanded axis
(default ``settling_time_s``; a run that never settles or stopped early counts as
infinitely bad).
"""

from __future__ import annotations

import concurrent.futures
import csv
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.tuning import Tuning, load_tuning
from heli_mj.files import atomic_path
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, ParameterError, Params
from heli_mj.sim.scenario import Scenario, load_scenario

__all__ = [
    "MAX_SWEEP_POINTS",
    "METRICS",
    "ChunkTask",
    "SweepResult",
    "grid_points",
    "parse_range",
    "random_points",
    "run_chunk",
    "sweep",
]

#: The most points one sweep accepts (a point is ~3 MB of signals while its chunk runs).
MAX_SWEEP_POINTS = 100_000

#: Per-axis metrics a sweep can rank by (the commanded axis's).
METRICS = ("settling_time_s", "overshoot_pct", "iae_deg_s", "steady_state_error_deg", "rise_time_s")

_RANGES = {"L_p": L_P_RANGE, "M_q": M_Q_RANGE}


def parse_range(*, text: str, name: str) -> tuple[float, float, int]:
    """``"A:B:N"`` -> ``(A, B, N)``, checked: ``A <= B``, ``N >= 1``, inside the parameter's valid range."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"{name}={text!r} must be A:B:N (start, stop, number of points)")
    try:
        a, b = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"{name}={text!r} must be A:B:N with numbers A, B and an integer N") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{name}={text!r}: A and B must be finite")
    if a > b:
        raise ValueError(f"{name}={text!r}: A={a:g} is greater than B={b:g}")
    if n < 1:
        raise ValueError(f"{name}={text!r}: N={n} must be at least 1")
    if n > MAX_SWEEP_POINTS:
        raise ValueError(f"{name}={text!r}: N={n} is more than the {MAX_SWEEP_POINTS} points a sweep accepts")
    if n > 1 and a == b:
        raise ValueError(f"{name}={text!r}: N={n} points need A < B")
    field_name = {"lp": "L_p", "mq": "M_q"}.get(name, name)
    lo, hi = _RANGES[field_name]
    if a < lo or b > hi:
        raise ValueError(f"{name}={text!r} leaves the report's range of {field_name}, [{lo:g}, {hi:g}]")
    return a, b, n


def grid_points(*, lp: tuple[float, float, int] | None, mq: tuple[float, float, int] | None) -> list[dict[str, float]]:
    """The grid's points (``L_p`` major, ``M_q`` minor); a missing axis stays at its nominal value."""
    nominal = Params()
    lps = np.linspace(*lp) if lp else np.array([nominal.L_p])
    mqs = np.linspace(*mq) if mq else np.array([nominal.M_q])
    return [{"L_p": float(a), "M_q": float(b)} for a in lps for b in mqs]


def random_points(*, n: int, seed: int) -> list[dict[str, float]]:
    """``n`` points drawn uniformly over both damping ranges (reproducible from ``seed``)."""
    if not 1 <= n <= MAX_SWEEP_POINTS:
        raise ValueError(f"samples={n} must be between 1 and {MAX_SWEEP_POINTS}")
    if seed < 0:
        raise ValueError(f"seed={seed} must be a non-negative integer")
    rng = np.random.default_rng(seed)
    return [{"L_p": float(rng.uniform(*L_P_RANGE)), "M_q": float(rng.uniform(*M_Q_RANGE))} for _ in range(n)]


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of a sweep: everything :func:`run_chunk` needs, all picklable."""

    scenario: Scenario
    travel: str | None
    tuning: Tuning
    points: tuple[dict[str, float], ...]
    seeds: tuple[int, ...]
    duration: float | None = None
    nthread: int = 0


def run_chunk(task: ChunkTask) -> list[dict[str, Any]]:
    """Fly one chunk (a pure function of ``task``): one dict per sample with its parameters, metrics, verdict."""
    from heli_mj.sim.batch import simulate_batch
    from heli_mj.sim.metrics import compute_metrics

    params = [Params(**pt) for pt in task.points]
    results = simulate_batch(
        scenario=task.scenario,
        params=params,
        travel=task.travel,
        tuning=task.tuning,
        design_params=Params(),
        seeds=list(task.seeds),
        duration=task.duration,
        nthread=task.nthread,
    )
    out = []
    for pt, seed, res in zip(task.points, task.seeds, results, strict=True):
        m = compute_metrics(result=res, scenario=task.scenario, V_coll0=float(res.metadata["V_coll0"]))
        out.append({"params": dict(pt), "seed": seed, "metrics": m.as_dict(), "passed": m.passed, "status": res.status})
    return out


@dataclass
class SweepResult:
    """Per-sample outcomes and the summary of a sweep."""

    scenario: str
    travel: str
    samples: list[dict[str, Any]]
    metric: str
    grid: dict[str, list[float]] | None = None
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.samples)

    @property
    def pass_rate(self) -> float:
        """Fraction of samples that met every spec."""
        return sum(s["passed"] for s in self.samples) / max(len(self.samples), 1)

    def axis(self) -> str:
        """The scenario's commanded axis (the one ranked)."""
        sc = load_scenario(self.scenario) if isinstance(self.scenario, str) else self.scenario
        return sc.commanded_axes[0] if sc.commanded_axes else "roll"

    def badness(self, sample: dict[str, Any]) -> float:
        """The ranking value of a sample: its metric, infinite if unset or the run stopped early."""
        if sample["status"] != "ok":
            return math.inf
        value = sample["metrics"]["axes"][self.axis()][self.metric]
        return math.inf if value is None else float(value)

    @property
    def worst(self) -> dict[str, Any]:
        """The worst sample: its parameters, the metric, its value (``inf``: never settled / unstable)."""
        worst = max(self.samples, key=self.badness)
        return {
            "params": worst["params"],
            "metric": self.metric,
            "axis": self.axis(),
            "value": self.badness(worst),
            "passed": worst["passed"],
            "status": worst["status"],
        }

    def as_dict(self) -> dict[str, Any]:
        """The CLI's JSON: ``n_samples``, ``pass_rate``, ``worst``, ``samples``, and the grid."""
        worst = dict(self.worst)
        if math.isinf(worst["value"]):
            worst["value"] = None
            worst["note"] = "never settled or stopped early"
        return {
            "scenario": self.scenario,
            "travel": self.travel,
            "n_samples": self.n_samples,
            "pass_rate": self.pass_rate,
            "worst": worst,
            "grid": self.grid,
            "wall_time_s": self.wall_time_s,
            "samples": self.samples,
        }

    def rows(self) -> list[dict[str, Any]]:
        """Flat per-sample rows (for CSV / Parquet)."""
        out = []
        for s in self.samples:
            m = s["metrics"]
            row: dict[str, Any] = {
                "L_p": s["params"]["L_p"],
                "M_q": s["params"]["M_q"],
                "seed": s["seed"],
                "passed": s["passed"],
                "status": s["status"],
            }
            for axis in ("roll", "pitch"):
                for k, v in m["axes"][axis].items():
                    row[f"{axis}_{k}"] = v
            row["travel_max_rate_deg_s"] = m["axes"]["travel"]["max_rate_deg_s"]
            for k in ("peak_V_cyc", "peak_dV_coll", "peak_V_front", "peak_V_back", "stop_contact"):
                row[k] = m[k]
            out.append(row)
        return out

    def write_csv(self, path: Path) -> None:
        """Per-sample metrics as CSV (atomically)."""
        rows = self.rows()
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)

    def write_parquet(self, path: Path) -> bool:
        """Per-sample metrics as Parquet if pyarrow is installed; returns whether it was written."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return False
        with atomic_path(path) as tmp:
            pq.write_table(pa.Table.from_pylist(self.rows()), tmp)
        return True

    def write_heatmap(self, path: Path) -> bool:
        """For a 2-D grid: a heat map of the metric over (L_p, M_q), failures hatched. Returns whether written."""
        if not self.grid or len(self.grid["L_p"]) < 2 or len(self.grid["M_q"]) < 2:
            return False
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        lps, mqs = self.grid["L_p"], self.grid["M_q"]
        values = np.full((len(mqs), len(lps)), np.nan)
        failed = np.zeros_like(values, dtype=bool)
        for s in self.samples:
            i, j = mqs.index(s["params"]["M_q"]), lps.index(s["params"]["L_p"])
            b = self.badness(s)
            values[i, j] = b if math.isfinite(b) else np.nan
            failed[i, j] = not s["passed"]
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        mesh = ax.pcolormesh(lps, mqs, values, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=f"{self.axis()} {self.metric}")
        for i, mq in enumerate(mqs):
            for j, lp in enumerate(lps):
                if failed[i, j]:
                    ax.plot(lp, mq, "rx", markersize=10)
                if np.isnan(values[i, j]):
                    ax.text(lp, mq, "not settled", ha="center", va="bottom", color="red", fontsize=7)
        ax.set_xlabel("roll damping L_p [N m s/rad]")
        ax.set_ylabel("pitch damping M_q [N m s/rad]")
        ax.set_title(
            f"{self.scenario} ({self.travel}): {self.metric}; x: spec failed, blank: never settled", fontsize=9
        )
        with atomic_path(path, suffix=".png") as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
        return True


def sweep(
    *,
    scenario: Scenario | str,
    travel: str | None = None,
    tuning: Tuning | str | None = None,
    lp: tuple[float, float, int] | None = None,
    mq: tuple[float, float, int] | None = None,
    samples: int | None = None,
    seed: int = 0,
    points: Sequence[dict[str, float]] | None = None,
    executor: concurrent.futures.Executor | None = None,
    chunk_size: int = 64,
    duration: float | None = None,
    metric: str = "settling_time_s",
    nthread: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Fly ``scenario`` over a grid (``lp``/``mq`` as ``(A, B, N)``), ``samples`` random points, or ``points``.

    Parameters
    ----------
    scenario, travel, tuning, duration
        As :func:`heli_mj.sim.simulate.simulate`.
    lp, mq
        Grid axes ``(start, stop, n)``; an axis not given stays nominal.
    samples, seed
        Random points over both damping ranges instead of a grid.
    points
        Explicit ``{"L_p": .., "M_q": ..}`` points instead of either.
    executor
        Where chunks run (default: here, one after the other, each on all cores).
    chunk_size
        Samples per chunk (memory: each chunk holds its runs' signals).
    metric
        Ranking metric of the commanded axis (one of :data:`METRICS`).
    nthread
        Physics threads per chunk (0: all cores).
    progress
        Called as ``progress(done, total)`` after each chunk.
    """
    import time

    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning if tuning is not None else sc.tuning)
    if metric not in METRICS:
        raise ValueError(f"metric={metric!r} is not valid; valid: {', '.join(METRICS)}")
    if chunk_size < 1:
        raise ValueError(f"chunk_size={chunk_size} must be at least 1")
    chosen = [x is not None for x in ((lp or mq), samples, points)]
    if sum(chosen) != 1:
        raise ValueError("give exactly one of a grid (lp and/or mq), samples, or points")
    grid = None
    if points is not None:
        pts = [dict(p) for p in points]
    elif samples is not None:
        pts = random_points(n=samples, seed=seed)
    else:
        pts = grid_points(lp=lp, mq=mq)
        if len(pts) > MAX_SWEEP_POINTS:
            raise ValueError(f"the grid has {len(pts)} points, more than the {MAX_SWEEP_POINTS} a sweep accepts")
        grid = {"L_p": sorted({p["L_p"] for p in pts}), "M_q": sorted({p["M_q"] for p in pts})}
    for p in pts:
        try:
            Params(**p)
        except ParameterError as exc:
            raise ValueError(f"sweep point {p}: {exc}") from None
    seeds = [seed + i for i in range(len(pts))]
    tasks = [
        ChunkTask(
            scenario=sc,
            travel=travel,
            tuning=tun,
            points=tuple(pts[i : i + chunk_size]),
            seeds=tuple(seeds[i : i + chunk_size]),
            duration=duration,
            nthread=nthread,
        )
        for i in range(0, len(pts), chunk_size)
    ]
    start = time.perf_counter()
    outcomes: list[dict[str, Any]] = []
    mapped: Iterable[list[dict[str, Any]]] = (
        map(run_chunk, tasks) if executor is None else executor.map(run_chunk, tasks)
    )
    for chunk in mapped:
        outcomes.extend(chunk)
        if progress is not None:
            progress(len(outcomes), len(pts))
    rig = travel if travel is not None else sc.travel
    return SweepResult(
        scenario=sc.name,
        travel=rig,
        samples=outcomes,
        metric=metric,
        grid=grid,
        wall_time_s=time.perf_counter() - start,
    )
