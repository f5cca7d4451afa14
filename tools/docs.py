"""The generated blocks of ``docs/*.md``: each table of numbers the docs show, computed from the code.

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``. After changing
the code, rewrite the blocks with ``python tools/docs.py`` (from the repository's root) and read
the diff; ``tests/test_docs.py`` fails while any block differs from what the code computes. A
tool of the repository, not of the installed package.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # ``python tools/docs.py`` from a checkout
    sys.path.insert(0, str(ROOT))

from controllers.tuning import DEFAULT_TUNING, load_tuning, tuning_names
from heli_mj.linear.analytic import analytic_model, coupled_model, travel_roll_inertia
from heli_mj.linear.linearize import linearize
from heli_mj.plant import inertia, names
from heli_mj.plant.model import build_model, indices, mass_matrix
from heli_mj.plant.params import Params, describe_fields, preset
from heli_mj.plant.rig import report_chosen
from heli_mj.sim.setup import design_controllers

DOCS = ROOT / "docs"
RNG_SEED = 20261215

# References to the material outside the repository, assembled so that this file does not
# contain them itself.
_OUT = "shared"
FORBIDDEN = (f"../{_OUT}", f"{_OUT}/" + "GUI" + "DE", f"{_OUT}/reference", "quanser-3dof-course-" + "report.txt")
#: The outside guide named as a document (upper case, a word of its own).
FORBIDDEN_WORD = re.compile(r"\b" + "GUI" + r"DE\b")

#: Markdown files whose relative links must resolve.
LINKED = ("README.md", "models/quanser_3dof/README.md")


# --------------------------------------------------------------------------------------
# number formatting


def num(x: float, sig: int = 5) -> str:
    """``x`` to ``sig`` significant digits; scientific (``2.5901e-3``) when tiny or huge."""
    x = float(x)
    if x == 0.0:
        return "0"
    if 1e-2 <= abs(x) < 1e5:
        s = f"{x:#.{sig}g}"
        return s.removesuffix(".")
    mant, exp = f"{x:.{sig - 1}e}".split("e")
    return f"{mant}e{int(exp)}"


def cnum(z: complex, sig: int = 4) -> str:
    """A complex eigenvalue as ``a ± bj`` (its conjugate implied), or a real one."""
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return num(z.real, sig)
    return f"{num(z.real, sig)} ± {num(abs(z.imag), sig)}j"


def eig_text(values: np.ndarray, sig: int = 4) -> str:
    """Eigenvalues sorted by real part, conjugate pairs shown once."""
    out = []
    for z in sorted(np.asarray(values, dtype=complex), key=lambda z: (round(z.real, 9), z.imag)):
        if z.imag < -1e-12 * max(1.0, abs(z)):
            continue
        out.append(cnum(z, sig))
    return ", ".join(out)


def cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return str(text).replace("|", "\\|")


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------
# docs/model.md blocks

#: How the docs write each parameter (a field without an entry is shown by its name).
SYMBOLS = {
    "l_phi": "l_φ",
    "l_theta": "l_θ",
    "K_tau": "K_τ",
    "theta_rest": "θ_rest",
    "motor_pole": "a",
    "K_v_factor": "0.0125 of eq. 12",
}


def params_block() -> str:
    """Every field of :class:`Params`: value, unit, source, valid range (``describe_fields``)."""
    meta = {f.name: f.metadata for f in dataclasses.fields(Params)}
    rows = []
    for r in describe_fields():
        md = meta[r["name"]]
        value = r["default"]
        shown = f"`{value!r}`" if isinstance(value, str) else f"{value:g}"
        rng = r["range"]
        if r["unit"] == "rad":
            shown += f" ({math.degrees(value):.4g}°)"
            ends = [md["lo"], md["hi"]]
            rng += " = " + rng[0] + ", ".join("-inf" if e is None else f"{math.degrees(e):g}°" for e in ends) + rng[-1]
        if not md.get("hard", True):
            rng += " (the report's band; `allow_out_of_range=True` goes past it)"
        rows.append(
            [f"`{r['name']}`", SYMBOLS.get(r["name"], r["name"]), shown, r["unit"], r["source"], rng, r["description"]]
        )
    return table(["field", "symbol", "value", "unit", "source", "valid range", "meaning"], rows)


#: Derived values: formula and unit (a value without an entry shows its name only).
DERIVED = {
    "omega_coll0": ("−M g l_θ sin θ_rest / (K_τ l_boom)", "rad/s"),
    "V_coll0": ("a ω_coll0 / k_coll", "V"),
    "K_v": ("0.0125 ω_coll0 K_τ l_boom", "N s/rad"),
    "rotor_speed_per_volt": ("k_coll / a", "(rad/s)/V"),
    "cyc_mix": ("k_cyc / k_coll", "1"),
    "pitch_natural_frequency": ("sqrt(M g l_θ cos θ_rest / I_yy)", "rad/s"),
    "travel_coupling": ("K_τ l_boom ω_coll0 / I_zz", "1/s²"),
}


def derived_block() -> str:
    """``Params().derived()`` with formulas and units."""
    rows = []
    for name, value in Params().derived().items():
        formula, unit = DERIVED.get(name, ("", ""))
        rows.append([f"`{name}`", formula, num(value), unit])
    return table(["property", "formula", "value", "unit"], rows)


def slip_block() -> str:
    """Eqs. 11-12 as the report prints them against heli-mj's correction."""
    p = Params()
    printed = p.M * p.g * p.l_theta * math.sin(p.theta_rest) / (p.K_tau * p.l_boom)
    rows = [
        ["ω_coll0 (rad/s)", num(printed), num(p.omega_coll0)],
        ["V_coll0 = a ω_coll0 / k_coll (V)", num(p.motor_pole * printed / p.k_coll), num(p.V_coll0)],
        ["K_v = 0.0125 ω_coll0 K_τ l_boom (N s/rad)", num(p.K_v_factor * printed * p.K_tau * p.l_boom), num(p.K_v)],
        [
            "∂ψ̈/∂φ = K_τ l_boom ω_coll0 / I_zz (1/s²)",
            num(p.K_tau * p.l_boom * printed / p.I_zz),
            num(p.travel_coupling),
        ],
    ]
    return table(["quantity", "eq. 11 as printed", "corrected (heli-mj)"], rows)


