"""Scoring a tuning by its worst case over a box of damping values.

A candidate tuning is designed once at the nominal parameters (as the report designs
Table 3) and judged on plants whose damping ``(L_p, M_q)`` ranges over a box (default
Table 1's ranges, :data:`heli_mj.plant.params.L_P_RANGE` and :data:`~heli_mj.plant.params.M_Q_RANGE`).
It is scored in two stages:

1. **Linear screen** (:func:`linear_screen`): on a dense ``n x n`` grid of the box, the
   closed loop of the *discrete* compensator the kernel flies
   (:func:`controllers.discrete.compensator` at the control period) around each plant's
   MuJoCo linearisation (``mjd_transitionFD``, :func:`heli_mj.linear.linearize.linearize`,
   the roll and pitch subsystems), discretised with a zero-order hold at the same period.
   A pole on or outside the unit circle at any grid point fails the candidate without a
   single nonlinear run. The plants' discretisations do not depend on the tuning and are
   computed once per grid.
2. **Nonlinear runs** (:func:`nonlinear_score`): every scenario of the set flown with
   :func:`heli_mj.sim.batch.simulate_batch` on the box's four corners, a scrambled Sobol
   sample (:class:`scipy.stats.qmc.Sobol`, fixed seed) and the nominal plant; every spec of
   :func:`heli_mj.sim.metrics.compute_metrics` judged, and at the nominal plant the
   *nominal targets* (:class:`NominalTargets`: settling no slower than the baseline's, pitch
   overshoot at most a limit).

The objective is lexicographic, folded into one number (:attr:`Score.value`): the number
of failures first (a failed run, a failed nominal target), then the worst settling time
over the box (per commanded axis, relative to the baseline's nominal settling time of that
axis, summed over the axes). A candidate that fails the linear screen scores above every
candidate that passes it (:data:`LINEAR_FAIL`), ordered by how many grid points are unstable.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from controllers.compensator import Compensator
from controllers.discrete import zoh
from controllers.errors import DesignInputError
from controllers.schedule import Schedule
from controllers.tuning import Tuning
from heli_mj.budget import check_count, pieces
from heli_mj.errors import InputError
from heli_mj.linear.linearize import linearize
from heli_mj.plant import names
from heli_mj.plant.model import Travel, check_travel
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE, Params
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.metrics import Metrics, compute_metrics
from heli_mj.sim.scenario import Scenario, as_scenario, table2_names
from heli_mj.sim.setup import design_controllers, resolve_options, timestep_of
from heli_mj.tune.defaults import LINEAR_GRID, PITCH_OVERSHOOT_PCT, SAMPLE_POINTS, SAMPLE_SEED

__all__ = [
    "LINEAR_FAIL",
    "Box",
    "NominalTargets",
    "Plan",
    "Point",
    "RunOutcome",
    "Score",
    "evaluate",
    "fly_points",
    "grid_points",
    "linear_screen",
    "nominal_targets",
    "nonlinear_score",
    "sample_points",
]

#: Score offset of a candidate whose linear loops are unstable somewhere on the screen's grid.
LINEAR_FAIL = 1.0e6
#: Score of a candidate whose weights admit no design (a Riccati equation without a stabilising solution).
DESIGN_FAIL = 2.0 * LINEAR_FAIL
#: Weight of one failure in :attr:`Score.value` (above any settling term: at most a few units per axis).
FAILURE_WEIGHT = 1.0e3

#: The per-axis design families the search tunes (their [roll] and [pitch] weights).
AXIS_CONTROLLERS = ("dofb", "lqservo", "lqr")
#: The coupled free-rig designs the search tunes (their [travel] weights; the scheduled one's runs fly the schedule,
#: its linear screen checks the level point's record).
COUPLED = ("travel-dofb", "travel-dofb-scheduled")
#: The default scenario set of the coupled design: the 30 deg travel step (issue 16's travel target).
TRAVEL_CASES = ("travel+30",)

#: A plant: ``(L_p, M_q)``, N m s/rad.
Point = tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class Box:
    """A box of damping values, N m s/rad: ``L_p`` in ``lp``, ``M_q`` in ``mq`` (each ``(low, high)``).

    Both ranges must lie within the report's uncertainty ranges (Table 1: ``L_p`` in
    [0.02, 0.2], ``M_q`` in [0.1, 0.9]) with ``low < high``; :class:`~heli_mj.errors.InputError`
    otherwise, naming the value.
    """

    lp: tuple[float, float] = L_P_RANGE
    mq: tuple[float, float] = M_Q_RANGE

    def __post_init__(self) -> None:
        for name, value, valid in (("lp", self.lp, L_P_RANGE), ("mq", self.mq, M_Q_RANGE)):
            shown = "L_p" if name == "lp" else "M_q"
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise InputError(f"box {shown}={value!r} is not valid; valid: two numbers LOW:HIGH") from None
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise InputError(f"box {shown}={lo:g}:{hi:g} is not valid; valid: finite numbers")
            if lo < valid[0] - 1e-12 or hi > valid[1] + 1e-12:
                raise InputError(
                    f"box {shown}={lo:g}:{hi:g} is outside the parameter's valid range "
                    f"{valid[0]:g}:{valid[1]:g} N m s/rad (the report's Table 1)"
                )
            if not lo < hi:
                raise InputError(f"box {shown}={lo:g}:{hi:g} is not valid; valid: LOW < HIGH")
            object.__setattr__(self, name, (lo, hi))

    def corners(self) -> list[Point]:
        """The four corners, ``(L_p, M_q)``."""
        return [(lp, mq) for lp in self.lp for mq in self.mq]

    def scale(self, unit: NDArray[np.float64]) -> list[Point]:
        """Points of the unit square ``(k, 2)`` mapped onto the box."""
        lo = np.array([self.lp[0], self.mq[0]])
        hi = np.array([self.lp[1], self.mq[1]])
        return [(float(a), float(b)) for a, b in qmc.scale(np.asarray(unit, dtype=float), lo, hi)]

    def as_dict(self) -> dict[str, list[float]]:
        """``{"L_p": [low, high], "M_q": [low, high]}``."""
        return {"L_p": list(self.lp), "M_q": list(self.mq)}


def grid_points(*, box: Box, n: int, name: str = "grid n") -> list[Point]:
    """An ``n x n`` grid of ``box`` (``2 <= n``, ``n x n`` at most :data:`~heli_mj.budget.MAX_POINTS`), ``L_p`` major.

    ``name`` is how a message names ``n`` (``"--map-grid"``); the size is checked before any point is built.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 2:
        raise InputError(f"{name}={n!r} is not valid; valid: an integer >= 2")
    check_count(count=n * n, what=f"{name}={n}: a {n} x {n} grid")
    return [(float(a), float(b)) for a in np.linspace(*box.lp, n) for b in np.linspace(*box.mq, n)]


