"""Coupled free-rig design (controllers.coupled) on the MuJoCo linearisation, and the [travel] tuning table."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.linalg

from controllers import (
    DofbDesign,
    TravelTuning,
    TuningError,
    analyse_coupled,
    bryson_weights,
    coupled_dofb,
    coupled_lq_servo,
    coupled_lqe,
    dofb,
    encoder_noise_intensity,
    load_tuning,
    lq_servo,
    parse_tuning,
)
from controllers.analysis import travel_step
from controllers.coupled import COUPLED_INPUTS, COUPLED_OUTPUTS, coupled_closed_loop, coupled_plant
from controllers.errors import DesignInputError
from controllers.regulator import LqServoDesign
from controllers.tuning import TRAVEL_KEYS
from controllers.weights import COUPLED_STATES
from heli_mj.linear.linearize import linearize
from heli_mj.plant.params import preset

PRESETS = ("nominal", "worst")


@pytest.fixture(scope="module")
def plants() -> dict[str, control.StateSpace]:
    """The free rig's 8-state MuJoCo linearisation at the level hover, per preset."""
    return {name: linearize(travel="free", params=preset(name)).model.ss() for name in PRESETS}


@pytest.fixture(scope="module")
def travel() -> TravelTuning:
    t = load_tuning().travel
    assert t is not None
    return t


@pytest.fixture(scope="module")
def designs(plants: dict[str, control.StateSpace], travel: TravelTuning) -> dict[str, DofbDesign]:
    return {name: coupled_dofb(plant=plants[name], tuning=travel) for name in PRESETS}


def _matrices(plant: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C in the design's order, taken by name (independently of coupled_plant)."""
    ix = [plant.state_labels.index(s) for s in COUPLED_STATES]
    iu = [plant.input_labels.index(s) for s in COUPLED_INPUTS]
    iy = [plant.output_labels.index(s) for s in COUPLED_OUTPUTS]
    A, B, C = (np.asarray(m) for m in (plant.A, plant.B, plant.C))
    return A[np.ix_(ix, ix)], B[np.ix_(ix, iu)], C[np.ix_(iy, ix)]


def _print_figures(name: str, design: DofbDesign) -> None:
    a = analyse_coupled(design=design)
    s = a.dofb_step
    print(
        f"\n[{name}] 30 deg travel step (linear DOFB): settling {s.settling_time_s:.2f} s, overshoot "
        f"{s.overshoot_pct:.2f} %, peak roll {math.degrees(s.peak_roll):.2f} deg, peak pitch "
        f"{math.degrees(s.peak_pitch):.4f} deg, peak |V_cyc| {s.peak_V_cyc:.3f} V, peak |dV_coll| "
        f"{s.peak_dV_coll:.4f} V, final error {math.degrees(s.final_error):.2e} deg"
    )
    print(
        f"[{name}] slowest servo pole {a.servo_poles[-1]:.3f}, estimator {a.estimator_poles[-1]:.3f}, DOFB {a.dofb_poles[-1]:.3f}"
    )
    for label, margins in (("servo", a.servo_margins), ("DOFB", a.dofb_margins)):
        for ch, m in zip(COUPLED_INPUTS, margins, strict=True):
            print(f"[{name}] {label} loop at {ch}: GM {m.gain_margin_db:.1f} dB, PM {m.phase_margin_deg:.1f} deg")


# --------------------------------------------------------------------------- the plant


def test_linearisation_is_the_coupled_model(plants: dict[str, control.StateSpace]) -> None:
    for plant in plants.values():
        p = coupled_plant(plant)
        assert p.states == COUPLED_STATES
        assert p.inputs == COUPLED_INPUTS
        assert p.outputs == COUPLED_OUTPUTS
        assert p.A.shape == (8, 8)
        assert p.B.shape == (8, 2)
        assert p.C.shape == (3, 8)
        # Roll pushes travel: psi'' ~ 0.22 phi (the coupling the free rig is about).
        assert 0.15 < p.A[COUPLED_STATES.index("psi_dot"), COUPLED_STATES.index("phi")] < 0.3


def test_plant_names_are_taken_by_name(plants: dict[str, control.StateSpace], travel: TravelTuning) -> None:
    plant = plants["nominal"]
    perm = [7, 3, 0, 5, 1, 6, 2, 4]
    T = np.eye(8)[perm]
    shuffled = control.ss(
        T @ plant.A @ T.T,
        T @ plant.B,
        plant.C @ T.T,
        0,
        states=[plant.state_labels[i] for i in perm],
        inputs=plant.input_labels,
        outputs=plant.output_labels,
    )
    q, r = bryson_weights(travel)
    a = coupled_lq_servo(plant=plant, q=q, r=r)
    b = coupled_lq_servo(plant=shuffled, q=q, r=r)
    np.testing.assert_allclose(b.K, a.K, rtol=1e-8, atol=1e-10)


# --------------------------------------------------------------------------- python-control reproduced


@pytest.mark.parametrize("name", PRESETS)
def test_servo_gain_is_a_direct_lqr(plants: dict[str, control.StateSpace], travel: TravelTuning, name: str) -> None:
    A, B, C = _matrices(plants[name])
    Ctr = C[[1, 2], :]
    A_aug = np.block([[A, np.zeros((8, 2))], [-Ctr, np.zeros((2, 2))]])
    B_aug = np.vstack([B, np.zeros((2, 2))])
    q, r = bryson_weights(travel)
    K, _P, E = control.lqr(A_aug, B_aug, np.diag(q), np.diag(r))
    d = coupled_lq_servo(plant=plants[name], q=q, r=r)
    np.testing.assert_allclose(d.K, K, rtol=1e-12)
    np.testing.assert_array_equal(d.K_x, d.K[:, :8])
    np.testing.assert_array_equal(d.K_i, d.K[:, 8:])
    np.testing.assert_allclose(d.A_aug, A_aug)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(E), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(d.closed_loop.A)), np.sort_complex(E), rtol=1e-7)


