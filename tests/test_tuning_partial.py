"""Tuning files that ask only what they need: partial tunings, ``base = ...``, refusal by key.

A tuning may set only the keys its controller uses, or start from another tuning and
override some keys; unknown keys and bad values are still refused by name, and a partial
tuning is refused, naming ``axis.key``, by a controller that needs more.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest

from controllers.tuning import CONTROLLER_KEYS, AxisTuning, TuningError, load_tuning
from heli_mj.cli import main
from heli_mj.plant.params import Params
from heli_mj.sim.setup import design_controllers

RHO_ONLY = """\
description = "LQR weights only"

[roll]
rho = 0.02

[pitch]
rho = 0.05
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_rho_only_tuning_designs_lqr_and_matches_a_full_file(tmp_path):
    """An LQR needs only rho: the partial file designs the same gains as a full file with those rho."""
    t = load_tuning(_write(tmp_path, "rho-only.toml", RHO_ONLY))
    assert t.roll.keys == ("rho",)
    assert t.as_dict()["pitch"] == {"rho": 0.05}
    assert t.require(controller="lqr") is t
    full = load_tuning("report-lqr")  # rho = 0.02 on both axes, plus the other weights
    partial = design_controllers(controller="lqr", tuning=t, params=Params(), travel="locked")
    same_roll = design_controllers(controller="lqr", tuning=full, params=Params(), travel="locked")
    assert partial["roll"].K.tolist() == same_roll["roll"].K.tolist()
    assert partial["roll"].Nbar == same_roll["roll"].Nbar
    assert partial["pitch"].K.tolist() != same_roll["pitch"].K.tolist()  # pitch rho differs (0.05 vs 0.02)


@pytest.mark.parametrize(
    ("controller", "missing"),
    [
        ("dofb", "roll.r_ww, roll.r_vv, roll.int_penalty, pitch.r_ww, pitch.r_vv, pitch.int_penalty"),
        ("lqservo", "roll.int_penalty, pitch.int_penalty"),
        ("lqe", "roll.r_ww, roll.r_vv, pitch.r_ww, pitch.r_vv"),
    ],
)
def test_partial_tuning_refused_by_key_for_a_controller_needing_more(tmp_path, controller, missing):
    t = load_tuning(_write(tmp_path, "rho-only.toml", RHO_ONLY))
    with pytest.raises(TuningError, match=rf"does not set {missing}, which the {controller} design needs") as info:
        t.require(controller=controller)
    assert isinstance(info.value, ValueError)
    assert f"uses {', '.join(CONTROLLER_KEYS[controller])}" in str(info.value)


def test_unset_key_read_directly_names_file_axis_and_key(tmp_path):
    """A design reached without require() still cannot use an unset weight: reading it raises, by name."""
    path = _write(tmp_path, "rho-only.toml", RHO_ONLY)
    t = load_tuning(path)
    with pytest.raises(TuningError, match=r"rho-only\.toml: pitch\.r_vv is not set \(this tuning sets rho\)"):
        _ = t.pitch.r_vv
    with pytest.raises(TuningError, match=r"roll\.int_penalty is not set"):
        design_controllers(controller="lqservo", tuning=t, params=Params(), travel="locked")


