import math

import mujoco
import numpy as np
import pytest

from heli_mj.plant.model import build_model, indices, step
from heli_mj.plant.params import Params, preset
from heli_mj.plant.trim import TrimError, apply_trim, hover_trim


def test_level_trim_matches_guide():
    t = hover_trim()
    assert t.V_coll == pytest.approx(0.82080, rel=2e-3)
    assert t.V_coll == pytest.approx(Params().V_coll0, rel=1e-9)
    assert t.V_cyc == pytest.approx(0.0, abs=1e-12)
    assert t.V_front == pytest.approx(t.V_back, rel=1e-12)
    assert t.omega_coll == pytest.approx(73.872, abs=1e-3)
    assert t.residual_qacc < 1e-9


@pytest.mark.parametrize("travel", ["free", "locked"])
@pytest.mark.parametrize(("pitch_deg", "roll_deg"), [(10, 20), (-5, 0), (30, -25), (-20, 15)])
def test_trim_holds_pitch_and_roll_still(travel, pitch_deg, roll_deg):
    t = hover_trim(pitch=math.radians(pitch_deg), roll=math.radians(roll_deg), travel=travel)
    assert t.residual_qacc < 1e-9
    model = build_model(travel=travel, scene=False)
    data = mujoco.MjData(model)
    apply_trim(model=model, data=data, trim=t)
    idx = indices(model)
    step(model=model, data=data, idx=idx, nstep=200)
    # Pitch and roll stay put for 0.2 s (travel may spin up off level roll).
    assert abs(data.qpos[idx.qpos["pitch"]] - t.pitch) < math.radians(0.01)
    assert abs(data.qpos[idx.qpos["roll"]] - t.roll) < math.radians(0.01)
    if travel == "free" and roll_deg != 0:
        assert t.travel_qacc * roll_deg > 0  # positive roll turns the rig positively
    else:
        assert abs(t.travel_qacc) < 1e-9


def test_trim_tracks_the_pitch_pendulum():
    p = Params()
    for deg in (-20, 0, 20):
        t = hover_trim(pitch=math.radians(deg), travel="locked")
        expected = p.M * p.g * p.l_theta * math.sin(math.radians(deg) - p.theta_rest) / (p.K_tau * p.l_boom)
        assert t.omega_coll == pytest.approx(expected, rel=1e-9)


def test_worst_preset_same_trim():
    assert hover_trim(params=preset("worst")).V_coll == pytest.approx(hover_trim().V_coll, rel=1e-12)


@pytest.mark.parametrize(
    ("kw", "pattern"),
    [
        ({"pitch": math.radians(40)}, r"pitch_deg=40 is outside the hardware stops.*-27.5 and 36"),
        ({"pitch": math.radians(-30)}, r"pitch_deg=-30"),
        ({"roll": math.radians(32)}, r"roll_deg=32 .*-32 and 32"),
        ({"roll": float("nan")}, r"roll_deg=nan"),
    ],
)
def test_trim_outside_stops_fails_clearly(kw, pattern):
    with pytest.raises(TrimError, match=pattern):
        hover_trim(**kw)


def test_no_trim_beyond_amplifier():
    weak = Params(K_tau=1e-5)
    with pytest.raises(TrimError, match=r"no trim .*beyond the amplifier's \+-24 V"):
        hover_trim(params=weak, pitch=math.radians(20))


def test_trim_is_an_equilibrium_of_the_full_step():
    t = hover_trim(pitch=math.radians(10))
    model = build_model(scene=False)
    data = mujoco.MjData(model)
    apply_trim(model=model, data=data, trim=t)
    q0 = data.qpos.copy()
    step(model=model, data=data, idx=indices(model), nstep=1000)
    np.testing.assert_allclose(data.qpos, q0, atol=1e-6)