@pytest.mark.parametrize("name", PRESETS)
def test_lqe_gain_is_a_direct_lqe(plants: dict[str, control.StateSpace], travel: TravelTuning, name: str) -> None:
    A, B, C = _matrices(plants[name])
    r_ww = np.array([travel.r_ww_cyc, travel.r_ww_coll])
    r_vv = np.array([travel.r_vv_phi, travel.r_vv_theta, travel.r_vv_psi])
    d = coupled_lqe(plant=plants[name], r_ww=r_ww, r_vv=r_vv)
    qn = B @ np.diag(r_ww) @ B.T
    qn = (qn + qn.T) / 2
    np.testing.assert_array_equal(d.QN, d.QN.T)
    L, _P, E = control.lqe(A, np.eye(8), C, qn, np.diag(r_vv))
    np.testing.assert_allclose(d.L, L, rtol=1e-12)
    # And independently of python-control: the filter Riccati equation through SciPy.
    P = scipy.linalg.solve_continuous_are(A.T, C.T, qn, np.diag(r_vv))
    np.testing.assert_allclose(d.L, P @ C.T @ np.diag(1 / r_vv), rtol=1e-5, atol=1e-8 * np.abs(d.L).max())
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(E), rtol=1e-9)


# --------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize("name", PRESETS)
def test_closed_loops_are_stable_and_separate(designs: dict[str, DofbDesign], name: str) -> None:
    d = designs[name]
    assert len(d.poles) == 18
    assert np.all(d.servo.poles.real < 0)
    assert np.all(d.estimator.poles.real < 0)
    assert np.all(d.poles.real < 0)
    expected = np.sort_complex(np.concatenate([d.servo.poles, d.estimator.poles]))
    np.testing.assert_allclose(np.sort_complex(d.poles), expected, rtol=1e-6, atol=1e-8)
    _print_figures(name, d)


