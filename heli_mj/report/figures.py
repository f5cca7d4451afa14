"""The report's figures, redrawn from the experiments (PNG, matplotlib's Agg canvas, no screen).

Conventions of every time-response figure: the MuJoCo run is a solid line, the
linear-model prediction of the same design a dotted line of the same colour, the
reference a thin black dashed line, design limits (+-5 V) red dashed lines. Angles
in degrees, rates in deg/s, rotor speeds in rad/s, voltages in V, time in s. Each
title names the report figure it reproduces.

Figures are drawn on :class:`matplotlib.figure.Figure` objects (no ``pyplot``, no global
state) and written atomically (:func:`heli_mj.files.atomic_path`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from heli_mj.files import atomic_path
from heli_mj.plant import names
from heli_mj.plant.params import Params
from heli_mj.report.experiments import (
    DOFB_STEP,
    DofbRun,
    LqeRun,
    LqrExperiment,
    ServoRun,
    Table2Run,
    TravelRun,
)
from heli_mj.report.robustness import RobustnessRow

__all__ = [
    "fig_dofb",
    "fig_lqe_angle",
    "fig_lqe_errors",
    "fig_lqr_response",
    "fig_lqr_vcyc",
    "fig_lqservo",
    "fig_lqservo_vcoll",
    "fig_robustness",
    "fig_table2",
    "fig_travel",
]

DPI = 100
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
_DEG = 180.0 / math.pi
_GREEK = {"roll": r"$\phi$", "pitch": r"$\theta$", "travel": r"$\psi$"}


def _thin(*arrays: np.ndarray, n_max: int = 2500) -> list[np.ndarray]:
    """Every k-th sample, so that about ``n_max`` are drawn (1 ms is far finer than a figure)."""
    k = max(1, len(arrays[0]) // n_max)
    return [np.asarray(a)[::k] for a in arrays]


def _line(ax: Axes, x: Any, y: Any, *args: Any, **kwargs: Any) -> None:
    """``ax.plot`` of ``(x, y)`` thinned by :func:`_thin`."""
    xs, ys = _thin(np.asarray(x), np.asarray(y))
    ax.plot(xs, ys, *args, **kwargs)


def _title(ax: Axes, text: str, **kwargs: Any) -> None:
    """``ax.set_title`` at 10 pt, wrapped at about 90 characters (never inside ``$...$``)."""
    words, lines, cur = text.split(" "), [], ""
    math_open = False
    for w in words:
        if cur and not math_open and len(cur) + len(w) > 90:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}" if cur else w
        math_open ^= w.count("$") % 2 == 1
    lines.append(cur)
    ax.set_title("\n".join(lines), fontsize=kwargs.pop("fontsize", 10), **kwargs)


def _figure(
    *, width: float = 9.0, height: float = 5.0, rows: int = 1, cols: int = 1, sharex: bool = True
) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def _save(fig: Figure, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path


def _finish(ax: Axes, *, ylabel: str, xlabel: str | None = "time [s]", legend: bool = True) -> None:
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=8)


def _limits(ax: Axes, limit: float, label: str = "design limit") -> None:
    ax.axhline(limit, color="red", ls="--", lw=1.0, label=f"{label} $\\pm${limit:g} V")
    ax.axhline(-limit, color="red", ls="--", lw=1.0)


# ----- Fig. 1-2 ---------------------------------------------------------------------------------


def fig_lqr_response(*, exp: LqrExperiment, path: Path) -> Path:
    """Report Fig. 1: roll of q4.m's open loop, LQR and LQR with N-bar, beside the MuJoCo run."""
    fig, ax = _figure()
    a = ax[0, 0]
    t, res = exp.t, exp.case.result
    _line(a, t, exp.y_open * _DEG, ":", color="grey", lw=1.8, label="open loop, u = r (linear)")
    _line(a, t, exp.y_lqr * _DEG, ":", color=COLORS[1], lw=1.8, label=r"LQR, u = r $-$ Kx (linear)")
    _line(a, t, exp.y_nbar * _DEG, ":", color=COLORS[0], lw=2.2, label=r"LQR with $\bar{N}$ (linear)")
    _line(
        a,
        res.time,
        res["phi"] * _DEG,
        "-",
        color=COLORS[0],
        lw=1.2,
        label=r"LQR with $\bar{N}$ (MuJoCo, locked rig)",
    )
    _line(a, res.time, res["phi_ref"] * _DEG, "--", color="black", lw=0.8, label="reference")
    a.axhline(math.degrees(Params().roll_max), color="grey", lw=0.8, ls="-.", label="roll stop of the rig")
    ts = exp.case.metrics.axes["roll"].settling_time_s
    if ts is not None:
        a.axvline(ts, color=COLORS[0], lw=0.8, alpha=0.6, label=f"2 % settling (MuJoCo) {ts:.2f} s")
    _title(a, r"Report Fig. 1: LQR roll controller, 20° roll step (q4.m, $\rho$ = 0.02)")
    _finish(a, ylabel=r"roll angle $\phi$ [deg]")
    return _save(fig, path)


