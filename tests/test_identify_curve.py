"""``identify --fit`` of a thrust curve's coefficients (issue 24, item 5): the curve fields of a curve rig, a run
flown on a rig with known coefficients identified back to them within their intervals, the fitted rig file
written and flown, and ``K_f`` (only the curves' secant) refused by name.

The rigs are Quanser's standard rig (which the shipped designs fly) with its ``K_f V`` thrust written as a curve:
a ``piecewise`` curve (the benchmark's form, C1 at +-1 V, 0.1188 N/V on its lines) and a ``table``. The benchmark
rig itself cannot be flown by a linear design (``B = 0`` at level hover: docs/thrust-curves.md).
"""

from __future__ import annotations

import csv
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from heli_mj.cli import main
from heli_mj.errors import InputError, RigError
from heli_mj.logs import Run
from heli_mj.plant.curve_fields import curve_document, curve_fields, unseen, with_curves, without_moved
from heli_mj.plant.fit_check import known_floor
from heli_mj.plant.identify import REQUIRED_COLUMNS, Progress, identify
from heli_mj.plant.rig import load_rig, parse_rig
from heli_mj.plant.rig_edit import dump_rig
from heli_mj.sim.cases import fly

#: The truth the piecewise runs are flown with: each rotor's negative line (where Quanser's rig hovers, -8 V)
#: moved from the file's 0.1188 N/V.
TRUE_LIN_NEG = {"thrust.front.lin_neg": 0.13, "thrust.back.lin_neg": 0.11}


#: The run: a roll step, then a pitch step, on the locked rig (8 s). A manoeuvre of steps is what the intervals
#: are measured on (docs/identify.md: a long hold at one attitude, 19 s of a roll step alone, gives intervals of
#: the curve's lines that are too narrow).
STEPS = """description = "identification: a roll step, then a pitch step, on the locked rig"
duration_s = 8.0
controller = "dofb"
tuning = "quanser-robust"
travel = "locked"

[[steps]]
axis = "roll"
size_deg = 15.0
time_s = 0.5

[[steps]]
axis = "pitch"
size_deg = 10.0
time_s = 4.0
"""


#: The flyable curve rig: Quanser's standard rig with its K_f V as a C1 piecewise curve (lines of 0.1188 N/V).
CURVE_RIG = Path(__file__).parent / "data" / "quanser-standard-curve.toml"


def _q(value: float | list[float], unit: str) -> dict:
    return {"value": value, "unit": unit, "source": "test"}


def _curve_doc() -> dict:
    return tomllib.loads(CURVE_RIG.read_text())


def _table() -> dict:
    return {
        "form": "table",
        "voltage": _q([-24.0, -10.0, -4.0, 0.0, 4.0, 24.0], "V"),
        "force": _q([-2.9, -1.15, -0.42, 0.0, 0.45, 2.95], "N"),
    }


def _table_doc() -> dict:
    """The curve rig with a table curve on both rotors."""
    doc = _curve_doc()
    doc["thrust"] = {"model": "curve", "front": _table(), "back": _table()}
    return doc


def test_a_curve_rig_has_its_curve_fields_and_no_k_f():
    piecewise = parse_rig(_curve_doc(), where="<piecewise>")
    table = parse_rig(_table_doc(), where="<table>")
    fields = curve_fields(rig=piecewise)
    assert fields["thrust.front.scale"] == 1.0
    assert fields["thrust.back.lin_neg"] == pytest.approx(0.1188)
    assert fields["thrust.front.v_pos"] == 1.0
    assert not any("offset" in f for f in fields)  # the offsets follow from continuity
    assert set(curve_fields(rig=table)) == {"thrust.front.scale", "thrust.back.scale"}
    assert curve_fields(rig=load_rig("quanser-standard")) == {}
    assert curve_fields(rig=None) == {}