@pytest.mark.parametrize("name", PRESETS)
def test_compensator_closed_with_the_plant_is_the_closed_loop(
    plants: dict[str, control.StateSpace], designs: dict[str, DofbDesign], name: str
) -> None:
    d, plant = designs[name], plants[name]
    comp = d.compensator
    assert comp.input_labels == ["r_theta", "r_psi", "y_phi", "y_theta", "y_psi"]
    assert comp.output_labels == ["V_cyc", "V_coll"]
    assert comp.state_labels[-2:] == ["xi_theta", "xi_psi"]
    loop = control.interconnect(
        [
            control.ss(
                plant.A,
                plant.B,
                plant.C,
                0,
                inputs=plant.input_labels,
                outputs=[f"y_{o}" for o in plant.output_labels],
                name="P",
            ),
            comp,
        ],
        inplist=["r_theta", "r_psi"],
        outlist=["y_phi", "y_theta", "y_psi", "V_cyc", "V_coll"],
    )
    t = np.linspace(0, 20, 2001)
    u = np.vstack([np.full_like(t, math.radians(2)), np.full_like(t, math.radians(30))])
    y1 = control.forced_response(loop, T=t, U=u).outputs
    y2 = control.forced_response(d.closed_loop, T=t, U=u).outputs
    np.testing.assert_allclose(y1, y2, atol=1e-9)


@pytest.mark.parametrize("name", PRESETS)
def test_loop_at_a_time_margins(designs: dict[str, DofbDesign], name: str) -> None:
    d = designs[name]
    a = analyse_coupled(design=d)
    for ch in (0, 1):
        # Closing each broken loop with unity negative feedback gives back the closed loop's poles.
        for loop, poles in ((d.servo.loop(ch), d.servo.poles), (d.loop(ch), d.poles)):
            closed = np.linalg.eigvals(control.feedback(loop, 1).A)
            np.testing.assert_allclose(np.sort_complex(closed), np.sort_complex(poles), rtol=1e-5, atol=1e-7)
        # LQR with a diagonal R: each channel keeps >= 60 deg of phase margin.
        assert a.servo_margins[ch].phase_margin_deg >= 60.0
        assert a.dofb_margins[ch].phase_margin_deg >= 30.0
        assert a.dofb_margins[ch].gain_margin_db >= 6.0


@pytest.mark.parametrize("name", PRESETS)
def test_travel_step_meets_the_targets(designs: dict[str, DofbDesign], name: str) -> None:
    d = designs[name]
    s = travel_step(closed_loop=d.closed_loop)
    assert s.step == pytest.approx(math.radians(30))
    assert s.settling_time_s <= 10.0
    assert s.overshoot_pct <= 5.0
    assert math.degrees(s.peak_pitch) <= 1.0
    assert math.degrees(s.peak_roll) < 25.0
    assert s.peak_V_cyc <= 5.0
    assert s.peak_dV_coll <= 5.0
    assert abs(math.degrees(s.final_error)) <= 0.01
    # The reference does not excite the estimation error: state feedback gives the same step.
    s_sf = travel_step(closed_loop=d.servo.closed_loop)
    assert s_sf.settling_time_s == pytest.approx(s.settling_time_s, abs=0.02)
    assert s_sf.peak_roll == pytest.approx(s.peak_roll, rel=1e-6)


