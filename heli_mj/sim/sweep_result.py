"""What a sweep gives: :class:`SweepResult`, its samples, summary, worst case and the files it writes.

:func:`heli_mj.sim.sweep.sweep` fills one; its rows go to CSV and (with pyarrow) Parquet, a 2-D grid
to a heat map.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from heli_mj.files import atomic_path

__all__ = ["SweepResult"]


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
    n_total: int | None = None
    files: list[Path] = field(default_factory=list)
    #: The scenario's commanded axis, the one ranked (kept here: a scenario file need not be shipped).
    commanded_axis: str = "roll"

    @property
    def n_samples(self) -> int:
        """Number of samples done."""
        return len(self.samples)

    @property
    def partial(self) -> bool:
        """Whether the sweep stopped before every point was flown (``n_samples < n_total``)."""
        return self.n_total is not None and self.n_samples < self.n_total

    @property
    def pass_rate(self) -> float:
        """Fraction of samples that met every spec."""
        return sum(s["passed"] for s in self.samples) / max(len(self.samples), 1)

    def axis(self) -> str:
        """The scenario's commanded axis (the one ranked)."""
        return self.commanded_axis

    def badness(self, sample: dict[str, Any]) -> float:
        """The ranking value of a sample: its metric, infinite if unset or the run stopped early."""
        if sample["status"] != "ok":
            return math.inf
        value = sample["metrics"]["axes"][self.axis()][self.metric]
        return math.inf if value is None else float(value)

    @property
    def worst(self) -> dict[str, Any] | None:
        """The worst sample: its parameters, the metric, its value (``inf``: never settled / unstable).

        ``None`` for a sweep with no sample done yet (a partial one).
        """
        if not self.samples:
            return None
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
        """The CLI's JSON: ``n_samples`` (done), ``n_total``, ``partial``, ``pass_rate``, ``worst``, the grid, ``samples``."""
        worst = None if self.worst is None else dict(self.worst)
        if worst is not None and math.isinf(worst["value"]):
            worst["value"] = None
            worst["note"] = "never settled or stopped early"
        return {
            "scenario": self.scenario,
            "travel": self.travel,
            "partial": self.partial,
            "n_samples": self.n_samples,
            "n_total": self.n_total if self.n_total is not None else self.n_samples,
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
