"""``heli-mj report``: run the experiments, draw the figures, check the claims, write ``report.md``.

:func:`build_report` is the whole job; it writes into one folder:

==========================  ========================================================
file                        content
==========================  ========================================================
``fig01-...png`` ...        the report's Figures 1-10, redrawn (linear and MuJoCo)
``app07-...png`` ...        the Table 2 cases (appendices 7-12), both rigs
``robustness-<rig>.png``    pass/fail and settling time over the damping ranges
``report.md``               every figure with its table, the Appendix 2 analysis,
                            the robustness table and the claims table
``report.json``             the measurements, claims and robustness summary
==========================  ========================================================

Every file is written to a temporary name and renamed when complete.
:func:`gallery_block` is the README's ``gallery`` block (a few figures and the claims).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from heli_mj import __version__
from heli_mj.files import atomic_path
from heli_mj.report import experiments as ex
from heli_mj.report import figures as fg
from heli_mj.report.claims import Claim, Measurements, check_claims, claims_rows, measure
from heli_mj.report.robustness import Robustness, robustness_study
from heli_mj.scenario import table2_names
from heli_mj.tables import format_table, metrics_table

__all__ = ["FigureRef", "Report", "ReportError", "build_report", "gallery_block", "md_table"]

#: The figures the README's gallery shows.
GALLERY = ("fig01-lqr-roll.png", "fig03-lqservo-pitch.png", "fig09-dofb-roll.png", "app12-pitch+15-roll20.png",
           "robustness-locked.png", "fig05-lqe-roll-angle.png")


class ReportError(ValueError):
    """Bad output folder (names it)."""


@dataclass(frozen=True)
class FigureRef:
    """A written figure: file name (relative to the report folder) and its title."""

    file: str
    title: str


@dataclass(frozen=True)
class Report:
    """What :func:`build_report` produced."""

    out: Path
    quick: bool
    figures: list[FigureRef]
    claims: list[Claim]
    measurements: Measurements
    robustness: Robustness
    timings: dict[str, float] = field(default_factory=dict)

    def claims_table(self) -> str:
        """The claims as a plain-text table (verdict first for reading in a terminal)."""
        return format_table(header=["#", "verdict", "claim (where)", "measured"],
                            rows=[[r[0], r[5], f"{r[2]} ({r[1]})", r[4]] for r in claims_rows(self.claims)],
                            align="rlll")

    def robustness_table(self) -> str:
        """The robustness rows as a plain-text table."""
        return format_table(header=_ROB_HEADER, rows=_robustness_rows(self.robustness), align="lll" + "r" * 5 + "l")


def md_table(*, header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub-flavoured markdown table (``|`` in cells escaped)."""
    def cell(v: Any) -> str:
        return str(v).replace("|", "\\|").replace("\n", " ")
    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _f(v: float | None, spec: str = ".3f", none: str = "never") -> str:
    if v is None:
        return none
    return "never" if math.isinf(v) else format(v, spec)


def _poles(p: Any) -> str:
    return ", ".join(f"{z.real:.3g}{z.imag:+.3g}j" if abs(z.imag) > 1e-9 else f"{z.real:.3g}" for z in p)


_ROB_HEADER = ["case", "rig", "points", "pass", "worst settle s", "worst OS %", "max |Vcyc| V", "max |dVcoll| V",
               "failures (L_p, M_q: why)"]


def _robustness_rows(rob: Robustness) -> list[list[str]]:
    rows = []
    for r in rob.rows:
        fails = "; ".join(f"({lp:g}, {mq:g}): {why}" for lp, mq, why in r.failures()) or "-"
        rows.append([r.scenario, r.rig, str(r.n), f"{r.n_passed}/{r.n}", _f(r.worst_settling_s, ".2f"),
                     _f(r.worst_overshoot_pct, ".1f", "-"), f"{r.peak_V_cyc:.2f}", f"{r.peak_dV_coll:.2f}", fails])
    return rows