def sample_points(*, box: Box, n: int, seed: int) -> list[Point]:
    """``n`` points of a scrambled Sobol sequence (seed ``seed``) over ``box`` (``n >= 0``)."""
    check_count(count=n, what=f"samples={n}: a sample")
    if n == 0:
        return []
    sobol = qmc.Sobol(d=2, scramble=True, seed=np.random.default_rng(seed))
    return box.scale(sobol.random(n))


def _nominal(base: Params) -> Point:
    return (base.L_p, base.M_q)


@dataclass(frozen=True, kw_only=True)
class Plan:
    """What a candidate is judged on.

    Attributes
    ----------
    scenarios : tuple of Scenario
        The scenario set (non-empty), each with the duration it is flown for.
    travel : {"locked", "free"}
        The rig every scenario is flown on.
    controller : str
        The design family (``dofb``, ``lqservo``, ``lqr``) every scenario is flown with.
    box : Box
        The damping box.
    linear_n : int
        Points per range of the linear screen's grid.
    points : tuple of Point
        The nonlinear runs' plants: the corners, the Sobol sample, and the nominal plant last.
    base : Params
        The rig: the candidates are designed for it, and each point is it with that point's damping
        (default the report's nominal rig; another with ``load_rig(NAME).params()``). Its own damping is
        the nominal plant when the box holds it.
    """

    scenarios: tuple[Scenario, ...]
    travel: Travel
    controller: str
    box: Box
    linear_n: int
    points: tuple[Point, ...]
    base: Params = field(default_factory=Params)

    def plant(self, point: Point) -> Params:
        """The plant at ``point``: :attr:`base` with its damping ``(L_p, M_q)``."""
        return self.base.replace(L_p=point[0], M_q=point[1])

    @classmethod
    def make(
        cls,
        *,
        scenarios: Sequence[str | Scenario] | None = None,
        travel: str | None = None,
        controller: str = "dofb",
        box: Box | None = None,
        linear_n: int = LINEAR_GRID,
        samples: int = SAMPLE_POINTS,
        seed: int = SAMPLE_SEED,
        duration: float | None = None,
        base: Params | None = None,
    ) -> Plan:
        """Validate and build a plan (``InputError`` naming the bad value).

        ``scenarios`` default: the six Table 2 cases (``travel-dofb``: :data:`TRAVEL_CASES`);
        ``travel`` default: ``locked`` (``travel-dofb``: ``free``, the only rig it flies);
        ``duration`` (s) overrides each scenario's; ``base`` is the rig (see :attr:`base`).
        """
        if base is not None and not isinstance(base, Params):
            raise InputError(f"base={base!r} must be a Params (e.g. load_rig(NAME).params()) or None")
        rig = base if base is not None else Params()
        if controller not in (*AXIS_CONTROLLERS, *COUPLED):
            raise InputError(
                f"controller={controller!r} is not valid; valid: {', '.join((*AXIS_CONTROLLERS, *COUPLED))}"
            )
        coupled = controller in COUPLED
        if travel is None:
            travel = "free" if coupled else "locked"
        if coupled and travel != "free":
            raise InputError(f"travel={travel!r} is not valid for {controller!r}; valid: free (travel must turn)")
        default = TRAVEL_CASES if coupled else table2_names()
        names_ = list(default) if scenarios is None else list(scenarios)
        if not names_:
            raise InputError("the scenario set is empty; give at least one scenario (default: the six Table 2 cases)")
        scs = []
        for s in names_:
            sc = as_scenario(s)
            if duration is not None:
                sc = sc.with_duration(float(duration))
            scs.append(sc)
        for sc in scs:
            if not coupled and any(a not in names.AXES for a in sc.commanded_axes):
                raise InputError(
                    f"scenario {sc.name!r} commands {', '.join(sc.commanded_axes)}; valid: scenarios that step "
                    "roll and/or pitch only with a per-axis design (a travel step: --controller travel-dofb)"
                )
            # every run option checked now, before any work (duration a whole number of steps, ...)
            resolve_options(
                scenario=_with_controller(sc, controller),
                travel=travel,
                tuning="table3",
                timestep=timestep_of(rig),
            )
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
            raise InputError(f"samples={samples!r} is not valid; valid: an integer >= 0")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise InputError(f"seed={seed!r} is not valid; valid: a non-negative integer")
        bx = box if box is not None else Box()
        grid_points(box=bx, n=linear_n, name="linear_n")  # validates linear_n (its size too)
        pts = [*bx.corners(), *sample_points(box=bx, n=samples, seed=seed)]
        nom = _nominal(rig)
        if bx.lp[0] <= nom[0] <= bx.lp[1] and bx.mq[0] <= nom[1] <= bx.mq[1]:
            pts.append(nom)
        return cls(
            scenarios=tuple(scs),
            travel=check_travel(travel),
            controller=controller,
            box=bx,
            linear_n=linear_n,
            points=tuple(pts),
            base=rig,
        )

    @property
    def has_nominal(self) -> bool:
        """Whether the nominal plant is among :attr:`points` (it is the last one if so)."""
        return bool(self.points) and self.points[-1] == _nominal(self.base)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready identity of the plan (what a resumed search must match)."""
        return {
            "scenarios": [s.name for s in self.scenarios],
            "durations_s": [s.duration for s in self.scenarios],
            "travel": self.travel,
            "controller": self.controller,
            "box": self.box.as_dict(),
            "linear_n": self.linear_n,
            "points": [list(p) for p in self.points],
            **({} if self.base == Params() else {"rig": self.base.as_dict()}),
        }


# ----- linear screen ------------------------------------------------------------------------------


@functools.lru_cache(maxsize=4096)
def _discrete_plant(plant: Params, travel: Travel, axis: str, period: float) -> tuple[NDArray, ...]:
    """``(Ad, Bd, C)`` of one axis of ``plant``'s MuJoCo linearisation, ZOH at ``period`` s."""
    sub = linearize(params=plant, travel=travel).model.subsystem(axis)
    Ad, Bd = zoh(a=sub.A, b=sub.B, period=period)
    return Ad, Bd, np.asarray(sub.C)


