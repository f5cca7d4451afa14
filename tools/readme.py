"""Regenerating the README's measured blocks from the code (never pasted by hand).

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``.
``python tools/readme.py [--block NAME ...]`` (from the repository's root) recomputes each
block and rewrites ``README.md`` atomically. A tool of the repository, not of the installed
package.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from heli_mj.files import atomic_path

__all__ = ["BLOCKS", "design_table_block", "replace_block", "run_table_block", "update_readme"]


def replace_block(*, text: str, name: str, body: str) -> str:
    """``text`` with block ``name``'s content replaced by ``body`` (``ValueError`` if the markers are missing)."""
    pattern = re.compile(rf"(<!-- {re.escape(name)}:start -->\n)(.*?)(<!-- {re.escape(name)}:end -->)", re.DOTALL)
    if not pattern.search(text):
        raise ValueError(f"the README has no block {name!r} (<!-- {name}:start --> ... <!-- {name}:end -->)")
    return pattern.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(3), text, count=1)


def run_table_block() -> str:
    """The ``heli-mj run`` metrics table of every Table 2 case on both rigs, as a code block."""
    from heli_mj.sim.cases import fly
    from heli_mj.sim.scenario import table2_names
    from heli_mj.tables import metrics_table

    cases = [fly(scenario=n, travel=rig) for rig in ("locked", "free") for n in table2_names()]
    return "```\n" + metrics_table(cases=cases) + "\n```"


#: The cases the Other rigs section flies on Quanser's standard rig: the report's DOFB on the locked
#: rig, the coupled travel DOFB on the free rig (scenario, travel).
STANDARD_RIG_CASES = (
    ("roll+15", "locked"),
    ("pitch+15", "locked"),
    ("pitch+15-roll20", "locked"),
    ("travel+30", "free"),
    ("travel+90-pitch+10", "free"),
    ("pitch+15-travel-held", "free"),
)


def standard_rig_block() -> str:
    """Quanser's standard rig designed for and flown (``heli-mj simulate SCENARIO --rig quanser-standard``)."""
    from heli_mj.plant.rig import load_rig
    from heli_mj.sim.cases import fly
    from heli_mj.tables import metrics_table

    p = load_rig("quanser-standard").params()
    cases = [fly(scenario=n, travel=travel, params=p) for n, travel in STANDARD_RIG_CASES]
    # The locked cases again with the tuning searched for this rig (heli-mj tune --rig quanser-standard).
    tuned = [
        fly(scenario=n, travel=travel, params=p, tuning="quanser-robust")
        for n, travel in STANDARD_RIG_CASES
        if travel == "locked"
    ]
    return (
        "Shipped tunings:\n\n```\n"
        + metrics_table(cases=cases)
        + "\n```\n\nThe locked cases with `--tuning quanser-robust`:\n\n```\n"
        + metrics_table(cases=tuned)
        + "\n```"
    )


def _sci(x: float, sig: int = 5) -> str:
    """``x`` to ``sig`` significant digits, as ``2.5901e-3`` below 0.01."""
    if abs(x) >= 1e-2:
        return f"{x:#.{sig}g}".removesuffix(".")
    mant, exp = f"{x:.{sig - 1}e}".split("e")
    return f"{mant}e{int(exp)}"


def _minus(x: float, spec: str) -> str:
    """``x`` formatted with ``spec`` and a typographic minus (as the README's tables write it)."""
    return format(x, spec).replace("-", "\u2212")