# ----- sections ----------------------------------------------------------------------------------


def _img(ref: FigureRef) -> str:
    return f"![{ref.title}]({ref.file})"


def _lqr_section(exp: ex.LqrExperiment, m: Measurements, figs: list[FigureRef]) -> str:
    roll = exp.case.metrics.axes["roll"]
    rows = [["2 % settling time [s]", _f(m.lqr_settling_linear_s), _f(roll.settling_time_s), "about 1.5"],
            ["overshoot [%]", "-", _f(roll.overshoot_pct, ".2f"), "-"],
            ["final roll [deg]", f"{math.degrees(exp.y_nbar[-1]):.3f}", f"{roll.final_deg:.3f}", "20"],
            ["max abs V_cyc [V]", f"{m.lqr_peak_V_cyc_linear:.3f}", f"{m.lqr_peak_V_cyc:.3f}", "within 5"]]
    return "\n\n".join([
        "## Figures 1-2: LQR roll controller (q4.m)",
        (f"Full-state LQR with N-bar, rho = {exp.design.rho:g}, designed on the locked rig's linearisation at nominal "
        f"damping (K = [{', '.join(f'{k:.4g}' for k in exp.design.K)}], N-bar = {exp.design.Nbar:.4g}); the MuJoCo "
        "run is scenario `lqr-roll20` on the locked rig. The open-loop curve is q4.m's \"Raw SS\": the linear plant "
        "driven by u = r (0.349 V); it passes the rig's roll stop, which the linear model does not have. q4.m "
        "plotted only the omega_cyc term of -K x as V_cyc; here V_cyc is the whole input N-bar r - K x."),
        _img(figs[0]), _img(figs[1]),
        md_table(header=["", "linear model", "MuJoCo (locked)", "report"], rows=rows),
    ])


def _servo_section(runs: list[ex.ServoRun], m: Measurements, figs: list[FigureRef]) -> str:
    rows = [[f"{r['rho']:g}", f"{r['int_penalty']:g}", _f(r["settling_linear_s"], ".2f"), _f(r["settling_s"], ".2f"),
             _f(run.case.metrics.axes["pitch"].overshoot_pct, ".1f"), f"{r['peak_dV_coll_linear']:.2f}",
             f"{r['peak_dV_coll']:.2f}", f"{r['sse_deg']:.4f}"] for r, run in zip(m.lqservo, runs, strict=True)]
    return "\n\n".join([
        "## Figures 3-4: LQ servo pitch controller (q5.m)",
        ("q5.m's four (rho, integration penalty) pairs on a 20 deg pitch step, scenario `lqservo-pitch20` on the "
        "locked rig with each pair (built with `dataclasses.replace` and a `Tuning`), beside the linear prediction."),
        _img(figs[0]), _img(figs[1]),
        md_table(header=["rho", "penalty", "settle s (linear)", "settle s (MuJoCo)", "OS % (MuJoCo)",
                         "max abs dV_coll V (linear)", "max abs dV_coll V (MuJoCo)", "sse deg (MuJoCo)"], rows=rows),
    ])


