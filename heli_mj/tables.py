"""Plain-text tables for the terminal (no numbers computed here, only laid out)."""

from __future__ import annotations

from typing import Any

import numpy as np

from heli_mj.linear.linearize import Linearization
from heli_mj.sim.scenario import is_coupled

__all__ = [
    "design_markdown",
    "design_table",
    "format_table",
    "linearization_table",
    "metrics_table",
    "not_applicable",
    "not_applicable_note",
]


def format_table(*, header: list[str], rows: list[list[Any]], align: str | None = None) -> str:
    """Monospace table; ``align`` is one char per column (``l`` or ``r``, default: first l, rest r)."""
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    align = align or ("l" + "r" * (len(header) - 1))

    def fmt(r: list[str]) -> str:
        return "  ".join(c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(r, widths, align, strict=True))

    sep = "  ".join("-" * w for w in widths)
    return "\n".join([fmt(cells[0]), sep, *(fmt(r) for r in cells[1:])])


def _rel(a: float, b: float) -> str:
    if b == 0.0:
        return "(zero)" if abs(a) < 1e-12 else "(struct. 0)"
    return f"{(a - b) / abs(b):+.2%}"


def linearization_table(
    *, lin: Linearization, A_analytic: np.ndarray, B_analytic: np.ndarray, analysis: dict[str, Any]
) -> str:
    """Every non-negligible entry of A and B from MuJoCo beside the report's model, with the relative difference."""
    lm = lin.model
    rows = []
    for mat_name, fd, an, cols in (("A", lm.A, A_analytic, lm.states), ("B", lm.B, B_analytic, lm.inputs)):
        full_row = np.hstack([lm.A, lm.B])
        for i, r in enumerate(lm.states):
            scale = float(np.max(np.abs(full_row[i]))) or 1.0
            for j, c in enumerate(cols):
                a, b = float(fd[i, j]), float(an[i, j])
                if b == 0.0 and abs(a) < 1e-3 * scale:
                    continue
                rows.append([f"{mat_name}[{r}, {c}]", f"{a:.6g}", f"{b:.6g}", _rel(a, b)])
    out = [
        (
            f"linearisation at level hover ({lin.travel} travel), mjd_transitionFD at dt={lin.dt:g} s, "
            f"L_p={lin.params.L_p:g}, M_q={lin.params.M_q:g}"
        ),
        "entries below 0.1% of their row's largest are omitted unless the report's model has them",
        format_table(header=["entry", "MuJoCo", "report", "rel. diff"], rows=rows),
        "",
        "eigenvalues (MuJoCo): "
        + ", ".join(f"{e.real:.5g}{e.imag:+.5g}j" if abs(e.imag) > 0 else f"{e.real:.5g}" for e in lm.eigenvalues()),
        "",
        format_table(
            header=["system", "stable", "controllable", "observable", "stabilizable", "detectable"],
            rows=[
                [k, v["stable"], v["controllable"], v["observable"], v["stabilizable"], v["detectable"]]
                for k, v in analysis.items()
            ],
        ),
    ]
    return "\n".join(out)


def _fmt(value: Any, spec: str = ".3g") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(value, spec)


def not_applicable(case: Any) -> str | None:
    """Why a failed case is not a controller failure, or None.

    On the free rig any roll other than zero pushes travel (the decoupled per-axis designs do
    not control travel), so a case that commands or holds roll there cannot be flown with
    travel still: the rig turns, and the coupling drags pitch and roll off their references.
    That is the rig's physics, not the design's fault; the coupled ``travel-*`` designs control
    travel through roll instead.
    """
    sc = case.scenario
    controller = case.result.info.controller if case.result.info is not None else sc.controller
    rolls = sc.initial_roll != 0.0 or "roll" in sc.commanded_axes
    if case.travel != "free" or is_coupled(controller) or not rolls or case.metrics.passed:
        return None
    what = "roll step" if "roll" in sc.commanded_axes else "held roll"
    return f"n/a: {what} on a free rig spins travel"