@functools.lru_cache(maxsize=4096)
def _discrete_full(plant: Params, travel: Travel, period: float) -> tuple[Any, ...]:
    """``(Ad, Bd, C, outputs)`` of ``plant``'s whole MuJoCo linearisation, ZOH at ``period`` s."""
    lm = linearize(params=plant, travel=travel).model
    Ad, Bd = zoh(a=lm.A, b=lm.B, period=period)
    return Ad, Bd, np.asarray(lm.C), tuple(lm.outputs)


def _measurement_matrix(comp: Compensator, C: NDArray, n: int, outputs: tuple[str, ...] = ()) -> NDArray:
    """Rows mapping the plant state to what the compensator measures.

    ``y`` (a SISO axis's output, ``C``'s first row), ``x<i>`` (state ``i``) or ``<output>_meas``
    (the row of ``C`` named ``<output>`` in ``outputs``: the coupled design's encoders).
    """
    rows = []
    for m in comp.measures:
        if m == "y":
            rows.append(C[0])
        elif m.endswith("_meas"):
            rows.append(C[outputs.index(m.removesuffix("_meas"))])
        else:
            row = np.zeros(n)
            row[int(m[1:])] = 1.0
            rows.append(row)
    return np.array(rows).reshape(len(comp.measures), n)


