"""Step-response metrics and pass/fail specs of a run.

Definitions (all on the true angle, measured from the time ``t_s`` of the axis's
last step, of size ``Delta = r - y0`` from the reference ``y0`` before it to the
final reference ``r``; a single step starts from the initial angle):

- **final**: mean of the last second of the run; **steady-state error**: ``|final - r|``;
- **rise time**: from 10 % to 90 % of ``Delta`` (python-control ``step_info``);
- **settling time**: time after ``t_s`` from which ``|y - r| <= 2 % |Delta|`` until the end
  (``None`` if it never settles): :func:`controllers.analysis.settling_time`, the one
  definition the design-time analysis uses too, with the band around the reference ``r``;
  the spec "settled before the end" asks for it to be settled for at least the last second
  (settling time <= duration - t_s - 1 s);
- **overshoot**: largest excursion past ``r`` in the step's direction, % of ``|Delta|``;
- **IAE**: integral of ``|r(t) - y(t)|`` over the run, deg s;
- held axes: the largest ``|y - y0|``, deg;
- travel: initial and final angle, deg, the largest ``|psi_dot|`` and the mean travel rate
  over the last second, deg/s, and the largest ``|phi|`` of the run (deg: on the free rig roll
  is what pushes travel, and it must stay clear of the +-32 deg stops). Where the scenario
  steps travel (flown by a coupled design, ``travel-*``) also the step metrics above, for its
  last step, and each step's settling time measured up to the next travel step (the legs
  of a circuit: spec ``travel_legs_settled``, every leg settled before the next starts).

Disturbances and faults (:mod:`heli_mj.sim.faults`), from the *onset* ``t0`` (the first disturbance or
fault start): per controlled axis the **peak deviation** ``max |y - r|`` after ``t0`` (deg) and the
**recovery time**, from ``t0`` to the last sample outside the band ``2 % x`` the larger axis's peak around the reference
(``None`` if outside at the end); per alarm its **detection delay** (alarm time minus the latest onset at
or before it); **false alarms**: alarms before ``t0`` (every alarm of a fault-free run). Specs
``max_peak_deviation_deg`` and ``max_recovery_time_s`` (the worse axis), ``max_detection_delay_s`` (the
first expected alarm), ``expect_alarm`` (``alarm_<kind>``: raised at or after ``t0``) and, for a scenario
with a disturbance or fault, ``no_false_alarms``.

Held axes are the controlled ones without a step; under a coupled design, and under a controller of your
own (:mod:`heli_mj.sim.user`) flying a scenario that steps travel or bounds the roll (``max_roll_deg``), roll
is the inner variable, not held (its spec is ``max_roll_deg`` instead).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from controllers.analysis import RISE_TIME_LIMITS, SETTLING_THRESHOLD, settling_time
from heli_mj.plant import names
from heli_mj.plant.model import Travel
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import CONTROLLERS, Scenario, is_coupled

__all__ = [
    "SETTLING_BAND",
    "AxesMetrics",
    "AxisMetrics",
    "Metrics",
    "Rejection",
    "SpecResult",
    "TravelMetrics",
    "compute_metrics",
    "step_metrics",
]

#: The settling band, a fraction of the step (the design-time analysis's, one definition).
SETTLING_BAND = SETTLING_THRESHOLD


@dataclass(frozen=True)
class AxisMetrics:
    """One controlled axis (roll or pitch), degrees and seconds (``None`` where a metric does not apply)."""

    initial_deg: float
    reference_deg: float
    final_deg: float
    steady_state_error_deg: float
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float | None
    iae_deg_s: float
    max_deviation_deg: float | None


@dataclass(frozen=True)
class TravelMetrics:
    """The travel axis (no controller, no reference), degrees and deg/s.

    Attributes
    ----------
    initial_deg : float
        Travel angle at the first sample, deg.
    final_deg : float
        Mean travel angle over the last second, deg.
    max_rate_deg_s : float
        Largest ``|psi_dot|`` of the run, deg/s.
    final_rate_deg_s : float
        Mean ``psi_dot`` over the last second, deg/s (signed: counter-clockwise from above positive).
    max_roll_deg : float
        Largest ``|phi|`` of the run, deg.
    reference_deg, steady_state_error_deg, rise_time_s, settling_time_s, overshoot_pct
        Where travel is stepped: the final reference (deg), ``|final - r|`` (deg), and the last
        step's rise time (s), 2 % settling time (s, from the step) and overshoot (%); ``None`` otherwise.
    leg_settling_s : tuple of float or None
        Per travel step, its 2 % settling time (s, from that step) on the window up to the
        next travel step (or the end); ``None`` for a leg that did not settle in its window.
    """

    initial_deg: float
    final_deg: float
    max_rate_deg_s: float
    final_rate_deg_s: float
    max_roll_deg: float = math.nan
    reference_deg: float | None = None
    steady_state_error_deg: float | None = None
    rise_time_s: float | None = None
    settling_time_s: float | None = None
    overshoot_pct: float | None = None
    leg_settling_s: tuple[float | None, ...] = ()


@dataclass(frozen=True)
class AxesMetrics:
    """The three axes' metrics; ``axes["roll"]``/``axes["pitch"]`` index the controlled two by name."""

    roll: AxisMetrics
    pitch: AxisMetrics
    travel: TravelMetrics

    def __getitem__(self, axis: str) -> AxisMetrics:
        if axis == "roll":
            return self.roll
        if axis == "pitch":
            return self.pitch
        raise KeyError(f"{axis!r} is not a controlled axis; valid: {', '.join(names.AXES)} (travel: .travel)")

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{"roll": {...}, "pitch": {...}, "travel": {...}}`` (travel's step metrics only where travel was stepped)."""
        travel = asdict(self.travel)
        if self.travel.reference_deg is None:
            travel = {k: travel[k] for k in ("initial_deg", "final_deg", "max_rate_deg_s", "final_rate_deg_s")}
        return {"roll": asdict(self.roll), "pitch": asdict(self.pitch), "travel": travel}


@dataclass(frozen=True)
class SpecResult:
    """A spec: its limit, the measured value, whether it passed."""

    limit: float | bool
    value: float | bool | None
    passed: bool


@dataclass(frozen=True)
class Rejection:
    """Disturbance rejection of one controlled axis after the onset: peak ``|y - r|`` (deg), recovery to the
    2 % band (s from the onset; ``None``: not back in the band at the end)."""

    peak_deviation_deg: float
    recovery_time_s: float | None


@dataclass(frozen=True)
class Metrics:
    """Everything the CLI's ``simulate --json`` prints."""

    scenario: str
    travel: Travel
    duration_s: float
    axes: AxesMetrics
    peak_V_cyc: float
    peak_dV_coll: float
    peak_V_front: float
    peak_V_back: float
    stop_contact: bool
    specs: dict[str, SpecResult]
    passed: bool
    status: str
    #: The health monitor's alarms (``time_s``, ``kind``, ``axis``, ``value``) with ``delay_s`` (from the
    #: latest onset at or before it; ``None`` before any), false alarms, per-axis rejection (faulted runs).
    alarms: tuple[dict[str, Any], ...] = ()
    false_alarms: int = 0
    rejection: dict[str, Rejection] | None = None
    #: Each planned travel step (:mod:`heli_mj.plan.travel`): ``time_s``, ``size_deg``, ``roll_limit_deg``, the
    #: plan's own settling time on the linear loop ``planned_s``, the rig's minimum-time bound ``bound_s``, the
    #: measured ``settling_s`` (the step's leg, s after the step) and ``over_bound`` (``settling_s / bound_s``).
    plans: tuple[dict[str, Any], ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict (keys as the CLI documents)."""
        d = asdict(self)
        d["axes"] = self.axes.as_dict()
        return d


def step_metrics(
    *, t: NDArray[np.float64], y: NDArray[np.float64], y0: float, r: float, t_step: float
) -> tuple[float | None, float | None, float | None]:
    """Rise time (10-90 %), 2 % settling time and overshoot % of a step from ``y0`` to ``r`` at ``t_step``.

    Times are measured from ``t_step``. Returns ``(rise, settling, overshoot)``; ``settling``
    (:func:`controllers.analysis.settling_time`, band around ``r``) is ``None`` if the response
    is outside the 2 % band at the end, ``rise`` is ``None`` if it never reaches 90 %.
    """
    mask = t >= t_step - 1e-12
    tt, yy = t[mask] - t_step, y[mask] - y0
    delta = r - y0
    if delta == 0.0 or tt.size < 2:
        return None, None, None
    frac = yy / delta
    rise = None
    if np.any(frac >= RISE_TIME_LIMITS[1]):  # python-control's step_info needs the 90 % crossing to exist
        info = control.step_info(
            yy, T=tt, yfinal=delta, SettlingTimeThreshold=SETTLING_BAND, RiseTimeLimits=RISE_TIME_LIMITS
        )
        rise = float(info["RiseTime"])
    settling = settling_time(t=tt, y=yy, target=delta, step=delta, band=SETTLING_BAND)
    overshoot = float(max(0.0, (np.max(frac) - 1.0) * 100.0))
    return rise, settling, overshoot


def _travel_metrics(
    *,
    t: NDArray[np.float64],
    psi: NDArray[np.float64],
    psi_dot: NDArray[np.float64],
    phi: NDArray[np.float64],
    last: NDArray[np.bool_],
    scenario: Scenario,
) -> TravelMetrics:
    """:class:`TravelMetrics` of a run (with the step metrics where ``scenario`` steps travel)."""
    base: dict[str, Any] = {
        "initial_deg": math.degrees(float(psi[0])) if psi.size else math.nan,
        "final_deg": math.degrees(_mean(psi[last])),
        "max_rate_deg_s": math.degrees(_peak(psi_dot)),
        "final_rate_deg_s": math.degrees(_mean(psi_dot[last])),
        "max_roll_deg": math.degrees(_peak(phi)),
    }
    steps = sorted((s for s in scenario.steps if s.axis == "travel"), key=lambda s: s.time)
    if not steps:
        return TravelMetrics(**base)
    r = scenario.final_reference("travel")
    t_last = steps[-1].time
    before = scenario.level_before("travel", t_last)
    rise, settling, overshoot = step_metrics(t=t, y=psi, y0=before, r=r, t_step=t_last)
    if not math.isfinite(base["final_deg"]):  # no final value: it never settled
        settling = None
    legs: list[float | None] = []
    times = sorted({s.time for s in steps})
    for j, ts in enumerate(times):
        window = t < times[j + 1] - 1e-12 if j + 1 < len(times) else np.ones_like(t, dtype=bool)
        level = scenario.level_after("travel", ts)
        prev = scenario.level_before("travel", ts)
        legs.append(step_metrics(t=t[window], y=psi[window], y0=prev, r=level, t_step=ts)[1])
    return TravelMetrics(
        **base,
        reference_deg=math.degrees(r),
        steady_state_error_deg=abs(math.degrees(_mean(psi[last]) - r)),
        rise_time_s=rise,
        settling_time_s=settling,
        overshoot_pct=overshoot,
        leg_settling_s=tuple(legs),
    )


def _plans(*, scenario: Scenario, travel: TravelMetrics) -> tuple[dict[str, Any], ...]:
    """:attr:`Metrics.plans`: each planned travel step's times against its bound (the flown scenario's plans)."""
    times = sorted({s.time for s in scenario.steps if s.axis == "travel"})
    out = []
    for s in scenario.steps:
        if not (s.plan and s.profile and s.bound_s):
            continue
        leg = travel.leg_settling_s[times.index(s.time)] if len(travel.leg_settling_s) == len(times) else None
        out.append(
            {
                "time_s": s.time,
                "size_deg": math.degrees(s.size),
                "plan": s.plan,
                "roll_limit_deg": math.degrees(s.roll_limit),
                "planned_s": s.planned_s,
                "bound_s": s.bound_s,
                "settling_s": leg,
                "over_bound": None if leg is None else leg / s.bound_s,
            }
        )
    return tuple(out)


def _peak(x: NDArray[np.float64]) -> float:
    """The largest ``|x|``; NaN for a run that kept no sample (stopped at its first tick)."""
    return float(np.max(np.abs(x))) if x.size else math.nan


def _mean(x: NDArray[np.float64]) -> float:
    """The mean of ``x``; NaN for no sample."""
    return float(np.mean(x)) if x.size else math.nan


def _spec(limit: float, value: float | None) -> SpecResult:
    passed = value is not None and math.isfinite(value) and value <= limit + 1e-12
    return SpecResult(limit=limit, value=value, passed=bool(passed))


def compute_metrics(*, result: Result, scenario: Scenario, V_coll0: float | None = None) -> Metrics:
    """Metrics and specs of ``result`` for ``scenario``.

    ``V_coll0`` is the design-point collective, V (default ``result.info.V_coll0``); the rig
    is ``result.info.travel`` (the scenario's for a result without :class:`~heli_mj.sim.result.RunInfo`).
    """
    info = result.info
    if V_coll0 is None:
        if info is None:
            raise TypeError("compute_metrics() needs V_coll0= for a result without RunInfo")
        V_coll0 = info.V_coll0
    t = result.time
    # The run's length is its step count times the timestep (to the nanosecond, far below a step), not
    # the last accumulated MuJoCo time: 20 s of 1 ms steps sums to 20.00000000000146.
    h = info.timestep_s if info is not None else None
    duration = (round((t.size - 1) * h, 9) if h else float(t[-1])) if t.size else 0.0
    last = t >= duration - 1.0
    early = result.status != "ok"  # the run stopped before its end (unstable, non-finite): no settling time
    axes: dict[str, AxisMetrics] = {}
    specs = scenario.all_specs()
    out_specs: dict[str, SpecResult] = {}
    controller = info.controller if info is not None else scenario.controller
    # Roll is the inner variable of a design that follows travel, so not a held axis there: the coupled designs,
    # and a controller of your own (heli_mj.sim.user) on a scenario for them, one that steps travel or bounds the
    # roll (max_roll_deg; only a roll turns travel).
    own = controller not in CONTROLLERS and ("travel" in scenario.commanded_axes or "max_roll_deg" in specs)
    coupled = is_coupled(controller) or own
    for axis in names.AXES:
        sig = names.AXIS_ANGLE[axis]
        y = result[sig]
        ref = result[f"{sig}_ref"]
        y0 = scenario.initial(axis)
        r = scenario.final_reference(axis)
        final = _mean(y[last])
        iae = float(np.trapezoid(np.degrees(np.abs(ref - y)), t))
        commanded = axis in scenario.commanded_axes
        if commanded:
            # The last step of the axis, from the reference just before it to the final one.
            t_step = max(s.time for s in scenario.steps if s.axis == axis)
            before = scenario.level_before(axis, t_step)
            rise, settling, overshoot = step_metrics(t=t, y=y, y0=before, r=r, t_step=t_step)
            if early or not math.isfinite(final):  # stopped early (diverged): it never settled, whatever came before
                settling = None
            dev = None
        else:
            rise = settling = overshoot = None
            dev = math.degrees(_peak(y - y0))
        axes[axis] = AxisMetrics(
            initial_deg=math.degrees(y0),
            reference_deg=math.degrees(r),
            final_deg=math.degrees(final),
            steady_state_error_deg=abs(math.degrees(final - r)),
            rise_time_s=rise,
            settling_time_s=settling,
            overshoot_pct=overshoot,
            iae_deg_s=iae,
            max_deviation_deg=dev,
        )
        if commanded:
            m = axes[axis]
            out_specs[f"{axis}_steady_state_error_deg"] = _spec(
                specs["max_steady_state_error_deg"], m.steady_state_error_deg
            )
            # Settled for at least the last second (the window the final value is the mean of).
            out_specs[f"{axis}_settled_before_end_s"] = _spec(duration - t_step - 1.0, settling)
            for key, value in (
                ("max_settling_time_s", settling),
                ("max_rise_time_s", rise),
                ("max_overshoot_pct", overshoot),
                ("max_iae_deg_s", m.iae_deg_s),
            ):
                if key in specs:
                    out_specs[f"{axis}_{key.removeprefix('max_')}"] = _spec(specs[key], value)
        elif "max_held_deviation_deg" in specs and not (coupled and axis == "roll"):
            out_specs[f"{axis}_held_deviation_deg"] = _spec(
                specs["max_held_deviation_deg"], axes[axis].max_deviation_deg
            )
    psi, psi_dot = result["psi"], result["psi_dot"]
    travel = _travel_metrics(t=t, psi=psi, psi_dot=psi_dot, phi=result["phi"], last=last, scenario=scenario)
    if early and travel.settling_time_s is not None:
        travel = replace(travel, settling_time_s=None)
    if travel.reference_deg is not None:
        t_step = max(s.time for s in scenario.steps if s.axis == "travel")
        out_specs["travel_steady_state_error_deg"] = _spec(specs["max_travel_error_deg"], travel.steady_state_error_deg)
        out_specs["travel_settled_before_end_s"] = _spec(duration - t_step - 1.0, travel.settling_time_s)
        for key, value in (
            ("max_settling_time_s", travel.settling_time_s),
            ("max_rise_time_s", travel.rise_time_s),
            ("max_overshoot_pct", travel.overshoot_pct),
        ):
            if key in specs:
                out_specs[f"travel_{key.removeprefix('max_')}"] = _spec(specs[key], value)
        if len(travel.leg_settling_s) > 1:
            unsettled = sum(v is None for v in travel.leg_settling_s)
            out_specs["travel_legs_settled"] = SpecResult(limit=0, value=unsettled, passed=unsettled == 0)
    elif coupled and "max_held_deviation_deg" in specs:
        # A coupled design holds travel where no step moves it.
        out_specs["travel_held_deviation_deg"] = _spec(
            specs["max_held_deviation_deg"], math.degrees(_peak(psi - psi[0])) if psi.size else math.nan
        )
    if "max_roll_deg" in specs:
        out_specs["max_roll_deg"] = _spec(specs["max_roll_deg"], travel.max_roll_deg)
    if "max_travel_rate_deg_s" in specs:
        out_specs["travel_rate_deg_s"] = _spec(specs["max_travel_rate_deg_s"], travel.max_rate_deg_s)
    peak_cyc = _peak(result["V_cyc"])
    peak_dcoll = _peak(result["V_coll"] - V_coll0)
    out_specs["peak_V_cyc_V"] = _spec(specs["max_abs_V_cyc_V"], peak_cyc)
    out_specs["peak_dV_coll_V"] = _spec(specs["max_abs_dV_coll_V"], peak_dcoll)
    contact = bool(np.any(result["stop_contact"] > 0))
    out_specs["no_stop_contact"] = SpecResult(limit=False, value=contact, passed=not contact)
    if result.status != "ok":
        out_specs["ran_to_end"] = SpecResult(limit=True, value=False, passed=False)
    alarms, false_alarms, rejection = _fault_metrics(result=result, scenario=scenario)
    if rejection is not None:
        peak = max(r.peak_deviation_deg for r in rejection.values())
        recs = [r.recovery_time_s for r in rejection.values()]
        recovery = None if any(r is None for r in recs) else max(r for r in recs if r is not None)
        if "max_peak_deviation_deg" in specs:
            out_specs["peak_deviation_deg"] = _spec(specs["max_peak_deviation_deg"], peak)
        if "max_recovery_time_s" in specs:
            out_specs["recovery_time_s"] = _spec(specs["max_recovery_time_s"], recovery)
        out_specs["no_false_alarms"] = SpecResult(limit=0, value=false_alarms, passed=false_alarms == 0)
    for kind in scenario.expect_alarms:
        hits = [a for a in alarms if a["kind"] == kind and a["delay_s"] is not None]
        out_specs[f"alarm_{kind}"] = SpecResult(limit=True, value=bool(hits), passed=bool(hits))
        if "max_detection_delay_s" in specs:
            out_specs[f"alarm_{kind}_delay_s"] = _spec(
                specs["max_detection_delay_s"], hits[0]["delay_s"] if hits else None
            )
    return Metrics(
        plans=_plans(scenario=info.scenario if info is not None else scenario, travel=travel),
        scenario=scenario.name,
        travel=info.travel if info is not None else scenario.travel,
        duration_s=duration,
        axes=AxesMetrics(roll=axes["roll"], pitch=axes["pitch"], travel=travel),
        peak_V_cyc=peak_cyc,
        peak_dV_coll=peak_dcoll,
        peak_V_front=_peak(result["V_front"]),
        peak_V_back=_peak(result["V_back"]),
        stop_contact=contact,
        specs=out_specs,
        passed=all(s.passed for s in out_specs.values()),
        status=result.status,
        alarms=alarms,
        false_alarms=false_alarms,
        rejection=rejection,
    )


def _fault_metrics(
    *, result: Result, scenario: Scenario
) -> tuple[tuple[dict[str, Any], ...], int, dict[str, Rejection] | None]:
    """The alarms with their detection delays, the false alarms, and per-axis rejection (``None``: fault-free)."""
    onsets = sorted({d.start for d in scenario.disturbances} | {f.start for f in scenario.faults})
    alarms = []
    for a in result.alarms:
        before = [t0 for t0 in onsets if t0 <= a.time_s + 1e-12]
        alarms.append({**a.as_dict(), "delay_s": (a.time_s - before[-1]) if before else None})
    false_alarms = sum(a["delay_s"] is None for a in alarms)
    if not onsets:
        return tuple(alarms), false_alarms, None
    t = result.time
    after = t >= onsets[0] - 1e-12
    rejection = {}
    devs = {
        axis: np.abs(result[names.AXIS_ANGLE[axis]] - result[f"{names.AXIS_ANGLE[axis]}_ref"])[after]
        for axis in names.AXES
    }
    if any(dev.size == 0 for dev in devs.values()):
        return tuple(alarms), false_alarms, None
    # One band for both axes: 2 % of the larger peak (an axis the disturbance hardly moves has recovered).
    band = SETTLING_BAND * max(float(np.max(dev)) for dev in devs.values())
    for axis, dev in devs.items():
        peak = float(np.max(dev))
        out = np.nonzero(dev > band)[0]
        last = int(out[-1]) if out.size else -1
        recovery = None if last == dev.size - 1 else (float(t[after][last + 1] - onsets[0]) if last >= 0 else 0.0)
        rejection[axis] = Rejection(peak_deviation_deg=math.degrees(peak), recovery_time_s=recovery)
    return tuple(alarms), false_alarms, rejection
