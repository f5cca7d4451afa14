"""The compensator table's layout and the tick's scheduling step: a scheduled record blended at its reference.

Part of the one compiled tick (:mod:`heli_mj.sim.tick` inlines :func:`schedule` into its loop; numba's cache of
the loop is keyed on this file's source as well, :data:`heli_mj.sim.tick.CACHE_KEY`). The equations are
:mod:`controllers.schedule`'s: the record flown is the linear blend of the two grid points around the scheduling
reference, and where the blend changes after the start the bumpless states (the integrators) are re-solved so
the output moves by the trim feed-forward's change only.

The packed compensator table (per compensator ``c``; the offsets below are compile-time constants):

``cidx`` int64: 0-3 ``nz``, ``nr``, ``ny``, ``nu``; 4-6 reference codes; 7-17 measure codes; 18-19 channel codes;
20-27 per rig state the index of its estimate in ``z``; 28 grid points (1: a fixed record); 29 the scheduling
reference's code; 30-31 the bumpless states. ``cmat`` float64 ``(c, point, M_*, rows, cols)``: 0 ``Phi``, 1 ``G``,
2 ``H``, 3 ``D``, 4 ``Z0``, 5 ``freeze``, 6 the offsets (column 0 ``g0`` on ``nz`` rows, 1 ``s0``, 2 ``h0`` on ``nu``
rows, 3 the point's trim feed-forward ``u*`` on ``nu`` rows). ``cgrid`` ``(c, point + NSMOOTH)``: the scheduling value (rad) at each point, then (the last NSMOOTH columns)
the filter from the scheduling reference to the value blended at, ``[F (2x2, row-major), g (2), x* (2), snap, blend step]``
(:mod:`controllers.smoothing`; ``[0, 0, 0, 0, 1, 0, 1, 0, snap, 0]``: the reference itself). The flight's ``sv`` ``(c, NSV)``: 0
the value the record flown was blended at (NaN before the first tick), 1-2 the filter's state ``x``.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

__all__ = ["NSMOOTH", "NSV", "clip_to", "expected", "output", "schedule"]

# cidx, int64, per compensator
C_NZ, C_NR, C_NY, C_NU = 0, 1, 2, 3
C_REF = 4  # 4-6
C_MEAS = 7  # 7-17
C_OUT = 18  # 18-19
C_EST = 20  # 20-27
C_NPT, C_SREF = 28, 29  # grid points (1: a fixed record); the scheduling reference's code
C_BUMP = 30  # 30-31: the bumpless states (a schedule's integrators)
NCIDX = 32
# cmat, float64, per compensator and grid point: (7, rows, cols) matrices; the record flown is the blend (st.cm)
M_PHI, M_G, M_H, M_D, M_Z0, M_FREEZE = 0, 1, 2, 3, 4, 5
M_OFF = 6  # column 0: update offset g0 (nz rows); 1: start offset s0 (nz); 2: output offset h0 (nu); 3: the
# point's trim feed-forward (nu; what a point change may move the output by)
NCMAT = 7
#: The expected-value filter's packed length (cgrid's last columns) and the flight's ``sv`` columns.
NSMOOTH = 10
NSV = 3

# Inlined into the tick's loop at numba's IR level (not cached apart: the loop's cache holds them).
_inline_plain = numba.njit(nogil=True, inline="always")


@_inline_plain
def output(c: int, o: int, nz: int, nw: int, cm: Any, z: Any, wv: Any) -> float:
    """Output ``o`` of compensator ``c``'s record flown, ``H z + D w + h0``, on the inputs in ``wv``."""
    s = cm[c, M_OFF, o, 2]
    for r in range(nz):
        if cm[c, M_H, o, r] != 0.0:
            s += cm[c, M_H, o, r] * z[c, r]
    for j in range(nw):
        if cm[c, M_D, o, j] != 0.0:
            s += cm[c, M_D, o, j] * wv[c, j]
    return s