def _lqe_section(runs: dict[str, ex.LqeRun], m: Measurements, figs: list[FigureRef]) -> str:
    rows = []
    for axis, run in runs.items():
        q = m.lqe[axis]
        rows.append([axis, f"{run.design.r_ww:g}", f"{run.design.r_vv:g}", _poles(run.design.poles),
                     _poles(run.plant_poles), _f(q["error_settling_linear_s"], ".2f"),
                     _f(q["error_settling_mujoco_s"], ".2f"), f"{q['residual_error_mujoco_deg']:.3f}",
                     f"{q['peak_mujoco_deg']:.2f}", "yes" if q["stop_contact"] else "no"])
    return "\n\n".join([
        "## Figures 5-8: LQE roll and pitch (q6.m)",
        ("Worst-case damping (L_p = 0.02, M_q = 0.1), estimator designed on the locked rig's linearisation there. As "
        "in q6.m the plant runs open loop, driven by u = deg2rad(10) = 0.1745 V on its input. Unlike q6.m (which "
        "started plant and estimate at zero, so its error plot showed only its Euler integration error) the "
        f"estimate starts {math.degrees(ex.LQE_INITIAL_ERROR):g} deg off in angle so that convergence is visible. "
        "The MuJoCo run feeds the same estimator (exact discretisation, 1 ms) the rig's measured angle."),
        *(_img(f) for f in figs),
        md_table(header=["axis", "R_ww", "R_vv", "estimator poles", "plant poles", "error within 2 % from s (linear)",
                         "same (MuJoCo)", "last-second abs error deg (MuJoCo)", "max abs angle deg (MuJoCo)",
                         "stop contact"], rows=rows),
    ])


def _dofb_section(runs: dict[str, list[ex.DofbRun]], m: Measurements, figs: list[FigureRef]) -> str:
    rows = []
    for axis, rs in m.dofb.items():
        for k, r in enumerate(rs):
            rows.append([axis, str(k + 1), "[" + ", ".join(f"{w:g}" for w in r["weights"]) + "]",
                         _f(r["settling_linear_s"], ".2f"), f"{r['peak_u_linear_V']:.2f}",
                         _f(r["settling_mujoco_s"], ".2f") if r["flown"] else "not flown",
                         f"{r['peak_u_mujoco_V']:.2f}" if r["flown"] else "-"])
    effect = ", ".join(f"{a}: {v:.1e} deg" for a, v in m.dofb_rvv_effect_deg.items())
    return "\n\n".join([
        "## Figures 9-10: DOFB roll and pitch (q7.m)",
        ("q7.m's six [rho, R_ww, R_vv, penalty] sets at the worst-case damping, 10 deg step at t = 0 (q7.m wrote "
        "u = 10), designed on the locked rig's linearisation there; the MuJoCo runs fly the same designs on the "
        "worst-case locked rig. Sets 5 and 6 differ only in R_vv and give the same reference response (largest "
        f"difference {effect}): with no initial estimation error the estimator gain does not enter r -> y. q7.m's "
        "last pitch call used rho = 0.001 while its legend and text say 0.01; this follows the text."),
        *(_img(f) for f in figs),
        md_table(header=["axis", "set", "weights", "settle s (linear)", "max abs u V (linear)", "settle s (MuJoCo)",
                         "max abs u V (MuJoCo)"], rows=rows),
    ])


def _analysis_section(analysis: dict[str, Any]) -> str:
    rows = []
    for model, systems in analysis.items():
        for name, a in systems.items():
            ev = ", ".join(f"{re:.4g}{im:+.4g}j" if abs(im) > 1e-9 else f"{re:.4g}" for re, im in a.eigenvalues)
            rows.append([model, name, ev, *("yes" if getattr(a, k) else "**no**" for k in
                                            ("stable", "controllable", "observable", "stabilizable", "detectable"))])
    return "\n\n".join([
        "## Appendix 2: system analysis",
        ("Eigenvalues and PBH rank tests (`heli_mj.analysis.analyze_all`) of the free rig's MuJoCo linearisation and "
        "of the report's Appendix 1 model, nominal damping. Outputs are the three angles."),
        md_table(header=["model", "system", "eigenvalues [1/s]", "stable", "controllable", "observable",
                         "stabilisable", "detectable"], rows=rows),
    ])