def closed_loop_radius(
    *, comp: Compensator, Ad: NDArray, Bd: NDArray, C: NDArray, outputs: tuple[str, ...] = ()
) -> float:
    """Largest pole magnitude of the discrete loop ``[x; z]`` at reference zero (< 1: stable).

    ``x+ = Ad x + Bd u``, ``u = H z + D_m M x``, ``z+ = Phi z + G_m M x + G_u u``, with ``M``
    the measurement rows, ``D_m``/``G_m`` the measurement columns and ``G_u`` the applied-input columns
    (``nu`` of them, ``Bd``'s width); the ``nr`` reference columns come first.
    """
    n, nu = Ad.shape[0], Bd.shape[1]
    M = _measurement_matrix(comp, C, n, outputs)
    ny = M.shape[0]
    nz = np.asarray(comp.Phi).size and np.asarray(comp.Phi).shape[0]
    D = np.asarray(comp.D, dtype=float).reshape(nu, -1)
    nr = D.shape[1] - ny
    Dm = D[:, nr : nr + ny]
    Acl = Ad + Bd @ Dm @ M
    if nz:
        H = np.asarray(comp.H, dtype=float).reshape(nu, nz)
        G = np.asarray(comp.G, dtype=float).reshape(nz, nr + ny + nu)
        Gm, Gu = G[:, nr : nr + ny], G[:, nr + ny :]
        Phi = np.asarray(comp.Phi, dtype=float)
        Acl = np.block([[Acl, Bd @ H], [Gm @ M + Gu @ Dm @ M, Phi + Gu @ H]])
    return float(np.max(np.abs(np.linalg.eigvals(Acl))))


@dataclass(frozen=True, kw_only=True)
class LinearScreen:
    """The linear screen's verdict: unstable grid points (of ``n``) and the worst decay rate.

    ``max_real`` is the continuous-equivalent largest pole real part, ``ln(max |z|) / T``, 1/s.
    """

    n: int
    unstable: int
    max_real: float

    @property
    def passed(self) -> bool:
        return self.unstable == 0


