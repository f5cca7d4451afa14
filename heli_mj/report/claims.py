"""The course report's claims, each checked against what this run measured.

:func:`heli_mj.report.measurements.measure` reduces the experiments and the robustness
study to plain numbers, a :class:`~heli_mj.report.measurements.Measurements`;
:func:`check_claims` turns those numbers into one :class:`Claim` per statement of the
report, with the criterion used and a verdict computed from the numbers: ``holds``,
``does not hold`` or ``cannot be checked`` (and why). The bounds (1.5 s +- 0.3 s, 5 V,
...) are the report's own words; every verdict is a comparison of a measurement with such
a bound, never a typed outcome. Change a measurement (``dataclasses.replace``) and the
verdict follows.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from heli_mj.report.experiments import LQE_INITIAL_ERROR, LQSERVO_PAIRS, WINDOW_S
from heli_mj.report.measurements import Measurements, measure

__all__ = [
    "CANNOT",
    "DOES_NOT_HOLD",
    "HOLDS",
    "Claim",
    "Measurements",
    "check_claims",
    "claims_rows",
    "measure",
    "verdict",
]

HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
CANNOT = "cannot be checked"

#: The report's LQR claim: settles at 20 deg "at approximately 1.5 seconds"; the tolerance read
#: into "approximately".
LQR_CLAIMED_SETTLING_S = 1.5
LQR_SETTLING_TOLERANCE_S = 0.3
#: The weights the report says are best: q5.m's pair and q7.m's set (index into DOFB_SETS).
LQSERVO_CHOSEN = (0.05, 300.0)
DOFB_CHOSEN = 5
#: Two responses differing by less than this (deg) cannot be told apart on a figure.
INDISTINGUISHABLE_DEG = 1e-3


def verdict(ok: bool | None, /) -> str:
    """``True`` -> holds, ``False`` -> does not hold, ``None`` -> cannot be checked."""
    return CANNOT if ok is None else (HOLDS if ok else DOES_NOT_HOLD)


@dataclass(frozen=True)
class Claim:
    """One statement of the report and its check.

    Attributes
    ----------
    key : str
        Stable identifier (``"lqr-settling"``, ...).
    where : str
        Where the report says it.
    quote : str
        The statement (quoted or closely paraphrased).
    criterion : str
        What was measured and the bound it is compared with.
    measured : str
        The measured values, formatted.
    verdict : str
        :data:`HOLDS`, :data:`DOES_NOT_HOLD` or :data:`CANNOT`.
    value : float or None
        The main measured number (for tests and JSON), in the unit ``criterion`` names.
    """

    key: str
    where: str
    quote: str
    criterion: str
    measured: str
    verdict: str
    value: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


# ----- checking ----------------------------------------------------------------------------------


def _s(v: float | None, unit: str = "s", spec: str = ".3f") -> str:
    return "never (outside the band at the end)" if v is None else f"{v:{spec}} {unit}"


def _ev(evs: list[list[float]]) -> str:
    return ", ".join(f"{re + 0.0:.4g}{im:+.4g}j" if abs(im) > 1e-12 else f"{re + 0.0:.4g}" for re, im in evs)


def _fastest(rows: list[dict[str, Any]], settle: str, peak: str, limit: float) -> int | None:
    """Index of the fastest-settling row within ``limit`` V (``None`` if none qualifies)."""
    ok = [(r[settle], i) for i, r in enumerate(rows) if r[settle] is not None and r[peak] <= limit]
    return min(ok)[1] if ok else None


def _structure_claims(m: Measurements) -> list[Claim]:
    out = []
    report_w, trim_w = m.omega_coll0_report, m.omega_coll0_trim
    out.append(
        Claim(
            key="eq11-omega-coll0",
            where="Problem Definition, eq. 11",
            quote="omega_coll0 = M g l_theta sin(theta_rest) / (K_tau l_boom)",
            criterion="eq. 11 evaluated with Table 1 equals the rotor speed MuJoCo's hover trim needs (within 1 %)",
            measured=f"eq. 11: {report_w:.3f} rad/s; trim: {trim_w:.3f} rad/s",
            verdict=verdict(abs(report_w - trim_w) <= 0.01 * abs(trim_w)),
            value=report_w,
        )
    )
    evs = m.eigenvalues["MuJoCo"]
    bad = [e for e in evs if not (e[0] < 0 and abs(e[1]) <= 1e-9)]
    out.append(
        Claim(
            key="eigenvalues-negative-real",
            where="Results (Appendices 1-2)",
            quote="the system and state-space representation have all negative real eigenvalues",
            criterion="every eigenvalue of the full 8-state model has Re < 0 and Im = 0",
            measured=f"{len(bad)} of {len(evs)} are not negative real: {_ev(bad)}",
            verdict=verdict(not bad),
            value=float(len(bad)),
        )
    )
    flags = m.analysis
    systems = [(model, sys_) for model in flags for sys_ in flags[model]]
    n_bad = sum(not flags[mo][sy]["controllable"] or not flags[mo][sy]["observable"] for mo, sy in systems)
    out.append(
        Claim(
            key="zero-uncontrollable-unobservable",
            where="Results (Appendix 2)",
            quote="zero uncontrollable and unobservable system states",
            criterion="PBH: no uncontrollable or unobservable mode in the full model or a subsystem (MuJoCo, analytic)",
            measured=f"{n_bad} of {len(systems)} systems have such a mode",
            verdict=verdict(n_bad == 0),
            value=float(n_bad),
        )
    )
    full_stable = {mo: flags[mo]["full"]["stable"] for mo in flags}
    out.append(
        Claim(
            key="stable-full",
            where="Results (Appendix 2)",
            quote="the total defined system is stable",
            criterion="the full 8-state model is asymptotically stable (every Re < 0)",
            measured=", ".join(f"{mo}: {'stable' if v else 'not stable'}" for mo, v in full_stable.items())
            + f"; max Re = {max(e[0] for e in evs):.3g} 1/s (MuJoCo)",
            verdict=verdict(all(full_stable.values())),
            value=max(e[0] for e in evs),
        )
    )
    subs = [(mo, sy) for mo, sy in systems if sy in ("roll", "pitch")]
    out.append(
        Claim(
            key="stable-subsystems",
            where="Results (Appendix 2; q4.m computes eig(Aroll))",
            quote="the total defined system is stable (as the scripts test it: the roll and pitch subsystems)",
            criterion="the roll and pitch subsystems are asymptotically stable",
            measured=", ".join(
                f"{mo} {sy}: {'stable' if flags[mo][sy]['stable'] else 'not stable'}" for mo, sy in subs
            ),
            verdict=verdict(all(flags[mo][sy]["stable"] for mo, sy in subs)),
        )
    )
    for prop, word in (
        ("controllable", "controllable"),
        ("observable", "observable"),
        ("stabilizable", "stabilisable"),
        ("detectable", "detectable"),
    ):
        failing = [f"{mo} {sy}" for mo, sy in systems if not flags[mo][sy][prop]]
        out.append(
            Claim(
                key=word,
                where="Results (Appendix 2)",
                quote=f"the total defined system is ... {word}",
                criterion=f"PBH test: {word}, full model and each subsystem, MuJoCo and analytic",
                measured=f"{len(systems) - len(failing)} of {len(systems)} systems {word}"
                + (f" (not: {', '.join(failing)})" if failing else ""),
                verdict=verdict(not failing),
            )
        )
    return out


def _lqr_claims(m: Measurements) -> list[Claim]:
    lo, hi = (
        LQR_CLAIMED_SETTLING_S - LQR_SETTLING_TOLERANCE_S,
        LQR_CLAIMED_SETTLING_S + LQR_SETTLING_TOLERANCE_S,
    )
    ts = m.lqr_settling_s
    ok = ts is not None and lo <= ts <= hi and m.lqr_sse_deg <= m.sse_limit_deg
    out = [
        Claim(
            key="lqr-settling",
            where="Results, Fig. 1 (q4.m, rho = 0.02)",
            quote="The system stabilizes at the steady-state roll angle of 20 deg at approximately 1.5 seconds",
            criterion=f"MuJoCo lqr-roll20 (locked): 2 % settling time in [{lo:g}, {hi:g}] s and "
            "steady-state error "
            f"<= {m.sse_limit_deg:g} deg",
            measured=f"settles in {_s(ts)} (linear model {_s(m.lqr_settling_linear_s)}), final "
            f"{m.lqr_final_deg:.3f} deg",
            verdict=verdict(ok),
            value=ts,
        )
    ]
    out.append(
        Claim(
            key="lqr-vcyc",
            where="Results, Fig. 2",
            quote="the V_cyc does not exit the +-5V range",
            criterion=f"max |V_cyc| <= {m.V_limit:g} V (MuJoCo run and linear model)",
            measured=f"max |V_cyc| = {m.lqr_peak_V_cyc:.3f} V (linear {m.lqr_peak_V_cyc_linear:.3f} V)",
            verdict=verdict(max(m.lqr_peak_V_cyc, m.lqr_peak_V_cyc_linear) <= m.V_limit),
            value=m.lqr_peak_V_cyc,
        )
    )
    out.append(
        Claim(
            key="nbar-zero-sse",
            where="Theory",
            quote="scaling factor N-bar to facilitate a zero error at steady-state",
            criterion=f"MuJoCo lqr-roll20 steady-state error <= {m.sse_limit_deg:g} deg (nominal plant)",
            measured=f"{m.lqr_sse_deg:.4f} deg",
            verdict=verdict(m.lqr_sse_deg <= m.sse_limit_deg),
            value=m.lqr_sse_deg,
        )
    )
    change = abs(m.nbar_worst_sse_deg - m.lqr_sse_deg)
    out.append(
        Claim(
            key="nbar-sensitive",
            where="Theory",
            quote="[N-bar] is generally sensitive to system parameters being accurately known",
            criterion="for the report's uncertain parameters: lqr-roll20 designed at nominal and "
            "flown at L_p = 0.02 (15 s) has a steady-state error differing from the nominal run's "
            "by more than "
            f"{m.sse_limit_deg:g} deg",
            measured=f"{m.nbar_worst_sse_deg:.4f} deg against {m.lqr_sse_deg:.4f} deg nominal "
            f"(change {change:.4f} deg; "
            "the damping does not enter the roll DC gain)",
            verdict=verdict(change > m.sse_limit_deg),
            value=change,
        )
    )
    return out


def _servo_claims(m: Measurements) -> list[Claim]:
    rows = m.lqservo
    chosen = next(i for i, r in enumerate(rows) if (r["rho"], r["int_penalty"]) == LQSERVO_CHOSEN)
    best = _fastest(rows, "settling_s", "peak_dV_coll", m.V_limit)
    best_lin = _fastest(rows, "settling_linear_s", "peak_dV_coll_linear", m.V_limit)
    listing = "; ".join(f"({r['rho']:g}, {r['int_penalty']:g}): {_s(r['settling_s'], 's', '.2f')}" for r in rows)
    sse = max(r["sse_deg"] for r in rows)
    return [
        Claim(
            key="lqservo-chosen",
            where="Results, Fig. 3 (q5.m)",
            quote="the optimal values for the controlled parameters are rho = 0.05 and an integration penalty of 300",
            criterion=f"of q5.m's {len(LQSERVO_PAIRS)} pairs, (0.05, 300) settles fastest (2 %) "
            "within "
            f"|dV_coll| <= {m.V_limit:g} V, on MuJoCo and on the linear model",
            measured=f"MuJoCo settling {listing}",
            verdict=verdict(best == chosen and best_lin == chosen),
            value=rows[chosen]["settling_s"],
        ),
        Claim(
            key="lqservo-zero-sse",
            where="Theory",
            quote="LQ servo ... ensure[s] that zero steady state error is robustly achieved",
            criterion=f"steady-state error <= {m.sse_limit_deg:g} deg: every q5.m pair at nominal "
            "damping, and "
            "(0.05, 300) designed at nominal on the worst-case plant",
            measured=f"largest {sse:.4f} deg at nominal; {m.lqservo_worst_sse_deg:.4f} deg worst case",
            verdict=verdict(max(sse, m.lqservo_worst_sse_deg) <= m.sse_limit_deg),
            value=sse,
        ),
    ]


def _lqe_claims(m: Measurements) -> list[Claim]:
    q = m.lqe
    window = WINDOW_S
    e0 = math.degrees(LQE_INITIAL_ERROR)
    quote = (
        "No controllers were used in this process, explaining why the angle response does not "
        "reach a steady state value"
    )
    unsettled = [a for a, v in q.items() if v["open_loop_settling_linear_s"] is None]
    out = [
        Claim(
            key="lqe-no-steady-state",
            where="Results, Figs. 5-8",
            quote=quote,
            criterion="the open-loop angle (linear, worst-case damping) is not within 2 % of its "
            "final value by "
            f"the end of q6.m's {window:g} s window",
            measured="; ".join(
                f"{a}: 2 % settling {_s(v['open_loop_settling_linear_s'], 's', '.1f')}, "
                f"{v['open_loop_final_window_deg']:.2f} deg in the last second against "
                f"{v['open_loop_dc_deg']:.2f} deg final"
                for a, v in q.items()
            ),
            verdict=verdict(len(unsettled) == len(q)),
        ),
        Claim(
            key="lqe-no-controller-explains",
            where="Results, Figs. 5-8",
            quote=quote,
            criterion="the reason given: without a controller the open-loop roll and pitch "
            "subsystems have a pole "
            "with Re >= 0 (no steady state to reach)",
            measured="; ".join(
                f"{a}: max Re = {v['plant_max_real']:.3f} 1/s (asymptotically stable, slow: light worst-case damping)"
                if v["plant_max_real"] < 0
                else f"{a}: max Re = {v['plant_max_real']:.3f} 1/s"
                for a, v in q.items()
            ),
            verdict=verdict(any(v["plant_max_real"] >= 0 for v in q.values())),
            value=max(v["plant_max_real"] for v in q.values()),
        ),
    ]
    for rig, key in (("linear", "lqe-low-error-linear"), ("mujoco", "lqe-low-error-mujoco")):
        settle = {a: v[f"error_settling_{rig}_s"] for a, v in q.items()}
        ok = all(s is not None and s <= window for s in settle.values())
        out.append(
            Claim(
                key=key,
                where="Results, Figs. 6 and 8 (q6.m)",
                quote="there is low estimation error for the chosen tuning parameter, R_vv = 0.4 "
                "for both roll and pitch",
                criterion=f"{'linear model' if rig == 'linear' else 'MuJoCo rig, open loop'}: the "
                f"angle estimate's error, started at {e0:g} deg, stays within 2 % of it "
                f"({0.02 * e0:g} deg) before the end of q6.m's "
                f"{window:g} s window",
                measured="; ".join(
                    f"{a}: within 2 % from {_s(s, 's', '.2f')}, last-second |e| "
                    f"{q[a][f'residual_error_{rig}_deg']:.3f} deg"
                    + (" (run touched a stop)" if rig == "mujoco" and q[a]["stop_contact"] else "")
                    for a, s in settle.items()
                ),
                verdict=verdict(ok),
                value=max(q[a][f"residual_error_{rig}_deg"] for a in q),
            )
        )
    worst = max(v["estimator_max_real"] for v in q.values())
    out.append(
        Claim(
            key="lqe-worst-case",
            where="Results (LQE)",
            quote="The LQE (and thus the tuning parameters) was also analyzed for the worst case "
            "damping ratios, "
            "L_p = 0.02 and M_q = 0.1",
            criterion="at the worst-case damping the estimator error dynamics eig(A - L C) are "
            "stable and the linear "
            "error converges within the window",
            measured=f"max Re eig(A - L C) = {worst:.3f} 1/s; "
            + ", ".join(f"{a} within 2 % from {_s(v['error_settling_linear_s'], 's', '.2f')}" for a, v in q.items()),
            verdict=verdict(worst < 0 and all(v["error_settling_linear_s"] is not None for v in q.values())),
            value=worst,
        )
    )
    return out


def _dofb_claims(m: Measurements) -> list[Claim]:
    out = []
    best = {}
    for axis, rows in m.dofb.items():
        fastest = best[axis] = _fastest(rows, "settling_linear_s", "peak_u_linear_V", m.V_limit)
        chosen = rows[DOFB_CHOSEN]
        # Sets that differ only in R_vv give the same reference response: compare (rho, penalty).
        same_reg = fastest is not None and (
            rows[fastest]["weights"][0],
            rows[fastest]["weights"][3],
        ) == (chosen["weights"][0], chosen["weights"][3])
        listing = "; ".join(
            f"[{', '.join(f'{w:g}' for w in r['weights'])}]: {_s(r['settling_linear_s'], 's', '.2f')}" for r in rows
        )
        out.append(
            Claim(
                key=f"dofb-chosen-{axis}",
                where=f"Results, Fig. {9 if axis == 'roll' else 10} (q7.m)",
                quote="the optimal system parameters for both the roll and pitch DOFB controllers "
                "are rho = 0.01, "
                "R_ww = 1, R_vv = 0.4, and integration penalty of 300",
                criterion=f"{axis}, worst-case damping, 10 deg step: the chosen set's (rho, "
                "penalty) settles fastest "
                f"(2 %, linear) of q7.m's six within |u| <= {m.V_limit:g} V",
                measured=listing,
                verdict=verdict(same_reg),
                value=chosen["settling_linear_s"],
            )
        )
    effect = max(m.dofb_rvv_effect_deg.values())
    out.append(
        Claim(
            key="dofb-rvv",
            where="Results, Figs. 9-10 (q7.m)",
            quote="From the cyan dashed line, the optimal ... R_vv = 0.4",
            criterion="the sets differing only in R_vv (1 vs 0.4) give reference responses that "
            "differ by more than "
            f"{INDISTINGUISHABLE_DEG:g} deg, so a figure can pick R_vv",
            measured=f"largest difference {effect:.2e} deg: with zero initial estimation error the "
            "reference response "
            "does not depend on the estimator gain (separation)",
            verdict=CANNOT if effect <= INDISTINGUISHABLE_DEG else verdict(_rvv_helps(m)),
            value=effect,
        )
    )
    out.append(
        Claim(
            key="dofb-same-values",
            where="Results (DOFB)",
            quote="The results from the DOFB controllers can be simplified to have the same values "
            "for tuning parameters",
            criterion="the fastest set within the voltage limit is the same on roll and pitch",
            measured=", ".join(f"{a}: set {b + 1 if b is not None else '-'}" for a, b in best.items()),
            verdict=verdict(len(set(best.values())) == 1 and None not in best.values()),
        )
    )
    return out


def _rvv_helps(m: Measurements) -> bool:
    """Whether the chosen set settles no later than its twin with the other R_vv, on every axis."""
    out = True
    for rows in m.dofb.values():
        c = rows[DOFB_CHOSEN]
        for r in rows:
            if r is not c and (r["weights"][0], r["weights"][3]) == (
                c["weights"][0],
                c["weights"][3],
            ):
                out = out and (c["settling_linear_s"] or math.inf) <= (r["settling_linear_s"] or math.inf)
    return out


def _table2_claims(m: Measurements) -> list[Claim]:
    out = []
    for rig in ("locked", "free"):
        rows = [r for r in m.table2 if r["rig"] == rig]
        if not rows:
            continue
        failed = [f"{r['scenario']} ({', '.join(r['failed'])})" for r in rows if not r["passed"]]
        out.append(
            Claim(
                key=f"table3-{rig}",
                where="Results, Table 2-3 (appendices 7-12)",
                quote="the chosen tuning parameters in Table 3 resulted in optimal performance of "
                "the Quanser system in "
                "all test conditions",
                criterion=f"{rig} rig: every Table 2 case meets every spec (|V| <= {m.V_limit:g} "
                f"V, steady-state error <= {m.sse_limit_deg:g} deg, settled before the end, no "
                "stop contact, ran to the "
                "end)",
                measured=f"{len(rows) - len(failed)} of {len(rows)} pass"
                + (f"; fail: {'; '.join(failed)}" if failed else ""),
                verdict=verdict(not failed),
                value=float(len(rows) - len(failed)),
            )
        )
    peaks = [("lqr-roll20", m.lqr_peak_V_cyc)]
    chosen = next(r for r in m.lqservo if (r["rho"], r["int_penalty"]) == LQSERVO_CHOSEN)
    peaks.append(("lqservo-pitch20", chosen["peak_dV_coll"]))
    peaks += [(f"{r['scenario']} {r['rig']}", max(r["peak_V_cyc"], r["peak_dV_coll"])) for r in m.table2]
    worst = max(peaks, key=lambda p: p[1])
    out.append(
        Claim(
            key="design-constraints",
            where="Conclusion",
            quote="all without exceeding our design constraints set out in the Problem Definition",
            criterion=f"max |V_cyc| and |V_coll - V_coll0| <= {m.V_limit:g} V in every MuJoCo run "
            "of the chosen designs "
            "(LQR, LQ servo (0.05, 300), Table 3 on both rigs)",
            measured=f"largest {worst[1]:.3f} V ({worst[0]})",
            verdict=verdict(worst[1] <= m.V_limit),
            value=worst[1],
        )
    )
    unsettled = [f"{r['scenario']} {r['rig']}" for r in m.table2 if r["settling_s"] is None]
    out.append(
        Claim(
            key="stabilising",
            where="Conclusion",
            quote="stabilizing after an acceptable amount of time at steady state",
            criterion="every Table 2 run with Table 3 settles (2 %) before its end, on both rigs",
            measured=f"{len(m.table2) - len(unsettled)} of {len(m.table2)} settle"
            + (f"; never: {', '.join(unsettled)}" if unsettled else ""),
            verdict=verdict(not unsettled),
            value=float(len(unsettled)),
        )
    )
    return out


def _robustness_claims(m: Measurements) -> list[Claim]:
    rows = m.robustness
    n = sum(r["points"] for r in rows)
    ok = sum(r["passed"] for r in rows)
    unstable = sorted({(f["L_p"], f["M_q"]) for r in rows for f in r["failures"] if "unstable" in f["reason"]})
    scope = (
        "quick study: 2 cases, corners and centre, locked rig"
        if m.quick
        else "5 x 5 grid on the six cases (locked rig), corners and centre (free rig)"
    )
    return [
        Claim(
            key="robust",
            where="Conclusion",
            quote="these robust controller designs",
            criterion="the Table 3 design, made at nominal damping, meets every spec over L_p in "
            "[0.02, 0.2] x "
            f"M_q in [0.1, 0.9] ({scope})",
            measured=f"{ok} of {n} runs pass; linearly unstable at (L_p, M_q) = "
            + (", ".join(f"({a:g}, {b:g})" for a, b in unstable) or "none"),
            verdict=verdict(ok == n and n > 0),
            value=float(ok) / n if n else None,
        ),
        Claim(
            key="optimal-minimising",
            where="Abstract",
            quote="the Quanser system is optimally controlled to the given test scenarios, "
            "minimizing system "
            "response time and transient steady-state error",
            criterion="a stated cost that Table 3 minimises over the alternatives",
            measured="no cost or set of alternatives is stated; each LQ design minimises its own "
            "quadratic cost by construction (tested in tests/test_controllers_regulator.py), which "
            "says nothing "
            "about response time",
            verdict=verdict(None),
        ),
    ]


def check_claims(*, measurements: Measurements) -> list[Claim]:
    """Every checked claim of the report, in the report's order, with its computed verdict."""
    m = measurements
    return [
        *_structure_claims(m),
        *_lqr_claims(m),
        *_servo_claims(m),
        *_lqe_claims(m),
        *_dofb_claims(m),
        *_table2_claims(m),
        *_robustness_claims(m),
    ]


def claims_rows(*, claims: list[Claim]) -> list[list[str]]:
    """Rows ``[#, where, claim, criterion, measured, verdict]`` for a table."""
    return [[str(i + 1), c.where, c.quote, c.criterion, c.measured, c.verdict] for i, c in enumerate(claims)]