def not_applicable_note(*, cases: list[Any]) -> str | None:
    """What the n/a rows of :func:`metrics_table` mean, said once for all of them (None: no such row)."""
    na = [f"{c.scenario.name}-{c.travel}" for c in cases if not_applicable(c)]
    if not na:
        return None
    return (
        f"n/a ({len(na)} cases: {', '.join(na)}): on the free rig the decoupled per-axis designs do not "
        "control travel, so a case that steps or holds roll spins the rig and drags pitch and roll off their "
        "references; that is the rig's physics, not a controller failure (the travel-* cases fly the coupled "
        "design, which steers travel through roll)"
    )


def metrics_table(*, cases: list[Any], explain_na: bool = True) -> str:
    """One row per flown case: the commanded axis's step metrics, the held axis, travel, voltages, verdict.

    A travel case (a coupled design) shows travel as its axis; a free-rig roll case of the
    decoupled designs says "n/a" (:func:`not_applicable`) with the specs it missed, and why on
    each such row; ``explain_na=False``: the row says only "n/a" and the specs, for a table printed
    under :func:`not_applicable_note`.
    """
    rows = []
    for c in cases:
        m = c.metrics
        axes = c.scenario.commanded_axes
        cmd = "travel" if "travel" in axes else (axes[0] if axes else "roll")
        held = "pitch" if cmd in ("roll", "travel") else "roll"
        a = m.axes.travel if cmd == "travel" else m.axes[cmd]
        b = m.axes[held]
        failed = [k for k, s in m.specs.items() if not s.passed]
        na = not_applicable(c)
        said = na if explain_na else "n/a"
        verdict = f"{said} (misses {', '.join(failed)})" if na else "FAIL: " + ", ".join(failed)
        rows.append(
            [
                c.scenario.name,
                c.travel,
                cmd,
                _fmt(a.final_deg, ".3f"),
                _fmt(a.steady_state_error_deg, ".3f"),
                _fmt(a.rise_time_s, ".2f"),
                _fmt(a.settling_time_s, ".2f"),
                _fmt(a.overshoot_pct, ".1f"),
                _fmt(b.max_deviation_deg, ".2f"),
                _fmt(m.axes.travel.max_rate_deg_s, ".1f"),
                _fmt(m.peak_V_cyc, ".2f"),
                _fmt(m.peak_dV_coll, ".2f"),
                "pass" if m.passed else verdict,
            ]
        )
    table = format_table(
        header=[
            "scenario",
            "travel",  # the free or locked rig (a rig file is --rig)
            "axis",
            "final deg",
            "sse deg",
            "rise s",
            "settle s",
            "OS %",
            "held dev deg",
            "travel max deg/s",
            "|Vcyc| V",
            "|dVcoll| V",
            "verdict",
        ],
        rows=rows,
        align="lll" + "r" * 9 + "l",
    )
    # The health monitor's alarms, a line per case that raised any (a fault-free table is unchanged).
    notes = [
        f"alarms {c.scenario.name}-{c.travel}: "
        + "; ".join(
            f"{a['kind']} {a['axis']} at {a['time_s']:.3f} s"
            + (" (false alarm)" if a["delay_s"] is None else f" (+{a['delay_s']:.3f} s)")
            for a in c.metrics.alarms
        )
        for c in cases
        if getattr(c.metrics, "alarms", ())
    ]
    # Each planned travel step against the rig's minimum-time bound (heli_mj.plan.travel), a line per step.
    notes += [
        f"plan {c.scenario.name}-{c.travel}: travel {p['size_deg']:+g} deg at {p['time_s']:g} s ({p['plan']}, "
        f"roll <= {p['roll_limit_deg']:g} deg): settled {_fmt(p['settling_s'], '.2f')} s, the rig's minimum-time "
        f"bound {p['bound_s']:.2f} s" + ("" if p["over_bound"] is None else f" ({p['over_bound']:.3f} x the bound)")
        for c in cases
        for p in getattr(c.metrics, "plans", ())
    ]
    return "\n".join([table, *notes])