def test_cli_rho_only_tuning_flown_with_dofb_exits_2_naming_roll_r_ww(tmp_path, capsys):
    path = _write(tmp_path, "rho-only.toml", RHO_ONLY)
    assert main(["simulate", "roll+15", "--tuning", str(path), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "roll.r_ww" in err
    assert "dofb" in err
    # The same file designs an LQR from the command line, and is refused for dofb there too.
    assert main(["design", "--controller", "lqr", "--tuning", str(path), "--json"]) == 0
    capsys.readouterr()
    assert main(["design", "--controller", "dofb", "--tuning", str(path)]) == 2
    assert "roll.r_ww" in capsys.readouterr().err


def test_partial_lqr_tuning_flies_the_lqr_scenario(tmp_path):
    from heli_mj.sim.simulate import simulate

    t = load_tuning(_write(tmp_path, "rho-only.toml", RHO_ONLY))
    res = simulate(scenario="lqr-roll20", tuning=t, duration=2.0)
    assert res.status == "ok"
    assert res.info.tuning.roll.keys == ("rho",)


def test_base_then_override(tmp_path):
    """``base = "table3"`` then one key: every other key is table3's; description from the file or the base."""
    path = _write(
        tmp_path, "softer.toml", 'base = "table3"\ndescription = "table3, softer pitch"\n[pitch]\nrho = 0.3\n'
    )
    t, base = load_tuning(path), load_tuning("table3")
    assert t.name == "softer"
    assert t.description == "table3, softer pitch"
    assert t.roll == base.roll
    assert t.pitch.as_dict() == {**base.pitch.as_dict(), "rho": 0.3}
    assert t.travel == base.travel
    assert t.require(controller="dofb") is t
    bare = load_tuning(_write(tmp_path, "same.toml", 'base = "table3"\n'))
    assert (bare.roll, bare.pitch, bare.travel, bare.description) == (
        base.roll,
        base.pitch,
        base.travel,
        base.description,
    )
    # A [travel] table over a base may set only the keys it changes.
    tr = load_tuning(_write(tmp_path, "tr.toml", 'base = "table3"\n[travel]\npsi_max_deg = 20.0\n'))
    assert tr.travel is not None
    assert base.travel is not None
    assert tr.travel.as_dict() == {**base.travel.as_dict(), "psi_max_deg": 20.0}


def test_base_chain_by_relative_path(tmp_path):
    """A base path is relative to the file naming it; a chain of bases applies in order."""
    (tmp_path / "sub").mkdir()
    _write(tmp_path, "lqr.toml", RHO_ONLY)
    _write(tmp_path / "sub", "mid.toml", 'base = "../lqr.toml"\n[roll]\nr_ww = 2.0\nr_vv = 0.5\n')
    top = load_tuning(_write(tmp_path / "sub", "top.toml", 'base = "mid.toml"\n[roll]\nint_penalty = 50\n'))
    assert top.roll.as_dict() == {"rho": 0.02, "r_ww": 2.0, "r_vv": 0.5, "int_penalty": 50.0}
    assert top.pitch.as_dict() == {"rho": 0.05}
    assert top.description == "LQR weights only"
    with pytest.raises(TuningError, match=r"pitch\.r_ww"):
        top.require(controller="dofb")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('base = "tabel3"\n', r"base='tabel3': unknown tuning 'tabel3'; valid names: .*table3"),
        ("base = 3\n", r"base=3 is not valid; valid: a shipped tuning name \(.*table3.*\) or a path"),
        ('base = ""\n', r"base='' is not valid; valid: a shipped tuning name"),
        ('base = "nope.toml"\n', r"base='nope\.toml': .*nope\.toml: cannot read the tuning file"),
        ('base = "table3"\n[roll]\ngain = 1\n', r"roll\.gain is not a known key; valid: rho, r_ww"),
        ('base = "table3"\n[pitch]\nrho = -1\n', r"pitch\.rho=-1 is negative; valid: a finite number > 0"),
        (
            'base = "table3"\n[travel]\npsi_max_deg = 0\n',
            r"travel\.psi_max_deg=0 is outside its valid range; valid: a finite number > 0",
        ),
        (
            'base = "table3"\n[yaw]\nrho = 1\n',
            r"yaw is not a known key; valid: description, rig, base, roll, pitch, travel",
        ),
        (
            "[roll]\nrho = 0.1\n[travel]\npsi_max_deg = 20.0\n",
            r"travel\.phi_max_deg is missing; the coupled design uses all of phi_max_deg, ",
        ),
        ('description = "nothing"\n', r"the tuning sets no weights"),
        ("[roll]\nr_vv = 0\n", r"roll\.r_vv=0 is outside its valid range; valid: a finite number > 0"),
    ],
)
def test_bad_partial_or_based_files_refused_by_name(tmp_path, text, expected):
    path = _write(tmp_path, "bad.toml", text)
    with pytest.raises(TuningError, match=expected) as info:
        load_tuning(path)
    assert str(path) in str(info.value)


def test_bad_value_in_a_base_names_the_base_file(tmp_path):
    base = _write(tmp_path, "base.toml", "[roll]\nrho = nan\n")
    path = _write(tmp_path, "child.toml", 'base = "base.toml"\n')
    with pytest.raises(TuningError, match=r"child\.toml: base='base\.toml': .*base\.toml: roll\.rho=nan is not finite"):
        load_tuning(path)
    assert base.exists()


def test_base_cycle_refused(tmp_path):
    _write(tmp_path, "a.toml", 'base = "b.toml"\n')
    _write(tmp_path, "b.toml", 'base = "a.toml"\n')
    with pytest.raises(TuningError, match=r"a chain of base keys comes back to this tuning"):
        load_tuning(tmp_path / "a.toml")
    with pytest.raises(TuningError, match=r"comes back"):
        load_tuning(_write(tmp_path, "self.toml", 'base = "self.toml"\n'))


def test_axis_tuning_partial_equality_hash_pickle():
    a = AxisTuning(rho=0.1)
    assert a == AxisTuning.from_mapping({"rho": 0.1}, where="elsewhere.toml: roll")
    assert a != AxisTuning(rho=0.1, r_ww=1.0)
    assert hash(a) == hash(AxisTuning(rho=0.1))
    assert pickle.loads(pickle.dumps(a)) == a
    with pytest.raises(AttributeError, match="immutable"):
        a.rho = 2.0  # type: ignore[misc]
    with pytest.raises(TuningError, match=r"AxisTuning\.r_ww is not set"):
        _ = a.r_ww
    with pytest.raises(
        TuningError, match=r"x\.toml: roll\.r_vv=0 is outside its valid range; valid: a finite number > 0"
    ):
        AxisTuning.from_mapping({"r_vv": 0}, where="x.toml: roll")
    with pytest.raises(
        TuningError, match=r"x\.toml: roll\.gain is not a known key; valid: rho, r_ww, r_vv, int_penalty"
    ):
        AxisTuning.from_mapping({"gain": 1.0}, where="x.toml: roll")