#: The report's linear model entry by entry: (row state, column state or input) -> formula.
LINEAR_A = {
    ("phi", "phi_dot"): "1",
    ("theta", "theta_dot"): "1",
    ("psi", "psi_dot"): "1",
    ("phi_dot", "phi"): "−m g l_φ / I_xx",
    ("phi_dot", "phi_dot"): "−L_p / I_xx",
    ("phi_dot", "psi_dot"): "−K_v l_h / I_xx",
    ("phi_dot", "omega_cyc"): "K_τ l_h / I_xx",
    ("theta_dot", "theta"): "−M g l_θ cos θ_rest / I_yy",
    ("theta_dot", "theta_dot"): "−M_q / I_yy",
    ("theta_dot", "psi_dot"): "−K_v l_boom / I_yy",
    ("theta_dot", "omega_coll"): "K_τ l_boom / I_yy",
    ("psi_dot", "phi"): "K_τ l_boom ω_coll0 / I_zz",
    ("psi_dot", "psi_dot"): "−K_D l_boom / I_zz",
    ("omega_cyc", "omega_cyc"): "−a",
    ("omega_coll", "omega_coll"): "−a",
}
LINEAR_B = {("omega_cyc", "V_cyc"): "k_cyc", ("omega_coll", "V_coll"): "k_coll"}