def test_a_fit_moves_the_curve_as_one_continuous_increasing_curve():
    base = parse_rig(_curve_doc(), where="<piecewise>").params()
    moved = with_curves(params=base, values={"thrust.front.lin_neg": 0.13, "thrust.back.scale": 0.9})
    assert moved.rig is not None
    front, back = moved.rig.thrust.front, moved.rig.thrust.back
    old = base.rig.thrust.front
    assert front.force(-1.0) == pytest.approx(old.force(-1.0), abs=1e-12)  # the quadratic kept, joined at -1 V
    assert front.slope(-5.0) == pytest.approx(0.13)
    assert front.check(v_max=24.0) is None
    for v in (-20.0, -1.0, -0.3, 0.0, 0.7, 1.0, 12.0):
        assert back.force(v) == pytest.approx(0.9 * old.force(v), abs=1e-12)
    assert moved.K_f == pytest.approx(moved.rig.params().K_f)  # the secant moves with the curves
    assert moved.K_f != pytest.approx(base.K_f, rel=1e-3)
    table = parse_rig(_table_doc(), where="<table>").params()
    doc = curve_document(document=moved.rig.document, values={}, source="x")
    assert doc["thrust"]["front"]["offset_neg"]["value"] == pytest.approx(-0.0594 + 0.13)
    scaled = with_curves(params=table, values={"thrust.front.scale": 1.1})
    assert scaled.rig.document["thrust"]["front"]["force"]["value"] == pytest.approx(
        [1.1 * f for f in _table()["force"]["value"]]
    )
    with pytest.raises(RigError, match="lin_neg"):  # a line that falls: the rig reader's range
        with_curves(params=base, values={"thrust.front.lin_neg": -0.05})
    # the piecewise form's signs (the reader's ranges) and continuity keep it increasing; a table's scale must
    with pytest.raises(RigError, match="must be strictly increasing"):
        with_curves(params=table, values={"thrust.back.scale": 0.0})
    with pytest.raises(InputError, match="common factor"):
        with_curves(params=base, values={"thrust.front.scale": 1.1, "thrust.front.quad_pos": 0.05})
    other = _curve_doc()
    other["thrust"]["back"]["lin_pos"]["value"] = 0.2
    lines = ("thrust.front.lin_neg", "thrust.back.lin_neg")
    assert without_moved(document=other, fit=lines) != without_moved(document=_curve_doc(), fit=lines)
    moved_doc = with_curves(params=base, values=TRUE_LIN_NEG).rig.document
    assert without_moved(document=moved_doc, fit=tuple(TRUE_LIN_NEG)) == without_moved(
        document=base.rig.document, fit=tuple(TRUE_LIN_NEG)
    )


