"""Is the fitted model the rig? The fit's residual against the measurement noise it should be left with.

A model that fits a log leaves the sensors' errors behind: per axis, the rms of an encoder's quantisation
(a uniform error of one count ``q``: ``q / sqrt(12)``) and of the added noise ``sigma``,

.. math:: e_a = \\sqrt{q_a^2 / 12 + \\sigma_a^2}.

:func:`known_floor` takes ``q`` and ``sigma`` from what a run says of itself (a heli-mj run's sidecar);
:func:`estimated_floor` measures them in the log: ``q`` as the spacing of the grid the readings lie on,
``sigma`` as the spread in the quietest stretch of the log (a still segment). :func:`check_fit` compares
the fit's rms residual per axis with ``e_a``: more than :data:`MISMATCH_RATIO` times it is a model that is
not the rig's, and the verdict names the likely causes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controllers.weights import encoder_error_rms

__all__ = ["AXES", "MISMATCH_RATIO", "FitCheck", "NoiseFloor", "check_fit", "estimated_floor", "known_floor"]

#: The fitted outputs, in the residual's order.
AXES: tuple[str, ...] = ("roll", "pitch")
#: A residual rms above this multiple of the noise floor is a model mismatch. A right model leaves about
#: 1x (measured: 0.89-1.13x); a wrong travel joint leaves 6-200x (measured: 6.3x, 14x on 8 s; 134x, 208x on 20 s).
MISMATCH_RATIO = 3.0
#: The replay's own numerical floor, rad (a run with no noise and no quantisation fits to about 1e-7 rad).
NUMERICAL_FLOOR = 1e-5
#: The still segment's length, s (and at least this many samples).
STILL_SECONDS, STILL_SAMPLES = 0.5, 50

#: The likely causes of a mismatch, in the order to check them.
CAUSES: tuple[str, ...] = (
    "the wrong travel joint (--travel free or locked: the rig the log was recorded on)",
    "the wrong rig (--rig: its masses, lengths and thrust constants)",
    "the thrust model (lag or static thrust; a rotor whose thrust is not linear in voltage)",
    "a field that is not fitted and not the rig's (fit it too: --fit ...,K_D or a thrust field)",
    "the log's columns, units or signs (--map), or a time base that is not the voltages'",
)


@dataclass(frozen=True, kw_only=True)
class NoiseFloor:
    """The measurement error a right model leaves, per axis (:data:`AXES`).

    Attributes
    ----------
    step : dict of str to float
        Quantisation step per axis, rad (0: not quantised).
    sigma : dict of str to float
        Noise standard deviation per axis, rad.
    source : str
        Where the figures come from (the run's sidecar, or the log's still segment).
    """

    step: dict[str, float]
    sigma: dict[str, float]
    source: str

    def rms(self, axis: str) -> float:
        """``sqrt(q^2/12 + sigma^2)`` of ``axis``, rad (at least :data:`NUMERICAL_FLOOR`)."""
        return max(encoder_error_rms(step=self.step[axis], noise=self.sigma[axis]), NUMERICAL_FLOOR)


def known_floor(*, step: dict[str, float], sigma: float, source: str) -> NoiseFloor:
    """The floor of a run whose measurement model is known (steps per axis and one noise level, rad)."""
    return NoiseFloor(step={a: float(step[a]) for a in AXES}, sigma={a: float(sigma) for a in AXES}, source=source)


def _grid_step(x: NDArray[np.float64]) -> float:
    """The spacing of the grid the readings lie on (0 when they do not: noise on top, or a fine encoder).

    The smallest gap between distinct readings is the candidate; the readings are on its grid when every one
    is a whole multiple of it within 1 % of a step.
    """
    values = np.unique(x)
    if values.size < 3:
        return 0.0
    gaps = np.diff(values)
    q = float(np.min(gaps[gaps > 1e-12])) if np.any(gaps > 1e-12) else 0.0
    if q <= 0.0:
        return 0.0
    k = values / q
    return q if float(np.max(np.abs(k - np.rint(k)))) < 0.01 else 0.0


def _still_sigma(t: NDArray[np.float64], x: NDArray[np.float64]) -> tuple[float, float]:
    """The spread of ``x`` about a line in its quietest window (rad), and that window's start (s)."""
    dt = float(np.median(np.diff(t)))
    w = max(STILL_SAMPLES, round(STILL_SECONDS / dt))
    if x.size < w:
        return float(np.std(x)), float(t[0])
    best, start = math.inf, 0
    s = np.arange(w) - (w - 1) / 2.0
    for i in range(0, x.size - w + 1, max(1, w // 2)):
        seg = x[i : i + w]
        slope = float(s @ (seg - seg.mean())) / float(s @ s)
        spread = float(np.std(seg - seg.mean() - slope * s))
        if spread < best:
            best, start = spread, i
    return best, float(t[start])


def estimated_floor(*, time: NDArray[np.float64], angles: dict[str, NDArray[np.float64]]) -> NoiseFloor:
    """The floor measured in the log: each axis's grid step and its noise in its quietest 0.5 s.

    A still segment shows the noise (a held angle's quantisation error is constant there, so the step is
    taken from the readings' grid instead). Readings with noise added after quantisation lie on no grid: the
    step is then 0 and the noise is what the still segment shows.
    """
    steps, sigmas, starts = {}, {}, {}
    for a in AXES:
        x = np.asarray(angles[a], dtype=float)
        steps[a] = _grid_step(x)
        sigmas[a], starts[a] = _still_sigma(time, x)
    where = ", ".join(f"{a} from {starts[a]:.2f} s" for a in AXES)
    return NoiseFloor(
        step=steps, sigma=sigmas, source=f"estimated from the log (grid step; still {STILL_SECONDS} s: {where})"
    )


@dataclass(frozen=True, kw_only=True)
class FitCheck:
    """A fit's residual against the noise floor, per axis (:data:`AXES`).

    Attributes
    ----------
    residual_rms : dict of str to float
        The fit's rms residual, rad.
    floor : NoiseFloor
        What a right model leaves.
    ratio : dict of str to float
        ``residual_rms / floor.rms``.
    """

    residual_rms: dict[str, float]
    floor: NoiseFloor
    ratio: dict[str, float]

    @property
    def mismatch(self) -> bool:
        """Whether any axis's ratio is above :data:`MISMATCH_RATIO`."""
        return any(r > MISMATCH_RATIO for r in self.ratio.values())

    def message(self) -> str:
        """The verdict in words: the ratios, and on a mismatch the likely causes."""
        parts = ", ".join(
            f"{a} {math.degrees(self.residual_rms[a]):.3g} deg = {self.ratio[a]:.3g}x "
            f"the {math.degrees(self.floor.rms(a)):.3g} deg floor"
            for a in AXES
        )
        if not self.mismatch:
            return f"residual at the measurement noise: {parts} ({self.floor.source})"
        causes = "".join(f"\n  - {c}" for c in CAUSES)
        return (
            f"MODEL MISMATCH: the residual is far above the measurement noise ({parts}; more than "
            f"{MISMATCH_RATIO:g}x is not noise; floor {self.floor.source}). The estimates and intervals describe "
            f"a model that is not this rig's. Likely causes:{causes}"
        )

    def as_dict(self) -> dict[str, object]:
        """JSON-ready: rms residual and floor per axis (deg), ratios, the verdict."""
        return {
            "residual_rms_deg": {a: math.degrees(v) for a, v in self.residual_rms.items()},
            "floor_deg": {a: math.degrees(self.floor.rms(a)) for a in AXES},
            "step_deg": {a: math.degrees(v) for a, v in self.floor.step.items()},
            "sigma_deg": {a: math.degrees(v) for a, v in self.floor.sigma.items()},
            "floor_source": self.floor.source,
            "ratio": dict(self.ratio),
            "mismatch": self.mismatch,
        }


def check_fit(*, residual: NDArray[np.float64], floor: NoiseFloor) -> FitCheck:
    """Compare the fit's residual (shape ``(2, n)``: roll, pitch; rad) with ``floor``."""
    r = np.asarray(residual, dtype=float)
    rms = {a: float(np.sqrt(np.mean(r[i] ** 2))) for i, a in enumerate(AXES)}
    return FitCheck(residual_rms=rms, floor=floor, ratio={a: rms[a] / floor.rms(a) for a in AXES})