@pytest.mark.parametrize(("designed", "flown"), [("nominal", "worst"), ("worst", "nominal")])
def test_design_flies_the_other_preset(
    plants: dict[str, control.StateSpace], designs: dict[str, DofbDesign], designed: str, flown: str
) -> None:
    """A compensator designed on one preset, closed around the other's linearisation: stable, still tracks."""
    d = designs[designed]
    own = coupled_closed_loop(plant=plants[designed], design=d)
    np.testing.assert_allclose(own.A, d.closed_loop.A)
    cl = coupled_closed_loop(plant=plants[flown], design=d)
    assert np.all(np.linalg.eigvals(cl.A).real < 0)
    s = travel_step(closed_loop=cl)
    print(
        f"\n[designed {designed}, flown {flown}] settling {s.settling_time_s:.2f} s, overshoot {s.overshoot_pct:.2f} %, "
        f"peak roll {math.degrees(s.peak_roll):.2f} deg, peak |V_cyc| {s.peak_V_cyc:.3f} V"
    )
    assert abs(math.degrees(s.final_error)) <= 0.01
    assert s.overshoot_pct <= 5.0
    assert math.degrees(s.peak_roll) < 25.0


def test_bryson_alone_misses_the_settling_target(plants: dict[str, control.StateSpace], travel: TravelTuning) -> None:
    """The documented adjustment is needed: without the factor 2 on travel the step settles after 10 s."""
    f = 2.0
    bryson = dataclasses.replace(
        travel,
        psi_max_deg=travel.psi_max_deg * f,
        psi_dot_max_deg_per_s=travel.psi_dot_max_deg_per_s * f,
        xi_psi_max_deg_s=travel.xi_psi_max_deg_s * f,
    )
    assert bryson.psi_max_deg == 30.0
    s = travel_step(closed_loop=coupled_dofb(plant=plants["nominal"], tuning=bryson).closed_loop)
    assert s.settling_time_s > 10.0


def test_design_needs_the_roll_travel_coupling(plants: dict[str, control.StateSpace], travel: TravelTuning) -> None:
    plant = plants["nominal"]
    A = np.array(plant.A)
    B = np.array(plant.B)
    i_psi, i_rate = plant.state_labels.index("psi"), plant.state_labels.index("psi_dot")
    # Nothing pushes travel any more: psi' = psi_dot, psi_dot' = 0.
    A[[i_psi, i_rate], :] = 0.0
    A[i_psi, i_rate] = 1.0
    B[[i_psi, i_rate], :] = 0.0
    broken = control.ss(
        A, B, plant.C, 0, states=plant.state_labels, inputs=plant.input_labels, outputs=plant.output_labels
    )
    with pytest.raises(DesignInputError, match="no stabilising solution"):
        coupled_dofb(plant=broken, tuning=travel)


# --------------------------------------------------------------------------- bad input


def test_bad_weights_are_refused_by_name(plants: dict[str, control.StateSpace], travel: TravelTuning) -> None:
    plant = plants["nominal"]
    q, r = bryson_weights(travel)
    bad_q = np.array(q)
    bad_q[3] = -1.0
    with pytest.raises(DesignInputError, match=r"q\[3\]=-1.0"):
        coupled_lq_servo(plant=plant, q=bad_q, r=r)
    bad_q = np.array(q)
    bad_q[9] = 0.0
    with pytest.raises(DesignInputError, match=r"q\[9\]=0.0 .*> 0"):
        coupled_lq_servo(plant=plant, q=bad_q, r=r)
    with pytest.raises(DesignInputError, match=r"r\[1\]=nan"):
        coupled_lq_servo(plant=plant, q=q, r=[1.0, math.nan])
    with pytest.raises(DesignInputError, match=r"q=\[1.0, 2.0\].*10 numbers"):
        coupled_lq_servo(plant=plant, q=[1.0, 2.0], r=r)
    with pytest.raises(DesignInputError, match=r"r_ww\[0\]=0.0"):
        coupled_lqe(plant=plant, r_ww=[0.0, 1.0], r_vv=[1e-10] * 3)
    with pytest.raises(DesignInputError, match=r"r_vv=\[1e-10, 1e-10\]"):
        coupled_lqe(plant=plant, r_ww=[1.0, 1.0], r_vv=[1e-10] * 2)
    with pytest.raises(DesignInputError, match="channel=2"):
        coupled_dofb(plant=plant, tuning=travel).loop(2)
    with pytest.raises(TypeError, match="no \\[travel\\] table"):
        coupled_dofb(plant=plant, tuning=None)  # type: ignore[arg-type]
    with pytest.raises(DesignInputError, match=r"noise_std=-1\.0"):
        encoder_noise_intensity(counts=4096, noise_std=-1.0, period=1e-3)