def fig_lqr_vcyc(*, exp: LqrExperiment, path: Path) -> Path:
    """Report Fig. 2: V_cyc of the N-bar loop, linear and MuJoCo, with the +-5 V design limit."""
    fig, ax = _figure()
    a = ax[0, 0]
    res = exp.case.result
    _line(a, exp.t, exp.u_nbar, ":", color=COLORS[0], lw=2.2, label=r"$V_{cyc}$ (linear)")
    _line(
        a,
        res.time,
        res["V_cyc"],
        "-",
        color=COLORS[0],
        lw=1.2,
        label=r"$V_{cyc}$ (MuJoCo, locked rig)",
    )
    _limits(a, Params().V_design)
    _title(a, r"Report Fig. 2: LQR $V_{cyc}$ time series (q4.m, $\rho$ = 0.02)")
    _finish(a, ylabel=r"$V_{cyc}$ [V]")
    return _save(fig, path)


# ----- Fig. 3-4 ---------------------------------------------------------------------------------


def _servo_label(r: ServoRun) -> str:
    return rf"$\rho$ = {r.rho:g}, penalty {r.int_penalty:g}"


def fig_lqservo(*, runs: Sequence[ServoRun], path: Path) -> Path:
    """Report Fig. 3: pitch angle for q5.m's four weight pairs, linear and MuJoCo."""
    fig, ax = _figure()
    a = ax[0, 0]
    for c, r in zip(COLORS, runs, strict=False):
        res = r.case.result
        _line(a, res.time, r.y * _DEG, ":", color=c, lw=2.0, label=f"{_servo_label(r)} (linear)")
        _line(
            a,
            res.time,
            res["theta"] * _DEG,
            "-",
            color=c,
            lw=1.1,
            label=f"{_servo_label(r)} (MuJoCo)",
        )
    res = runs[0].case.result
    _line(a, res.time, res["theta_ref"] * _DEG, "--", color="black", lw=0.8, label="reference")
    _title(a, "Report Fig. 3: LQ servo pitch controller, 20° pitch step (q5.m), locked rig")
    _finish(a, ylabel=r"pitch angle $\theta$ [deg]")
    return _save(fig, path)


def fig_lqservo_vcoll(*, runs: Sequence[ServoRun], path: Path) -> Path:
    """Report Fig. 4: V_coll - V_coll0 for q5.m's four weight pairs, linear and MuJoCo."""
    fig, ax = _figure()
    a = ax[0, 0]
    for c, r in zip(COLORS, runs, strict=False):
        res = r.case.result
        v0 = r.case.info.V_coll0
        _line(a, res.time, r.u, ":", color=c, lw=2.0, label=f"{_servo_label(r)} (linear)")
        _line(
            a,
            res.time,
            res["V_coll"] - v0,
            "-",
            color=c,
            lw=1.1,
            label=f"{_servo_label(r)} (MuJoCo)",
        )
    _limits(a, Params().V_design)
    _title(
        a,
        r"Report Fig. 4: LQ servo $V_{coll}$ time series (q5.m), deviation from hover $V_{coll,0}$",
    )
    _finish(a, ylabel=r"$V_{coll} - V_{coll,0}$ [V]")
    return _save(fig, path)


# ----- Fig. 5-8 ---------------------------------------------------------------------------------