def coupling_block() -> str:
    """The Conventions section's derived values (params.py) and the travel mode with each roll sign."""
    import numpy as np

    from heli_mj.linear.analytic import analytic_model
    from heli_mj.plant import names
    from heli_mj.plant.params import Params

    p = Params()
    A = analytic_model(params=p).A.copy()
    s = {n: i for i, n in enumerate(names.STATES)}
    A[s["psi_dot"], s["phi"]] *= -1.0  # the opposite roll sign
    flipped = min((z for z in np.linalg.eigvals(A) if abs(z) > 1e-12), key=abs)
    return (
        f"With this roll sign the travel coupling is `∂ψ̈/∂φ = +K_τ l_boom ω_coll0 / I_zz = "
        f"+{_sci(p.travel_coupling)} 1/s²`,\n"
        "and the report's K_v thrust loss damps travel. (With the opposite roll sign the same equations\n"
        f"give a travel mode at {flipped.real:+.2g} 1/s: the sign is physics, not cosmetics.)\n\n"
        "The report's eq. 11 has a sign slip (ω_coll0 comes out negative); holding the boom level needs\n"
        f"positive thrust, `ω_coll0 = −M g l_θ sin θ_rest /(K_τ l_boom) = {_sci(p.omega_coll0)} rad/s`,\n"
        f"`V_coll0 = {_sci(p.V_coll0)} V`, `K_v = {_sci(p.K_v)} N s/rad`."
    )


def trim_block() -> str:
    """The hover trims the model section quotes (``heli-mj trim``), level and at pitch 10 deg, roll 20 deg."""
    import math

    from heli_mj.plant.params import Params
    from heli_mj.plant.trim import hover_trim

    level = hover_trim()
    tilted = hover_trim(pitch=math.radians(10.0), roll=math.radians(20.0), travel="free")
    return (
        f"Hover trim (`heli-mj trim`): at level, `V_coll = {level.V_coll:.6f} V` (the corrected eq. 11,\n"
        f"[docs/model.md](docs/model.md): {_sci(Params().V_coll0)} V), `V_cyc = {round(level.V_cyc, 9) + 0.0:g}`, "
        f"residual |qacc| {level.residual_qacc:.0e} rad/s².\n"
        f"At pitch 10°, roll 20° on the free rig: `V_cyc = {tilted.V_cyc:.4f} V`, `V_coll = {tilted.V_coll:.4f} V`,\n"
        f"and travel accelerates at {tilted.travel_qacc:.3f} rad/s² (the tilted thrust turns the rig; no trim\n"
        "can stop that, the trim reports it)."
    )


#: The linearisation table's rows: (row state, column state or input, label, why the models differ).
LINEARIZATION_ROWS: tuple[tuple[str, str, str, str], ...] = (
    ("phi_dot", "phi", "∂φ̈/∂φ", "travel–roll product of inertia −m l_boom l_φ"),
    ("phi_dot", "phi_dot", "∂φ̈/∂φ̇", "integrator, O(h)"),
    ("phi_dot", "psi_dot", "∂φ̈/∂ψ̇", ""),
    ("phi_dot", "omega_cyc", "∂φ̈/∂ω_cyc", ""),
    ("theta_dot", "theta", "∂θ̈/∂θ", ""),
    ("theta_dot", "theta_dot", "∂θ̈/∂θ̇", ""),
    ("theta_dot", "psi_dot", "∂θ̈/∂ψ̇", ""),
    ("theta_dot", "omega_coll", "∂θ̈/∂ω_coll", ""),
    ("psi_dot", "phi", "∂ψ̈/∂φ", "travel–roll product of inertia"),
    ("psi_dot", "phi_dot", "∂ψ̈/∂φ̇", "travel–roll product of inertia: travel feels the roll damping torque"),
    (
        "phi_dot",
        "V_cyc",
        "∂φ̈/∂V_cyc",
        (
            "MuJoCo applies a control one step later (force from the activation at the start of the step); "
            "the logarithm renders it as −(h/2)·A·B"
        ),
    ),
)


