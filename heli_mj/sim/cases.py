"""Flying scenarios and writing what they produced: CSV, NPZ, metrics JSON, summaries.

Every file is written to a temporary name beside its target and renamed when
complete (:func:`heli_mj.files.atomic_path`), so an interrupted run leaves no
half-written file.
"""

from __future__ import annotations

import csv
import json
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heli_mj.errors import InputError
from heli_mj.files import atomic_path
from heli_mj.plant.model import Travel, check_travel
from heli_mj.plant.params import Params
from heli_mj.sim.metrics import Metrics, compute_metrics
from heli_mj.sim.result import Precision, Result, RunInfo
from heli_mj.sim.run_facts import facts_block
from heli_mj.sim.scenario import Scenario, as_scenario
from heli_mj.sim.setup import RunOptions
from heli_mj.sim.simulate import simulate, simulate_options

__all__ = ["CSV_COLUMNS", "Case", "fly", "json_default", "write_csv", "write_json", "write_outputs"]

#: CSV columns: (header, signal, scale). Angles in degrees, voltages in V.
CSV_COLUMNS: tuple[tuple[str, str, float], ...] = (
    ("time_s", "time", 1.0),
    ("roll_deg", "phi", 180 / math.pi),
    ("pitch_deg", "theta", 180 / math.pi),
    ("travel_deg", "psi", 180 / math.pi),
    ("roll_ref_deg", "phi_ref", 180 / math.pi),
    ("pitch_ref_deg", "theta_ref", 180 / math.pi),
    ("roll_est_deg", "est_phi", 180 / math.pi),
    ("pitch_est_deg", "est_theta", 180 / math.pi),
    ("roll_meas_deg", "phi_meas", 180 / math.pi),
    ("pitch_meas_deg", "theta_meas", 180 / math.pi),
    ("travel_rate_deg_s", "psi_dot", 180 / math.pi),
    ("V_cyc", "V_cyc", 1.0),
    ("V_coll", "V_coll", 1.0),
    ("V_front", "V_front", 1.0),
    ("V_back", "V_back", 1.0),
    ("thrust_front_N", "thrust_front", 1.0),
    ("thrust_back_N", "thrust_back", 1.0),
    ("stop_contact", "stop_contact", 1.0),
)


@dataclass
class Case:
    """One flown scenario: its definition, result and metrics."""

    scenario: Scenario
    travel: Travel
    result: Result
    metrics: Metrics

    @property
    def info(self) -> RunInfo:
        """The run's facts, ``result.info`` (a flown case always has them)."""
        assert self.result.info is not None, "simulate() attaches a RunInfo to every result"
        return self.result.info

    @property
    def stem(self) -> str:
        """File stem ``<scenario>-<travel>``."""
        return f"{self.scenario.name}-{self.travel}"


def fly(*, scenario: Scenario | str, travel: str | None = None, **kwargs: Any) -> Case:
    """:func:`~heli_mj.sim.simulate.simulate` and :func:`~heli_mj.sim.metrics.compute_metrics` in one call.

    ``kwargs`` are :func:`~heli_mj.sim.simulate.simulate`'s (``duration``, ``tuning``, ``params``, ...).
    """
    sc = as_scenario(scenario)
    duration = kwargs.pop("duration", None)
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, numbers.Real):
            raise InputError(f"duration={duration!r} must be a number of seconds")
        sc = sc.with_duration(float(duration))
    result = simulate(scenario=sc, travel=None if travel is None else check_travel(travel), **kwargs)
    metrics = compute_metrics(result=result, scenario=sc)
    return Case(scenario=sc, travel=metrics.travel, result=result, metrics=metrics)


def fly_options(*, options: RunOptions, params: Params | None = None) -> Case:
    """:func:`fly` of a run whose options are resolved already (nothing loaded or checked again).

    The case's scenario is the one flown (``options.scenario``: its duration and controller as resolved).
    """
    result = simulate_options(options=options, params=params)
    metrics = compute_metrics(result=result, scenario=options.scenario)
    return Case(scenario=options.scenario, travel=metrics.travel, result=result, metrics=metrics)


def write_csv(*, result: Result, path: Path) -> None:
    """Write the run's main signals as CSV (see :data:`CSV_COLUMNS`)."""
    cols = [np.asarray(result[sig]) * scale for _, sig, scale in CSV_COLUMNS]
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([h for h, _, _ in CSV_COLUMNS])
        for row in zip(*cols, strict=True):
            writer.writerow([f"{v:.9g}" for v in row])


def write_json(*, obj: Any, path: Path) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    with atomic_path(path) as tmp, open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, default=json_default)
        fh.write("\n")


def json_default(obj: Any) -> Any:
    """``json.dump``'s ``default``: numpy arrays, scalars and booleans as plain Python."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer | np.bool_):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_outputs(
    *,
    case: Case,
    out_dir: Path,
    extras: list[Callable[[Case, Path], None]] | None = None,
    with_csv: bool = True,
    precision: Precision = "double",
) -> list[Path]:
    """Write ``<stem>.csv`` (unless ``with_csv=False``), ``<stem>.npz`` (signals in ``precision``,
    :meth:`~heli_mj.sim.result.Result.save_npz`) and ``<stem>.json`` (metrics, and the run's facts under ``"run"``:
    :mod:`heli_mj.sim.run_facts`) into ``out_dir``, and ``<stem>.alarms.csv`` where the health monitor raised
    any alarm."""
    out_dir.mkdir(parents=True, exist_ok=True)
    npz, metrics = out_dir / f"{case.stem}.npz", out_dir / f"{case.stem}.json"
    paths = [out_dir / f"{case.stem}.csv"] if with_csv else []
    if with_csv:
        write_csv(result=case.result, path=paths[0])
    case.result.save_npz(npz, precision=precision)
    spacing = float(case.result.time[1] - case.result.time[0]) if case.result.n > 1 else case.info.timestep_s
    write_json(obj={**case.metrics.as_dict(), "run": facts_block(info=case.info, sample_time_s=spacing)}, path=metrics)
    paths += [npz, metrics]
    if case.metrics.alarms:
        # The health monitor's alarms (heli_mj.sim.faults): time, kind, axis, value, detection delay.
        paths.append(out_dir / f"{case.stem}.alarms.csv")
        with atomic_path(paths[-1]) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["time_s", "kind", "axis", "value", "delay_s"])
            for a in case.metrics.alarms:
                delay = "" if a["delay_s"] is None else f"{a['delay_s']:.9g}"
                writer.writerow([f"{a['time_s']:.9g}", a["kind"], a["axis"], f"{a['value']:.9g}", delay])
    for extra in extras or []:
        extra(case, out_dir)
    return paths