def linear_block() -> str:
    """Every entry of the report's Appendix 1 model that has a formula, at nominal and worst damping."""
    nominal, worst = analytic_model(params=Params()), analytic_model(params=preset("worst"))
    s = {n: i for i, n in enumerate(names.STATES)}
    u = {n: i for i, n in enumerate(names.INPUTS)}
    for M, formulas, cols in ((nominal.A, LINEAR_A, s), (nominal.B, LINEAR_B, u)):
        for i, j in zip(*np.nonzero(M), strict=True):
            key = (names.STATES[i], next(k for k, v in cols.items() if v == j))
            if key not in formulas:
                raise AssertionError(f"analytic model entry {key} = {M[i, j]!r} has no formula in tools/docs.py")
    rows = []
    for (r, c), formula in LINEAR_A.items():
        rows.append([f"A[`{r}`, `{c}`]", formula, num(nominal.A[s[r], s[c]]), num(worst.A[s[r], s[c]])])
    for (r, c), formula in LINEAR_B.items():
        rows.append([f"B[`{r}`, `{c}`]", formula, num(nominal.B[s[r], u[c]]), num(worst.B[s[r], u[c]])])
    return table(["entry", "formula", "nominal", "worst case"], rows)


def eigen_block() -> str:
    """Eigenvalues of the full 8-state model: the report's (analytic) and the MuJoCo rig's."""
    rows = []
    for label, pr in (
        ("nominal (L_p = 0.11, M_q = 0.5)", Params()),
        ("worst case (L_p = 0.02, M_q = 0.1)", preset("worst")),
    ):
        rows.append([f"report's model, {label}", eig_text(np.linalg.eigvals(analytic_model(params=pr).A))])
    rows.append(["MuJoCo rig (`mjd_transitionFD`), nominal", eig_text(np.linalg.eigvals(linearize().model.A))])
    return table(["model", "eigenvalues (1/s)"], rows)


def _entry_name(r: str, c: str) -> str:
    acc = {"phi_dot": "φ̈", "theta_dot": "θ̈", "psi_dot": "ψ̈"}[r]
    return f"∂{acc}/∂{_SYM.get(c, c)}"


def coupling_block() -> str:
    """Where the 3-D rig's linearisation differs from the report's planar model."""
    p = Params()
    planar, coupled, fd = analytic_model(params=p), coupled_model(params=p), linearize(params=p).model
    s = {n: i for i, n in enumerate(names.STATES)}
    rows = []
    for r in ("phi_dot", "theta_dot", "psi_dot"):
        for c in names.STATES:
            a, b = planar.A[s[r], s[c]], coupled.A[s[r], s[c]]
            if abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1e-30) or (a == 0.0 and abs(b) < 1e-15):
                continue
            change = f"{100 * (b - a) / abs(a):+.2f} %" if a != 0.0 else "(not in the report)"
            rows.append([_entry_name(r, c), num(a), num(b), change, num(fd.A[fd.state_index(r), fd.state_index(c)])])
    head = [
        "entry",
        "report (planar)",
        "with −m l_boom l_φ",
        "(3-D − planar) / \\|planar\\|",
        "MuJoCo (`mjd_transitionFD`)",
    ]
    model = build_model(params=p, scene=False)
    data = mujoco.MjData(model)
    idx = indices(model)
    t = idx.dof["travel"]
    izz = []
    for deg in (-25.0, 0.0, 20.0):
        mujoco.mj_resetData(model, data)
        data.qpos[idx.qpos["pitch"]] = math.radians(deg)
        mujoco.mj_forward(model, data)
        izz.append(f"{num(mass_matrix(model=model, data=data)[t, t], 4)} at θ = {deg:g}°")
    return (
        f"Travel–roll product of inertia −m l_boom l_φ = {num(travel_roll_inertia(params=p), 4)} kg m². "
        f"Travel inertia M[travel, travel] (kg m², φ = 0): {', '.join(izz)}.\n\n" + table(head, rows)
    )


def _travel_mode(A: np.ndarray) -> complex:
    """The slow travel eigenvalue: the one nearest 0 that is not 0 itself."""
    ev = [z for z in np.linalg.eigvals(A) if abs(z) > 1e-12]
    return min(ev, key=abs)