def _designs(plan: Plan, tuning: Tuning, period: float) -> dict[str, Compensator]:
    """Each design's record at ``period`` (``roll``, ``pitch``, or the coupled ``travel``), local names kept
    (a schedule's: the level point's, :meth:`~controllers.schedule.Schedule.at` 0, the loop's own operating point)."""
    designs = design_controllers(controller=plan.controller, tuning=tuning, params=plan.base, travel=plan.travel)
    out: dict[str, Compensator] = {}
    for key, design in designs.items():
        rec = design.discretise(period=period)
        out[key] = rec.at(0.0) if isinstance(rec, Schedule) else rec
    return out


def _radius(plan: Plan, comps: dict[str, Compensator], lp: float, mq: float, period: float) -> float:
    """Largest closed-loop pole magnitude at ``(lp, mq)``: both axes' loops, or the coupled loop."""
    if "travel" in comps:
        Ad, Bd, C, outputs = _discrete_full(plan.plant((lp, mq)), plan.travel, period)
        return closed_loop_radius(comp=comps["travel"], Ad=Ad, Bd=Bd, C=C, outputs=outputs)
    return max(
        closed_loop_radius(comp=comps[a], Ad=d[0], Bd=d[1], C=d[2])
        for a in names.AXES
        for d in [_discrete_plant(plan.plant((lp, mq)), plan.travel, a, period)]
    )


def _period(plan: Plan) -> float:
    periods = {s.control_period or 0.001 for s in plan.scenarios}
    return min(periods)


def linear_screen(*, plan: Plan, tuning: Tuning) -> LinearScreen:
    """Closed-loop poles of ``tuning``'s nominal design on every plant of the plan's dense grid (see module)."""
    period = _period(plan)
    comps = _designs(plan, tuning, period)
    pts = grid_points(box=plan.box, n=plan.linear_n)
    unstable, worst = 0, 0.0
    for lp, mq in pts:
        r = _radius(plan, comps, lp, mq, period)
        worst = max(worst, r)
        unstable += r >= 1.0
    return LinearScreen(n=len(pts), unstable=int(unstable), max_real=math.log(max(worst, 1e-300)) / period)


def linearly_stable(*, plan: Plan, tuning: Tuning, points: Sequence[Point]) -> list[bool]:
    """Per point, whether both axes' discrete loops are stable there (as :func:`linear_screen` judges)."""
    period = _period(plan)
    comps = _designs(plan, tuning, period)
    out = []
    for lp, mq in points:
        out.append(_radius(plan, comps, lp, mq, period) < 1.0)
    return out


# ----- nonlinear runs -----------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class RunOutcome:
    """One scenario flown at one point: whether every spec passed, which failed, and the settling times.

    ``settling_s`` maps each commanded axis to its 2 % settling time, s (``None``: never settled).
    """

    scenario: str
    point: Point
    passed: bool
    failed: tuple[str, ...]
    settling_s: dict[str, float | None]
    overshoot_pct: dict[str, float | None]
    error_frac: dict[str, float]


def _axis_metrics(m: Metrics, axis: str) -> Any:
    """The metrics of a commanded axis: roll, pitch, or travel (where a coupled design steps it)."""
    return m.axes.travel if axis == "travel" else m.axes[axis]


def _error_frac(m: Metrics, axis: str) -> float:
    """``|final - r| / |r - initial|`` of a commanded axis (0 if the step is zero)."""
    a = _axis_metrics(m, axis)
    step = abs(a.reference_deg - a.initial_deg)
    return abs(a.final_deg - a.reference_deg) / step if step > 0 else 0.0


def _outcome(sc: Scenario, point: Point, m: Metrics) -> RunOutcome:
    return RunOutcome(
        scenario=sc.name,
        point=point,
        passed=m.passed,
        failed=tuple(k for k, v in m.specs.items() if not v.passed),
        settling_s={a: _axis_metrics(m, a).settling_time_s for a in sc.commanded_axes},
        overshoot_pct={a: _axis_metrics(m, a).overshoot_pct for a in sc.commanded_axes},
        error_frac={a: _error_frac(m, a) for a in sc.commanded_axes},
    )


