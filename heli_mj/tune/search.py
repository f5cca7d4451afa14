"""Searching the tuning weights for the best worst case over the box.

The search variable is ``x``, the base-10 logarithms of the eight weights:

=====  =========================  ==========================================
index  name                       unit of the weight
=====  =========================  ==========================================
0      ``roll.rho``               1/V^2 (against Q = C^T C in 1/rad^2)
1      ``roll.r_ww``              V^2 s
2      ``roll.r_vv``              rad^2 s
3      ``roll.int_penalty``       1/(rad^2 s^2)
4..7   the same for ``pitch``
=====  =========================  ==========================================

bounded to ``baseline +- span`` decades (default 2, around Table 3).
:func:`scipy.optimize.differential_evolution` (fixed seed, the baseline in its first
population, ``polish=False``, evaluations one at a time in this process: each one's runs
already fill every core) minimises :func:`heli_mj.tune.score.evaluate`'s value.

Every evaluation is appended to a JSONL log (one object per line, flushed), after a header
line naming the plan, the bounds and the seed. A stopped search resumes from its log: the
same seed makes differential evolution ask for the same candidates in the same order, and
those in the log are answered from it without flying them again. ``budget`` caps the
evaluations (the search stops with the best candidate so far when it is spent).
"""

from __future__ import annotations

import json
import math
import numbers
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import differential_evolution

from controllers.tuning import AXES, TRAVEL_KEYS, AxisTuning, TravelTuning, Tuning, load_tuning
from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_stop
from heli_mj.progress import echo
from heli_mj.progress import task as progress_task
from heli_mj.tune.defaults import BUDGET, MAX_SPAN, POPSIZE, SEED, SPAN
from heli_mj.tune.log import read_log
from heli_mj.tune.score import COUPLED, NominalTargets, Plan, Score, evaluate, nominal_targets

__all__ = [
    "KEYS",
    "SearchResult",
    "bounds_around",
    "search",
    "to_tuning",
    "to_vector",
    "tuning_toml",
]

#: The weights of one axis, in the search vector's order.
KEYS = ("rho", "r_ww", "r_vv", "int_penalty")
LOG_VERSION = 1


def to_vector(tuning: Tuning, *, coupled: bool = False) -> NDArray[np.float64]:
    """The eight log10 weights of ``tuning`` (see the module's table); ``r_ww = 0`` is refused.

    ``coupled``: instead the log10 of its ``[travel]`` table, :data:`controllers.tuning.TRAVEL_KEYS`'
    order (17 values: Bryson scales in deg, deg/s, rad/s, deg s, V, and noise intensities).
    """
    if coupled:
        if tuning.travel is None:
            raise InputError(f"tuning {tuning.name!r} has no [travel] table; the coupled design's search needs one")
        return np.log10(np.array([tuning.travel.as_dict()[k] for k in TRAVEL_KEYS], dtype=float))
    vals = [getattr(tuning.axis(a), k) for a in AXES for k in KEYS]
    if min(vals) <= 0:
        raise InputError(f"tuning {tuning.name!r} has a zero weight; the search works on log-weights (all > 0)")
    return np.log10(np.array(vals, dtype=float))


def to_tuning(
    x: NDArray[np.float64],
    *,
    name: str,
    description: str = "",
    travel: Any = None,
    like: Tuning | None = None,
    rig: str = "report",
) -> Tuning:
    """The tuning whose log10 weights are ``x``; the rest carried over.

    ``x`` of 8 values (the module's order): the axes' weights, with ``travel`` as the ``[travel]``
    table. ``x`` of ``len(TRAVEL_KEYS)`` values: the ``[travel]`` table, with ``like``'s axes.
    ``rig`` is the rig it was searched on (:attr:`controllers.tuning.Tuning.rig`).
    """
    w = [float(10.0**v) for v in np.asarray(x, dtype=float)]
    if len(w) == len(TRAVEL_KEYS):
        if like is None:
            raise InputError("to_tuning: a [travel] vector needs like=, the tuning whose axes it keeps")
        return Tuning(
            name=name,
            description=description,
            roll=like.roll,
            pitch=like.pitch,
            travel=TravelTuning(**dict(zip(TRAVEL_KEYS, w, strict=True))),
            rig=rig,
        )
    axes = {
        a: AxisTuning.from_mapping(dict(zip(KEYS, w[4 * i : 4 * i + 4], strict=True)), where="AxisTuning")
        for i, a in enumerate(AXES)
    }
    return Tuning(name=name, description=description, roll=axes["roll"], pitch=axes["pitch"], travel=travel, rig=rig)