def _cli(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def curve_run(tmp_path_factory):
    """A closed-loop run on the piecewise rig with the true lines (quantised, 0.02 deg noise), and the rig file
    the fit starts from (the same rig with the file's 0.1188 N/V lines)."""
    folder = tmp_path_factory.mktemp("curve")
    truth = folder / "truth.toml"
    truth.write_text(dump_rig(curve_document(document=_curve_doc(), values=TRUE_LIN_NEG, source="test")))
    start = CURVE_RIG
    scenario = folder / "steps.toml"
    scenario.write_text(STEPS)
    argv = ["simulate", str(scenario), "--rig", str(truth), "--lp", "0.05", "--mq", "0.2"]
    argv += ["--quantize", "--noise-deg", "0.02", "--out", str(folder / "run")]
    assert main(argv) in (0, 1)
    return folder / "run" / "steps-locked.csv", start


def test_a_curve_rigs_run_identifies_its_coefficients_within_their_intervals(capsys, curve_run, tmp_path):
    """Flown on lines of 0.13 and 0.11 N/V (a roll and a pitch step, 8 s), fitted from the file's 0.1188 with the damping: each coefficient back
    within its 95 % interval, the residual at the sensors' noise, the fitted rig file its curve, and it flies."""
    run, start = curve_run
    fitted = tmp_path / "fitted.toml"
    fit = "L_p,M_q,thrust.front.lin_neg,thrust.back.lin_neg"
    code, out, err = _cli(
        capsys, "identify", str(run), "--rig", str(start), "--fit", fit, "--out", str(fitted), "--json"
    )
    assert code == 0, err
    doc = json.loads(out)
    truth = {"L_p": 0.05, "M_q": 0.2, **TRUE_LIN_NEG}
    for name, value in truth.items():
        assert abs(doc["estimate"][name] - value) <= doc["ci95"][name], (name, doc["estimate"][name], doc["ci95"][name])
    for name in TRUE_LIN_NEG:  # the start was far outside: the fit moved it
        assert abs(0.1188 - truth[name]) > 100 * doc["ci95"][name]
    assert not doc["check"]["mismatch"]
    rig = load_rig(fitted)
    for rotor in ("front", "back"):
        table = rig.document["thrust"][rotor]
        lin = doc["estimate"][f"thrust.{rotor}.lin_neg"]
        assert table["lin_neg"]["value"] == pytest.approx(lin, rel=1e-12)
        assert "heli-mj identify" in table["lin_neg"]["source"]
        assert table["offset_neg"]["value"] == pytest.approx(-0.0594 + lin, rel=1e-12)  # continuous at -1 V
        assert table["lin_pos"]["value"] == 0.1188  # not fitted: the file's
    assert rig.damping_roll == pytest.approx(doc["estimate"]["L_p"], rel=1e-12)
    case = fly(scenario="roll+15", travel="locked", params=rig.params(), duration=2.0)
    assert np.all(np.isfinite(np.asarray(case.result["phi"])))


def test_a_run_with_its_sidecar_and_another_rig_is_compared_beyond_the_fitted_curve(capsys, curve_run):
    """--rig beside the run's own rig: agreeing but for the fitted curve fields, it is the fit's start; the
    curve fields not fitted are compared (the lines differ, and lin_pos is not fitted)."""
    run, start = curve_run
    code, _, err = _cli(capsys, "identify", str(run), "--rig", str(start), "--fit", "L_p,M_q,thrust.front.lin_neg")
    assert code == 2
    assert "contradicts the run's sidecar" in err
    assert "its rig file's [thrust] (beyond the fitted fields)" in err


@pytest.mark.parametrize(
    ("fit", "match"),
    [
        ("L_p,thrust.middle.scale", r"unknown fields \['thrust.middle.scale'\]"),
        ("thrust.front.lin_neg,K_f", "K_f is, on a thrust-curve rig, only its curves' secant"),
    ],
)
def test_a_bad_field_beside_a_sidecar_and_another_rig_is_named_as_such(capsys, curve_run, fit, match):
    """--rig beside the run's own rig with a misspelt or unfittable field: the field is refused naming it (it was
    reported as the rigs' differences instead, "drop --rig ... or fit the fields that differ")."""
    import re

    run, start = curve_run
    code, out, err = _cli(capsys, "identify", str(run), "--rig", str(start), "--fit", fit)
    assert code == 2
    assert out == ""
    assert re.search(match, err), err
    assert "contradicts the run's sidecar" not in err


def _foreign_log(path):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(REQUIRED_COLUMNS)
        w.writerows([[i * 0.01, 0.0, 0.0, -8.0, -8.0] for i in range(100)])
    return path


@pytest.mark.parametrize("form", ["piecewise", "table"])
def test_k_f_on_a_curve_rig_is_refused_naming_the_curve_fields(capsys, tmp_path, form):
    rig = tmp_path / "curve.toml"
    rig.write_text(dump_rig(_curve_doc() if form == "piecewise" else _table_doc()))
    log = _foreign_log(tmp_path / "run.csv")
    code, out, err = _cli(capsys, "identify", str(log), "--rig", str(rig), "--travel", "locked", "--fit", "L_p,K_f")
    assert code == 2
    assert out == ""
    assert "K_f is, on a thrust-curve rig, only its curves' secant at hover" in err
    assert "valid: g, L_p, M_q, K_D, thrust.front.scale" in err
    assert ("thrust.back.lin_neg" in err) == (form == "piecewise")
    assert not (tmp_path / "run-fitted.toml").exists()  # refused before any work


@pytest.mark.parametrize(
    ("fit", "match"),
    [
        ("thrust.front.offset_pos", r"unknown fields \['thrust.front.offset_pos'\]"),
        ("thrust.front.scale,thrust.front.v_pos", "fit either the rotor's scale or its coefficients"),
    ],
)
def test_what_a_curve_fit_cannot_move_is_refused(capsys, tmp_path, fit, match):
    import re

    rig = tmp_path / "curve.toml"
    rig.write_text(dump_rig(_curve_doc()))
    log = _foreign_log(tmp_path / "run.csv")
    code, _, err = _cli(capsys, "identify", str(log), "--rig", str(rig), "--travel", "locked", "--fit", fit)
    assert code == 2
    assert re.search(match, err), err


def test_a_curve_field_on_a_rig_without_curves_is_refused(capsys, tmp_path):
    log = _foreign_log(tmp_path / "run.csv")
    argv = ["identify", str(log), "--rig", "quanser-standard", "--travel", "locked", "--fit", "thrust.front.scale"]
    code, _, err = _cli(capsys, *argv)
    assert code == 2
    assert "thrust.front.scale name a thrust curve's fields, and this rig has static thrust, no curves" in err
    assert "valid: g, L_p, M_q, K_D, K_f" in err


def test_a_tables_scale_per_rotor_is_identified_with_progress():
    """A table curve's scale per rotor (1.06 and 0.95 of the file's forces) from a 6-s roll step, through the
    Python API; the fit reports its stages, replays and cost as every identification does."""
    base = parse_rig(_table_doc(), where="<table>").params().replace(L_p=0.05, M_q=0.2)
    truth_scale = {"thrust.front.scale": 1.06, "thrust.back.scale": 0.95}
    truth = with_curves(params=base, values=truth_scale)
    case = fly(scenario="roll+15", travel="locked", params=truth, duration=6.0, quantize=True, noise_deg=0.02)
    r = case.result
    run = Run(time=r.time, roll=r["phi_meas"], pitch=r["theta_meas"], V_front=r["V_front"], V_back=r["V_back"])
    steps = {"roll": 2 * np.pi / truth.counts_roll, "pitch": 2 * np.pi / truth.counts_pitch}
    floor = known_floor(step=steps, sigma=np.radians(0.02), source="the run's measurement model")
    seen: list[Progress] = []
    fit = identify(run=run, base=base, fit=tuple(truth_scale), travel="locked", floor=floor, progress=seen.append)
    for name, value in truth_scale.items():
        assert abs(fit.estimate[name] - value) <= fit.ci95[name], (name, fit.estimate[name], fit.ci95[name])
        assert fit.ci95[name] < 0.005
    assert fit.check is not None
    assert not fit.check.mismatch
    assert [p.evaluations for p in seen] == list(range(1, len(seen) + 1))
    assert {p.stage for p in seen} == {1, 2, 3}
    assert seen[-1].stages == 3
    assert seen[-1].cost < seen[0].cost
    assert fit.params.rig is not None
    assert fit.params.rig.thrust.front.force(-10.0) == pytest.approx(fit.estimate["thrust.front.scale"] * -1.15)


def test_a_curve_field_the_runs_voltages_never_reach_is_refused_before_any_work(capsys, tmp_path):
    """A rotor that only pulls (every voltage negative, as Quanser's rig hovers) never reaches its curve's positive
    side: the residuals do not depend on ``lin_pos``, ``quad_pos`` or ``v_pos`` there (a zero Jacobian column,
    which gave ``+- 0`` intervals and a value wherever the solver left it), so fitting them is refused naming
    the field and the run's voltage range; the negative side's fields and the scale are not."""
    base = parse_rig(_curve_doc(), where="<piecewise>").params()
    pulling = {"front": np.linspace(-8.5, -4.8, 50), "back": np.full(50, -8.0)}
    fields = ("thrust.front.lin_pos", "thrust.front.quad_pos", "thrust.back.v_pos", "thrust.front.lin_neg")
    blind = unseen(params=base, fit=(*fields, "thrust.back.scale", "L_p"), voltages=pulling)
    assert blind == {
        "thrust.front.lin_pos": (-8.5, -4.8),
        "thrust.front.quad_pos": (-8.5, -4.8),
        "thrust.back.v_pos": (-8.0, -8.0),
    }
    # past v_pos (1 V) the front's positive side is seen; the back's reaches 0.5 V: its quadratic, not its threshold
    both = {"front": np.linspace(-8.5, 4.8, 50), "back": np.linspace(-8.0, 0.5, 50)}
    positive = ("thrust.front.lin_pos", "thrust.front.quad_pos", "thrust.back.quad_pos", "thrust.back.v_pos")
    assert unseen(params=base, fit=positive, voltages=both) == {"thrust.back.v_pos": (-8.0, 0.5)}
    rig = tmp_path / "curve.toml"
    rig.write_text(dump_rig(_curve_doc()))
    log = _foreign_log(tmp_path / "run.csv")  # both rotors at -8 V
    argv = ["identify", str(log), "--rig", str(rig), "--travel", "locked", "--fit", "L_p,thrust.front.lin_pos"]
    code, out, err = _cli(capsys, *argv)
    assert code == 2
    assert out == ""
    assert "never reach where thrust.front.lin_pos act on the curve" in err
    assert "thrust.front.lin_pos (V_front -8 to -8 V)" in err
    assert not (tmp_path / "run-fitted.toml").exists()