def test_bad_plants_are_refused_by_name(plants: dict[str, control.StateSpace]) -> None:
    plant = plants["nominal"]
    renamed = control.ss(
        plant.A,
        plant.B,
        plant.C,
        0,
        inputs=["V_front", "V_back"],
        outputs=plant.output_labels,
        states=plant.state_labels,
    )
    with pytest.raises(DesignInputError, match="V_front"):
        coupled_plant(renamed)
    with pytest.raises(DesignInputError, match=r"dt=0\.001"):
        coupled_plant(control.c2d(plant, 0.001))
    locked = linearize(travel="locked").model.ss()
    with pytest.raises(DesignInputError, match="psi"):
        coupled_plant(locked)
    with pytest.raises(TypeError, match="StateSpace"):
        coupled_plant(np.eye(8))


# --------------------------------------------------------------------------- the [travel] table

_TABLE3 = Path(__file__).resolve().parents[1] / "controllers" / "tunings" / "table3.toml"


def _doc() -> dict:
    return tomllib.loads(_TABLE3.read_text())


def test_travel_table_parses(travel: TravelTuning) -> None:
    doc = _doc()
    assert set(doc["travel"]) == set(TRAVEL_KEYS)
    t = parse_tuning(doc, source="table3.toml")
    assert t.travel == travel
    assert t.as_dict()["travel"] == travel.as_dict()
    # Round trip through as_dict, and a tuning without the table has none.
    again = parse_tuning({k: v for k, v in t.as_dict().items() if k != "name"}, source="x.toml")
    assert again.travel == travel
    assert load_tuning("report-lqr").travel is None
    assert load_tuning("report-lqr").as_dict()["travel"] is None


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s.update(psi_gain=1.0), r"travel\.psi_gain is not a known key; valid: phi_max_deg, "),
        (lambda s: s.pop("r_vv_psi"), r"travel\.r_vv_psi is missing; the coupled design uses all of "),
        (
            lambda s: s.update(phi_max_deg=0.0),
            r"travel\.phi_max_deg=0.0 is outside its valid range; valid: a finite number > 0",
        ),
        (lambda s: s.update(V_cyc_max=-5.0), r"travel\.V_cyc_max=-5.0 is negative; valid: a finite number > 0"),
        (lambda s: s.update(r_ww_cyc=math.inf), r"travel\.r_ww_cyc=inf is not finite; valid: a finite number > 0"),
        (lambda s: s.update(xi_psi_max_deg_s="30"), r"travel\.xi_psi_max_deg_s='30' is not a number"),
        (lambda s: s.update(theta_max_deg=True), r"travel\.theta_max_deg=True is not a number"),
    ],
)
def test_bad_travel_keys_are_refused_by_name(edit: Callable[[dict[str, object]], object], message: str) -> None:
    doc = _doc()
    edit(doc["travel"])
    with pytest.raises(TuningError, match=message):
        parse_tuning(doc, source="mine.toml")


def test_travel_table_must_be_a_table() -> None:
    doc = _doc()
    doc["travel"] = 3
    with pytest.raises(TuningError, match=r"travel=3 is not valid; valid: a table \[travel\]"):
        parse_tuning(doc, source="mine.toml")


