"""The numbers the report's claims are checked against, reduced from the experiments.

:func:`measure` turns the experiments (:mod:`heli_mj.report.experiments`) and the
robustness study (:mod:`heli_mj.report.robustness`) into a :class:`Measurements`: plain
numbers, lists and dicts (JSON-ready), so that :func:`heli_mj.report.claims.check_claims`
is a pure function of them and a test can change one (``dataclasses.replace``) and watch
the verdict follow.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from controllers.analysis import settling_time
from heli_mj.linear.analysis import Analysis
from heli_mj.plant.params import Params
from heli_mj.plant.trim import hover_trim
from heli_mj.report.experiments import (
    DOFB_STEP,
    LQE_INITIAL_ERROR,
    LQE_INPUT_V,
    DofbRun,
    LqeRun,
    LqrExperiment,
    ServoRun,
    Table2Run,
)
from heli_mj.report.robustness import Robustness
from heli_mj.sim.metrics import SETTLING_BAND, step_metrics
from heli_mj.sim.scenario import DEFAULT_SPECS

__all__ = ["Measurements", "measure"]


@dataclass(frozen=True)
class Measurements:
    """Every number the claims are checked against (degrees, seconds, volts, 1/s).

    Lists of dicts keep one entry per weight pair, set, case or axis, with the keys named
    in :func:`measure`. ``None`` is a settling time that never came (outside the band at the end).
    """

    quick: bool
    V_limit: float
    sse_limit_deg: float
    omega_coll0_report: float
    omega_coll0_trim: float
    eigenvalues: dict[str, list[list[float]]]
    analysis: dict[str, dict[str, dict[str, bool]]]
    lqr_settling_s: float | None
    lqr_settling_linear_s: float | None
    lqr_final_deg: float
    lqr_sse_deg: float
    lqr_peak_V_cyc: float
    lqr_peak_V_cyc_linear: float
    nbar_worst_sse_deg: float
    lqservo: list[dict[str, Any]]
    lqservo_worst_sse_deg: float
    lqe: dict[str, dict[str, Any]]
    dofb: dict[str, list[dict[str, Any]]]
    dofb_rvv_effect_deg: dict[str, float]
    table2: list[dict[str, Any]]
    robustness: list[dict[str, Any]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def _settling(t: np.ndarray, y: np.ndarray, y0: float, r: float, t_step: float = 0.0) -> float | None:
    return step_metrics(t=t, y=y, y0=y0, r=r, t_step=t_step)[1]


def _error_settling(t: np.ndarray, e: np.ndarray, e0: float) -> float | None:
    """Time after which ``|e| <= 2 % |e0|`` until the end (``None`` if outside at the end).

    :func:`controllers.analysis.settling_time` with the band around zero (the error's final value).
    """
    return settling_time(t=t, y=e, target=0.0, step=e0, band=SETTLING_BAND)


def _analysis_flags(a: Analysis) -> dict[str, bool]:
    return {k: bool(getattr(a, k)) for k in ("stable", "controllable", "observable", "stabilizable", "detectable")}


def _lqe_numbers(run: LqeRun) -> dict[str, Any]:
    t = run.t
    last = t >= t[-1] - 1.0
    y_lin = run.x_lin[:, 0]
    dc = float(np.mean(y_lin[last]))
    return {
        "estimator_max_real": float(np.max(run.design.poles.real)),
        "plant_max_real": float(np.max(run.plant_poles.real)),
        "error_settling_linear_s": _error_settling(t, run.e_lin[:, 0], LQE_INITIAL_ERROR),
        "error_settling_mujoco_s": _error_settling(t, run.e_mj[:, 0], LQE_INITIAL_ERROR),
        "residual_error_linear_deg": float(np.degrees(np.max(np.abs(run.e_lin[last, 0])))),
        "residual_error_mujoco_deg": float(np.degrees(np.max(np.abs(run.e_mj[last, 0])))),
        "open_loop_dc_deg": float(np.degrees(_dc_gain(run) * LQE_INPUT_V)),
        "open_loop_settling_linear_s": _settling(t, y_lin, 0.0, _dc_gain(run) * LQE_INPUT_V),
        "open_loop_final_window_deg": math.degrees(dc),
        "peak_mujoco_deg": float(np.degrees(np.max(np.abs(run.x_mj[:, 0])))),
        "stop_contact": bool(run.stop_contact),
    }


def _dc_gain(run: LqeRun) -> float:
    p = run.design.plant
    return float(-(p.C @ np.linalg.solve(p.A, p.B))[0, 0])


def _dofb_numbers(run: DofbRun) -> dict[str, Any]:
    out: dict[str, Any] = {
        "weights": list(run.weights),
        "settling_linear_s": _settling(run.t, run.y, 0.0, DOFB_STEP),
        "peak_u_linear_V": float(np.max(np.abs(run.u))),
        "settling_mujoco_s": None,
        "peak_u_mujoco_V": None,
        "flown": run.case is not None,
    }
    if run.case is not None:
        out["settling_mujoco_s"] = run.case.metrics.axes[run.axis].settling_time_s
        peak = run.case.metrics.peak_V_cyc if run.axis == "roll" else run.case.metrics.peak_dV_coll
        out["peak_u_mujoco_V"] = float(peak)
    return out


def measure(
    *,
    lqr: LqrExperiment,
    nbar_worst_sse_deg: float,
    servo: list[ServoRun],
    servo_worst_sse_deg: float,
    lqe: dict[str, LqeRun],
    dofb: dict[str, list[DofbRun]],
    table2: Mapping[tuple[str, str], Table2Run],
    analysis: dict[str, dict[str, Analysis]],
    robustness: Robustness,
    quick: bool,
) -> Measurements:
    """Reduce the experiments to :class:`Measurements` (every number the claims use)."""
    p = Params()
    roll = lqr.case.metrics.axes["roll"]
    r = lqr.case.scenario.final_reference("roll")
    servo_rows = []
    for run in servo:
        m = run.case.metrics
        sc = run.case.scenario
        servo_rows.append(
            {
                "rho": run.rho,
                "int_penalty": run.int_penalty,
                "settling_s": m.axes["pitch"].settling_time_s,
                "settling_linear_s": _settling(
                    run.case.result.time, run.y, sc.initial("pitch"), sc.final_reference("pitch")
                ),
                "peak_dV_coll": m.peak_dV_coll,
                "peak_dV_coll_linear": float(np.max(np.abs(run.u))),
                "sse_deg": m.axes["pitch"].steady_state_error_deg,
            }
        )
    rvv = {}
    for axis, runs in dofb.items():
        same = [
            (i, j)
            for i in range(len(runs))
            for j in range(i + 1, len(runs))
            if runs[i].weights[:2] == runs[j].weights[:2] and runs[i].weights[3] == runs[j].weights[3]
        ]
        rvv[axis] = max(
            (float(np.degrees(np.max(np.abs(runs[i].y - runs[j].y)))) for i, j in same),
            default=math.nan,
        )
    t2 = []
    for (name, rig), t2_run in table2.items():
        m = t2_run.case.metrics
        axis = t2_run.case.scenario.commanded_axes[0]
        t2.append(
            {
                "scenario": name,
                "rig": rig,
                "axis": axis,
                "passed": m.passed,
                "status": m.status,
                "failed": [k for k, s in m.specs.items() if not s.passed],
                "settling_s": m.axes[axis].settling_time_s,
                "sse_deg": m.axes[axis].steady_state_error_deg,
                "peak_V_cyc": m.peak_V_cyc,
                "peak_dV_coll": m.peak_dV_coll,
                "rms_vs_linear": t2_run.rms,
            }
        )
    return Measurements(
        quick=quick,
        V_limit=p.V_design,
        sse_limit_deg=DEFAULT_SPECS["max_steady_state_error_deg"],
        omega_coll0_report=p.M * p.g * p.l_theta * math.sin(p.theta_rest) / (p.K_tau * p.l_boom),
        omega_coll0_trim=hover_trim(params=p).omega_coll,
        eigenvalues={k: v["full"].eigenvalues for k, v in analysis.items()},
        analysis={k: {s: _analysis_flags(a) for s, a in v.items()} for k, v in analysis.items()},
        lqr_settling_s=roll.settling_time_s,
        lqr_settling_linear_s=_settling(lqr.t, lqr.y_nbar, 0.0, r),
        lqr_final_deg=roll.final_deg,
        lqr_sse_deg=roll.steady_state_error_deg,
        lqr_peak_V_cyc=lqr.case.metrics.peak_V_cyc,
        lqr_peak_V_cyc_linear=float(np.max(np.abs(lqr.u_nbar))),
        nbar_worst_sse_deg=nbar_worst_sse_deg,
        lqservo=servo_rows,
        lqservo_worst_sse_deg=servo_worst_sse_deg,
        lqe={axis: _lqe_numbers(run) for axis, run in lqe.items()},
        dofb={axis: [_dofb_numbers(r) for r in runs] for axis, runs in dofb.items()},
        dofb_rvv_effect_deg=rvv,
        table2=t2,
        robustness=[row.as_dict() for row in robustness.rows],
    )