def bounds_around(x0: NDArray[np.float64], *, span: float) -> list[tuple[float, float]]:
    """``[(x0_i - span, x0_i + span)]``, decades (``0 < span <=`` :data:`MAX_SPAN`)."""
    if isinstance(span, bool) or not isinstance(span, numbers.Real) or not 0 < float(span) <= MAX_SPAN:
        raise InputError(f"span={span!r} is not valid; valid: a number of decades in (0, {MAX_SPAN:g}]")
    return [(float(v - span), float(v + span)) for v in x0]


def _fmt_weights(t: Tuning) -> str:
    return "; ".join(f"{a}: " + ", ".join(f"{k}={getattr(t.axis(a), k):.4g}" for k in KEYS) for a in AXES)


def tuning_toml(*, tuning: Tuning, comments: list[str]) -> str:
    """``tuning`` as a tuning file (:mod:`controllers.tuning`'s format), ``comments`` as ``#`` lines on top.

    Values are written with ``repr`` (exact round trip); the ``[travel]`` table is kept if present.
    """
    lines = [f"# {c}" if c else "#" for c in comments]
    desc = tuning.description.replace("\\", "\\\\").replace('"""', '\\"\\"\\"')
    lines += [f'description = """\\\n{desc}"""']
    if tuning.rig != "report":
        lines.append(f"rig = {tuning.rig!r}")
    lines.append("")
    for axis in AXES:
        lines.append(f"[{axis}]")
        lines += [f"{k} = {getattr(tuning.axis(axis), k)!r}" for k in KEYS]
        lines.append("")
    if tuning.travel is not None:
        lines.append("[travel]")
        lines += [f"{k} = {v!r}" for k, v in tuning.travel.as_dict().items()]
        lines.append("")
    return "\n".join(lines)


@dataclass
class SearchResult:
    """The search's outcome.

    Attributes
    ----------
    best_x : ndarray
        The best log10 weights found (8, the module's order).
    best : Score
        Its score.
    baseline : Score
        The baseline tuning's score on the same plan.
    evaluations : int
        Candidates scored (the log's count, resumed ones included).
    flown : int
        Candidates scored in this call (not answered from the log).
    wall_time_s : float
        This call's wall time, s.
    stopped : str
        Why the search ended: ``"converged"``, ``"maxiter"`` or ``"budget"``.
    targets : NominalTargets or None
    """

    best_x: NDArray[np.float64]
    best: Score
    baseline: Score
    evaluations: int
    flown: int
    wall_time_s: float
    stopped: str
    targets: NominalTargets | None


class _BudgetSpent(Exception):
    """Raised from the objective when the evaluation budget is spent (ends the optimiser's loop)."""


def _key(x: NDArray[np.float64]) -> tuple[float, ...]:
    return tuple(float(v) for v in x)


