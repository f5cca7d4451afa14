"""Parameter sweeps: a grid or random samples of the damping ranges, in chunks, through an Executor.

A sweep flies one scenario on many plants (the controllers designed once at
nominal). Its unit of work, :func:`run_chunk`, is a pure function of a
:class:`ChunkTask` (picklable inputs in, plain dicts out), mapped through any
``concurrent.futures.Executor``: by default chunks run one after the other in
this process, each a :func:`heli_mj.sim.batch.simulate_batch` on all cores. On a
Dask distributed cluster pass ``scheduler="tcp://HOST:8786"`` (:func:`dask_executor`
connects, checks the workers and maps the chunks over them; the ``distributed`` extra,
``pip install "heli-mj[distributed]"``, on this machine and every worker), or pass any
other ``Executor`` (a Ray one, say) as ``executor``; the samples are the same either way.

Per-sample metrics are those of :func:`heli_mj.sim.metrics.compute_metrics`. The
*worst* sample is the one with the largest ``metric`` on the commanded axis
(default ``settling_time_s``; a run that never settles or stopped early counts as
infinitely bad).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import csv
import functools
import hashlib
import json
import math
import numbers
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.tuning import Tuning, load_tuning
from heli_mj.budget import MAX_POINTS, check_record
from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_stop, ensure_folder, folder_lock, signals_deferred, wait_results
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, ParameterError, Params
from heli_mj.sim.arguments import check_folder
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.cases import json_default, write_json
from heli_mj.sim.cluster import SCHEDULER_TIMEOUT_S, dask_executor
from heli_mj.sim.journal import check_appendable, read_journal, rewrite
from heli_mj.sim.metrics import compute_metrics
from heli_mj.sim.scenario import EXTERNAL, Scenario, as_scenario
from heli_mj.sim.setup import resolve_options, timestep_of
from heli_mj.sim.sweep_journal import check_header, sample_reader
from heli_mj.sim.sweep_result import SweepResult
from heli_mj.sim.user import controller_name, fly_controller_batch, resolve_controller

__all__ = [
    "MAX_SWEEP_POINTS",
    "METRICS",
    "SCHEDULER_TIMEOUT_S",
    "ChunkTask",
    "SweepResult",
    "check_range",
    "dask_executor",
    "grid_points",
    "parse_range",
    "random_points",
    "run_chunk",
    "sweep",
    "sweep_files",
]

#: The most points one sweep accepts (the study budget, :data:`heli_mj.budget.MAX_POINTS`).
MAX_SWEEP_POINTS = MAX_POINTS

#: Per-axis metrics a sweep can rank by (the commanded axis's).
METRICS = ("settling_time_s", "overshoot_pct", "iae_deg_s", "steady_state_error_deg", "rise_time_s")

_RANGES = {"L_p": L_P_RANGE, "M_q": M_Q_RANGE}


def parse_range(*, text: str, name: str) -> tuple[float, float, int]:
    """``"A:B:N"`` -> ``(A, B, N)``, checked by :func:`check_range` (the API's grid axes get the same check)."""
    if not isinstance(text, str):
        raise InputError(f"{name}={text!r} must be a string A:B:N (start, stop, number of points)")
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(f"{name}={text!r} must be A:B:N (start, stop, number of points)")
    try:
        a, b = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise InputError(f"{name}={text!r} must be A:B:N with numbers A, B and an integer N") from None
    return check_range(value=(a, b, n), name=name, shown=repr(text))


def check_range(*, value: Any, name: str, shown: str | None = None) -> tuple[float, float, int]:
    """One grid axis ``(A, B, N)`` checked: finite ``A <= B`` inside the report's range, ``1 <= N <= MAX``.

    The one check of a grid axis, for the CLI's ``--lp A:B:N`` (:func:`parse_range`) and the
    API's ``sweep(lp=(A, B, N))`` alike. ``name`` is ``lp``/``mq`` (or ``L_p``/``M_q``);
    ``shown`` how the caller wrote the value (default its ``repr``).

    Raises
    ------
    InputError
        Naming the axis, the value and what is valid.
    """
    label = f"{name}={shown if shown is not None else repr(value)}"
    if not isinstance(value, tuple | list) or len(value) != 3:
        raise InputError(f"{label} must be (A, B, N): start, stop, number of points")
    a, b, n = value
    for part, what in ((a, "A"), (b, "B")):
        if isinstance(part, bool) or not isinstance(part, numbers.Real):
            raise InputError(f"{label}: {what}={part!r} is not a number")
    if isinstance(n, bool) or not isinstance(n, numbers.Integral):
        raise InputError(f"{label}: N={n!r} must be a whole number of points")
    a, b, n = float(a), float(b), int(n)
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InputError(f"{label}: A and B must be finite")
    if a > b:
        raise InputError(f"{label}: A={a:g} is greater than B={b:g}")
    if n < 1:
        raise InputError(f"{label}: N={n} must be at least 1")
    if n > MAX_SWEEP_POINTS:
        raise InputError(f"{label}: N={n} is more than the {MAX_SWEEP_POINTS} points a sweep accepts")
    if n > 1 and a == b:
        raise InputError(f"{label}: N={n} points need A < B")
    field_name = {"lp": "L_p", "mq": "M_q"}.get(name, name)
    if field_name not in _RANGES:
        raise InputError(f"{label}: {name!r} is not a swept parameter; valid: lp, mq")
    lo, hi = _RANGES[field_name]
    if a < lo or b > hi:
        raise InputError(f"{label} leaves the report's range of {field_name}, [{lo:g}, {hi:g}]")
    return a, b, n


def _grid_size(lp: tuple[float, float, int] | None, mq: tuple[float, float, int] | None) -> int:
    """The number of grid points, from the axes' counts (checked before any point is built)."""
    n_lp = check_range(value=lp, name="lp")[2] if lp is not None else 1
    n_mq = check_range(value=mq, name="mq")[2] if mq is not None else 1
    total = n_lp * n_mq
    if total > MAX_SWEEP_POINTS:
        raise InputError(
            f"lp x mq: a grid of {n_lp} x {n_mq} = {total} points is more than the {MAX_SWEEP_POINTS} a sweep accepts"
        )
    return total


def grid_points(
    *, lp: tuple[float, float, int] | None, mq: tuple[float, float, int] | None, base: Params | None = None
) -> list[dict[str, float]]:
    """The grid's points (``L_p`` major, ``M_q`` minor); a missing axis stays at ``base``'s value (default nominal).

    The axes are checked (:func:`check_range`) and the point count (the product of the axes'
    counts) limited to :data:`MAX_SWEEP_POINTS` before any point is built.
    """
    _grid_size(lp, mq)
    nominal = base if base is not None else Params()
    lps = np.linspace(*check_range(value=lp, name="lp")) if lp is not None else np.array([nominal.L_p])
    mqs = np.linspace(*check_range(value=mq, name="mq")) if mq is not None else np.array([nominal.M_q])
    return [{"L_p": float(a), "M_q": float(b)} for a in lps for b in mqs]


def _check_count(value: Any, name: str, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{name}={value!r} must be a whole number")
    count = int(value)
    if count < lo or (hi is not None and count > hi):
        valid = f"between {lo} and {hi}" if hi is not None else f"at least {lo}"
        raise InputError(f"{name}={value!r} must be {valid}")
    return count


def random_points(*, n: int, seed: int) -> list[dict[str, float]]:
    """``n`` points drawn uniformly over both damping ranges (reproducible from ``seed``)."""
    _check_count(n, "samples", 1, MAX_SWEEP_POINTS)
    _check_count(seed, "seed", 0)
    rng = np.random.default_rng(seed)
    return [{"L_p": float(rng.uniform(*L_P_RANGE)), "M_q": float(rng.uniform(*M_Q_RANGE))} for _ in range(n)]


def _check_points(points: Any, base: Params) -> list[dict[str, float]]:
    """Explicit sweep points: a non-empty sequence of ``{"L_p": .., "M_q": ..}``, each a valid plant on ``base``."""
    if isinstance(points, str | bytes | dict) or not isinstance(points, Sequence | np.ndarray | Iterable):
        raise InputError(f"points={points!r} must be a sequence of {{'L_p': .., 'M_q': ..}} mappings")
    pts = list(points)
    if not pts:
        raise InputError("points=[] is empty: a sweep needs at least one point")
    if len(pts) > MAX_SWEEP_POINTS:
        raise InputError(f"points has {len(pts)} entries, more than the {MAX_SWEEP_POINTS} a sweep accepts")
    out = []
    for i, p in enumerate(pts):
        if not isinstance(p, Mapping) or set(p) != {"L_p", "M_q"}:
            raise InputError(f"points[{i}]={p!r} must be a mapping with exactly the keys 'L_p' and 'M_q'")
        try:
            base.replace(L_p=p["L_p"], M_q=p["M_q"], allow_out_of_range=False)
        except ParameterError as exc:
            raise InputError(f"points[{i}]={dict(p)}: {exc}") from None
        out.append({"L_p": float(p["L_p"]), "M_q": float(p["M_q"])})
    return out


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
    #: The plant every point varies (its rig; ``L_p``, ``M_q`` replaced per point), and the design's plant.
    base: Params = field(default_factory=Params)
    #: Your controller (:mod:`heli_mj.sim.user`): a ``"module:object"`` name (a worker imports it) or the object;
    #: None flies the scenario's design.
    controller: Any = None


def run_chunk(task: ChunkTask) -> list[dict[str, Any]]:
    """Fly one chunk (a pure function of ``task``): one dict per sample with its parameters, metrics, verdict."""

    params = [task.base.replace(L_p=pt["L_p"], M_q=pt["M_q"]) for pt in task.points]
    common: dict[str, Any] = {"scenario": task.scenario, "params": params, "travel": task.travel}
    common |= {
        "design_params": task.base,
        "seeds": list(task.seeds),
        "duration": task.duration,
        "nthread": task.nthread,
    }
    if task.controller is not None:
        results = [c.result for c in fly_controller_batch(controller=task.controller, **common)]
    else:
        results = simulate_batch(tuning=task.tuning, **common)
    out = []
    for pt, seed, res in zip(task.points, task.seeds, results, strict=True):
        m = compute_metrics(result=res, scenario=task.scenario)
        out.append({"params": dict(pt), "seed": seed, "metrics": m.as_dict(), "passed": m.passed, "status": res.status})
    return out


def sweep_files(*, folder: Path, scenario: str, travel: str) -> dict[str, Path]:
    """The files a sweep of ``scenario`` on the ``travel`` rig writes into ``folder``, by kind.

    ``csv`` (one row a sample), ``samples`` (JSON lines: a header, then every finished sample's
    full record: the journal ``resume`` continues from), ``json`` (the summary, ``"partial"``
    until the last sample), ``parquet`` (with pyarrow) and ``png`` (the heat map of a 2-D grid),
    the last two written when the sweep completes.
    """
    stem = f"sweep-{scenario}-{travel}"
    return {
        "csv": folder / f"{stem}.csv",
        "samples": folder / f"{stem}.samples.jsonl",
        "json": folder / f"{stem}.json",
        "parquet": folder / f"{stem}.parquet",
        "png": folder / f"{stem}.png",
    }


class _Journal:
    """A sweep's files in its output folder, kept valid after every chunk.

    After each chunk (stop signals held back until it is written): its samples are appended
    to the JSON-lines journal and flushed to disk, its rows appended to the CSV, and the
    summary JSON rewritten with ``"partial": true`` and ``n_samples`` of ``n_total``.
    """

    def __init__(
        self,
        *,
        folder: Path,
        identity: dict[str, Any],
        result: SweepResult,
        points: Sequence[dict[str, float]],
        seeds: Sequence[int],
    ) -> None:
        self.paths = sweep_files(folder=folder, scenario=result.scenario, travel=result.travel)
        self.identity = identity
        self.points, self.seeds = points, seeds
        self.result = result
        self.fieldnames: list[str] | None = None

    def start(self) -> None:
        """A fresh sweep: the journal holds only its header; older files of this sweep's name go."""
        with signals_deferred():
            for kind in ("csv", "parquet", "png"):
                with contextlib.suppress(FileNotFoundError):
                    self.paths[kind].unlink()
            with atomic_path(self.paths["samples"]) as tmp, open(tmp, "w") as fh:
                fh.write(json.dumps({"sweep": self.identity}) + "\n")
            self._write_summary()

    def load(self) -> dict[int, dict[str, Any]]:
        """The finished samples of the partial sweep on disk, by index (``InputError`` if it is another sweep).

        Every line is checked (:mod:`heli_mj.sim.sweep_journal`): a bad one is dropped (said on stderr) and its
        sample flown again; the journal is rewritten only if a line was dropped.
        """
        path = self.paths["samples"]
        journal = read_journal(
            path,
            what="sweep journal",
            header=functools.partial(check_header, path=str(path)),
            record=sample_reader(points=self.points, seeds=self.seeds),
            key=lambda rec: rec[0],
        )
        for key, value in self.identity.items():
            if journal.header.get(key) != value:
                raise InputError(
                    f"resume: the partial sweep in {str(path)!r} differs in "
                    f"{_what_differs(key, journal.header.get(key), value)}"
                    "; give the same scenario, rig, tuning, duration, points and seed, or drop --resume"
                )
        check_appendable(path, what="sweep journal")
        done = dict(rec for _, rec in journal.records)
        if journal.dropped:
            print(journal.note(), file=sys.stderr)
        with signals_deferred():
            rewrite(journal)
            self.result.samples = [done[i] for i in sorted(done)]
            self._rewrite_csv()
            self._write_summary()
        return done

    def append(self, indexed: list[tuple[int, dict[str, Any]]]) -> None:
        """Record one finished chunk (journal, CSV, summary), all or nothing as far as signals go."""

        with signals_deferred():
            with open(self.paths["samples"], "a") as fh:
                fh.writelines(
                    json.dumps({"index": index, **sample}, default=json_default) + "\n" for index, sample in indexed
                )
                fh.flush()
                os.fsync(fh.fileno())
            rows = SweepResult(
                scenario=self.result.scenario,
                travel=self.result.travel,
                samples=[s for _, s in indexed],
                metric=self.result.metric,
                commanded_axis=self.result.commanded_axis,
            ).rows()
            new = not self.paths["csv"].exists()
            with open(self.paths["csv"], "a", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
                if new:
                    writer.writeheader()
                writer.writerows(rows)
            self._write_summary()

    def finish(self) -> list[Path]:
        """The complete sweep: Parquet and heat map too, the summary without ``partial``; returns the files."""
        written = [self.paths["csv"], self.paths["samples"]]
        if self.result.samples and self.result.write_parquet(self.paths["parquet"]):
            written.append(self.paths["parquet"])
        if self.result.write_heatmap(self.paths["png"]):
            written.append(self.paths["png"])
        self._write_summary()
        written.append(self.paths["json"])
        return written

    def _rewrite_csv(self) -> None:
        if not self.result.samples:
            with contextlib.suppress(FileNotFoundError):
                self.paths["csv"].unlink()
            return
        self.result.write_csv(self.paths["csv"])

    def _write_summary(self) -> None:

        summary = {k: v for k, v in self.result.as_dict().items() if k != "samples"}
        summary["files"] = {k: p.name for k, p in self.paths.items()}
        write_json(obj=summary, path=self.paths["json"])


def _what_differs(key: str, old: Any, new: Any) -> str:
    """``"seed: 3 there, 4 here"``, or for a scenario / tuning the fields of it that differ."""
    if key == "points_sha256":
        return "its points (another grid, sample count or point list)"
    if isinstance(old, dict) and isinstance(new, dict):
        if old.get("name") != new.get("name"):
            return f"{key}: {old.get('name')!r} there, {new.get('name')!r} here"
        parts = [
            f"{k}: {old.get(k)!r} there, {new.get(k)!r} here" if not isinstance(new.get(k), dict | list) else k
            for k in sorted({*old, *new})
            if old.get(k) != new.get(k)
        ]
        return f"{key} {new.get('name')!r} ({'; '.join(parts)})"
    return f"{key}: {old!r} there, {new!r} here"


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
    params: Params | None = None,
    executor: concurrent.futures.Executor | None = None,
    scheduler: str | None = None,
    scheduler_timeout: float = SCHEDULER_TIMEOUT_S,
    chunk_size: int = 64,
    duration: float | None = None,
    metric: str = "settling_time_s",
    nthread: int = 0,
    progress: Callable[[int, int], None] | None = None,
    out: Path | str | None = None,
    resume: bool = False,
    holder: str | None = None,
    controller: Any = None,
) -> SweepResult:
    """Fly ``scenario`` over a grid (``lp``/``mq`` as ``(A, B, N)``), ``samples`` random points, or ``points``.

    Parameters
    ----------
    scenario, travel, tuning, duration
        As :func:`heli_mj.sim.simulate.simulate`.
    lp, mq
        Grid axes ``(start, stop, n)``; an axis not given stays nominal.
    samples, seed
        Random points over both damping ranges instead of a grid. ``seed`` also seeds the
        noise: sample ``i`` flies with seed ``seed + i``.
    points
        Explicit ``{"L_p": .., "M_q": ..}`` points instead of either.
    params
        The plant the points vary (default the report's nominal rig), e.g. another rig's
        ``load_rig(NAME).params()``: each sample is it with the point's ``L_p`` and ``M_q``,
        and the controllers are designed for it.
    executor
        Where chunks run (default: here, one after the other, each on all cores).
    scheduler, scheduler_timeout
        Instead of ``executor``: the address of a Dask distributed scheduler
        (``tcp://HOST:8786``) whose workers fly the chunks (:func:`dask_executor`, which
        connects, waiting at most ``scheduler_timeout`` s, once every other argument is
        checked and before any chunk flies or ``out`` is created). The samples are those of
        the local run.
    chunk_size
        Samples per chunk (memory: each chunk holds its runs' signals).
    metric
        Ranking metric of the commanded axis (one of :data:`METRICS`).
    nthread
        Physics threads per chunk (0: all cores).
    progress
        Called as ``progress(done, total)`` after each chunk (and once at the start of a resumed sweep).
    out
        A folder to keep the sweep in, written as it goes (see :func:`sweep_files`): after every
        chunk the CSV, the sample journal and the summary JSON hold every finished sample, the
        summary marked ``"partial": true`` until the last one. An interrupted sweep (a stop
        signal, an error in a later chunk) leaves them valid. The folder is locked while the
        sweep runs (:func:`heli_mj.files.folder_lock`).
    resume
        With ``out``: continue the partial sweep found there, flying only the samples it lacks
        (``InputError`` naming what differs if it was another sweep: scenario, rig, tuning,
        duration, seed or points). Starts afresh if ``out`` holds no such sweep.
    holder
        How the folder's lock names this writer (default: this call and the program).
    controller
        Your own controller (:mod:`controllers.protocol`) instead of the scenario's design: its
        ``"module:object"`` name (what a Dask worker can import) or the object; ``tuning`` is then unused.

    Returns
    -------
    SweepResult
        Every sample in point order (those of a resumed sweep read back from its journal);
        ``files`` lists what was written into ``out``; ``wall_time_s`` is this call's flying time.
    """
    sc = as_scenario(scenario)
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning if tuning is not None else sc.tuning)
    if metric not in METRICS:
        raise InputError(f"metric={metric!r} is not valid; valid: {', '.join(METRICS)}")
    chunk_size = _check_count(chunk_size, "chunk_size", 1)
    seed = _check_count(seed, "seed", 0)
    nthread = _check_count(nthread, "nthread", 0)
    if progress is not None and not callable(progress):
        raise InputError(f"progress={progress!r} must be callable as progress(done, total) or None")
    if params is not None and not isinstance(params, Params):
        raise InputError(f"params={params!r} must be a Params (e.g. load_rig(NAME).params()) or None")
    base = params if params is not None else Params()
    if controller is not None:
        resolve_controller(controller=controller)  # imported and checked before any work
    pts, grid = _sweep_points(
        sc=sc,
        travel=travel,
        tun=tun,
        lp=lp,
        mq=mq,
        samples=samples,
        seed=seed,
        points=points,
        base=base,
        chunk_size=chunk_size,
        duration=duration,
        controller=controller,
    )
    if resume and out is None:
        raise InputError("resume=True needs out= (the folder holding the partial sweep)")
    out = check_folder(out) if out is not None else None
    if scheduler is not None and executor is not None:
        raise InputError(f"give executor= or scheduler={scheduler!r}, not both")
    with contextlib.ExitStack() as stack:
        if scheduler is not None:  # connect once every argument is checked, before any chunk flies or out is made
            executor = stack.enter_context(dask_executor(address=scheduler, timeout=scheduler_timeout))
        return _sweep_flown(
            sc=sc,
            travel=travel,
            tun=tun,
            pts=pts,
            grid=grid,
            seed=seed,
            base=base,
            metric=metric,
            executor=executor,
            chunk_size=chunk_size,
            duration=duration,
            nthread=nthread,
            progress=progress,
            out=out,
            resume=resume,
            holder=holder,
            controller=controller,
        )


def _sweep_flown(
    *,
    sc: Scenario,
    travel: str | None,
    tun: Tuning,
    pts: list[dict[str, float]],
    grid: dict[str, list[float]] | None,
    seed: int,
    base: Params,
    metric: str,
    executor: concurrent.futures.Executor | None,
    chunk_size: int,
    duration: float | None,
    nthread: int,
    progress: Callable[[int, int], None] | None,
    out: Path | None,
    resume: bool,
    holder: str | None,
    controller: Any = None,
) -> SweepResult:
    """Fly checked points, in ``out``'s journal when given (locked, resumable)."""
    rig = travel if travel is not None else sc.travel
    result = SweepResult(
        scenario=sc.name,
        travel=rig,
        samples=[],
        metric=metric,
        grid=grid,
        n_total=len(pts),
        commanded_axis=sc.commanded_axes[0] if sc.commanded_axes else "roll",
    )
    fly = functools.partial(
        _fly,
        sc=sc,
        travel=travel,
        tun=tun,
        pts=pts,
        seeds=[seed + i for i in range(len(pts))],
        base=base,
        executor=executor,
        chunk_size=chunk_size,
        duration=duration,
        nthread=nthread,
        progress=progress,
        controller=controller,
    )
    if out is None:
        return fly(result=result, done={}, journal=None)
    flown = sc if duration is None else sc.with_duration(float(duration))
    identity = {
        "scenario": flown.as_dict(),
        "travel": rig,
        "tuning": tun.as_dict(),
        "seed": seed,
        "n_points": len(pts),
        "points_sha256": hashlib.sha256(json.dumps([[p["L_p"], p["M_q"]] for p in pts]).encode()).hexdigest(),
    }
    if base != Params():  # another rig or plant (a default sweep's journal stays as it was)
        identity["plant"] = base.as_dict()
    if controller is not None:  # your controller, by the name a run's info gives it
        identity["controller"] = controller_name(controller=controller)
    command = holder if holder is not None else f"heli_mj.sim.sweep.sweep(scenario={sc.name!r}) in {sys.argv[0]!r}"
    folder = ensure_folder(out)
    with folder_lock(folder, command=command):
        journal = _Journal(
            folder=folder, identity=identity, result=result, points=pts, seeds=[seed + i for i in range(len(pts))]
        )
        done: dict[int, dict[str, Any]] = {}
        if resume and journal.paths["samples"].exists():
            done = journal.load()
        else:
            journal.start()
        result = fly(result=result, done=done, journal=journal)
        result.files = journal.finish()
    return result


def _sweep_points(
    *,
    sc: Scenario,
    travel: str | None,
    tun: Tuning,
    lp: tuple[float, float, int] | None,
    mq: tuple[float, float, int] | None,
    samples: int | None,
    seed: int,
    points: Sequence[dict[str, float]] | None,
    base: Params,
    chunk_size: int,
    duration: float | None,
    controller: Any = None,
) -> tuple[list[dict[str, float]], dict[str, list[float]] | None]:
    """A sweep's points and (for a grid) its axes, the size of the work checked before any point is built."""
    chosen = [lp is not None or mq is not None, samples is not None, points is not None]
    if sum(chosen) != 1:
        raise InputError("give exactly one of a grid (lp and/or mq), samples, or points")
    timestep = timestep_of(base)
    opts = resolve_options(
        scenario=sc,
        travel=travel,
        tuning=tun,
        duration=duration,
        timestep=timestep,
        controller=EXTERNAL if controller is not None else None,
    )
    if points is not None:
        pts_checked = _check_points(points, base)
        n_points = len(pts_checked)
    elif samples is not None:
        n_points = _check_count(samples, "samples", 1, MAX_SWEEP_POINTS)
    else:
        n_points = _grid_size(lp, mq)
    check_record(
        duration=opts.duration,
        timestep=timestep,
        nsim=min(chunk_size, n_points),
        what=f"chunk_size={chunk_size} (samples per chunk, of {n_points})",
    )
    if points is not None:
        return pts_checked, None
    if samples is not None:
        return random_points(n=n_points, seed=seed), None
    pts = grid_points(lp=lp, mq=mq, base=base)
    return pts, {"L_p": sorted({p["L_p"] for p in pts}), "M_q": sorted({p["M_q"] for p in pts})}


def _fly(
    *,
    result: SweepResult,
    sc: Scenario,
    travel: str | None,
    tun: Tuning,
    pts: list[dict[str, float]],
    seeds: list[int],
    base: Params,
    done: dict[int, dict[str, Any]],
    journal: _Journal | None,
    executor: concurrent.futures.Executor | None,
    chunk_size: int,
    duration: float | None,
    nthread: int,
    progress: Callable[[int, int], None] | None,
    controller: Any = None,
) -> SweepResult:
    """Fly the points not in ``done`` in chunks; record each chunk as it finishes; samples in point order."""
    import time

    todo = [i for i in range(len(pts)) if i not in done]
    batches = [todo[k : k + chunk_size] for k in range(0, len(todo), chunk_size)]
    tasks = [
        ChunkTask(
            scenario=sc,
            travel=travel,
            tuning=tun,
            points=tuple(pts[i] for i in batch),
            seeds=tuple(seeds[i] for i in batch),
            duration=duration,
            nthread=nthread,
            base=base,
            controller=controller,
        )
        for batch in batches
    ]
    start = time.perf_counter()
    outcomes = dict(done)
    if progress is not None and done:
        progress(len(outcomes), len(pts))
    with contextlib.ExitStack() as stack:  # an early end (a stop, an error) cancels the chunks not started
        mapped: Iterable[list[dict[str, Any]]] = (
            map(run_chunk, tasks)
            if executor is None
            else stack.enter_context(contextlib.closing(wait_results([executor.submit(run_chunk, t) for t in tasks])))
        )
        for batch, chunk in zip(batches, mapped, strict=False):
            indexed = list(zip(batch, chunk, strict=True))
            outcomes.update(indexed)
            result.samples = [outcomes[i] for i in sorted(outcomes)]
            result.wall_time_s = time.perf_counter() - start
            if journal is not None:
                journal.append(indexed)
            if progress is not None:
                progress(len(outcomes), len(pts))
            check_stop()  # a safe point between chunks
    result.samples = [outcomes[i] for i in sorted(outcomes)]
    result.wall_time_s = time.perf_counter() - start
    return result
