"""System analysis of a linear model (the report's Appendix 2, with true verdicts).

Eigenvalues, asymptotic stability, and the Popov-Belevitch-Hautus (PBH) rank
tests: a mode ``lambda`` of ``A`` is controllable iff
``rank [lambda I - A, B] = n`` and observable iff ``rank [lambda I - A; C] = n``.
The system is stabilisable (detectable) iff every mode with ``Re lambda >= 0`` is
controllable (observable). Ranks use singular values relative to the largest,
with the tolerance ``rtol``; a real part counts as negative below ``-stable_tol``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from heli_mj.linear.statespace import LinearModel

__all__ = ["Analysis", "analyze", "analyze_all"]


@dataclass(frozen=True)
class Analysis:
    """Verdicts for one model; ``uncontrollable``/``unobservable`` list the failing modes ``[re, im]``."""

    name: str
    eigenvalues: list[list[float]]
    stable: bool
    controllable: bool
    observable: bool
    stabilizable: bool
    detectable: bool
    uncontrollable: list[list[float]]
    unobservable: list[list[float]]

    def as_dict(self) -> dict[str, object]:
        """JSON-ready dict."""
        return asdict(self)


def _rank_deficient(M: NDArray[np.complex128], n: int, rtol: float) -> bool:
    s = np.linalg.svd(M, compute_uv=False)
    return bool(s.size < n or s[n - 1] <= rtol * max(s[0], 1.0))


def _distinct(ev: NDArray[np.complex128], tol: float = 1e-9) -> list[complex]:
    out: list[complex] = []
    for lam in ev:
        if all(abs(lam - mu) > tol * max(1.0, abs(mu)) for mu in out):
            out.append(complex(lam))
    return out


def analyze(*, model: LinearModel, name: str = "", rtol: float = 1e-9, stable_tol: float = 1e-9) -> Analysis:
    """Eigenvalues, stability, controllability, observability, stabilisability, detectability.

    Parameters
    ----------
    model
        The linear model (``A``, ``B``, ``C``).
    name
        A label for the result (e.g. ``"roll"``).
    rtol
        Relative singular-value tolerance of the PBH rank tests.
    stable_tol
        A mode is asymptotically stable if ``Re lambda < -stable_tol``.
    """
    A, B, C = model.A, model.B, model.C
    n = A.shape[0]
    ev = model.eigenvalues()
    uncontrollable, unobservable = [], []
    for lam in _distinct(ev):
        shifted = lam * np.eye(n) - A
        if _rank_deficient(np.hstack([shifted, B]).astype(complex), n, rtol):
            uncontrollable.append(lam)
        if _rank_deficient(np.vstack([shifted, C]).astype(complex), n, rtol):
            unobservable.append(lam)
    unstable = [lam for lam in _distinct(ev) if lam.real >= -stable_tol]
    return Analysis(
        name=name,
        eigenvalues=[[float(e.real), float(e.imag)] for e in ev],
        stable=not unstable,
        controllable=not uncontrollable,
        observable=not unobservable,
        stabilizable=all(lam not in uncontrollable for lam in unstable),
        detectable=all(lam not in unobservable for lam in unstable),
        uncontrollable=[[lam.real, lam.imag] for lam in uncontrollable],
        unobservable=[[lam.real, lam.imag] for lam in unobservable],
    )


def analyze_all(*, model: LinearModel) -> dict[str, Analysis]:
    """:func:`analyze` for the full model and each of its subsystems (roll, pitch, travel if present)."""
    out = {"full": analyze(model=model, name="full")}
    for sub in ("roll", "pitch", "travel"):
        if sub == "travel" and "psi" not in model.states:
            continue
        out[sub] = analyze(model=model.subsystem(sub), name=sub)
    return out