@_inline_plain
def schedule(
    k: int, tr: int, ci: Any, cs: Any, cg: Any, cm: Any, sv: Any, z: Any, refs: Any, wk: Any, wv: Any, mv: int
) -> None:
    """A scheduled compensator's record at this tick's scheduling reference: the blend of its grid neighbours,
    and where the blend changed after the start, its bumpless states re-solved so this tick's output is the one
    the previous blend gives plus the change of the trim feed-forward (:mod:`controllers.schedule`). ``wk[mv:]``
    holds the tick's measures by code."""
    for c in range(ci.shape[0]):
        npt = ci[c, C_NPT]
        if npt <= 1:
            continue
        g = cg[c]
        rs = refs[tr, ci[c, C_SREF]]
        s = clip_to(expected(c, rs, cg, sv), g[0], g[npt - 1])
        if s == sv[c, 0]:
            continue
        f = cg.shape[1] - NSMOOTH
        if abs(s - sv[c, 0]) < cg[c, f + 9] and sv[c, 1] != cg[c, f + 6] * rs:  # moved less than a blend step
            continue
        nz, nr, ny, nu = ci[c, C_NZ], ci[c, C_NR], ci[c, C_NY], ci[c, C_NU]
        transfer = k > 0 and not np.isnan(sv[c, 0])
        u_old0, u_old1 = 0.0, 0.0
        if transfer:  # this tick's inputs, and the output the previous blend gives on them
            for j in range(nr):
                wv[c, j] = refs[tr, ci[c, C_REF + j]]
            for j in range(ny):
                wv[c, nr + j] = wk[mv + ci[c, C_MEAS + j]]
            u_old0 = output(c, 0, nz, nr + ny, cm, z, wv) - cm[c, M_OFF, 0, 3]
            if nu > 1:
                u_old1 = output(c, 1, nz, nr + ny, cm, z, wv) - cm[c, M_OFF, 1, 3]
        i = 0
        while i < npt - 2 and s >= g[i + 1]:
            i += 1
        a = (s - g[i]) / (g[i + 1] - g[i])
        for m in range(cs.shape[2]):
            for r in range(cs.shape[3]):
                for j in range(cs.shape[4]):
                    cm[c, m, r, j] = (1.0 - a) * cs[c, i, m, r, j] + a * cs[c, i + 1, m, r, j]
        sv[c, 0] = s
        if not transfer:
            continue
        b0, b1 = ci[c, C_BUMP], ci[c, C_BUMP + 1]
        z[c, b0] = 0.0
        if nu > 1:
            z[c, b1] = 0.0
        r0 = u_old0 + cm[c, M_OFF, 0, 3] - output(c, 0, nz, nr + ny, cm, z, wv)  # what the bumpless states give
        if nu == 1:
            z[c, b0] = r0 / cm[c, M_H, 0, b0]
            continue
        r1 = u_old1 + cm[c, M_OFF, 1, 3] - output(c, 1, nz, nr + ny, cm, z, wv)
        h00, h01, h10, h11 = cm[c, M_H, 0, b0], cm[c, M_H, 0, b1], cm[c, M_H, 1, b0], cm[c, M_H, 1, b1]
        det = h00 * h11 - h01 * h10
        z[c, b0] = (h11 * r0 - h01 * r1) / det
        z[c, b1] = (h00 * r1 - h10 * r0) / det


@_inline_plain
def expected(c: int, r: float, cg: Any, sv: Any) -> float:
    """Compensator ``c``'s filter stepped on this tick's reference ``r``: ``x = F x + g r`` (``x = x* r`` at the
    first tick; landing on ``x* r`` within its packed ``snap``), and its value ``x_0`` (:mod:`controllers.smoothing`)."""
    f = cg.shape[1] - NSMOOTH
    e0, e1 = cg[c, f + 6] * r, cg[c, f + 7] * r
    if np.isnan(sv[c, 0]):
        x0, x1 = e0, e1
    else:
        a0, a1 = sv[c, 1], sv[c, 2]
        x0 = cg[c, f] * a0 + cg[c, f + 1] * a1 + cg[c, f + 4] * r
        x1 = cg[c, f + 2] * a0 + cg[c, f + 3] * a1 + cg[c, f + 5] * r
        if abs(x0 - e0) <= cg[c, f + 8] and abs(x1 - e1) <= cg[c, f + 8]:
            x0, x1 = e0, e1
    sv[c, 1], sv[c, 2] = x0, x1
    return x0


@_inline_plain
def clip_to(x: float, lo: float, hi: float) -> float:
    """``x`` clipped to ``[lo, hi]``."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x
