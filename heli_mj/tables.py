"""Plain-text tables for the terminal (no numbers computed here, only laid out)."""

from __future__ import annotations

from typing import Any

import numpy as np

from heli_mj.linearize import Linearization

__all__ = ["format_table", "linearization_table"]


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
        (f"linearisation at level hover ({lin.travel} travel), mjd_transitionFD at dt={lin.dt:g} s, "
        f"L_p={lin.params.L_p:g}, M_q={lin.params.M_q:g}"),
        "entries below 0.1% of their row's largest are omitted unless the report's model has them",
        format_table(header=["entry", "MuJoCo", "report", "rel. diff"], rows=rows),
        "",
        "eigenvalues (MuJoCo): " + ", ".join(
            f"{e.real:.5g}{e.imag:+.5g}j" if abs(e.imag) > 0 else f"{e.real:.5g}" for e in lm.eigenvalues()
        ),
        "",
        format_table(
            header=["system", "stable", "controllable", "observable", "stabilizable", "detectable"],
            rows=[[k, v["stable"], v["controllable"], v["observable"], v["stabilizable"], v["detectable"]]
                  for k, v in analysis.items()],
        ),
    ]
    return "\n".join(out)