def rollsign_block() -> str:
    """The travel mode with heli-mj's roll sign and with the opposite one."""
    p = Params()
    A = analytic_model(params=p).A
    s = {n: i for i, n in enumerate(names.STATES)}
    flipped = A.copy()
    flipped[s["psi_dot"], s["phi"]] *= -1.0
    rows = [
        [
            "heli-mj's: +φ tilts the thrust towards +ψ",
            num(A[s["psi_dot"], s["phi"]]),
            cnum(_travel_mode(A)),
            "decays",
        ],
        [
            "the opposite: +φ tilts the thrust towards −ψ",
            num(flipped[s["psi_dot"], s["phi"]]),
            cnum(_travel_mode(flipped)),
            "grows",
        ],
    ]
    for row, M in zip(rows, (A, flipped), strict=True):
        if (_travel_mode(M).real < 0) != (row[3] == "decays"):
            raise AssertionError(f"the travel mode {row[2]} does not {row[3]}")
    return table(["roll convention", "∂ψ̈/∂φ (1/s²)", "travel mode (1/s)", "a travel rate"], rows)


def inertia_block() -> str:
    """The three bodies' mass properties, and the compiled model's joint-space inertia at hover."""
    mp = inertia.mass_properties(params=Params(), chosen=report_chosen())
    rows = []
    for name in ("yoke", "boom", "heli"):
        b = getattr(mp, name)
        rows.append(
            [
                f"`{name}`",
                num(b.mass, 4),
                "(" + ", ".join(num(c, 4) for c in b.com) + ")",
                "(" + ", ".join(num(c, 4) for c in b.inertia) + ")",
            ]
        )
    model = build_model(params=Params(), scene=False)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.KEY_HOVER).id)
    mujoco.mj_forward(model, data)
    Mj = mass_matrix(model=model, data=data)
    d = indices(model).dof
    t, q, r = d["travel"], d["pitch"], d["roll"]
    compiled = (
        f"Compiled model at level hover (`mj_fullM`): M[travel, travel] = {num(Mj[t, t])}, "
        f"M[pitch, pitch] = {num(Mj[q, q])}, M[roll, roll] = {num(Mj[r, r])}, "
        f"M[travel, roll] = {num(Mj[t, r], 4)} kg m²; the other off-diagonal terms are "
        f"{num(max(abs(Mj[t, q]), abs(Mj[q, r])), 1)}."
    )
    return (
        table(["body", "mass (kg)", "centre of mass in the body frame (m)", "principal inertia (kg m²)"], rows)
        + "\n\n"
        + compiled
    )


# --------------------------------------------------------------------------------------
# docs/conventions.md blocks

_SYM = {
    "phi": "φ",
    "theta": "θ",
    "psi": "ψ",
    "phi_dot": "φ̇",
    "theta_dot": "θ̇",
    "psi_dot": "ψ̇",
    "omega_cyc": "ω_cyc",
    "omega_coll": "ω_coll",
}


def states_block() -> str:
    """The report's state vector (:data:`names.STATES`) with its MJCF source and unit."""
    rows = []
    for i, (s, unit) in enumerate(zip(names.STATES, names.STATE_UNITS, strict=True)):
        if s in names.STATE_JOINT:
            what = "velocity" if s.endswith("_dot") else "position"
            src = f"joint `{names.STATE_JOINT[s]}` {what} (`{'qvel' if what == 'velocity' else 'qpos'}`)"
        else:
            sign = "−" if s == "omega_cyc" else "+"
            src = f"(k/a) (act[`{names.ROTOR_FRONT}`] {sign} act[`{names.ROTOR_BACK}`])"
        rows.append([str(i), f"`{s}`", _SYM.get(s, s), src, unit])
    return table(["index", "name", "symbol", "MJCF source", "unit"], rows)