def linearization_block() -> str:
    """``heli-mj linearize`` at nominal damping: the entries either model has, and the kinematic rows."""
    import numpy as np

    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize

    lm, report = linearize().model, analytic_model()
    s = {n: i for i, n in enumerate(lm.states)}
    u = {n: i for i, n in enumerate(lm.inputs)}

    def entry(model: Any, row: str, col: str) -> float:
        return float(model.A[s[row], s[col]] if col in s else model.B[s[row], u[col]])

    rows = [
        "| entry | MuJoCo | report (sign-fixed) | difference | why |",
        "|---|---|---|---|---|",
    ]
    for row, col, label, why in LINEARIZATION_ROWS:
        a, b = entry(lm, row, col), entry(report, row, col)
        if b != 0.0:
            diff = f"{_minus(100 * (a - b) / abs(b), '+.2f')} %"
        else:
            scale = float(np.max(np.abs(np.hstack([lm.A[s[row]], lm.B[s[row]]]))))
            diff = f"({100 * abs(a) / scale:.1f} % of its row)"
        rows.append(f"| {label} | {_minus(a, '.6g')} | {_minus(b, '.6g')} | {diff} | {why} |".replace("|  |", "| |"))
    gains = [(entry(lm, "omega_cyc", "V_cyc"), entry(report, "omega_cyc", "V_cyc"))]
    gains.append((entry(lm, "omega_coll", "V_coll"), entry(report, "omega_coll", "V_coll")))
    worst = max(abs(a - b) / abs(b) for a, b in gains)
    diff = "< 0.001 %" if worst < 1e-5 else f"{100 * worst:.3f} %"
    rows.append(
        f"| ∂ω_cyc/∂V_cyc, ∂ω_coll/∂V_coll | {', '.join(f'{a:.3f}' for a, _ in gains)} "
        f"| {', '.join(f'{b:g}' for _, b in gains)} | {diff} | |"
    )
    kinematic = entry(lm, "phi", "phi_dot")
    return "\n".join(rows) + f"\n\nKinematic rows read {kinematic:.3f} instead of 1 (semi-implicit Euler, O(h))."


def _eigenvalues(values: list[list[float]]) -> str:
    """Eigenvalues ``[re, im]`` by real part, 4 significant digits, a conjugate pair once (``a ± bj``)."""
    out = []
    for x, y in sorted(values, key=lambda z: (z[0], abs(z[1]))):
        if y < 0.0:
            continue  # shown with its conjugate
        text = format(x, ".1g" if abs(x) < 1e-3 else ".4g").replace("e-0", "e-")
        real = "0" if x == 0.0 else text.replace("-", "\u2212")
        out.append(f"{real} ± {abs(y):.4g}j" if y > 0.0 else real)
    return ", ".join(out)


#: The analysis table's rows: system (``analyze_all`` key) -> its label.
ANALYSIS_ROWS = {
    "full": "full (8 states)",
    "roll": "roll (φ, φ̇, ω_cyc)",
    "pitch": "pitch (θ, θ̇, ω_coll)",
    "travel": "travel (ψ, ψ̇; driven by φ)",
}


