"""design_axis: the JSON summary, margins, step information and Bode data."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from controllers import (
    CONTROLLERS,
    AxisDesign,
    bode_data,
    design_axis,
    dofb,
    load_tuning,
    loop_margins,
    step_metrics,
)
from heli_mj.linear.analytic import analytic_model
from heli_mj.plant.params import Params

KEYS = {
    "K",
    "Nbar",
    "L",
    "closed_loop_poles",
    "estimator_poles",
    "gain_margin_db",
    "phase_margin_deg",
    "step",
    "tuning",
}
STEP_KEYS = {"rise_time_s", "settling_time_s", "overshoot_pct", "peak_input_V"}


def axis_plant(axis: str) -> control.StateSpace:
    return analytic_model(params=Params()).subsystem(axis).ss()


@pytest.fixture(scope="module")
def designs() -> dict[tuple[str, str], AxisDesign]:
    t = load_tuning()
    return {
        (axis, c): design_axis(plant=axis_plant(axis), controller=c, tuning=t.axis(axis))
        for axis in ("roll", "pitch")
        for c in CONTROLLERS
    }


@pytest.mark.parametrize("axis", ["roll", "pitch"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_as_dict_has_exactly_the_keys_and_is_strict_json(
    designs: dict[tuple[str, str], AxisDesign], axis: str, controller: str
) -> None:
    d = designs[axis, controller].as_dict()
    assert set(d) == KEYS
    assert set(d["step"]) == STEP_KEYS  # type: ignore[arg-type]
    json.dumps(d, allow_nan=False)
    assert d["tuning"] == load_tuning().axis(axis).as_dict()
    for pole in d["closed_loop_poles"] + d["estimator_poles"]:  # type: ignore[operator]
        assert len(pole) == 2
    if controller == "lqr":
        assert len(d["K"]) == 3  # type: ignore[arg-type]
        assert d["Nbar"] is not None
        assert d["L"] is None
        assert d["estimator_poles"] == []
        assert len(d["closed_loop_poles"]) == 3  # type: ignore[arg-type]
    if controller == "lqservo":
        assert len(d["K"]) == 4  # type: ignore[arg-type]
        assert d["K"][-1] < 0  # type: ignore[index]
        assert d["Nbar"] is None
        assert d["L"] is None
        assert d["estimator_poles"] == []
    if controller == "lqe":
        assert d["K"] is None
        assert d["Nbar"] is None
        assert len(d["L"]) == 3  # type: ignore[arg-type]
        assert d["closed_loop_poles"] == d["estimator_poles"]
        assert d["gain_margin_db"] is None
        assert d["phase_margin_deg"] is None
        assert all(v is None for v in d["step"].values())  # type: ignore[attr-defined]
    if controller == "dofb":
        assert len(d["K"]) == 4  # type: ignore[arg-type]
        assert len(d["L"]) == 3  # type: ignore[arg-type]
        assert len(d["closed_loop_poles"]) == 7  # type: ignore[arg-type]
        assert len(d["estimator_poles"]) == 3  # type: ignore[arg-type]


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_lqr_loops_have_the_guaranteed_margins(designs: dict[tuple[str, str], AxisDesign], axis: str) -> None:
    """Full-state LQR at the plant input: PM >= 60 deg; the phase never reaches -180 deg here (GM inf -> null)."""
    for controller in ("lqr", "lqservo"):
        d = designs[axis, controller]
        assert d.margins is not None
        assert d.margins.phase_margin_deg >= 60.0
        assert math.isinf(d.margins.gain_margin)
        assert d.as_dict()["gain_margin_db"] is None


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_dofb_margins_are_what_the_loop_gives(designs: dict[tuple[str, str], AxisDesign], axis: str) -> None:
    d = designs[axis, "dofb"]
    m = d.margins
    assert m is not None
    assert math.isfinite(m.gain_margin_db)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(m.gain_margin))
    loop = d.design.loop(0)  # type: ignore[union-attr]
    h_gc = complex(loop(1j * m.gain_crossover_rad_s))
    assert abs(h_gc) == pytest.approx(1.0, rel=1e-4)
    assert 180.0 + math.degrees(np.angle(h_gc)) == pytest.approx(m.phase_margin_deg, abs=0.05)
    h_pc = complex(loop(1j * m.phase_crossover_rad_s))
    assert 1.0 / abs(h_pc) == pytest.approx(m.gain_margin, rel=1e-4)


def test_table3_numbers(designs: dict[tuple[str, str], AxisDesign]) -> None:
    """Regression of the numbers reported for Table 3 on the nominal analytic plants."""
    roll, pitch = designs["roll", "dofb"], designs["pitch", "dofb"]
    assert roll.margins is not None
    assert pitch.margins is not None
    assert roll.margins.gain_margin_db == pytest.approx(5.23, abs=0.01)
    assert roll.margins.phase_margin_deg == pytest.approx(25.9, abs=0.1)
    assert pitch.margins.gain_margin_db == pytest.approx(6.39, abs=0.01)
    assert pitch.margins.phase_margin_deg == pytest.approx(29.3, abs=0.1)
    assert roll.K[-1] == pytest.approx(-math.sqrt(100 / 0.1))  # type: ignore[index]
    assert pitch.K[-1] == pytest.approx(-math.sqrt(20 / 0.15))  # type: ignore[index]


def test_step_metrics_scale_with_step_size() -> None:
    d = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    small = step_metrics(closed_loop=d.closed_loop, step_size=math.radians(5.0))
    big = step_metrics(closed_loop=d.closed_loop, step_size=-math.radians(20.0))
    assert big.peak_input_V == pytest.approx(4 * small.peak_input_V, rel=1e-9)
    assert big.settling_time_s == pytest.approx(small.settling_time_s, rel=1e-9)
    assert big.rise_time_s == pytest.approx(small.rise_time_s, rel=1e-9)
    assert big.overshoot_pct == pytest.approx(small.overshoot_pct, rel=1e-6)


def test_step_metrics_errors() -> None:
    d = dofb(plant=axis_plant("roll"), tuning=load_tuning().roll)
    with pytest.raises(ValueError, match=r"step_size=0.0 must be a finite non-zero number"):
        step_metrics(closed_loop=d.closed_loop, step_size=0.0)
    with pytest.raises(ValueError, match=r"1 input \(r\) and 2 outputs"):
        step_metrics(closed_loop=d.loop(0))
    unstable = control.ss([[1.0]], [[1.0]], [[1.0], [1.0]], [[0.0], [0.0]])
    with pytest.raises(ValueError, match=r"not asymptotically stable"):
        step_metrics(closed_loop=unstable)


def test_bode_data() -> None:
    d = dofb(plant=axis_plant("pitch"), tuning=load_tuning().pitch)
    m = loop_margins(loop=d.loop(0))
    w = np.array([0.5 * m.gain_crossover_rad_s, m.gain_crossover_rad_s, 2 * m.gain_crossover_rad_s])
    b = bode_data(system=d.loop(0), omega=w)
    assert b.magnitude_db[1] == pytest.approx(0.0, abs=1e-3)
    assert b.magnitude_db[0] > 0 > b.magnitude_db[2]
    default = bode_data(system=d.loop(0))
    assert default.omega_rad_s.shape == default.magnitude_db.shape == default.phase_deg.shape == (500,)
    assert np.all(np.abs(np.diff(default.phase_deg)) < 90.0)  # unwrapped
    with pytest.raises(ValueError, match=r"omega must be finite frequencies > 0"):
        bode_data(system=d.loop(0), omega=[0.0, 1.0])


def test_unknown_controller_lists_the_valid_names() -> None:
    with pytest.raises(ValueError, match=r"controller='lqg' is unknown; valid: lqr, lqservo, lqe, dofb"):
        design_axis(plant=axis_plant("roll"), controller="lqg", tuning=load_tuning().roll)
