"""How often identify's 95 % intervals of a thrust curve's coefficients cover the truth, over simulated runs.

The rig is the flyable curve rig of the tests (``tests/data/quanser-standard-curve.toml``: Quanser's standard rig,
its ``K_f V`` as a C1 piecewise curve with lines of 0.1188 N/V). Each run draws each rotor's true negative line
(``thrust.<rotor>.lin_neg``, where the rig hovers, about -8 V) from 0.10-0.14 N/V, flies the locked rig (DOFB,
the rig's ``quanser-robust`` tuning) from a start within a degree of level, quantised, 0.02 deg noise, and fits
the two lines from the file's 0.1188 N/V with the damping known (L_p 0.05, M_q 0.2), told the run's
measurement model as a run's sidecar tells ``heli-mj identify``. Two manoeuvres (``--manoeuvre``):

* ``steps``: a roll step (8-20 deg at 0.5 s), then a pitch step (5-12 deg at half time), 8 s;
* ``hold``: a roll step alone (8-20 deg at 0.5 s), then 19.5 s held at that attitude, 20 s.

It prints, per field, how often ``Fit.ci95`` (what ``identify`` reports), ``Fit.ci95_sandwich`` and
``Fit.ci95_white`` held the truth, with the binomial 95 % range of that count::

    python benchmarks/identify_curve_coverage.py [--manoeuvre steps|hold] [--runs 40] [--first-seed 0]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import scipy.stats

from heli_mj.plant.curve_fields import with_curves
from heli_mj.plant.fit_check import known_floor
from heli_mj.plant.identify import Run, identify
from heli_mj.plant.rig import load_rig
from heli_mj.sim.cases import fly
from heli_mj.sim.scenario import parse_scenario

RIG = Path(__file__).resolve().parents[1] / "tests" / "data" / "quanser-standard-curve.toml"
FIELDS = ("thrust.front.lin_neg", "thrust.back.lin_neg")
#: The truth's range of each line, N/V; the known damping, N m s/rad; the noise, deg.
LINE, DAMPING, NOISE_DEG = (0.10, 0.14), {"L_p": 0.05, "M_q": 0.2}, 0.02
DURATION = {"steps": 8.0, "hold": 20.0}


def draw(rng: np.random.Generator, manoeuvre: str) -> tuple[Any, dict[str, float]]:
    """One run's scenario and its true lines (N/V)."""
    u = rng.uniform
    duration = DURATION[manoeuvre]
    steps = [{"axis": "roll", "size_deg": u(8.0, 20.0), "time_s": 0.5}]
    start = {"roll_deg": u(-1.0, 1.0), "pitch_deg": u(-1.0, 1.0)}
    pitch = u(5.0, 12.0)
    if manoeuvre == "steps":
        steps.append({"axis": "pitch", "size_deg": pitch, "time_s": duration / 2})
    doc = {
        "description": f"curve coverage ({manoeuvre})",
        "duration_s": duration,
        "controller": "dofb",
        "tuning": "quanser-robust",
        "travel": "locked",
        "initial": start,
        "steps": steps,
    }
    return parse_scenario(doc, name="curve-coverage"), {f: u(*LINE) for f in FIELDS}


def main(argv: list[str] | None = None) -> int:
    """Fly ``--runs`` runs, fit each, print the coverage of the intervals."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--manoeuvre", choices=tuple(DURATION), default="steps")
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--first-seed", type=int, default=0, help="runs use seeds first .. first + runs - 1")
    args = ap.parse_args(argv)
    base = load_rig(RIG).params().replace(**DAMPING)
    kinds = ("ci95", "ci95_sandwich", "ci95_white")
    hits = {f: dict.fromkeys(kinds, 0) for f in FIELDS}
    worst = dict.fromkeys(FIELDS, 0.0)
    mismatches = 0
    started = time.perf_counter()
    for k in range(args.runs):
        seed = args.first_seed + k
        scenario, lines = draw(np.random.default_rng(seed), args.manoeuvre)
        truth = with_curves(params=base, values=lines)
        r = fly(scenario=scenario, params=truth, quantize=True, noise_deg=NOISE_DEG, seed=seed).result
        run = Run(time=r.time, roll=r["phi_meas"], pitch=r["theta_meas"], V_front=r["V_front"], V_back=r["V_back"])
        steps = {"roll": 2 * math.pi / truth.counts_roll, "pitch": 2 * math.pi / truth.counts_pitch}
        floor = known_floor(step=steps, sigma=math.radians(NOISE_DEG), source="the run's measurement model")
        fit = identify(run=run, base=base, fit=FIELDS, travel="locked", floor=floor)
        assert fit.check is not None  # identify always checks its fit
        mismatches += fit.check.mismatch
        for f in FIELDS:
            error = abs(fit.estimate[f] - lines[f])
            worst[f] = max(worst[f], error / fit.ci95[f])
            for kind in kinds:
                hits[f][kind] += error <= getattr(fit, kind)[f]
        said = ", ".join(f"{f} error {fit.estimate[f] - lines[f]:+.2e} ci95 {fit.ci95[f]:.2e}" for f in FIELDS)
        flag = ", MODEL MISMATCH" if fit.check.mismatch else ""
        print(f"run {k + 1}/{args.runs}: {said} ({fit.seconds:.1f} s{flag})", file=sys.stderr)
    n = args.runs
    lo, hi = (int(scipy.stats.binom.ppf(q, n, 0.95)) for q in (0.025, 0.975))
    print(f"coverage of the 95 % intervals of a curve's lines over {n} runs ({args.manoeuvre}, "
          f"seeds {args.first_seed}..{args.first_seed + n - 1}, {DURATION[args.manoeuvre]:g} s each, quantised, "
          f"{NOISE_DEG} deg noise)")  # fmt: skip
    print(f"  a right 95 % interval covers {lo}..{hi} of {n} (binomial 95 % range)")
    shown = {"ci95": "the interval (sensors)", "ci95_sandwich": "sandwich", "ci95_white": "white-noise"}
    for f in FIELDS:
        counts = ", ".join(f"{shown[k]} {hits[f][k]}/{n} = {hits[f][k] / n:.0%}" for k in kinds)
        print(f"  {f}: {counts}; the largest error {worst[f]:.2f}x its interval")
    print(f"  fits whose residual is far above the floor (MODEL MISMATCH): {mismatches} of {n}")
    print(f"  wall time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