def fig_lqe_angle(*, run: LqeRun, path: Path, number: int) -> Path:
    """Report Fig. 5 / 7: measured against estimated angle of the open-loop plant (q6.m)."""
    fig, ax = _figure()
    a = ax[0, 0]
    g = _GREEK[run.axis]
    curves = (  # (signal, line style, colour, width, label)
        (run.x_lin, ":", 0, 2.2, f"measured {g} (linear)"),
        (run.xhat_lin, ":", 1, 2.2, "LQE estimate (linear)"),
        (run.x_mj, "-", 0, 1.1, f"measured {g} (MuJoCo, open loop)"),
        (run.xhat_mj, "-", 1, 1.1, "LQE estimate (MuJoCo run)"),
    )
    for signal, style, colour, width, label in curves:
        _line(a, run.t, signal[:, 0] * _DEG, style, color=COLORS[colour], lw=width, label=label)
    if run.axis == "roll":
        a.axhline(
            math.degrees(Params().roll_max),
            color="grey",
            lw=0.8,
            ls="-.",
            label="roll stop of the rig",
        )
    r_ww = run.design.r_ww
    _title(
        a,
        f"Report Fig. {number}: LQE {run.axis} angle estimation (q6.m), worst-case damping, "
        f"$R_{{ww}}$ = {r_ww:g}, $R_{{vv}}$ = {run.design.r_vv:g}",
    )
    _finish(a, ylabel=f"{run.axis} angle {g} [deg]")
    return _save(fig, path)


def fig_lqe_errors(*, run: LqeRun, path: Path, number: int) -> Path:
    """Report Fig. 6 / 8: the three state-estimation errors ``x - x_hat``, linear and MuJoCo."""
    fig, ax = _figure(height=7.0, rows=3)
    rate = r"$\dot\phi$" if run.axis == "roll" else r"$\dot\theta$"
    omega = r"$\omega_{cyc}$" if run.axis == "roll" else r"$\omega_{coll}$"
    rows = (
        (f"{_GREEK[run.axis]} error [deg]", _DEG),
        (f"{rate} error [deg/s]", _DEG),
        (f"{omega} error [rad/s]", 1.0),
    )
    for i, (label, scale) in enumerate(rows):
        a = ax[i, 0]
        _line(a, run.t, run.e_lin[:, i] * scale, ":", color=COLORS[i], lw=2.2, label="linear")
        _line(a, run.t, run.e_mj[:, i] * scale, "-", color=COLORS[i], lw=1.1, label="MuJoCo run")
        a.axhline(0.0, color="black", lw=0.6)
        _finish(a, ylabel=label, xlabel="time [s]" if i == 2 else None)
    _title(
        ax[0, 0],
        f"Report Fig. {number}: LQE {run.axis} state-estimation errors $x - \\hat{{x}}$ (q6.m), "
        "estimate started 5° off",
    )
    return _save(fig, path)


# ----- Fig. 9-10 --------------------------------------------------------------------------------


def fig_dofb(*, runs: Sequence[DofbRun], path: Path, number: int) -> Path:
    """Report Fig. 9 / 10: q7.m's six DOFB sets, linear (and MuJoCo where flown)."""
    fig, ax = _figure(height=7.0, rows=2)
    axis = runs[0].axis
    a, b = ax[0, 0], ax[1, 0]
    for c, r in zip(COLORS, runs, strict=False):
        label = "[" + ", ".join(f"{w:g}" for w in r.weights) + "]"
        _line(a, r.t, r.y * _DEG, ":", color=c, lw=2.0, label=f"{label} (linear)")
        _line(b, r.t, r.u, ":", color=c, lw=2.0, label=f"{label} (linear)")
        if r.case is not None:
            res = r.case.result
            _line(a, res.time, res[names.AXIS_ANGLE[axis]] * _DEG, "-", color=c, lw=1.1, label=f"{label} (MuJoCo)")
            u = res["V_cyc"] if axis == "roll" else res["V_coll"] - r.case.info.V_coll0
            _line(b, res.time, u, "-", color=c, lw=1.1, label=f"{label} (MuJoCo)")
    _line(
        a,
        runs[0].t,
        np.full_like(runs[0].t, math.degrees(DOFB_STEP)),
        "--",
        color="black",
        lw=0.8,
        label="reference",
    )
    _title(
        a,
        f"Report Fig. {number}: DOFB {axis} response, sets [" + r"$\rho$, $R_{ww}$, $R_{vv}$, penalty] "
        "(q7.m), worst-case damping, locked rig",
    )
    _finish(a, ylabel=f"{axis} angle {_GREEK[axis]} [deg]", xlabel=None)
    _limits(b, Params().V_design)
    _finish(
        b,
        ylabel=r"$V_{cyc}$ [V]" if axis == "roll" else r"$V_{coll} - V_{coll,0}$ [V]",
        legend=False,
    )
    return _save(fig, path)