_INPUT_MEANING = {
    "V_cyc": "cyclic voltage: V_front − V_back = (k_cyc/k_coll) V_cyc (eq. 7)",
    "V_coll": "collective voltage: V_front + V_back = V_coll (eq. 8)",
}


def inputs_block() -> str:
    rows = [
        [str(i), f"`{n}`", _INPUT_MEANING.get(n, ""), u]
        for i, (n, u) in enumerate(zip(names.INPUTS, names.INPUT_UNITS, strict=True))
    ]
    return table(["index", "name", "meaning", "unit"], rows)


_CTRL_MEANING = {
    names.ROTOR_FRONT: ("front rotor voltage V_front", "V"),
    names.ROTOR_BACK: ("back rotor voltage V_back", "V"),
    names.TRAVEL_RATE_LOSS: ("the travel rate ψ̇, copied from `qvel` before every step", "rad/s"),
}


def mujoco_block() -> str:
    """The compiled free rig's joints, actuators and sensors, by MuJoCo index."""
    model = build_model(params=Params(), scene=False)
    jrows = []
    for j in range(model.njnt):
        jnt = model.joint(j)
        axis = "(" + ", ".join(f"{a:g}" for a in jnt.axis) + ")"
        if model.jnt_limited[j]:
            lo, hi = (math.degrees(v) for v in jnt.range)
            rng = f"{lo:.4g}° … {hi:.4g}°"
        else:
            rng = "unlimited"
        jrows.append([f"`{jnt.name}`", str(jnt.qposadr[0]), str(jnt.dofadr[0]), axis, rng, f"{jnt.damping[0]:g}"])
    arows = []
    for a in range(model.nu):
        act = model.actuator(a)
        meaning, unit = _CTRL_MEANING.get(act.name, ("", ""))
        limited = bool(model.actuator_ctrllimited[a])
        rng = f"±{act.ctrlrange[1]:g}" if limited else "unlimited"
        act_i = str(model.actuator_actadr[a]) if model.actuator_actadr[a] >= 0 else "none"
        arows.append([str(a), f"`{act.name}`", meaning, unit, rng, act_i, f"{act.gainprm[0]:.6g}"])
    srows = []
    for k in range(model.nsensor):
        sen = model.sensor(k)
        kind = mujoco.mjtSensor(int(sen.type[0])).name.removeprefix("mjSENS_").lower()
        srows.append([str(sen.adr[0]), f"`{sen.name}`", kind, f"`{model.joint(sen.objid[0]).name}`"])
    return "\n\n".join(
        [
            table(["joint", "qpos index", "qvel index", "axis (parent frame)", "range", "damping (N m s/rad)"], jrows),
            table(["ctrl index", "actuator", "control", "unit", "ctrl range", "act index", "gain (N per unit)"], arows),
            table(["sensordata index", "sensor", "type", "joint"], srows),
        ]
    )


# --------------------------------------------------------------------------------------
# docs/controllers.md block


def designs_block() -> str:
    """The shipped report designs on the nominal MuJoCo linearisation (free rig)."""
    p = Params()
    rows = []
    for controller, tuning in (("lqr", "report-lqr"), ("lqservo", "report-lqservo"), ("dofb", "table3")):
        t = load_tuning(tuning)
        designs = design_controllers(controller=controller, tuning=t, params=p, travel="free")
        for axis in names.AXES:
            d = designs[axis]
            w = t.axis(axis)
            if controller == "lqr":
                weights = f"ρ = {w.rho:g}"
                gains = "K = [" + ", ".join(num(k, 4) for k in d.K) + f"], N̄ = {num(d.Nbar, 4)}"
                poles = eig_text(d.poles)
            elif controller == "lqservo":
                weights = f"ρ = {w.rho:g}, q_I = {w.int_penalty:g}"
                gains = "K_x = [" + ", ".join(num(k, 4) for k in d.K_x[0]) + f"], k_I = {num(d.K_i[0, 0], 4)}"
                poles = eig_text(d.poles)
            else:
                weights = f"ρ = {w.rho:g}, q_I = {w.int_penalty:g}, R_ww = {w.r_ww:g}, R_vv = {w.r_vv:g}"
                gains = (
                    "K_x = ["
                    + ", ".join(num(k, 4) for k in d.servo.K_x[0])
                    + f"], k_I = {num(d.servo.K_i[0, 0], 4)}; L = ["
                    + ", ".join(num(k, 4) for k in d.L[:, 0])
                    + "]"
                )
                poles = f"regulator {eig_text(d.regulator_poles)}; estimator {eig_text(d.estimator_poles)}"
            rows.append([f"{controller} (`{tuning}`)", axis, weights, gains, poles])
    return table(["design (tuning)", "axis", "weights", "gains", "closed-loop poles (1/s)"], rows)