def fly_points(*, plan: Plan, tuning: Tuning, points: Sequence[Point], nthread: int = 0) -> list[RunOutcome]:
    """Every scenario of ``plan`` flown at every point (designed for :attr:`Plan.base`), scenario major."""
    pts = list(points)
    params = [plan.plant(p) for p in pts]
    out = []
    for sc in plan.scenarios:
        # in pieces whose records fit the memory budget: only each run's outcome is kept
        for part in pieces(n=len(pts), duration=sc.duration, timestep=timestep_of(plan.base)):
            results = simulate_batch(
                scenario=sc if sc.controller == plan.controller else _with_controller(sc, plan.controller),
                params=params[part.start : part.stop],
                design_params=plan.base,
                travel=plan.travel,
                tuning=tuning,
                nthread=nthread,
            )
            out += [
                _outcome(sc, pts[k], compute_metrics(result=r, scenario=sc)) for k, r in zip(part, results, strict=True)
            ]
    return out


def _with_controller(sc: Scenario, controller: str) -> Scenario:
    import dataclasses

    return dataclasses.replace(sc, controller=controller)


@dataclass(frozen=True, kw_only=True)
class NominalTargets:
    """What the nominal plant must achieve besides the specs.

    ``settling_s`` maps ``"<scenario>:<axis>"`` to the largest 2 % settling time allowed, s
    (the baseline tuning's own at nominal: no slower than it); ``pitch_overshoot_pct`` the
    largest pitch overshoot allowed in any case that commands pitch, %. ``baseline_overshoot_pct``
    records the baseline's own overshoot at nominal, %, per ``"<scenario>:<axis>"`` (for comparison only).
    """

    settling_s: dict[str, float]
    pitch_overshoot_pct: float = PITCH_OVERSHOOT_PCT
    baseline_overshoot_pct: dict[str, float | None] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def nominal_targets(
    *, plan: Plan, baseline: Tuning, pitch_overshoot_pct: float = PITCH_OVERSHOOT_PCT, nthread: int = 0
) -> NominalTargets:
    """The baseline's settling times at the nominal plant (measured, one batch per scenario) as targets."""
    runs = fly_points(plan=plan, tuning=baseline, points=[_nominal(plan.base)], nthread=nthread)
    settling, overshoot = {}, {}
    for r in runs:
        for axis, t in r.settling_s.items():
            settling[f"{r.scenario}:{axis}"] = t if t is not None else math.inf
            overshoot[f"{r.scenario}:{axis}"] = r.overshoot_pct[axis]
    return NominalTargets(
        settling_s=settling, pitch_overshoot_pct=pitch_overshoot_pct, baseline_overshoot_pct=overshoot
    )