def test_shipped_travel_table_follows_its_stated_rule(travel: TravelTuning) -> None:
    """The numbers in table3.toml are the rule its comments state (Bryson scales, encoder noise)."""
    t = travel
    assert (t.phi_max_deg, t.theta_max_deg, t.psi_max_deg) == (20.0, 1.0, 30.0 / 2)
    T_r, T_i = 0.5, 2.0
    assert (t.phi_dot_max_deg_per_s, t.theta_dot_max_deg_per_s, t.psi_dot_max_deg_per_s) == pytest.approx(
        (t.phi_max_deg / T_r, t.theta_max_deg / T_r, t.psi_max_deg / T_r)
    )
    assert (t.xi_theta_max_deg_s, t.xi_psi_max_deg_s) == pytest.approx((t.theta_max_deg * T_i, t.psi_max_deg * T_i))
    assert (t.V_cyc_max, t.V_coll_max) == (5.0, 5.0)
    # Rotor speeds: the deviation 5 V holds in steady state, from the linearisation's rotor rows.
    model = linearize(travel="free").model
    for state, inp, scale in (
        ("omega_cyc", "V_cyc", t.omega_cyc_max_rad_s),
        ("omega_coll", "V_coll", t.omega_coll_max_rad_s),
    ):
        gain = -model.entry(state, inp) / model.entry(state, state)
        assert scale == pytest.approx(5.0 * gain, rel=1e-3)
    sigma = math.radians(0.02)
    for counts, value in ((4096, t.r_vv_phi), (4096, t.r_vv_theta), (8192, t.r_vv_psi)):
        assert value == pytest.approx(encoder_noise_intensity(counts=counts, noise_std=sigma, period=1e-3), rel=1e-6)
    # Process noise: Table 3's roll ratio R_ww / R_vv = 1 / 0.01 with the encoder's R_vv.
    assert (t.r_ww_cyc, t.r_ww_coll) == pytest.approx((100 * t.r_vv_phi, 100 * t.r_vv_phi), rel=1e-6)
    q, r = bryson_weights(t)
    assert q[0] == pytest.approx(1 / math.radians(20.0) ** 2)
    assert r.tolist() == [1 / 25, 1 / 25]


def test_one_record_per_law_per_axis_and_coupled(plants: dict[str, control.StateSpace], travel: TravelTuning) -> None:
    """The per-axis LQ servo and DOFB are the coupled ones' records with one channel: same class, K (inputs, states)."""
    free = plants["nominal"]
    roll = linearize(travel="free", params=preset("nominal")).model.subsystem("roll").ss()
    t = load_tuning().roll
    q, r = bryson_weights(travel)
    servos = (lq_servo(plant=roll, rho=t.rho, int_penalty=t.int_penalty), coupled_lq_servo(plant=free, q=q, r=r))
    dofbs = (dofb(plant=roll, tuning=t), coupled_dofb(plant=free, tuning=travel))
    assert {type(d) for d in servos} == {LqServoDesign}
    assert {type(d) for d in dofbs} == {DofbDesign}
    assert [d.K.shape for d in (*servos, *dofbs)] == [(1, 4), (2, 10), (1, 4), (2, 10)]
    assert [d.L.shape for d in dofbs] == [(3, 1), (8, 3)]
    for d in (*servos, *dofbs):
        n = d.plant.n
        np.testing.assert_array_equal(d.gains.K, d.K)  # what a run records is the record's K
        # the loop broken at each input closes onto the design's own poles
        for ch in range(len(d.plant.inputs)):
            lp = d.loop(ch)
            closed = np.linalg.eigvals(np.asarray(lp.A) - np.asarray(lp.B) @ np.asarray(lp.C))
            np.testing.assert_allclose(np.sort_complex(closed), np.sort_complex(d.poles), rtol=1e-6, atol=1e-8)
        assert d.K[:, :n].shape == (len(d.plant.inputs), n)
    with pytest.raises(DesignInputError, match=r"channel=1 is not valid; valid: 0 \(V_cyc\)$"):
        servos[0].loop(1)
    with pytest.raises(DesignInputError, match=r"channel=2 is not valid; valid: 0 \(V_cyc\) or 1 \(V_coll\)$"):
        servos[1].loop(2)