def tunings_block() -> str:
    """Every shipped tuning file's weights, per axis."""
    keys = (("rho", "ρ"), ("int_penalty", "q_I"), ("r_ww", "R_ww"), ("r_vv", "R_vv"), ("r_dd", "R_dd"))
    rows = []
    for name in tuning_names():
        t = load_tuning(name)
        cells = []
        for axis in names.AXES:
            w = t.axis(axis)
            given = [(k, sym) for k, sym in keys if getattr(w, k, None) is not None and (k != "r_dd" or w.r_dd > 0)]
            cells.append(", ".join(f"{sym} = {getattr(w, k):g}" for k, sym in given))
        rows.append([f"`{name}`" + (" (default)" if name == DEFAULT_TUNING else ""), *cells])
    return table(["tuning", "roll", "pitch"], rows)


# --------------------------------------------------------------------------------------
# the blocks and their files

BLOCKS: dict[str, tuple[str, Callable[[], str]]] = {
    "params": ("model.md", params_block),
    "derived": ("model.md", derived_block),
    "slip": ("model.md", slip_block),
    "linear": ("model.md", linear_block),
    "eigen": ("model.md", eigen_block),
    "coupling": ("model.md", coupling_block),
    "inertia": ("model.md", inertia_block),
    "states": ("conventions.md", states_block),
    "inputs": ("conventions.md", inputs_block),
    "mujoco": ("conventions.md", mujoco_block),
    "rollsign": ("conventions.md", rollsign_block),
    "designs": ("controllers.md", designs_block),
    "tunings": ("controllers.md", tunings_block),
}

_MARK = re.compile(r"<!-- ([a-z0-9-]+):(start|end) -->")


def block_body(text: str, name: str) -> str:
    """The text between ``<!-- name:start -->`` and ``<!-- name:end -->`` (stripped)."""
    m = re.search(rf"<!-- {re.escape(name)}:start -->\n(.*?)<!-- {re.escape(name)}:end -->", text, flags=re.DOTALL)
    if m is None:
        raise KeyError(f"no block {name!r} (<!-- {name}:start --> ... <!-- {name}:end -->)")
    return m.group(1).strip("\n")


def write_blocks() -> list[str]:
    """Rewrite every generated block in ``docs/`` from the code; returns the files changed."""
    changed = []
    for fname in sorted({f for f, _ in BLOCKS.values()}):
        path = DOCS / fname
        text = old = path.read_text(encoding="utf-8")
        for name, (f, render) in BLOCKS.items():
            if f != fname:
                continue
            old_body = block_body(text, name)  # the markers must exist
            start, end = f"<!-- {name}:start -->\n", f"<!-- {name}:end -->"
            before = start + (old_body + "\n" if old_body else "")
            text = text.replace(before + end, start + render() + "\n" + end, 1)
        if text != old:
            tmp = path.with_suffix(".md.tmp")
            tmp.write_text(text, encoding="utf-8")
            tmp.replace(path)
            changed.append(str(path.relative_to(ROOT)))
    return changed


if __name__ == "__main__":
    done = write_blocks()
    print("rewrote " + ", ".join(done) if done else "every block is current")