def search(
    *,
    plan: Plan,
    baseline: Tuning | str = "table3",
    budget: int = BUDGET,
    seed: int = SEED,
    span: float = SPAN,
    popsize: int = POPSIZE,
    log: Path | None = None,
    resume: bool = False,
    nominal: bool = True,
    nthread: int = 0,
    progress: Callable[[str], None] | None = None,
) -> SearchResult:
    """Differential evolution on the log-weights, scored by :func:`heli_mj.tune.score.evaluate`.

    Parameters
    ----------
    plan
        Scenarios, rig, controller, box and points (:meth:`Plan.make`).
    baseline
        The tuning the bounds are centred on, seeded into the first population, scored for
        the "before" and (``nominal``) whose nominal settling times become the targets.
    budget
        Most candidates scored (>= 1; the baseline's own score is not counted).
    seed
        Differential evolution's seed (the plan's sample has its own).
    span
        Half-width of the log-bounds, decades.
    popsize
        Population multiplier (population ``popsize x 8``, >= 1).
    log
        The JSONL log's path (``None``: no log, no resume).
    resume
        Continue from ``log`` (its header must match this search's).
    nominal
        Judge the nominal targets (:class:`~heli_mj.tune.score.NominalTargets`).
    nthread
        Threads of each batch (0: all cores).
    progress
        Called with a line of text per evaluation.

    Raises
    ------
    InputError
        ``budget`` < 1, bad ``seed``/``span``/``popsize``, ``resume`` without ``log``, a log
        that does not match.
    """
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise InputError(f"budget={budget!r} is not valid; valid: an integer >= 1 (candidates to score)")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise InputError(f"seed={seed!r} is not valid; valid: an integer in [0, 2**32 - 1] (NumPy's seeds)")
    if isinstance(popsize, bool) or not isinstance(popsize, int) or popsize < 1:
        raise InputError(f"popsize={popsize!r} is not valid; valid: an integer >= 1")
    if resume and log is None:
        raise InputError("resume=True needs log=, the search's JSONL log")
    if resume and not Path(log).is_file():  # type: ignore[arg-type]
        raise InputError(f"--resume: no log at {log}; start a new search without --resume")
    base = baseline if isinstance(baseline, Tuning) else load_tuning(baseline)
    coupled = plan.controller in COUPLED
    x0 = to_vector(base, coupled=coupled)
    bounds = bounds_around(x0, span=span)
    say = progress or (lambda _line: None)
    t_start = time.perf_counter()

    with progress_task(f"scoring the baseline {base.name}"):
        targets = nominal_targets(plan=plan, baseline=base, nthread=nthread) if nominal and plan.has_nominal else None
        before = evaluate(plan=plan, tuning=base, targets=targets, nthread=nthread)
    say(f"baseline {base.name}: score {before.value:.4g} ({_describe(before)})")

    header = {
        "kind": "header",
        "version": LOG_VERSION,
        "plan": plan.as_dict(),
        "baseline": base.as_dict(),
        "bounds": bounds,
        "seed": seed,
        "popsize": popsize,
        "nominal_targets": None if targets is None else targets.as_dict(),
    }
    cache = read_log(Path(log), header={k: v for k, v in header.items() if k != "kind"}) if resume and log else {}
    if log is not None and not resume:
        Path(log).parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as fh:
            fh.write(json.dumps(header) + "\n")
    state: dict[str, Any] = {"n": 0, "flown": 0, "best": math.inf, "best_x": x0, "best_score": before}

    def objective(x: NDArray[np.float64]) -> float:
        check_stop()  # a safe point between evaluations
        if state["n"] >= budget:
            raise _BudgetSpent
        state["n"] += 1
        key = _key(x)
        rec = cache.get(key)
        if rec is not None:
            score = rec
        else:
            cand = to_tuning(x, name="candidate", travel=base.travel, like=base)
            score = evaluate(plan=plan, tuning=cand, targets=targets, nthread=nthread)
            state["flown"] += 1
            if log is not None:
                line = json.dumps({"kind": "eval", "n": state["n"], "x": list(key), "score": score.as_dict()})
                with open(log, "a") as fh:
                    fh.write(line + "\n")
                    fh.flush()
                    os.fsync(fh.fileno())
        if score.value < state["best"]:
            state.update(best=score.value, best_x=np.array(key), best_score=score)
        bar.advance(note=f"best so far {state['best']:.4g}")
        say(
            f"[{state['n']}/{budget}] {'log' if rec is not None else score.stage:>9} score {score.value:10.4g}  "
            f"best {state['best']:.4g} ({_describe(state['best_score'])})"
        )
        return score.value

    stopped = "budget"
    try:
        with progress_task("tune: candidates", total=budget, unit="evaluated") as bar:
            res = differential_evolution(
                objective,
                bounds,
                seed=seed,
                popsize=popsize,
                maxiter=max(1, math.ceil(budget / (popsize * len(x0)))),
                init="sobol" if popsize * len(x0) >= 2 else "latinhypercube",
                x0=x0,
                polish=False,
                tol=0.0,
                atol=0.0,
                updating="immediate",
                workers=1,
            )
        stopped = "maxiter" if not res.success or "maximum" in str(res.message).lower() else "converged"
    except _BudgetSpent:
        pass
    best_score: Score = state["best_score"]
    best_x = state["best_x"]
    if before.value <= best_score.value:
        best_x, best_score = x0, before
    return SearchResult(
        best_x=np.asarray(best_x, dtype=float),
        best=best_score,
        baseline=before,
        evaluations=state["n"],
        flown=state["flown"],
        wall_time_s=time.perf_counter() - t_start,
        stopped=stopped,
        targets=targets,
    )


def _describe(s: Score) -> str:
    if s.stage == "design":
        return "no design for these weights"
    if s.stage == "linear":
        return f"linear screen: {s.linear['unstable']}/{s.linear['n']} grid points unstable"
    w = ", ".join(f"{a} {'never' if v is None else f'{v:.3g} s'}" for a, v in s.worst_settling_s.items())
    return f"{s.failures} failure(s), {s.runs_passed}/{s.runs} runs pass, worst settling {w}"


def write_text(path: Path, text: str) -> None:
    """Write ``text`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)


def stderr_progress(line: str) -> None:
    """Progress printer: one line on stderr, flushed (above the progress display on a terminal)."""
    echo(line, err=True)