# ----- Table 2 (appendices 7-12) ----------------------------------------------------------------


def fig_table2(*, runs: dict[str, Table2Run], appendix: int, path: Path) -> Path:
    """Appendix 7-12: one Table 2 case on both rigs, MuJoCo beside the linear prediction.

    Panels: the commanded angle with its reference; the held angle; the inputs; the travel rate.
    """
    fig, ax = _figure(width=12.0, height=7.5, rows=2, cols=2)
    any_run = next(iter(runs.values()))
    sc = any_run.case.scenario
    cmd = sc.commanded_axes[0]
    held = "pitch" if cmd == "roll" else "roll"
    rig_color = {"locked": COLORS[0], "free": COLORS[1]}
    for rig, run in runs.items():
        c, res = rig_color[rig], run.case.result
        # (panel, values, line style, width, label), in drawing order: MuJoCo's lines thin, the linear model's thick.
        lines: list[tuple[Axes, Any, str, float, str]] = []
        for a, axis in ((ax[0, 0], cmd), (ax[0, 1], held)):
            lines.append((a, run.pred[axis]["y"] * _DEG, ":", 2.2, f"linear ({rig} design)"))
            lines.append((a, res[names.AXIS_ANGLE[axis]] * _DEG, "-", 1.1, f"MuJoCo, {rig} rig"))
        v0 = run.case.info.V_coll0
        u_name = "$V_{cyc}$" if cmd == "roll" else "$V_{coll} - V_{coll,0}$"
        lines += [
            (ax[1, 0], res["V_cyc"], "-", 1.1, rf"$V_{{cyc}}$, MuJoCo {rig}"),
            (ax[1, 0], res["V_coll"] - v0, "-.", 1.1, rf"$V_{{coll}} - V_{{coll,0}}$, MuJoCo {rig}"),
            (ax[1, 0], run.pred[cmd]["u"], ":", 2.2, f"{u_name}, linear ({rig} design)"),
            (ax[1, 1], res["psi_dot"] * _DEG, "-", 1.1, f"MuJoCo, {rig} rig"),
        ]
        for a, y, style, lw, label in lines:
            _line(a, res.time, y, style, color=c, lw=lw, label=label)
    res = any_run.case.result
    for a, axis in ((ax[0, 0], cmd), (ax[0, 1], held)):
        _line(a, res.time, res[f"{names.AXIS_ANGLE[axis]}_ref"] * _DEG, "--", color="black", lw=0.8, label="reference")
    _finish(ax[0, 0], ylabel=f"{cmd} {_GREEK[cmd]} [deg] (commanded)", xlabel=None)
    _finish(ax[0, 1], ylabel=f"{held} {_GREEK[held]} [deg] (held)", xlabel=None)
    _limits(ax[1, 0], Params().V_design)
    _finish(ax[1, 0], ylabel="input [V]")
    _finish(ax[1, 1], ylabel=r"travel rate $\dot\psi$ [deg/s]")
    verdicts = ", ".join(f"{rig}: {'pass' if r.case.metrics.passed else 'FAIL'}" for rig, r in runs.items())
    fig.suptitle(f"Report Appendix {appendix}: {sc.name} with the Table 3 DOFB ({verdicts})")
    return _save(fig, path)


# ----- beyond the report: the free rig's travel cases --------------------------------------------