def design_table(*, designs: dict[str, dict[str, Any]], meta: dict[str, Any]) -> str:
    """The ``design`` command's per-axis summary."""
    lines = [
        (
            f"{meta['controller']} design, tuning {meta['tuning']}, on the {meta['model']} linear model "
            f"({meta['preset']} parameters, rig {meta['rig']})"
        )
    ]
    for axis, d in designs.items():
        lines.append(f"\n{axis}")
        if d.get("K") is not None:
            lines.append(f"  K      {_vec(d['K'])}")
        if d.get("Nbar") is not None:
            lines.append(f"  Nbar   {d['Nbar']:.6g}")
        if d.get("L") is not None:
            lines.append(f"  L      {_vec(d['L'])}")
        if d["closed_loop_poles"]:
            lines.append(f"  closed-loop poles  {_poles(d['closed_loop_poles'])}")
        if d["estimator_poles"]:
            lines.append(f"  estimator poles    {_poles(d['estimator_poles'])}")
        if d.get("K") is None:
            lines.append("  margins: none (an estimator alone closes no loop)")
        else:  # null in the JSON means the margin is infinite
            gm = "inf" if d["gain_margin_db"] is None else format(d["gain_margin_db"], ".3g")
            pm = "inf" if d["phase_margin_deg"] is None else format(d["phase_margin_deg"], ".3g")
            lines.append(f"  gain margin {gm} dB, phase margin {pm} deg")
        st = d["step"]
        lines.append(
            f"  step: rise {_fmt(st['rise_time_s'], '.3g')} s, settling {_fmt(st['settling_time_s'], '.3g')} s, "
            f"overshoot {_fmt(st['overshoot_pct'], '.3g')} %, peak input {_fmt(st['peak_input_V'], '.3g')} V"
        )
        lines.append(f"  tuning {d['tuning']}")
    return "\n".join(lines)


def _vec(v: Any) -> str:
    return "[" + ", ".join(f"{float(x):.5g}" for x in v) + "]"


def _poles(p: list[list[float]]) -> str:
    return ", ".join(f"{re:.4g}{im:+.4g}j" if abs(im) > 0 else f"{re:.4g}" for re, im in p)


def _md_num(value: float | None, spec: str) -> str:
    """A number for a markdown table: ``spec``-formatted, with a typographic minus; ``inf`` for ``None``."""
    return "inf" if value is None else format(value, spec).replace("-", "\u2212")


def _md_vec(v: Any) -> str:
    return "[" + ", ".join(_md_num(float(x), ".4g") for x in v) + "]"


def design_markdown(*, designs: dict[str, dict[str, Any]]) -> str:
    """The README's design table: per axis (``AxisDesign.as_dict()`` of a DOFB), gains, margins, step figures.

    Columns: K = [K_x, k_I] (V per state unit), L (per state), gain margin (dB), phase margin
    (deg), and the linear 20 degree step's rise time, 2 % settling time (s), overshoot (%) and
    peak input (V). ``None`` margins (infinite) print as ``inf``.
    """
    header = (
        "| axis | K = [K_x, k_I] | L | gain margin | phase margin "
        "| linear 20° step: rise / 2 % settling / overshoot / peak input |"
    )
    rows = [header, "|---|---|---|---|---|---|"]
    for axis, d in designs.items():
        st = d["step"]
        step = (
            f"{_md_num(st['rise_time_s'], '.2f')} s / {_md_num(st['settling_time_s'], '.2f')} s / "
            f"{_md_num(st['overshoot_pct'], '.1f')} % / {_md_num(st['peak_input_V'], '.2f')} V"
        )
        rows.append(
            f"| {axis} | {_md_vec(d['K'])} | {_md_vec(d['L'])} | {_md_num(d['gain_margin_db'], '.3g')} dB "
            f"| {_md_num(d['phase_margin_deg'], '.3g')}° | {step} |"
        )
    return "\n".join(rows)