def _table2_section(runs: dict[tuple[str, str], ex.Table2Run], figs: list[FigureRef]) -> str:
    cases = [runs[(n, r)].case for r in ("locked", "free") for n in table2_names() if (n, r) in runs]
    rms = [[n, r, f"{100 * runs[(n, r)].rms:.2f}"] for r in ("locked", "free") for n in table2_names()
           if (n, r) in runs]
    return "\n\n".join([
        "## Table 2: the six test conditions (appendices 7-12)",
        ("The Table 3 DOFB on both rigs (locked: the report's assumption; free: the real rig), each beside the "
        "linear closed-loop prediction of the same design (`heli_mj.prediction.linear_prediction`)."),
        "```\n" + metrics_table(cases=cases) + "\n```",
        md_table(header=["case", "rig", "RMS(MuJoCo - linear) of the commanded angle, % of the step"], rows=rms),
        *(_img(f) for f in figs),
    ])


def _robustness_section(rob: Robustness, figs: list[FigureRef]) -> str:
    plan = ("quick: the four corners and the centre of the ranges, cases "
            + ", ".join(f"{n} ({d:g} s)" for n, d in rob.durations.items() if d is not None) + ", locked rig"
            if rob.quick else "a 5 x 5 grid on all six Table 2 cases on the locked rig, and the four corners and "
            "the centre on the free rig; the scenarios' own durations")
    return "\n\n".join([
        "## Robustness over the report's damping ranges",
        ("The Table 3 DOFB designed once at nominal damping (L_p = 0.11, M_q = 0.5) and flown on plants with L_p in "
        f"[0.02, 0.2] and M_q in [0.1, 0.9] N m s/rad: {plan}. Runs by {rob.engine}. A run fails if it misses a spec "
        "(voltage, steady-state error, settled before the end, no stop contact, ran to the end); the reason lists "
        "the failed specs, an early stop's status, and whether the nominal design's linear loop on that plant's "
        "linearisation is unstable (the Table 3 roll loop is, at L_p = 0.02: poles +0.449 +- 4.01j). A held "
        "axis with an unstable linear loop may still look quiet on the locked rig: nothing excites it."),
        md_table(header=_ROB_HEADER, rows=_robustness_rows(rob)),
        *(_img(f) for f in figs),
    ])


def _claims_section(claims: list[Claim]) -> str:
    return "\n\n".join([
        "## Claims checked",
        ("Every quantitative or checkable statement of the course report, what this run measured, and the verdict "
        "computed from it (`heli_mj.report.claims`)."),
        md_table(header=["#", "where", "claim", "checked as", "measured", "verdict"], rows=claims_rows(claims)),
    ])


# ----- the job -----------------------------------------------------------------------------------


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ReportError(f"--out {str(out)!r} is a file, not a folder; give a folder (created if missing)")


