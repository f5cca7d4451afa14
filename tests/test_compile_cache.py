"""One compile per plant per process: ``simulate`` (API and CLI) compiles the MuJoCo model once.

:func:`heli_mj.plant.model.build_model` caches each plant's compile (by rig, travel, scene) and hands
out copies; these tests count ``mujoco.MjSpec.compile`` calls from a cold start.
"""

import mujoco
import numpy as np
import pytest

from heli_mj.cli import main
from heli_mj.plant.model import build_model, build_spec, clear_model_cache, rig_key, with_damping
from heli_mj.plant.params import Params, preset
from heli_mj.plant.rig import load_rig, rig_from_params
from heli_mj.sim import scenario as scenario_module
from heli_mj.sim import setup
from heli_mj.sim.simulate import simulate


@pytest.fixture
def compiles(monkeypatch):
    """Cold caches, and a counter of ``MjSpec.compile`` calls (``compiles[0]``)."""
    clear_model_cache()
    for cached in (setup._linearization, setup._run_designs, setup._run_compensators, setup.timestep_of):
        cached.cache_clear()
    count = [0]
    compile_ = mujoco.MjSpec.compile

    def counting(self, *args, **kwargs):
        count[0] += 1
        return compile_(self, *args, **kwargs)

    monkeypatch.setattr(mujoco.MjSpec, "compile", counting)
    yield count
    clear_model_cache()


@pytest.mark.parametrize("travel", ["free", "locked"])
def test_one_simulate_compiles_once(compiles, travel):
    result = simulate(scenario="roll+15", travel=travel, duration=2.0)
    assert result.status == "ok"
    assert compiles[0] == 1


def test_the_cli_simulate_compiles_once(compiles, capsys):
    assert main(["simulate", "roll+15", "--duration", "2"]) == 0
    assert "roll+15" in capsys.readouterr().out
    assert compiles[0] == 1


def test_the_cli_simulate_resolves_its_run_once(compiles, capsys, monkeypatch):
    """One ``heli-mj simulate``: its options resolved, its scenario and tuning loaded, once each."""
    calls = {"resolve_options": 0, "load_scenario": 0, "load_tuning": 0}
    # Where each is looked up when called: the run's set-up resolves the options and loads the tuning; a scenario
    # name is loaded by the one scenario check (heli_mj.sim.scenario.as_scenario).
    homes = {"resolve_options": setup, "load_scenario": scenario_module, "load_tuning": setup}
    for name, home in homes.items():
        real = getattr(home, name)

        def counted(*args, _real=real, _name=name, **kwargs):
            calls[_name] += 1
            return _real(*args, **kwargs)

        monkeypatch.setattr(home, name, counted)
    assert main(["simulate", "roll+15", "--duration", "2"]) == 0
    assert calls == {"resolve_options": 1, "load_scenario": 1, "load_tuning": 1}


def test_a_second_run_of_the_same_plant_compiles_nothing(compiles):
    simulate(scenario="roll+15", duration=2.0)
    simulate(scenario="pitch+15", duration=2.0, params=Params(L_p=0.02))  # another damping: another plant
    assert compiles[0] == 2
    simulate(scenario="roll-15", duration=2.0)
    assert compiles[0] == 2


def test_each_build_is_its_own_copy_equal_to_a_fresh_compile(compiles):
    first = build_model(scene=False)
    first.dof_damping[:] = 123.0  # a caller changing its copy changes no other
    second = build_model(scene=False)
    assert compiles[0] == 1
    fresh = build_spec(scene=False).compile()
    for name in ("dof_damping", "body_mass", "body_inertia", "actuator_gainprm", "key_ctrl", "jnt_range"):
        np.testing.assert_array_equal(getattr(second, name), getattr(fresh, name))
    assert not np.array_equal(first.dof_damping, second.dof_damping)
    assert with_damping(model=second, params=Params(L_p=0.02)) is not second


def test_the_key_is_the_rigs_values_not_where_it_came_from(compiles):
    shipped = load_rig("quanser-standard")
    again = load_rig("quanser-standard")
    assert rig_key(shipped) == rig_key(again)
    build_model(rig=shipped, scene=False)
    build_model(rig=again, scene=False)
    build_model(rig=shipped, travel="locked", scene=False)
    build_model(rig=shipped, scene=True)
    assert compiles[0] == 3
    assert rig_key(rig_from_params(params=Params())) != rig_key(rig_from_params(params=preset("worst")))


def test_options_resolved_once_fly_as_simulate_does(compiles, monkeypatch):
    """``simulate_options``: the run of options resolved already, loading nothing again, bit-identical."""
    from heli_mj.sim.setup import resolve_options, timestep_of
    from heli_mj.sim.simulate import simulate_options

    p = Params()
    opts = resolve_options(scenario="roll+15", duration=2.0, timestep=timestep_of(p))
    loads = []
    monkeypatch.setattr(scenario_module, "load_scenario", lambda *a, **k: loads.append(a))
    monkeypatch.setattr(setup, "load_tuning", lambda *a, **k: loads.append(a))
    mine = simulate_options(options=opts, params=p)
    assert loads == []
    monkeypatch.undo()
    theirs = simulate(scenario="roll+15", duration=2.0)
    assert compiles[0] == 1
    for name in ("phi", "theta", "psi", "V_front", "V_back"):
        np.testing.assert_array_equal(mine[name], theirs[name])