@dataclass(frozen=True, kw_only=True)
class Score:
    """A candidate's score (lower is better).

    Attributes
    ----------
    value : float
        The objective: :data:`LINEAR_FAIL` + 1000 x unstable grid points if the linear screen
        fails; else 1000 x :attr:`failures` + :attr:`settling`.
    stage : {"design", "linear", "nonlinear"}
        How far the candidate got (``design``: no design exists for the weights, :data:`DESIGN_FAIL`).
    linear : dict
        The screen's verdict (:class:`LinearScreen` as a dict).
    failures : int or None
        Failed runs plus failed nominal targets (``None`` if not flown).
    runs, runs_passed : int
        Nonlinear runs flown and passed.
    settling : float or None
        Sum over commanded axes of the worst settling time over the points, relative to the
        axis's nominal target (a run that never settles counts its time after the step times
        ``1 + min(e, 1)``, ``e`` its final error as a fraction of the step).
    worst_settling_s : dict
        Axis -> worst settling time over the points, s (``None``: some run never settled).
    nominal : dict
        ``"<scenario>:<axis>"`` -> ``{"settling_s", "overshoot_pct"}`` at the nominal plant.
    target_failures : list of str
        The nominal targets missed.
    """

    value: float
    stage: str
    linear: dict[str, Any]
    failures: int | None = None
    runs: int = 0
    runs_passed: int = 0
    settling: float | None = None
    worst_settling_s: dict[str, float | None] = field(default_factory=dict)
    nominal: dict[str, dict[str, float | None]] = field(default_factory=dict)
    target_failures: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def nonlinear_score(
    *, plan: Plan, tuning: Tuning, targets: NominalTargets | None, linear: LinearScreen, nthread: int = 0
) -> Score:
    """Fly the plan's points and fold failures and the worst settling times into a :class:`Score`."""
    runs = fly_points(plan=plan, tuning=tuning, points=plan.points, nthread=nthread)
    failures = sum(not r.passed for r in runs)
    worst: dict[str, float | None] = {}
    rel = 0.0
    axes = [a for a in (*names.AXES, "travel") if any(a in s.commanded_axes for s in plan.scenarios)]
    for axis in axes:
        vals = [(r.settling_s[axis], r) for r in runs if axis in r.settling_s]
        settled = [v for v, _ in vals if v is not None]
        worst[axis] = max(settled) if len(settled) == len(vals) else None
        # a run that never settles counts its whole time after the step, and more the farther it ends
        # from the reference (so that among runs that never settle the search still sees which is closer)
        span = max(
            _after_step(plan, r.scenario, axis) * (1.0 + min(r.error_frac[axis], 1.0)) if v is None else v
            for v, r in vals
        )
        ref = [t for k, t in (targets.settling_s.items() if targets else []) if k.endswith(f":{axis}")]
        scale = max(ref) if ref and math.isfinite(max(ref)) and max(ref) > 0 else 1.0
        rel += span / scale
    nominal: dict[str, dict[str, float | None]] = {}
    missed: list[str] = []
    if plan.has_nominal:
        nom = plan.points[-1]
        for r in runs:
            if r.point != nom:
                continue
            for axis, t in r.settling_s.items():
                key = f"{r.scenario}:{axis}"
                nominal[key] = {"settling_s": t, "overshoot_pct": r.overshoot_pct[axis]}
                if targets is None:
                    continue
                limit = targets.settling_s.get(key)
                if limit is not None and (t is None or t > limit + 1e-9):
                    missed.append(f"{key} settling {_fmt(t)} s > {limit:.3g} s")
                os_ = r.overshoot_pct[axis]
                if axis == "pitch" and (os_ is None or os_ > targets.pitch_overshoot_pct + 1e-9):
                    missed.append(f"{key} overshoot {_fmt(os_)} % > {targets.pitch_overshoot_pct:g} %")
    n_fail = failures + len(missed)
    return Score(
        value=FAILURE_WEIGHT * n_fail + rel,
        stage="nonlinear",
        linear=asdict(linear),
        failures=n_fail,
        runs=len(runs),
        runs_passed=len(runs) - failures,
        settling=rel,
        worst_settling_s=worst,
        nominal=nominal,
        target_failures=missed,
    )


def _fmt(v: float | None) -> str:
    return "never" if v is None else f"{v:.3g}"


def _after_step(plan: Plan, scenario: str, axis: str) -> float:
    sc = next(s for s in plan.scenarios if s.name == scenario)
    return sc.duration - max(s.time for s in sc.steps if s.axis == axis)


def evaluate(*, plan: Plan, tuning: Tuning, targets: NominalTargets | None, nthread: int = 0) -> Score:
    """Score ``tuning``: the linear screen, then (if it passes) the nonlinear runs (see module)."""
    try:
        lin = linear_screen(plan=plan, tuning=tuning)
    except (DesignInputError, np.linalg.LinAlgError) as exc:  # weights with no stabilising design at all
        return Score(value=DESIGN_FAIL, stage="design", linear={"error": str(exc)})
    if not lin.passed:
        return Score(
            value=LINEAR_FAIL + FAILURE_WEIGHT * lin.unstable + max(lin.max_real, 0.0),
            stage="linear",
            linear=asdict(lin),
        )
    return nonlinear_score(plan=plan, tuning=tuning, targets=targets, linear=lin, nthread=nthread)
