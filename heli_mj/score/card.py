"""A controller's score on a suite: every case flown through the batch machinery, one number, one table.

The score
---------
Each run ``k`` (one case on one plant with one seed) gets a value :math:`s_k \\in [0, 1]`:

.. math::

    s_k = \\begin{cases} 0 & \\text{a spec missed, the run stopped early, or the controller cannot fly it} \\\\
        1 - \\tfrac12 \\min(1, J_k) - \\tfrac12 \\min(1, E_k) & \\text{otherwise} \\end{cases}

    J_k = \\frac{1}{|A|} \\sum_{a \\in A} \\frac{\\int_{t_a}^{T} (t - t_a)\\, |r_a - y_a|\\, dt}
          {\\max(|\\Delta r_a|, 1^\\circ)\\, \\tau^2}, \\qquad
    E_k = \\frac{\\int_0^T \\left(V_{cyc}^2 + (V_{coll} - V_{coll,0})^2\\right) dt}{V_{ref}^2\\, T}

``J`` is the ITAE (deg s^2) of the commanded axes ``A`` (each from its last step ``t_a``, of size
``Delta r_a``; a case stepping nothing: the held roll and pitch from ``t = 0``, roll left out for a
controller following travel, whose roll is an inner variable), normalised by the ITAE of a first-order
response with time constant :data:`TAU_S` (2 s), :math:`|\\Delta r| \\tau^2`: such a response loses half a
point. ``E`` is the mean squared control voltage (deviation from the design point) over :data:`V_REF`
(1 V) squared: 1 V rms for the whole run loses the other half. A group's score is its runs' mean, its pass
rate the share of runs meeting every spec; the **score** is 100 times the mean of the groups' scores (each
group weighs the same, whatever its size).

A case the controller cannot fly (a coupled travel design on a roll step, a full-state design on the noise
group, which needs encoders) counts as a failed run with the reason: every controller is scored on the same
cases.

The contender hook
------------------
:func:`contender` turns ``heli-mj score CONTROLLER``'s argument into a :class:`Contender`: a shipped design
name (with ``--tuning``), a tuning (name or ``.toml``, flown with ``--controller``, default ``dofb``), or a
gains file (``.json``/``.mat``). A ``module:object`` argument goes to :func:`user_contender`, the one function
a user-code controller (the controller protocol) plugs in through: it returns a :class:`Contender` whose
``fly`` flies a case as :func:`heli_mj.sim.batch.simulate_batch` does (the same keywords, a list of
:class:`~heli_mj.sim.result.Result` back).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from controllers.tuning import load_tuning, tuning_names
from heli_mj.errors import INPUT_ERRORS, InputError
from heli_mj.plant import names
from heli_mj.plant.params import Params
from heli_mj.score.suite import Case, Suite
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.given import given_controller
from heli_mj.sim.metrics import compute_metrics
from heli_mj.sim.result import Result, RunInfo
from heli_mj.sim.scenario import CONTROLLERS, is_coupled
from heli_mj.sim.user import fly_controller_batch, resolve_controller

__all__ = ["TAU_S", "V_REF", "Contender", "RunScore", "ScoreCard", "contender", "score", "user_contender"]

#: The ITAE's normalising time constant, s: a first-order response this slow loses half a point.
TAU_S: Final = 2.0
#: The energy's normalising voltage, V: this rms on the two channels for a whole run loses the other half.
V_REF: Final = 1.0


@dataclass(frozen=True)
class Contender:
    """A controller under test: its label and how it flies a case.

    ``fly`` takes :func:`heli_mj.sim.batch.simulate_batch`'s keywords (``scenario``, ``params``, ``travel``,
    ``design_params``, ``seeds``, ``quantize``, ``noise_deg``) and returns one result per plant; it raises an
    input error (:data:`heli_mj.errors.INPUT_ERRORS`) for a case the controller cannot fly.
    """

    label: str
    fly: Callable[..., list[Result]]


def user_contender(spec: str) -> Contender:
    """A ``module:object`` user-code controller (:mod:`controllers.protocol`) as a :class:`Contender`.

    Its ``fly`` is :func:`heli_mj.sim.user.fly_controller_batch` (the same keywords as
    :func:`~heli_mj.sim.batch.simulate_batch`), returning each case's results; the controller is imported and
    checked here, before any case flies.

    Raises
    ------
    InputError
        ``spec`` does not name a controller of the protocol (the message says what is wrong).
    """
    resolve_controller(controller=spec)

    def fly(**kwargs: Any) -> list[Result]:
        return [case.result for case in fly_controller_batch(controller=spec, **kwargs)]

    return Contender(label=spec, fly=fly)


def contender(text: str, *, tuning: str | None = None, controller: str | None = None) -> Contender:
    """``heli-mj score CONTROLLER``'s argument as a :class:`Contender` (see the module notes).

    Raises
    ------
    InputError
        An argument that is none of the accepted kinds (the message lists them), a tuning or gains file that
        does not load (named), or ``--tuning``/``--controller`` where they do not apply.
    """
    if text in CONTROLLERS:
        if controller is not None:
            raise InputError(f"--controller {controller!r} with CONTROLLER {text!r}: name the design once")
        tun = load_tuning(tuning) if tuning is not None else None
        label = text if tun is None else f"{text} ({tun.name})"
        return Contender(label=label, fly=functools.partial(simulate_batch, controller=text, tuning=tun))
    if text.lower().endswith((".json", ".mat")):
        if tuning is not None or controller is not None:
            raise InputError(f"{text!r} is a gains file: --tuning and --controller do not apply to it")
        gains = given_controller(text)
        return Contender(label=gains.name, fly=functools.partial(simulate_batch, gains=gains))
    if text in tuning_names() or text.endswith(".toml"):
        if tuning is not None:
            raise InputError(f"CONTROLLER {text!r} is a tuning; --tuning {tuning!r} names a second one")
        design = controller if controller is not None else "dofb"
        if design not in CONTROLLERS:
            raise InputError(f"--controller {design!r} is not valid; valid: {', '.join(CONTROLLERS)}")
        tun = load_tuning(text)
        return Contender(
            label=f"{design} ({tun.name})", fly=functools.partial(simulate_batch, controller=design, tuning=tun)
        )
    if ":" in text and not Path(text).exists():
        return user_contender(text)
    raise InputError(
        f"CONTROLLER {text!r} is not valid; valid: a shipped design ({', '.join(CONTROLLERS)}), a tuning "
        f"({', '.join(tuning_names())} or a .toml file), a gains file (.json/.mat), or module:object"
    )


@dataclass(frozen=True)
class RunScore:
    """One run's verdict and value (see the module notes for ``itae`` = J, ``energy`` = E, ``value`` = s)."""

    group: str
    case: str
    damping: tuple[float, float] | None
    seed: int | None
    passed: bool
    value: float
    itae: float | None
    energy: float | None
    why: str

    @property
    def where(self) -> str:
        """The run as a person names it: the case, then the damping point and the seed where it has them."""
        text = self.case + (f" at L_p={self.damping[0]:g}, M_q={self.damping[1]:g}" if self.damping else "")
        return text + (f", seed {self.seed}" if self.seed is not None else "")