def analysis_block() -> str:
    """The Appendix 2 analysis of the MuJoCo linearisation at nominal damping (PBH verdicts, eigenvalues)."""
    from heli_mj.linear.analysis import analyze_all
    from heli_mj.linear.linearize import linearize
    from heli_mj.plant.params import Params

    result = analyze_all(model=linearize().model)
    rows = [
        "| system | eigenvalues (MuJoCo, nominal) | stable | controllable | observable | stabilisable | detectable |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, label in ANALYSIS_ROWS.items():
        a = result[key]
        eig = _eigenvalues(a.eigenvalues)
        if key == "travel" and Params().K_D == 0.0:
            eig += " (K_D = 0: a double integrator)"
        flags = [a.stable, a.controllable, a.observable, a.stabilizable, a.detectable]
        rows.append(f"| {label} | {eig} | " + " | ".join("yes" if f else "**no**" for f in flags) + " |")
    full = result["full"]
    slow = max((x for x, y in full.eigenvalues if y == 0.0 and x < 0.0), default=float("nan"))
    pitch_complex = any(y != 0.0 for _, y in result["pitch"].eigenvalues)
    at_zero = any(x == 0.0 and y == 0.0 for x, y in full.eigenvalues)
    verdict = "not asymptotically stable, only stabilisable" if not full.stable else "asymptotically stable"
    return "\n".join(rows) + (
        "\n\nThe report says all eigenvalues are negative real: "
        f"{'the pitch pair is complex' if pitch_complex else 'the pitch eigenvalues are real'}"
        f"{' and travel adds an' if at_zero else ''}\n"
        f"{'eigenvalue at 0 ' if at_zero else ''}(and one at {_minus(slow, '.2g')} from the K_v damping), "
        f"so the full model is\n{verdict}."
    )


def controller_notes_block() -> str:
    """The Controllers section's findings on the analytic linear model (the plant the controller tests use)."""
    import math

    import numpy as np
    import scipy.optimize

    from controllers.analysis import design_axis, step_metrics
    from controllers.output_feedback import dofb
    from controllers.regulator import lqr
    from controllers.tuning import load_tuning, tuning_names
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.plant.params import L_P_RANGE, Params

    def roll_plant(lp: float) -> Any:
        return analytic_model(params=Params(L_p=lp)).subsystem("roll").ss()

    table3 = dofb(plant=roll_plant(Params().L_p), tuning=load_tuning("table3").roll)

    def closed_loop_poles(lp: float) -> Any:
        """Table 3's roll compensator (designed at nominal) closed around the plant at ``lp``."""
        c, true = table3.compensator, roll_plant(lp)
        A = np.block([[true.A, true.B @ c.C], [c.B[:, 1:] @ true.C, c.A]])
        return np.linalg.eigvals(A)

    worst = closed_loop_poles(L_P_RANGE[0])
    top = worst[np.argmax(worst.real + 1e-9 * np.abs(worst.imag))]
    edge = scipy.optimize.brentq(lambda lp: float(np.max(closed_loop_poles(lp).real)), L_P_RANGE[0], Params().L_p)
    analytic = analytic_model()
    phase, downward = [], {}
    for name in tuning_names():
        tuning = load_tuning(name)
        if tuning.rig != "report":  # the report's analytic model describes the report's rig only
            continue
        for controller in ("lqr", "lqservo"):
            for axis in ("roll", "pitch"):
                d = design_axis(plant=analytic.subsystem(axis).ss(), controller=controller, tuning=tuning.axis(axis))
                assert d.margins is not None
                phase.append(d.margins.phase_margin_deg)
                downward[(name, controller, axis)] = d.margins.gain_margin_db
    servo = load_tuning("report-lqservo").pitch
    rho = load_tuning("report-lqr").roll.rho
    step = step_metrics(closed_loop=lqr(plant=analytic.subsystem("roll").ss(), rho=rho).closed_loop)
    return (
        "The DOFB's margins are modest (LQG designs have no guaranteed margins): worth knowing before\n"
        "adding delay or gain error. The Table 3 roll DOFB, designed at nominal damping, is **unstable on\n"
        f"the worst-case roll plant** (L_p = {L_P_RANGE[0]:g}: closed-loop poles {top.real:+.3f} ± "
        f"{abs(top.imag):.2f}j; stable down to about\n"
        f"L_p = {edge:.2f}), while `report-dofb-first` stays stable over the whole range (tested in\n"
        "`tests/test_controllers_dofb.py`). The full-state loops keep LQR's guaranteed margins: infinite\n"
        f"upward gain margin and at least 60° of phase margin (measured {min(phase):.1f}–{max(phase):.1f}°); "
        "where python-control\n"
        "finds a downward gain margin it is beyond the −6 dB LQR guarantees "
        f"({_minus(downward[('report-lqservo', 'lqservo', 'pitch')], '.1f')} dB on the report's\n"
        f"LQ servo pitch loop, ρ = {servo.rho:g}, penalty {servo.int_penalty:g}). The report's LQR claim holds on "
        f"the linear model: ρ = {rho:g}\n"
        f"settles a {math.degrees(step.step_size):g}° roll step in {step.settling_time_s:.3f} s (2 %) with "
        f"|V_cyc| ≤ {step.peak_input_V:.3f} V (at t = 0, N̄ r)."
    )


def run_notes_block() -> str:
    """The paragraphs reading the run table: locked against linear, the free rig's spin-up, the figures' runs."""
    from heli_mj.report.experiments import table2_experiment
    from heli_mj.sim.cases import fly

    runs = table2_experiment()
    locked = [r for (_, rig), r in runs.items() if rig == "locked"]
    verdict = (
        "every"
        if all(r.case.metrics.passed for r in locked)
        else f"{sum(r.case.metrics.passed for r in locked)} of {len(locked)}"
    )
    rms = max(r.rms for r in locked)

    def free(name: str) -> Any:
        return runs[(name, "free")].case

    roll15, roll15p, tilted = free("roll+15"), free("roll+15-pitch10"), free("pitch+15-roll20")
    held_s = roll15.scenario.duration - max(st.time for st in roll15.scenario.steps)
    pitch_ref = tilted.metrics.axes["pitch"].reference_deg
    lqr = fly(scenario="lqr-roll20").metrics
    servo = fly(scenario="lqservo-pitch20").metrics
    return (
        f"**What the numbers say.** On the locked rig (the report's assumption) {verdict} Table 2 case meets\n"
        "every spec, and the response follows the linear closed-loop prediction of the same design to\n"
        f"within {100 * rms:.1f} % RMS of the step (tested, whole trajectories). On the free rig the report's\n"
        "decoupled design does what it must: a held roll tilts the thrust, the rig spins up\n"
        f"({roll15.metrics.axes.travel.max_rate_deg_s:.1f} °/s after {held_s:g} s at "
        f"{roll15.metrics.axes['roll'].reference_deg:g}° roll, {tilted.metrics.axes.travel.max_rate_deg_s:.0f} °/s "
        f"at {tilted.metrics.axes['roll'].reference_deg:g}° roll), and travel rate acts on the plant through the K_v thrust\n"
        "loss and the centrifugal terms of the 3-D rig. The roll loop's single integrator cannot cancel a\n"
        f"disturbance that grows with the travel rate, leaving {roll15.metrics.axes['roll'].steady_state_error_deg:.2f}° "
        f"({roll15p.metrics.axes['roll'].steady_state_error_deg:.1f}° with the boom at "
        f"{roll15p.metrics.axes['pitch'].reference_deg:g}°) of roll\n"
        f"error; with the heli held at {tilted.metrics.axes['roll'].reference_deg:g}° roll the spinning rig pulls the "
        "boom down and the pitch loop\n"
        f"ends {tilted.metrics.axes['pitch'].steady_state_error_deg:.1f}° short of its {pitch_ref:g}° reference. "
        "The report's claim that Table 3 \"resulted in optimal\n"
        'performance of the Quanser system in all test conditions" holds on the locked rig only; a\n'
        "travel controller is what the real rig needs: the coupled `travel-*` designs (see *Flying the free rig*)\n"
        "command pitch and travel with roll as the inner variable, and the table marks these cases n/a.\n\n"
        f"The report's LQR figure (`lqr-roll20`, ρ = 0.02): settles in {lqr.axes['roll'].settling_time_s:.2f} s with "
        f"|V_cyc| ≤ {lqr.peak_V_cyc:.2f} V on\n"
        "the locked rig (the report: about 1.5 s within ±5 V). The LQ servo figure (`lqservo-pitch20`):\n"
        f"{'zero' if servo.axes['pitch'].steady_state_error_deg < 0.05 else 'a'} steady-state error, settles in "
        f"{servo.axes['pitch'].settling_time_s:.2f} s."
    )


def design_table_block() -> str:
    """``heli-mj design`` (DOFB, Table 3, the free rig's MuJoCo linearisation, nominal) as a markdown table."""
    from controllers.analysis import design_axis
    from controllers.tuning import load_tuning
    from heli_mj.linear.linearize import linearize
    from heli_mj.tables import design_markdown

    lm = linearize(travel="free").model
    tuning = load_tuning("table3")
    designs = {
        axis: design_axis(plant=lm.subsystem(axis).ss(), controller="dofb", tuning=tuning.axis(axis)).as_dict()
        for axis in ("roll", "pitch")
    }
    return design_markdown(designs=designs)


def gallery_block() -> str:
    """``heli-mj report``'s gallery: a few figures and the claims; rebuilds ``docs/gallery/``."""
    from heli_mj.report import gallery_block as block

    return block(out_dir=Path("docs/gallery"))


def robustness_block() -> str:
    """The README's reading of the report's robustness study (``docs/gallery/report.json``, from the gallery block)."""
    import json

    from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE
    from heli_mj.report.robustness import unstable_pair_text

    rows = json.loads(Path("docs/gallery/report.json").read_text())["robustness"]
    passed, total = sum(r["passed"] for r in rows), sum(r["points"] for r in rows)
    overshoot = max(r["worst_overshoot_pct"] for r in rows if r["axis"] == "roll")
    lp, mq = L_P_RANGE[0], M_Q_RANGE[0]
    pitch_unsettled = all(
        any("pitch_settled_before_end_s" in f["reason"] for f in r["failures"] if f["M_q"] == mq)
        for r in rows
        if r["axis"] == "pitch" and r["rig"] == "locked"
    )
    pair = unstable_pair_text().replace("+-", "±")
    return (
        "**Robustness.** The Table 3 design, made at nominal damping, fails wherever "
        f"L_p = {lp:g} (the\n"
        f"worst-case roll damping): its roll loop is linearly unstable there (poles {pair}), the\n"
        f"roll oscillates into the stops (overshoot {overshoot:.0f} % on the roll steps); a held roll axis "
        "stays quiet\n"
        "on the locked rig only because nothing excites it, and those points are counted as failed."
        + (f" At\nM_q = {mq:g} the pitch loop does not settle within the run." if pitch_unsettled else "")
        + f" {passed} of {total} runs of the study pass\n"
        "(`docs/gallery/report.md`, heat maps `robustness-locked.png`, `robustness-free.png`)."
    )


STILL = Path("docs/gallery/still-pitch+15-roll20-free.png")


def still_block() -> str:
    """A still from the video of ``pitch+15-roll20`` on the free rig (t = 12 s), rendered by the video code."""
    from heli_mj.media.video import render_still
    from heli_mj.plant.model import build_model
    from heli_mj.sim.cases import fly

    case = fly(scenario="pitch+15-roll20", travel="free")
    scene = build_model(params=case.info.params, travel="free")
    STILL.parent.mkdir(parents=True, exist_ok=True)
    render_still(result=case.result, path=STILL, time_s=12.0, model=scene, width=800, height=450)
    return (
        f"![a frame of the pitch+15-roll20 video, free rig, t = 12 s]({STILL.as_posix()})\n\n"
        "*A frame of `heli-mj simulate pitch+15-roll20 --travel free --video x.mp4` at t = 12 s "
        "(the tracking camera rides on the yoke, so the rig seems still while the room turns: the held "
        "20° roll has spun the rig up).*"
    )


BENCH_RESULTS = Path("benchmarks/results.txt")

#: Rows of benchmarks/results.txt shown in the README: (row label, start of its measurement text, shown as).
_BENCH_ROWS: tuple[tuple[str, str, str], ...] = (
    ("(a)", "mujoco.rollout, 1 model, 1 thread", "physics floor: `mujoco.rollout`, 1 thread"),
    ("(a)", "mujoco.rollout, 256 initial states, 2 threads", "physics floor: `mujoco.rollout`, 256 states, 2 threads"),
    ("(b)", "simulate(roll+15, free), 20 s, DOFB", "`simulate()` of a 20-s DOFB run (build, trim, design, fly)"),
    ("(b)", "the compiled loop alone", "the compiled closed loop alone, per step"),
    ("(c)", "per simulation-step", "`simulate_batch` of 256 plants, per sim-step, 2 cores"),
    ("(sweep)", "sweep(pitch+15, samples=1000)", "`sweep` of 1000 x 20-s runs, 2 cores"),
    ("(d)", "python-control input_output_response, one combined", "python-control `input_output_response`, one run"),
    ("(f)", "record() of the 20-s run", "rerun recording of the 20-s run"),
    ("(f)", "per frame", "video frame, 640x480 (render, overlay, encode)"),
    ("(g)", "compile the kernel, empty cache", "compiling the kernel (empty cache)"),
    (
        "(g)",
        "heli-mj simulate roll+15 --travel free (20 s), fresh process, warm cache",
        "`heli-mj simulate` in a fresh process, warm cache",
    ),
)

#: Ratio lines of benchmarks/results.txt shown in the README (by a phrase each contains).
_BENCH_RATIOS: tuple[str, ...] = (
    "(c) batch per sim-step / rollout batch",
    "2-thread rollout of its steps",
)


def benchmark_block() -> str:
    """The benchmark's key rows and every target, as ``benchmarks/bench.py`` last wrote them (never retyped)."""
    text = BENCH_RESULTS.read_text(encoding="utf-8")
    lines = text.splitlines()
    machine = next(line for line in lines if line.startswith("machine:"))[len("machine:") :].strip()
    load = next(line for line in lines if line.startswith("load average"))
    rows = ["| measurement | best | median | unit |", "|---|---|---|---|"]
    for label, start, shown in _BENCH_ROWS:
        hit = next((ln for ln in lines if ln.startswith(label) and ln[len(label) :].strip().startswith(start)), None)
        if hit is None:
            raise ValueError(f"{BENCH_RESULTS}: no row {label} {start!r}; rerun python benchmarks/bench.py")
        m = re.search(r"\s(\d[\d,.]*)\s+(\d[\d,.]*)?\s+(\S+/\S+|\S+)\s+\d+\s", hit[len(label) + len(start) + 1 :])
        if m is None:
            raise ValueError(f"{BENCH_RESULTS}: cannot read the figures of {hit!r}")
        rows.append(f"| {shown} | {m.group(1)} | {m.group(2) or ''} | {m.group(3)} |")
    at = lines.index("targets")
    targets = ["| target | measured | verdict |", "|---|---|---|"]
    for ln in lines[at + 1 :]:
        m = re.match(r"\s+(.*?)\s{2,}(\S+ [<>]= \S+)\s+(.*?)\s{2,}(PASS|MISS by \S+)\s*(.*)$", ln)
        if m is None:
            continue
        note = f" ({m.group(5).strip()})" if m.group(5).strip() else ""
        targets.append(f"| {m.group(1)} | {m.group(2)} {m.group(3)} | {m.group(4)}{note} |")
    ratios = ["| ratio | value |", "|---|---|"]
    at_r = lines.index("ratios")
    for ln in lines[at_r + 1 : at]:
        m = re.match(r"\s+(.*?)\s{2,}(\S+)\s*$", ln)
        if m is not None and any(key in m.group(1) for key in _BENCH_RATIOS):
            ratios.append(f"| {m.group(1)} | {m.group(2)} |")
    return (
        f"Measured by `python benchmarks/bench.py` (every row in one run; the full output, ratios and notes in "
        f"[benchmarks/results.txt](benchmarks/results.txt)) on {machine}; {load}.\n\n"
        + "\n".join(rows)
        + "\n\n"
        + "\n".join(targets)
        + "\n\n"
        + "\n".join(ratios)
    )


#: Block name -> the function that computes its content.
BLOCKS: dict[str, Callable[[], str]] = {
    "coupling": coupling_block,
    "trim": trim_block,
    "linearization": linearization_block,
    "analysis": analysis_block,
    "design-table": design_table_block,
    "controller-notes": controller_notes_block,
    "run-table": run_table_block,
    "standard-rig": standard_rig_block,
    "run-notes": run_notes_block,
    "gallery": gallery_block,
    "robustness": robustness_block,
    "still": still_block,
    "benchmark": benchmark_block,
}


def update_readme(*, path: Path, names: list[str] | None = None) -> list[str]:
    """Recompute the named blocks (default all) in ``path``; returns the names updated."""
    text = path.read_text()
    chosen = names or list(BLOCKS)
    for name in chosen:
        if name not in BLOCKS:
            raise ValueError(f"unknown README block {name!r}; valid: {', '.join(BLOCKS)}")
        text = replace_block(text=text, name=name, body=BLOCKS[name]())
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return chosen


def main(argv: list[str] | None = None) -> int:
    """``python tools/readme.py [--file README.md] [--block NAME ...]``."""
    import argparse
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(description="regenerate the README's measured blocks from the code")
    parser.add_argument("--file", default="README.md")
    parser.add_argument("--block", action="append", default=None, choices=list(BLOCKS), help="only this block")
    args = parser.parse_args(argv)
    path = Path(args.file)
    if not path.is_file():
        parser.error(f"--file {args.file!r} does not exist; pass the project's README.md")
    done = update_readme(path=path, names=args.block or None)
    print(f"updated {', '.join(done)} in {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
