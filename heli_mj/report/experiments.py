"""The report's experiments, computed: the linear responses and MuJoCo runs behind each figure.

Every figure of the course report (its scripts q4.m-q9.m and the Table 2 cases) is
recomputed here twice where both apply: on the linear model the design was made on
(the rig's own ``mjd_transitionFD`` linearisation, :func:`heli_mj.linear.linearize.linearize`)
and on the MuJoCo rig (:func:`heli_mj.sim.cases.fly`). Nothing here plots or formats:
:mod:`heli_mj.report.figures` draws these objects and :mod:`heli_mj.report.claims`
checks the report's statements against them.

Arrays follow :mod:`heli_mj.sim.result`: SI units, angles in rad, voltages in V, and one
sample per entry of the matching time vector ``t`` (shape ``(n,)``; state arrays
``(n, 3)`` in the axis's state order ``[angle (rad), rate (rad/s), omega (rad/s)]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.discrete import DiscreteEstimator
from controllers.estimator import LqeDesign, lqe
from controllers.output_feedback import DofbDesign
from controllers.regulator import LqrDesign
from controllers.tuning import AxisTuning, Tuning, load_tuning
from heli_mj.linear.analysis import Analysis, analyze_all
from heli_mj.linear.analytic import analytic_model
from heli_mj.linear.linearize import linearize
from heli_mj.plant import names
from heli_mj.plant.mixer import mix, rotor_speeds
from heli_mj.plant.model import Travel, build_model, indices
from heli_mj.plant.model import step as step_plant
from heli_mj.plant.params import Params, preset
from heli_mj.plant.trim import apply_trim, hover_trim
from heli_mj.sim.cases import Case, fly
from heli_mj.sim.prediction import linear_prediction, rms_difference
from heli_mj.sim.scenario import Scenario, Step, load_scenario, table2_names
from heli_mj.sim.setup import design_controllers

__all__ = [
    "DOFB_SETS",
    "LQSERVO_PAIRS",
    "DofbRun",
    "LqeRun",
    "LqrExperiment",
    "ServoRun",
    "Table2Run",
    "analysis_experiment",
    "dofb_experiment",
    "lqe_experiment",
    "lqr_experiment",
    "lqservo_experiment",
    "nbar_worst_case",
    "servo_worst_case",
    "table2_experiment",
]

Array = NDArray[np.float64]

#: The report's figure scenarios (shipped TOML files).
LQR_SCENARIO = "lqr-roll20"
LQSERVO_SCENARIO = "lqservo-pitch20"
#: q5.m's four LQ-servo weight pairs (rho, integration penalty).
LQSERVO_PAIRS: tuple[tuple[float, float], ...] = (
    (0.1, 20.0),
    (0.1, 300.0),
    (0.05, 20.0),
    (0.05, 300.0),
)
#: q6.m: R_vv = 0.4 on both axes, R_ww = 0.1 (roll) and 1 (pitch).
LQE_R_VV = 0.4
LQE_R_WW: dict[str, float] = {"roll": 0.1, "pitch": 1.0}
#: q6.m drives the open-loop plant with ``u = deg2rad(10)``, a 0.1745 V step on the axis's input.
LQE_INPUT_V = math.radians(10.0)
#: The estimator starts with this error on the angle (q6.m started at zero error), rad.
LQE_INITIAL_ERROR = math.radians(5.0)
#: q6.m's and q7.m's time window, s.
WINDOW_S = 10.0
#: q7.m's six DOFB weight sets (rho, R_ww, R_vv, integration penalty).
DOFB_SETS: tuple[tuple[float, float, float, float], ...] = (
    (1.0, 1.0, 1.0, 20.0),
    (0.5, 1.0, 1.0, 20.0),
    (0.1, 1.0, 1.0, 20.0),
    (0.1, 1.0, 1.0, 300.0),
    (0.01, 1.0, 1.0, 300.0),
    (0.01, 1.0, 0.4, 300.0),
)
#: q7.m's reference step (it wrote ``u = 10``; read as 10 degrees), rad.
DOFB_STEP = math.radians(10.0)
#: Sample period of the linear responses, s (the rig's timestep and the scripts' ``dt``).
DT = 0.001


def _grid(duration: float) -> Array:
    return np.arange(round(duration / DT) + 1, dtype=np.float64) * np.float64(DT)


def _trim_u0(case: Case) -> dict[str, float]:
    """Per-axis deviation input at the initial trim, V (``u0`` of :func:`linear_prediction`)."""
    trim = case.info.initial_trim
    return {"roll": trim.V_cyc, "pitch": trim.V_coll - case.info.V_coll0}


# ----- Fig. 1-2: LQR with N-bar (q4.m) ----------------------------------------------------------


@dataclass(frozen=True)
class LqrExperiment:
    """q4.m: open loop, LQR without and with N-bar on the linear roll model, beside the MuJoCo run.

    Attributes
    ----------
    case : Case
        The MuJoCo run of ``lqr-roll20`` (locked rig, the scenario's).
    t : (n,) array
        The run's sample times, s; the linear curves are sampled there too.
    step : float
        The roll reference step, rad.
    y_open, y_lqr, y_nbar : (n,) arrays
        Roll angle, rad: the open-loop plant driven by ``u = r`` (q4.m's "Raw SS"), the
        closed loop ``u = r - K x`` and ``u = N-bar r - K x``.
    u_nbar : (n,) array
        V_cyc of the N-bar loop, V.
    design : LqrDesign
        The roll design (on the locked rig's linearisation at nominal damping).
    """

    case: Case
    t: Array
    step: float
    y_open: Array
    y_lqr: Array
    y_nbar: Array
    u_nbar: Array
    design: LqrDesign


def lqr_experiment() -> LqrExperiment:
    """Fly ``lqr-roll20`` and compute q4.m's three linear responses at the run's times."""
    case = fly(scenario=LQR_SCENARIO)
    sc = case.scenario
    designs = design_controllers(
        controller="lqr",
        tuning=load_tuning(sc.tuning),
        params=Params(),
        travel=case.travel,
    )
    d = designs["roll"]
    assert isinstance(d, LqrDesign)  # narrows setup's union: the report shows this family's rho and N-bar
    t = case.result.time
    step = sc.final_reference("roll") - sc.initial("roll")
    A, B, C = d.plant.A, d.plant.B, d.plant.C
    r = np.full_like(t, step)
    y_open = np.asarray(control.forced_response(control.ss(A, B, C, 0.0), T=t, U=r).outputs)
    cl = control.ss(A - B @ np.asarray(d.gains.K), B, C, 0.0)
    y_lqr = np.asarray(control.forced_response(cl, T=t, U=r).outputs)
    pred = linear_prediction(scenario=sc, designs=designs, t=t)
    return LqrExperiment(
        case=case,
        t=t,
        step=step,
        y_open=y_open,
        y_lqr=y_lqr,
        y_nbar=pred["roll"]["y"],
        u_nbar=pred["roll"]["u"],
        design=d,
    )


def nbar_worst_case(*, duration: float = 15.0) -> Case:
    """``lqr-roll20`` designed at nominal damping, flown on the worst-case plant (N-bar's test).

    The run is longer than the scenario's 5 s so that the lightly damped worst-case loop has
    settled before the steady-state error is read (the mean of the last second).
    """
    return fly(scenario=LQR_SCENARIO, params=preset("worst"), design_params=Params(), duration=duration)


# ----- Fig. 3-4: LQ servo (q5.m) ----------------------------------------------------------------


@dataclass(frozen=True)
class ServoRun:
    """One of q5.m's weight pairs: ``lqservo-pitch20`` flown with it, and its linear prediction.

    ``y`` (rad) and ``u`` (V_coll - V_coll0, V) are the linear prediction at ``case.result.time``.
    """

    rho: float
    int_penalty: float
    case: Case
    y: Array
    u: Array


def _servo_tuning(rho: float, int_penalty: float) -> Tuning:
    # The LQ servo reads rho and int_penalty only; the noise weights are placeholders.
    axis = AxisTuning(rho=rho, r_ww=1.0, r_vv=1.0, int_penalty=int_penalty)
    return Tuning(
        name=f"q5-rho{rho:g}-penalty{int_penalty:g}",
        description="q5.m weight pair",
        roll=axis,
        pitch=axis,
    )


def lqservo_experiment(*, pairs: tuple[tuple[float, float], ...] = LQSERVO_PAIRS) -> list[ServoRun]:
    """Fly ``lqservo-pitch20`` with each (rho, penalty) pair, each beside its linear prediction."""
    base = load_scenario(LQSERVO_SCENARIO)
    out = []
    for rho, pen in pairs:
        tun = _servo_tuning(rho, pen)
        sc = replace(
            base,
            name=f"{base.name}-rho{rho:g}-penalty{pen:g}",
            tuning=tun.name,
            description=f"{base.name} with rho = {rho:g}, integration penalty {pen:g} (q5.m)",
        )
        case = fly(scenario=sc, tuning=tun)
        designs = design_controllers(controller="lqservo", tuning=tun, params=Params(), travel=case.travel)
        pred = linear_prediction(scenario=sc, designs=designs, t=case.result.time)
        out.append(ServoRun(rho=rho, int_penalty=pen, case=case, y=pred["pitch"]["y"], u=pred["pitch"]["u"]))
    return out


def servo_worst_case() -> Case:
    """``lqservo-pitch20`` (q5.m's chosen pair) designed at nominal, flown at worst-case damping."""
    return fly(scenario=LQSERVO_SCENARIO, params=preset("worst"), design_params=Params())


# ----- Fig. 5-8: LQE (q6.m) ---------------------------------------------------------------------


@dataclass(frozen=True)
class LqeRun:
    """q6.m on one axis at the worst-case damping: the open-loop plant driven by a 0.1745 V step.

    Attributes
    ----------
    axis : str
    design : LqeDesign
        The estimator, designed on the locked rig's linearisation at the worst-case damping.
    t : (n,) array
        Times, s (``0 ... WINDOW_S``).
    x_lin, xhat_lin : (n, 3) arrays
        Linear plant state and estimate (the estimate starts ``LQE_INITIAL_ERROR`` off in angle).
    x_mj, xhat_mj : (n, 3) arrays
        MuJoCo rig state (deviation from the level-hover trim) and the estimate of the
        same estimator fed the rig's measured angle and the applied input.
    stop_contact : bool
        Whether the MuJoCo run touched a hardware stop.
    plant_poles : (3,) complex array
        Open-loop poles of the axis (worst-case damping), rad/s.
    """

    axis: str
    design: LqeDesign
    t: Array
    x_lin: Array
    xhat_lin: Array
    x_mj: Array
    xhat_mj: Array
    stop_contact: bool
    plant_poles: NDArray[np.complex128]

    @property
    def e_lin(self) -> Array:
        """Estimation error ``x - x_hat`` on the linear model, ``(n, 3)``."""
        return self.x_lin - self.xhat_lin

    @property
    def e_mj(self) -> Array:
        """Estimation error ``x - x_hat`` on the MuJoCo rig, ``(n, 3)``."""
        return self.x_mj - self.xhat_mj


def _lqe_linear(design: LqeDesign, t: Array, u: float, e0: Array) -> tuple[Array, Array]:
    p = design.plant
    n = p.n
    L = np.asarray(design.L)[:, None]
    A = np.block([[p.A, np.zeros((n, n))], [L @ p.C, p.A - L @ p.C]])
    B = np.vstack([p.B, p.B])
    sys = control.ss(A, B, np.eye(2 * n), 0.0)
    x0 = np.concatenate([np.zeros(n), -e0])
    resp = control.forced_response(sys, T=t, U=np.full_like(t, u), X0=x0)
    states = np.asarray(resp.outputs).T
    return states[:, :n], states[:, n:]


def _lqe_mujoco(
    design: LqeDesign, axis: str, params: Params, t: Array, u: float, e0: Array
) -> tuple[Array, Array, bool]:
    """Open-loop MuJoCo run (locked rig) with the estimator fed the measured angle each timestep."""
    model = build_model(params=params, travel="locked", scene=False)
    idx = indices(model)
    data = mujoco.MjData(model)
    trim = hover_trim(params=params, model=model)
    apply_trim(model=model, data=data, trim=trim)
    h = float(model.opt.timestep)
    if abs(h - DT) > 1e-12:
        raise ValueError(f"the rig's timestep {h!r} s differs from the report's dt={DT!r} s")
    est = DiscreteEstimator(design=design, period=h)
    est.set_state(state=-e0)
    v_cyc = trim.V_cyc + (u if axis == "roll" else 0.0)
    v_coll = trim.V_coll + (u if axis == "pitch" else 0.0)
    v_front, v_back = mix(V_cyc=v_cyc, V_coll=v_coll, params=params)
    w = params.rotor_speed_per_volt
    act_f, act_b = idx.rotor_act
    q, dof = idx.qpos[axis], idx.dof[axis]
    limit = int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
    x = np.zeros((t.size, 3))
    xhat = np.zeros((t.size, 3))
    contact = False
    for k in range(t.size):
        omega_cyc, omega_coll = rotor_speeds(act_front=data.act[act_f], act_back=data.act[act_b], per_volt=w)
        omega = omega_cyc if axis == "roll" else omega_coll - trim.omega_coll
        x[k] = (data.qpos[q], data.qvel[dof], omega)
        xhat[k] = est.estimate
        contact = contact or (data.nefc > 0 and bool(np.any(data.efc_type[: data.nefc] == limit)))
        if k == t.size - 1:
            break
        est.update(y=x[k, 0], u_applied=u)
        data.ctrl[idx.rotor_ctrl[0]], data.ctrl[idx.rotor_ctrl[1]] = v_front, v_back
        step_plant(model=model, data=data, idx=idx)
    return x, xhat, contact


def lqe_experiment(*, params: Params | None = None) -> dict[str, LqeRun]:
    """q6.m on roll and pitch at the worst-case damping (default), linear and on the MuJoCo rig."""
    p = params if params is not None else preset("worst")
    lm = linearize(params=p, travel="locked").model
    t = _grid(WINDOW_S)
    out = {}
    for axis in ("roll", "pitch"):
        sub = lm.subsystem(axis)
        design = lqe(plant=sub.ss(), r_ww=LQE_R_WW[axis], r_vv=LQE_R_VV)
        e0 = np.array([LQE_INITIAL_ERROR, 0.0, 0.0])
        x_lin, xhat_lin = _lqe_linear(design, t, LQE_INPUT_V, e0)
        x_mj, xhat_mj, contact = _lqe_mujoco(design, axis, p, t, LQE_INPUT_V, e0)
        out[axis] = LqeRun(
            axis=axis,
            design=design,
            t=t,
            x_lin=x_lin,
            xhat_lin=xhat_lin,
            x_mj=x_mj,
            xhat_mj=xhat_mj,
            stop_contact=contact,
            plant_poles=sub.eigenvalues(),
        )
    return out


# ----- Fig. 9-10: DOFB (q7.m) -------------------------------------------------------------------


@dataclass(frozen=True)
class DofbRun:
    """One of q7.m's weight sets on one axis at the worst-case damping (10 degree step at t = 0).

    ``y`` (rad) and ``u`` (V) are the linear closed loop at ``t``; ``case`` is the MuJoCo run
    (locked rig, designed and flown at the worst-case damping) or ``None`` if not flown.
    """

    axis: str
    weights: tuple[float, float, float, float]
    design: DofbDesign
    t: Array
    y: Array
    u: Array
    case: Case | None


def _dofb_scenario(axis: str) -> Scenario:
    base = load_scenario("roll+15" if axis == "roll" else "pitch+15")
    return replace(
        base,
        name=f"q7-{axis}10",
        group="figures",
        order=0,
        travel="locked",
        duration=WINDOW_S,
        initial_roll=0.0,
        initial_pitch=0.0,
        steps=(Step(axis=axis, size=DOFB_STEP, time=0.0),),
        description=f"q7.m: DOFB {axis} step 0 -> 10 deg at the worst-case damping, locked rig",
    )


def dofb_experiment(*, fly_sets: tuple[int, ...] = (5,), params: Params | None = None) -> dict[str, list[DofbRun]]:
    """q7.m's six sets on roll and pitch, linear; those in ``fly_sets`` also on MuJoCo."""
    p = params if params is not None else preset("worst")
    t = _grid(WINDOW_S)
    out: dict[str, list[DofbRun]] = {}
    for axis in ("roll", "pitch"):
        sc = _dofb_scenario(axis)
        runs = []
        for k, (rho, r_ww, r_vv, pen) in enumerate(DOFB_SETS):
            at = AxisTuning(rho=rho, r_ww=r_ww, r_vv=r_vv, int_penalty=pen)
            tun = Tuning(name=f"q7-set{k + 1}", description="q7.m weight set", roll=at, pitch=at)
            designs = design_controllers(controller="dofb", tuning=tun, params=p, travel="locked")
            pred = linear_prediction(scenario=sc, designs=designs, t=t)
            case = (
                fly(
                    scenario=replace(sc, name=f"{sc.name}-set{k + 1}", tuning=tun.name),
                    tuning=tun,
                    params=p,
                )
                if k in fly_sets
                else None
            )
            d = designs[axis]
            assert isinstance(d, DofbDesign)  # narrows setup's union: a DofbRun shows this family's weights
            runs.append(
                DofbRun(
                    axis=axis,
                    weights=(rho, r_ww, r_vv, pen),
                    design=d,
                    t=t,
                    y=pred[axis]["y"],
                    u=pred[axis]["u"],
                    case=case,
                )
            )
        out[axis] = runs
    return out


# ----- Table 2 (appendices 7-12) ----------------------------------------------------------------


@dataclass(frozen=True)
class Table2Run:
    """One Table 2 case on one rig with the Table 3 tuning, and its linear closed-loop prediction.

    ``pred`` is ``{axis: {"y": rad, "u": V (deviation input)}}`` at the run's times;
    ``rms`` is the RMS difference of the commanded angle from its prediction over the
    run, as a fraction of the step.
    """

    case: Case
    pred: dict[str, dict[str, Array]]
    rms: float


def table2_experiment(*, rigs: tuple[Travel, ...] = ("locked", "free")) -> dict[tuple[str, Travel], Table2Run]:
    """Every Table 2 case on each rig (Table 3 tuning), keyed ``(name, rig)``."""
    out: dict[tuple[str, Travel], Table2Run] = {}
    for rig in rigs:
        for name in table2_names():
            case = fly(scenario=name, travel=rig)
            designs = design_controllers(
                controller=case.scenario.controller,
                tuning=load_tuning(case.scenario.tuning),
                params=Params(),
                travel=rig,
            )
            pred = linear_prediction(scenario=case.scenario, designs=designs, t=case.result.time, u0=_trim_u0(case))
            axis = case.scenario.commanded_axes[0]
            step = case.scenario.final_reference(axis) - case.scenario.initial(axis)
            rms = rms_difference(a=case.result[names.AXIS_ANGLE[axis]], b=pred[axis]["y"], scale=step)
            out[(name, rig)] = Table2Run(case=case, pred=pred, rms=rms)
    return out


# ----- Appendix 2: the system analysis ----------------------------------------------------------


def analysis_experiment() -> dict[str, dict[str, Analysis]]:
    """:func:`heli_mj.linear.analysis.analyze_all` of the free rig's and the report's model, nominal."""
    p = Params()
    return {
        "MuJoCo": analyze_all(model=linearize(params=p, travel="free").model),
        "analytic": analyze_all(model=analytic_model(params=p)),
    }


# ----- beyond the report: flying the free rig --------------------------------------------------

#: The free-rig travel cases of the travel section: (scenario, what it shows).
TRAVEL_CASES: tuple[tuple[str, str], ...] = (
    ("travel+30", "a 30 deg travel step, coupled DOFB"),
    ("travel-circuit", "travel 0 -> 90 -> 180 -> 270 -> 360 deg, pitch at +5 deg"),
    ("pitch+15-travel-held", "the report's pitch step with travel held by the coupled DOFB"),
)


@dataclass(frozen=True)
class TravelRun:
    """One free-rig travel case flown by its coupled design, and the linear prediction of the same design.

    ``rms`` is the RMS difference of travel from its prediction, as a fraction of the largest
    travel reference change (of pitch's where travel is held).
    """

    case: Case
    pred: dict[str, dict[str, Array]]
    rms: float


def travel_experiment(*, cases: tuple[tuple[str, str], ...] = TRAVEL_CASES) -> dict[str, TravelRun]:
    """Each travel case on the free rig (its scenario's coupled controller), beside its linear prediction."""
    out: dict[str, TravelRun] = {}
    for name, _ in cases:
        case = fly(scenario=name, travel="free")
        sc = case.scenario
        designs = design_controllers(
            controller=sc.controller, tuning=load_tuning(sc.tuning), params=Params(), travel="free"
        )
        pred = linear_prediction(scenario=sc, designs=designs, t=case.result.time, u0=_trim_u0(case))
        axis = "travel" if "travel" in sc.commanded_axes else "pitch"
        size = max(abs(sc.final_reference(axis) - sc.initial(axis)), math.radians(1.0))
        rms = rms_difference(a=case.result[names.AXIS_ANGLE[axis]], b=pred[axis]["y"], scale=size)
        out[name] = TravelRun(case=case, pred=pred, rms=rms)
    return out