@dataclass(frozen=True)
class GroupScore:
    """A group's runs, pass rate and score (0-1)."""

    name: str
    runs: int
    passed: int
    score: float
    itae: float | None
    energy: float | None

    @property
    def pass_rate(self) -> float:
        return self.passed / self.runs if self.runs else 0.0


@dataclass(frozen=True)
class ScoreCard:
    """A contender's score on a suite."""

    controller: str
    suite: str
    rig: str
    groups: tuple[GroupScore, ...]
    runs: tuple[RunScore, ...]
    score: float
    wall_s: float

    @property
    def worst(self) -> RunScore:
        """The lowest-valued run flown (ties: the one missing most specs, then the larger ``J``); a run the
        controller could not fly only where none was flown."""
        flown = [r for r in self.runs if r.itae is not None]
        if not flown:
            return self.runs[0]
        return min(flown, key=lambda r: (r.value, -len(r.why.split(", ")) if r.why else 0, -(r.itae or 0.0)))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: the score, per group, the worst run and every run."""
        return {
            "controller": self.controller,
            "suite": self.suite,
            "rig": self.rig,
            "score": self.score,
            "pass_rate": sum(r.passed for r in self.runs) / len(self.runs),
            "groups": [{**asdict(g), "pass_rate": g.pass_rate} for g in self.groups],
            "worst": asdict(self.worst),
            "runs": [asdict(r) for r in self.runs],
            "wall_s": self.wall_s,
            "definition": {"tau_s": TAU_S, "V_ref": V_REF},
        }


def _info(result: Result) -> RunInfo:
    if result.info is None:
        raise ValueError("a scored run has its RunInfo (every kernel run does)")
    return result.info


def _itae(result: Result) -> float:
    """``J`` of the module notes (dimensionless)."""
    info = _info(result)
    sc = info.scenario
    t = result.time
    axes = list(sc.commanded_axes) or [a for a in names.AXES if not (a == "roll" and is_coupled(info.controller))]
    parts = []
    for axis in axes:
        sig = names.AXIS_ANGLE[axis]
        steps = [s.time for s in sc.steps if s.axis == axis]
        t0 = max(steps) if steps else 0.0
        size = abs(sc.final_reference(axis) - sc.level_before(axis, t0)) if steps else 0.0
        keep = t >= t0 - 1e-12
        err = np.degrees(np.abs(result[f"{sig}_ref"][keep] - result[sig][keep]))
        itae = float(np.trapezoid((t[keep] - t0) * err, t[keep]))
        parts.append(itae / (max(math.degrees(size), 1.0) * TAU_S**2))
    return float(np.mean(parts))


def _energy(result: Result) -> float:
    """``E`` of the module notes (dimensionless)."""
    t = result.time
    dv = result["V_coll"] - _info(result).V_coll0
    e = float(np.trapezoid(result["V_cyc"] ** 2 + dv**2, t))
    return e / (V_REF**2 * max(float(t[-1] - t[0]), 1e-9))


def _why(metrics: Any) -> str:
    failed = [k for k, s in metrics.specs.items() if not s.passed]
    if metrics.status != "ok":
        failed.insert(0, f"stopped: {metrics.status}")
    return ", ".join(failed)


def _fly_case(who: Contender, group: str, case: Case, base: Params) -> list[RunScore]:
    """Every run of ``case`` (its plants x seeds, one batch), scored."""
    plants = [base.replace(L_p=lp, M_q=mq) for lp, mq in case.damping] or [base]
    points: list[tuple[float, float] | None] = list(case.damping) or [None]
    seeds: Sequence[int | None] = case.seeds or (None,)
    params = [p for p in plants for _ in seeds]
    keys = [(pt, s) for pt in points for s in seeds]
    kwargs: dict[str, Any] = {"scenario": case.scenario, "params": params, "design_params": base}
    if case.travel is not None:
        kwargs["travel"] = case.travel
    if case.seeds:
        kwargs["seeds"] = [s for _ in plants for s in case.seeds]
    if case.noise_deg is not None:
        kwargs["noise_deg"] = case.noise_deg
    if case.quantize is not None:
        kwargs["quantize"] = case.quantize
    try:
        results = who.fly(**kwargs)
    except INPUT_ERRORS as exc:
        why = f"cannot fly: {exc}"
        return [RunScore(group, case.label, pt, s, False, 0.0, None, None, why) for pt, s in keys]
    out = []
    for (pt, s), r in zip(keys, results, strict=True):
        m = compute_metrics(result=r, scenario=_info(r).scenario)
        # A run stopped at its first tick keeps no sample: no ITAE or energy to give (it scores 0, failed).
        itae, energy = (_itae(r), _energy(r)) if r.time.size else (None, None)
        value = 0.0
        if m.passed and itae is not None and energy is not None:
            value = 1.0 - 0.5 * min(1.0, itae) - 0.5 * min(1.0, energy)
        out.append(RunScore(group, case.label, pt, s, bool(m.passed), value, itae, energy, _why(m)))
    return out


def _mean(values: Sequence[float | None]) -> float | None:
    vs = [v for v in values if v is not None]
    return float(np.mean(vs)) if vs else None


def score(
    *,
    contender: Contender,
    suite: Suite,
    params: Params | None = None,
    rig: str = "report",
    progress: Callable[[str], None] | None = None,
) -> ScoreCard:
    """Fly every case of ``suite`` with ``contender`` on ``params``' rig (default nominal) and score it.

    The controllers are designed for ``params`` (the damping group's plants differ from it). ``progress`` is
    called with each group's name as it starts.
    """
    base = params if params is not None else Params()
    start = time.perf_counter()
    runs: list[RunScore] = []
    groups = []
    for g in suite.groups:
        if progress is not None:
            progress(g.name)
        mine = [r for case in g.cases for r in _fly_case(contender, g.name, case, base)]
        runs += mine
        groups.append(
            GroupScore(
                name=g.name,
                runs=len(mine),
                passed=sum(r.passed for r in mine),
                score=float(np.mean([r.value for r in mine])),
                itae=_mean([r.itae for r in mine]),
                energy=_mean([r.energy for r in mine]),
            )
        )
    total = 100.0 * float(np.mean([g.score for g in groups]))
    return ScoreCard(
        controller=contender.label,
        suite=suite.name,
        rig=rig,
        groups=tuple(groups),
        runs=tuple(runs),
        score=total,
        wall_s=time.perf_counter() - start,
    )