def fig_travel(*, run: TravelRun, path: Path) -> Path:
    """A free-rig travel case flown by its coupled design, MuJoCo beside the linear prediction.

    Panels: travel with its reference; roll (the inner variable that steers travel); pitch with its
    reference; the inputs against the design limit.
    """
    fig, ax = _figure(width=12.0, height=7.5, rows=2, cols=2)
    res, sc = run.case.result, run.case.scenario
    for a, axis in ((ax[0, 0], "travel"), (ax[0, 1], "roll"), (ax[1, 0], "pitch")):
        _line(a, res.time, run.pred[axis]["y"] * _DEG, ":", color=COLORS[1], lw=2.2, label="linear (same design)")
        _line(a, res.time, res[names.AXIS_ANGLE[axis]] * _DEG, "-", color=COLORS[0], lw=1.1, label="MuJoCo, free rig")
        if axis != "roll":
            ref = res[f"{names.AXIS_ANGLE[axis]}_ref"] * _DEG
            _line(a, res.time, ref, "--", color="black", lw=0.8, label="reference")
        _finish(a, ylabel=f"{axis} {_GREEK[axis]} [deg]", xlabel=None if axis != "pitch" else "time [s]")
    v0 = run.case.info.V_coll0
    _line(ax[1, 1], res.time, res["V_cyc"], "-", color=COLORS[0], lw=1.1, label=r"$V_{cyc}$")
    _line(ax[1, 1], res.time, res["V_coll"] - v0, "-.", color=COLORS[2], lw=1.1, label=r"$V_{coll} - V_{coll,0}$")
    _limits(ax[1, 1], Params().V_design)
    _finish(ax[1, 1], ylabel="input [V]")
    verdict = "pass" if run.case.metrics.passed else "FAIL"
    fig.suptitle(f"Beyond the report: {sc.name} on the free rig, {sc.controller} ({verdict})")
    return _save(fig, path)


# ----- robustness -------------------------------------------------------------------------------


def fig_robustness(*, rows: Sequence[RobustnessRow], path: Path, title: str) -> Path:
    """Pass/fail and 2 % settling time of each case over the (L_p, M_q) points flown."""
    n = len(rows)
    cols = min(n, 3)
    nrows = math.ceil(n / cols)
    fig, ax = _figure(width=4.6 * cols, height=3.9 * nrows, rows=nrows, cols=cols, sharex=False)
    settle_max = (
        max(
            (s["metrics"]["axes"][r.axis]["settling_time_s"] or 0.0 for r in rows for s in r.samples),
            default=1.0,
        )
        or 1.0
    )
    mappable = None
    for k, row in enumerate(rows):
        a = ax[k // cols, k % cols]
        lp = np.array([s["params"]["L_p"] for s in row.samples])
        mq = np.array([s["params"]["M_q"] for s in row.samples])
        ts = [s["metrics"]["axes"][row.axis]["settling_time_s"] for s in row.samples]
        passed = np.array([row.ok(s) for s in row.samples])
        vals = np.array([np.nan if t is None else t for t in ts], dtype=float)
        shown = np.where(passed, vals, np.nan)
        mappable = a.scatter(
            lp[passed],
            mq[passed],
            c=shown[passed],
            cmap="viridis",
            vmin=0.0,
            vmax=settle_max,
            marker="s",
            s=900,
            edgecolors="black",
        )
        a.scatter(
            lp[~passed],
            mq[~passed],
            c="tab:red",
            marker="s",
            s=900,
            edgecolors="black",
            label="fails a spec",
        )
        for x, y, t, ok in zip(lp, mq, ts, passed, strict=True):
            text = ("never" if t is None else f"{t:.1f} s") + ("" if ok else "\nFAIL")
            dark = not ok or (t is not None and t < 0.6 * settle_max)  # viridis is dark at its low end
            a.annotate(
                text,
                (x, y),
                ha="center",
                va="center",
                fontsize=7,
                color="white" if dark else "black",
            )
        a.set_xlim(0.0, 0.22)
        a.set_ylim(0.0, 1.0)
        _title(a, f"{row.scenario} ({row.rig}): {row.n_passed}/{row.n} pass", fontsize=10)
        a.set_xlabel(r"$L_p$ [N m s/rad]")
        a.set_ylabel(r"$M_q$ [N m s/rad]")
    for k in range(n, nrows * cols):
        ax[k // cols, k % cols].set_visible(False)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax.ravel().tolist(), label="2 % settling time of the commanded axis [s]")
    fig.suptitle(title)
    return _save(fig, path)
