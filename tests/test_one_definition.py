"""Issue 21's clean-up: each concept the review found written several times now has one definition, used everywhere.

The coupled-design predicate, the encoder-error formula, the scenario-or-name check, the per-run seeds and offsets,
the output-folder name check, the journals' record reader and the examples' shared roll loop (no flight here: each
check is refused or computed before any work).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from controllers.examples import feedback_linearising, pid
from controllers.weights import encoder_error_rms, encoder_error_variance, encoder_noise_intensity
from heli_mj.errors import InputError, ScenarioError
from heli_mj.files import folder_path
from heli_mj.plant.fit_check import NoiseFloor
from heli_mj.plant.params import Params
from heli_mj.sim import faults
from heli_mj.sim.arguments import per_run
from heli_mj.sim.journal import LineError, record_line
from heli_mj.sim.scenario import CONTROLLERS, COUPLED_CONTROLLERS, as_scenario, is_coupled, load_scenario
from heli_mj.sim.user import fly_controller_batch
from heli_mj.tune.log import EvalLine

#: The report's roll and pitch encoder step (4096 counts per turn), rad; and 0.02 deg of added noise, rad.
_STEP = 2.0 * math.pi / 4096
_NOISE = math.radians(0.02)


def test_the_coupled_designs_are_the_travel_controllers_and_nothing_else():
    assert set(COUPLED_CONTROLLERS) <= set(CONTROLLERS)
    for c in CONTROLLERS:
        assert is_coupled(c) == c.startswith("travel-"), c
    for label in ("gains:roll.json", "controllers.examples.pid:PidCascade", "external", ""):
        assert not is_coupled(label)


def test_one_encoder_error_formula_feeds_the_alarm_the_fit_and_the_filter_weights():
    variance = _STEP**2 / 12.0 + _NOISE**2
    assert encoder_error_variance(step=_STEP, noise=_NOISE) == pytest.approx(variance, rel=1e-15)
    assert encoder_error_rms(step=_STEP, noise=_NOISE) == pytest.approx(math.sqrt(variance), rel=1e-15)
    period = 0.001
    assert encoder_noise_intensity(counts=4096, noise_std=_NOISE, period=period) == pytest.approx(
        variance * period, rel=1e-15
    )
    floor = NoiseFloor(step={"roll": _STEP, "pitch": _STEP}, sigma={"roll": _NOISE, "pitch": _NOISE}, source="test")
    assert floor.rms("roll") == pytest.approx(math.sqrt(variance), rel=1e-15)
    threshold = faults.innovation_threshold(axis="pitch", quant=_STEP, noise=_NOISE)
    assert threshold == max(faults.INNOVATION_K * math.sqrt(variance), faults.INNOVATION_FLOOR["pitch"])


def test_a_scenario_is_taken_as_it_is_loaded_by_name_or_refused_naming_the_value():
    sc = load_scenario("roll+15")
    assert as_scenario(sc) is sc
    assert as_scenario("roll+15") == sc
    for bad in (123, None, ["roll+15"]):
        with pytest.raises(
            ScenarioError, match=re.escape(f"scenario={bad!r} must be a Scenario, a shipped scenario name")
        ):
            as_scenario(bad)


def test_per_run_seeds_and_offsets_are_checked_once_and_named():
    assert per_run(n=2, seeds=None, initial_offsets_deg=None, default_seed=7) == ([7, 7], None)
    seeds, offsets = per_run(n=1, seeds=[3], initial_offsets_deg=[(90.0, -90.0)], default_seed=0)
    assert seeds == [3]
    assert offsets == [(math.pi / 2, -math.pi / 2)]
    with pytest.raises(InputError, match=r"seeds\[1\]=-1 is not valid; valid: a non-negative integer"):
        per_run(n=2, seeds=[0, -1], initial_offsets_deg=None, default_seed=0)
    with pytest.raises(InputError, match="initial_offsets_deg has 1 entries; expected 2"):
        per_run(n=2, seeds=None, initial_offsets_deg=[(0.0, 0.0)], default_seed=0)


def test_your_controllers_batch_refuses_bad_seeds_before_any_work():
    """``fly_controller_batch`` now checks its seeds as ``simulate_batch`` does (it took any list before)."""
    with pytest.raises(InputError, match=r"seeds\[0\]=1.5 is not valid"):
        fly_controller_batch(controller=pid.PidCascade(), scenario="roll+15", params=[Params()], seeds=[1.5])


def test_an_output_folder_name_is_checked_alike_everywhere(tmp_path: Path):
    assert folder_path("out", label="--out 'out'") == Path("out")
    with pytest.raises(InputError, match="--out '  ' is not a folder name"):
        folder_path("  ", label="--out '  '")
    a_file = tmp_path / "f"
    a_file.write_text("x")
    with pytest.raises(InputError, match=r"out='.*f' is a file, not a folder"):
        folder_path(str(a_file), label=f"out={str(a_file)!r}")


def test_a_journal_line_is_read_as_its_record_or_refused_saying_why():
    with pytest.raises(LineError, match="is not an evaluation record"):
        record_line("[1, 2]", model=EvalLine, what="an evaluation record")
    with pytest.raises(LineError, match="not JSON"):
        record_line("{", model=EvalLine, what="an evaluation record")
    with pytest.raises(LineError, match="kind"):
        record_line('{"kind": "other"}', model=EvalLine, what="an evaluation record")


def test_the_feedback_linearising_roll_loop_is_the_cascades():
    fl, cascade = feedback_linearising.Gains(), pid.Gains()
    for name in ("kp_phi", "ki_phi", "kd_phi", "phi_max", "tau", "tau_psi", "v_limit"):
        assert getattr(fl, name) == getattr(cascade, name), name
