"""The expected pitch: the pitch reference through the closed loop's dominant pitch modes (a schedule's variable).

A schedule flown on the raw pitch reference flies the target point's design and trim for the whole swing
from the old pitch, while the boom is there only at the end. Scheduling instead on where the boom is
*expected* to be, the reference through a model of the closed-loop pitch response, keeps the design flown
near the rig's attitude during the swing, and stays a function of the reference alone (noise-free, no second
loop through the gains).

**The model.** The design's linear closed loop from the pitch reference ``r`` to the pitch ``theta``,
``theta(s)/r(s) = sum_i rho_i / (s - p_i)`` (modal residues ``rho_i``), reduced to its dominant modes: of
every set of its modes that fits in two poles (one real mode, two real modes, or one complex pair), the one
whose step response, its residues scaled to unit DC gain, is nearest the loop's (the largest error over ten
times the slowest time constant) (``kappa = 1 / sum_i (-rho_i / p_i)``); a loop whose nearest such model misses its step by more than
:data:`MODEL_TOLERANCE` has no expected pitch and is scheduled on the reference itself:

.. math::

    M(s) = \\kappa \\sum_{i \\in S} \\frac{\\rho_i}{s - p_i}
         = \\frac{b_1 s + b_0}{s^2 + a_1 s + a_0}, \\qquad
    a_1 = -(p_1 + p_2),\\ a_0 = p_1 p_2,\\ b_1 = \\kappa(\\rho_1 + \\rho_2),\\
    b_0 = -\\kappa(\\rho_1 p_2 + \\rho_2 p_1) = a_0

(one real mode: ``M(s) = -p / (s - p)``), realised in observable form, ``x = [s_e, x_1]`` (``s_e`` the expected
pitch, rad; ``x_1`` rad/s), ``\\dot x = [[-a_1, 1], [-a_0, 0]] x + [b_1, b_0] r``, and held between ticks
(zero-order hold, period ``T``):

.. math::

    x_k = F x_{k-1} + g r_k, \\qquad s_k = x_{k,0}, \\qquad x_0 = x^* r_0, \\qquad x^* = [1, a_1 - b_1]

(``F = e^{A_f T}``, ``g = A_f^{-1}(F - I) b_f``: the hold's exact discretisation, the reference sampled at
the tick it applies; ``x^* r`` the rest state at a constant ``r``), landing on ``x^* r_k`` once within
:data:`SNAP` of it, so a settled schedule stops re-blending.

**Re-blending.** The record is re-blended (and the bumpless states re-solved) where ``s_k`` has moved from
the value the record flown was blended at by at least :data:`BLEND_STEP`, or has landed (:func:`blend_values`):
the blend moves in steps of ``BLEND_STEP`` (1e-4 rad, 0.11 % of a 5-deg grid interval: the record changes by
that share of its neighbours' difference, the trim feed-forward by ``|du*/ds| BLEND_STEP``, about 1.6e-4 V of
``V_coll``), so a swing costs a blend per ``BLEND_STEP`` of pitch, not one per tick. Packed as
``[F_00, F_01, F_10, F_11, g_0, g_1, x*_0, x*_1, snap, blend step]``; :data:`PASS_THROUGH` (``F = 0``,
``g = [1, 0]``, blend step 0) is the raw reference, blended wherever it changes, exactly.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from controllers.errors import DesignInputError

__all__ = [
    "BLEND_STEP",
    "MODEL_TOLERANCE",
    "PASS_THROUGH",
    "SNAP",
    "blend_values",
    "dominant_modes",
    "expected",
    "smoothing_filter",
]

#: Within this of the reference (rad) and at rest (rad/s), the filter lands on ``[r, 0]``: a settled schedule
#: stops re-blending (packed with the filter, so the compiled tick reads the same).
SNAP = 1e-9
#: How near the reduced model's step must come to the loop's (share of the step) to be the expected pitch: the
#: settling band, so the model and the loop settle alike by the metric the tool reports.
MODEL_TOLERANCE = 0.02
#: How far the expected value moves before the record is re-blended (rad; module notes).
BLEND_STEP = 1e-4
#: The packed filter that passes the reference unchanged (``s_k = r_k``), blended wherever it changes.
PASS_THROUGH: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, SNAP, 0.0)


def dominant_modes(
    *, A: ArrayLike, b: ArrayLike, c: ArrayLike, tolerance: float | None = None
) -> tuple[tuple[complex, ...], tuple[complex, ...]]:
    """The reduced model of ``c (sI - A)^-1 b`` (module notes): its poles (rad/s) and their residues, scaled to
    unit DC gain; one real pole, two real poles, or a complex pair: of all such sets of the loop's modes, the
    one whose step response is nearest the loop's (largest error over ten times the slowest time constant).
    With ``tolerance`` (a share of the step, e.g. :data:`MODEL_TOLERANCE`), a nearest model missing the loop's
    step by more gives no model, ``((), ())``: the reference itself.

    Raises :class:`DesignInputError` for an unstable or defective loop (no modal form).
    """
    a = np.asarray(A, dtype=np.float64)
    w, v = np.linalg.eig(a)
    if (w.real >= 0.0).any():
        raise DesignInputError(
            f"the closed loop has a pole with Re >= 0 ({w[np.argmax(w.real)]:.4g}); no expected pitch"
        )
    if np.linalg.cond(v) > 1e12:
        raise DesignInputError("the closed loop has no modal form (defective); no expected pitch")
    rho = (np.asarray(c, dtype=np.float64) @ v) * np.linalg.solve(v, np.asarray(b, dtype=np.float64))
    upper = [i for i in range(w.size) if w[i].imag >= -1e-9 * abs(w[i]) and abs(rho[i] / w[i].real) > 1e-9]
    t = np.linspace(0.0, 10.0 / float(np.min(-w.real)), 2001)

    def step(idx: list[int], scale: float) -> NDArray[np.float64]:
        y = np.zeros_like(t)
        for i in idx:
            term = (rho[i] / w[i]) * (np.exp(w[i] * t) - 1.0)
            y += (2.0 * term.real) if abs(w[i].imag) > 1e-9 * abs(w[i]) else term.real
        return scale * y

    full = step(upper, 1.0)
    best: tuple[float, list[int]] | None = None
    for i in upper:
        for j in [None, *upper]:
            idx = [i] if j is None else [i, j]
            if j is not None and (j <= i or any(abs(w[k].imag) > 1e-9 * abs(w[k]) for k in idx)):
                continue  # two real modes, each pair once; a complex pair already fills both poles
            dc = -sum((rho[k] / w[k]).real * (2.0 if abs(w[k].imag) > 1e-9 * abs(w[k]) else 1.0) for k in idx)
            if abs(dc) < 1e-12:
                continue
            err = float(np.max(np.abs(step(idx, 1.0 / dc) - full)))
            if best is None or err < best[0]:
                best = (err, idx)
    if best is None:
        raise DesignInputError("the loop's reference does not reach its output; no expected pitch")
    if tolerance is not None and best[0] > tolerance:
        return (), ()
    idx = best[1]
    dc = -sum((rho[k] / w[k]).real * (2.0 if abs(w[k].imag) > 1e-9 * abs(w[k]) else 1.0) for k in idx)
    poles: list[complex] = []
    res: list[complex] = []
    for k in idx:
        if abs(w[k].imag) > 1e-9 * abs(w[k]):
            poles += [complex(w[k]), complex(w[k]).conjugate()]
            res += [complex(rho[k]) / dc, complex(rho[k]).conjugate() / dc]
        else:
            poles.append(complex(w[k].real))
            res.append(complex(rho[k].real) / dc)
    return tuple(poles), tuple(res)


def smoothing_filter(
    *, poles: tuple[complex, ...], residues: tuple[complex, ...], period: float
) -> NDArray[np.float64]:
    """The packed discrete filter (module notes) of the reduced model ``sum rho_i / (s - p_i)`` (unit DC gain);
    no poles: :data:`PASS_THROUGH`."""
    if not poles:
        return np.array(PASS_THROUGH)
    if len(poles) != len(residues) or len(poles) > 2 or any(p.real >= 0.0 for p in poles) or not period > 0.0:
        raise DesignInputError(
            f"poles={poles!r}, residues={residues!r}, period={period!r}: valid one or two stable poles with a residue "
            "each, a period > 0"
        )
    if len(poles) == 1:
        p = poles[0].real
        af, bf, rest = np.array([[p, 0.0], [0.0, -1.0]]), np.array([-p, 0.0]), np.array([1.0, 0.0])
    else:
        (p1, p2), (r1, r2) = poles, residues
        a1, a0 = (-(p1 + p2)).real, (p1 * p2).real
        b1, b0 = (r1 + r2).real, (-(r1 * p2 + r2 * p1)).real
        af, bf, rest = np.array([[-a1, 1.0], [-a0, 0.0]]), np.array([b1, b0]), np.array([1.0, a1 - b1])
    f = scipy.linalg.expm(af * period)
    g = np.linalg.solve(af, (f - np.eye(2)) @ bf)
    if len(poles) == 1:
        f[1, 1] = 0.0  # x_1 is never driven
    return np.concatenate([f.ravel(), g, rest, [SNAP, BLEND_STEP]])


def expected(*, smoothing: ArrayLike, references: ArrayLike) -> NDArray[np.float64]:
    """The expected pitch ``s_k`` at each tick of the reference samples ``references`` (rad), from ``x_0 = x* r_0``."""
    pk = np.asarray(smoothing, dtype=np.float64)
    f, g, rest, snap = pk[:4].reshape(2, 2), pk[4:6], pk[6:8], pk[8]
    r = np.asarray(references, dtype=np.float64).reshape(-1)
    out = np.empty_like(r)
    x = rest * (r[0] if r.size else 0.0)
    for k, rk in enumerate(r):
        if k > 0:
            x = f @ x + g * rk
            if np.abs(x - rest * rk).max() <= snap:
                x = rest * rk
        out[k] = x[0]
    return out


def blend_values(*, smoothing: ArrayLike, references: ArrayLike, lo: float, hi: float) -> NDArray[np.float64]:
    """The value the record flown is blended at, per tick (rad): the expected value clipped to ``[lo, hi]`` (the
    grid's ends), moved where it has gone :data:`BLEND_STEP` (the packed step) from the last, or landed."""
    pk = np.asarray(smoothing, dtype=np.float64)
    rest, step = pk[6:8], pk[9]
    r = np.asarray(references, dtype=np.float64).reshape(-1)
    e = expected(smoothing=pk, references=r)
    out = np.empty_like(r)
    for k in range(r.size):
        s = min(max(float(e[k]), lo), hi)
        landed = e[k] == rest[0] * r[k]  # x_0 at rest; x_1 is landed with it (expected snaps both at once)
        if k == 0 or s == out[k - 1] or abs(s - out[k - 1]) >= step or landed:
            out[k] = s
        else:
            out[k] = out[k - 1]
    return out