def build_report(
    *,
    out: Path,
    quick: bool = False,
    executor: Executor | None = None,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Run every experiment, write the figures, ``report.md`` and ``report.json`` into ``out``.

    Parameters
    ----------
    out
        Output folder (created if missing; an existing file is refused with :class:`ReportError`).
    quick
        Fly only one DOFB set per axis on MuJoCo and the quick robustness plan
        (:func:`heli_mj.report.robustness.robustness_study`).
    executor
        Optional executor for the robustness runs.
    progress
        Called with one line of text per stage.
    """
    _check_out(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _line: None)
    timings: dict[str, float] = {}
    start = time.perf_counter()

    def stage(name: str, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        value = fn()
        timings[name] = time.perf_counter() - t0
        say(f"{name}: {timings[name]:.1f} s")
        return value

    lqr = stage("Fig. 1-2 LQR", ex.lqr_experiment)
    nbar = stage("N-bar on the worst-case plant", ex.nbar_worst_case)
    servo = stage("Fig. 3-4 LQ servo", ex.lqservo_experiment)
    servo_w = stage("LQ servo on the worst-case plant", ex.servo_worst_case)
    lqe = stage("Fig. 5-8 LQE", ex.lqe_experiment)
    fly_sets = (len(ex.DOFB_SETS) - 1,) if quick else tuple(range(len(ex.DOFB_SETS)))
    dofb = stage("Fig. 9-10 DOFB", lambda: ex.dofb_experiment(fly_sets=fly_sets))
    t2 = stage("Table 2 cases", ex.table2_experiment)
    analysis = stage("Appendix 2 analysis", ex.analysis_experiment)
    rob = stage("robustness", lambda: robustness_study(quick=quick, executor=executor, progress=say))
    meas = measure(lqr=lqr, nbar_worst_sse_deg=nbar.metrics.axes["roll"].steady_state_error_deg, servo=servo,
                   servo_worst_sse_deg=servo_w.metrics.axes["pitch"].steady_state_error_deg, lqe=lqe, dofb=dofb,
                   table2=t2, analysis=analysis, robustness=rob, quick=quick)
    claims = check_claims(meas)
    figs: dict[str, list[FigureRef]] = stage("figures", lambda: _draw(out, lqr, servo, lqe, dofb, t2, rob))
    sections = [
        _header(quick),
        _lqr_section(lqr, meas, figs["lqr"]), _servo_section(servo, meas, figs["servo"]),
        _lqe_section(lqe, meas, figs["lqe"]), _dofb_section(dofb, meas, figs["dofb"]),
        _analysis_section(analysis), _table2_section(t2, figs["table2"]), _robustness_section(rob, figs["rob"]),
        _claims_section(claims),
    ]
    timings["total"] = time.perf_counter() - start
    sections.append("## Timings\n\n" + md_table(header=["stage", "wall time s"],
                                                 rows=[[k, f"{v:.1f}"] for k, v in timings.items()]))
    with atomic_path(out / "report.md") as tmp:
        tmp.write_text("\n\n".join(sections) + "\n")
    all_figs = [f for group in figs.values() for f in group]
    report = Report(out=out, quick=quick, figures=all_figs, claims=claims, measurements=meas, robustness=rob,
                    timings=timings)
    with atomic_path(out / "report.json") as tmp:
        tmp.write_text(json.dumps({
            "quick": quick, "figures": [f.file for f in all_figs], "claims": [c.as_dict() for c in claims],
            "measurements": meas.as_dict(), "robustness": [r.as_dict() for r in rob.rows], "timings_s": timings,
        }, indent=1, default=_json_default) + "\n")
    return report


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _header(quick: bool) -> str:
    import mujoco

    return "\n\n".join([
        "# heli-mj report: the course report's figures, tables and claims, recomputed",
        f"Generated by `heli-mj report{' --quick' if quick else ''}` (heli-mj {__version__}, mujoco "
        f"{mujoco.__version__}). Source: `shared/reference/quanser-3dof-course-report.txt`, whose figures did not "
        "survive; its numbers and scripts q4.m-q9.m did. In every time-response figure the MuJoCo run is a solid "
        "line, the linear-model prediction of the same design a dotted line of the same colour, the reference a "
        "black dashed line and the +-5 V design limit red dashed lines."
        + (" This is a `--quick` run: fewer MuJoCo DOFB runs and a reduced robustness study." if quick else ""),
    ])


def _draw(out: Path, lqr: ex.LqrExperiment, servo: list[ex.ServoRun], lqe: dict[str, ex.LqeRun],
          dofb: dict[str, list[ex.DofbRun]], t2: dict[tuple[str, str], ex.Table2Run],
          rob: Robustness) -> dict[str, list[FigureRef]]:
    def ref(path: Path, title: str) -> FigureRef:
        return FigureRef(file=path.name, title=title)

    figs: dict[str, list[FigureRef]] = {
        "lqr": [ref(fg.fig_lqr_response(exp=lqr, path=out / "fig01-lqr-roll.png"), "Fig. 1: LQR roll response"),
                ref(fg.fig_lqr_vcyc(exp=lqr, path=out / "fig02-lqr-vcyc.png"), "Fig. 2: LQR V_cyc")],
        "servo": [ref(fg.fig_lqservo(runs=servo, path=out / "fig03-lqservo-pitch.png"), "Fig. 3: LQ servo pitch"),
                  ref(fg.fig_lqservo_vcoll(runs=servo, path=out / "fig04-lqservo-vcoll.png"), "Fig. 4: LQ servo V_coll")],
        "lqe": [], "dofb": [], "table2": [], "rob": [],
    }
    for axis, (n_angle, n_err) in (("roll", (5, 6)), ("pitch", (7, 8))):
        figs["lqe"].append(ref(fg.fig_lqe_angle(run=lqe[axis], number=n_angle,
                                                path=out / f"fig{n_angle:02d}-lqe-{axis}-angle.png"),
                               f"Fig. {n_angle}: LQE {axis} angle estimation"))
        figs["lqe"].append(ref(fg.fig_lqe_errors(run=lqe[axis], number=n_err,
                                                 path=out / f"fig{n_err:02d}-lqe-{axis}-errors.png"),
                               f"Fig. {n_err}: LQE {axis} state-estimation errors"))
    for axis, number in (("roll", 9), ("pitch", 10)):
        figs["dofb"].append(ref(fg.fig_dofb(runs=dofb[axis], number=number,
                                            path=out / f"fig{number:02d}-dofb-{axis}.png"),
                                f"Fig. {number}: DOFB {axis} response"))
    for k, name in enumerate(table2_names()):
        runs = {rig: t2[(name, rig)] for rig in ("locked", "free") if (name, rig) in t2}
        figs["table2"].append(ref(fg.fig_table2(runs=runs, appendix=7 + k, path=out / f"app{7 + k:02d}-{name}.png"),
                                  f"Appendix {7 + k}: {name}"))
    for rig in ("locked", "free"):
        rows = [r for r in rob.rows if r.rig == rig]
        if rows:
            title = (f"Robustness, {rig} rig: Table 3 DOFB designed at nominal damping, flown at (L_p, M_q)"
                     + (" (quick)" if rob.quick else ""))
            figs["rob"].append(ref(fg.fig_robustness(rows=rows, path=out / f"robustness-{rig}.png", title=title),
                                   f"Robustness over the damping ranges, {rig} rig"))
    return figs


def gallery_block(
    *, out_dir: Path = Path("docs/gallery"), quick: bool = False, report: Report | None = None,
    readme_dir: Path | None = None,
) -> str:
    """The README's ``gallery`` block: a few figures and the claims table, linking PNGs under ``out_dir``.

    Parameters
    ----------
    out_dir
        Where the figures are (default ``docs/gallery``); regenerated there by
        :func:`build_report` unless ``report`` is given.
    quick
        Build with ``--quick`` (only when ``report`` is ``None``).
    report
        An already built report (its folder is used instead of ``out_dir``).
    readme_dir
        Folder of the README the block goes into (default the working directory); links
        are relative to it.
    """
    rep = report if report is not None else build_report(out=out_dir, quick=quick)
    base = readme_dir if readme_dir is not None else Path.cwd()

    def link(name: str) -> str:
        return Path(os.path.relpath(Path(rep.out).resolve() / name, start=base.resolve())).as_posix()

    titles = {f.file: f.title for f in rep.figures}
    shown = [n for n in GALLERY if n in titles]
    cells = [f"![{titles[n]}]({link(n)})" for n in shown]
    grid = [cells[i:i + 2] + [""] * (2 - len(cells[i:i + 2])) for i in range(0, len(cells), 2)]
    table = ["| | |", "|---|---|", *("| " + " | ".join(r) + " |" for r in grid)]
    claims = md_table(header=["where", "claim", "checked as", "measured", "verdict"],
                      rows=[r[1:] for r in claims_rows(rep.claims)])
    return "\n\n".join([
        f"Figures and claims recomputed by `heli-mj report --out {link('.')}`"
        + (" --quick" if rep.quick else "") + f" (the whole report: [{link('report.md')}]({link('report.md')})).",
        "\n".join(table), "**The course report's claims, checked**", claims,
    ])
