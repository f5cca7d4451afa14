"""Issue 25, items 1, 6, 7 and 17: sizes bounded before work by the one budget, and the API's argument types.

Each test failed before the fix: ``simulate_batch`` took a million plants and was OOM-killed, ``tune``'s
``--linear-grid``, ``--grid``, ``--points``, ``--map-grid`` (the last only after the search), ``--samples``,
``--span 1e308`` and ``--seed 99999999999999999999`` ended in tracebacks or the kernel's OOM killer, an
identification replayed a run of any length, and ``simulate(params={...})``, ``params='worst'``,
``simulate_batch(params=[1, 2])``, ``seeds=[1.5, 2]`` raised raw ``TypeError``/``AttributeError``,
``duration=np.int64(2)`` was refused and ``sweep(out='')`` wrote into the current folder.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pytest

from heli_mj import budget
from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.plant.identify import Run, identify
from heli_mj.plant.params import Params
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.setup import resolve_options
from heli_mj.sim.simulate import simulate
from heli_mj.sim.sweep import MAX_SWEEP_POINTS, sweep
from heli_mj.tune.score import Box, Plan, grid_points, sample_points
from heli_mj.tune.validate import random_points


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


# ----- (a) one size budget -----------------------------------------------------------------------


def test_simulate_batch_applies_the_record_budget_before_any_work():
    start = time.perf_counter()
    fit = budget.largest_nsim(duration=20.0, timestep=0.001)
    with pytest.raises(InputError, match=rf"params \(1000000 simulations\).*4 GiB limit; at most {fit} simulation"):
        simulate_batch(scenario="roll+15", params=[Params()] * 1_000_000, duration=20)
    assert time.perf_counter() - start < 5.0  # refused, not flown


def test_the_sweep_and_the_study_limits_are_one_number():
    assert MAX_SWEEP_POINTS == budget.MAX_POINTS


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--linear-grid", "100000"], r"linear_n=100000: a 100000 x 100000 grid of 10000000000 points"),
        (["--map-grid", "100000"], r"--map-grid=100000: a 100000 x 100000 grid"),
        (["--samples", "1000000"], r"samples=1000000: a sample of 1000000 points"),
        (["--validate", "table3", "--grid", "1000"], r"--grid=1000: a 1000 x 1000 grid of 1000000 points"),
        (["--validate", "table3", "--points", "1000000"], r"points=1000000: a random sample of 1000000 points"),
        (["--span", "1e308"], r"--span 1e\+308 is not valid; valid: decades in \(0, 10\]"),
        (["--seed", "99999999999999999999"], r"--seed 99999999999999999999 is not valid; valid: an integer in \[0"),
    ],
)
def test_tune_sizes_refused_before_any_work(argv, needle, capsys, tmp_path):
    start = time.perf_counter()
    code, err = _cli(["tune", *argv, "--out", str(tmp_path / "t")], capsys)
    assert code == 2, err
    assert "Traceback" not in err
    assert "more than the 100000 points" in err or "not valid" in err
    assert re.search(needle, err), err
    assert not (tmp_path / "t").exists()  # nothing written
    assert time.perf_counter() - start < 10.0


def test_tune_api_sizes_use_the_budget():
    box = Box()
    with pytest.raises(InputError, match=r"a 400 x 400 grid of 160000 points is more than the 100000"):
        grid_points(box=box, n=400)
    with pytest.raises(InputError, match=r"samples=200000"):
        sample_points(box=box, n=200_000, seed=0)
    with pytest.raises(InputError, match=r"points=200000"):
        random_points(box=box, n=200_000)
    with pytest.raises(InputError, match=r"linear_n=1000"):
        Plan.make(scenarios=["roll+15"], linear_n=1000)
    assert len(grid_points(box=box, n=316)) == 316 * 316  # the largest that fits


def test_tune_batches_are_flown_in_pieces_that_fit():
    parts = budget.pieces(n=2000, duration=20.0, timestep=0.001)
    fit = budget.largest_nsim(duration=20.0, timestep=0.001)
    assert [len(p) for p in parts[:-1]] == [fit] * (len(parts) - 1)
    assert sum(len(p) for p in parts) == 2000
    assert parts[0].start == 0
    assert parts[-1].stop == 2000
    with pytest.raises(InputError, match=r"even one run"):
        budget.pieces(n=1, duration=1e7, timestep=0.001)


def _run(n: int, dt: float) -> Run:
    t = np.arange(n) * dt
    z = np.zeros(n)
    return Run(time=t, roll=z, pitch=z, V_front=z + 0.4, V_back=z + 0.4)


@pytest.mark.parametrize(
    ("n", "dt", "needle"),
    [(50, 100.0, r"span 5000 s, longer than the 3600 s"), (2_000_000, 1.0, r"is time_s in seconds")],
)
def test_identify_replay_bounded_before_any_replay(n, dt, needle):
    start = time.perf_counter()
    with pytest.raises(InputError, match=needle):
        identify(run=_run(n, dt), base=Params(), fit=("L_p",), travel="locked")
    assert time.perf_counter() - start < 2.0


# ----- (g) the API refuses wrong types with InputError -----------------------------------------------


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (
            lambda: simulate(scenario="roll+15", params={"L_p": 0.1}),
            r"params=\{'L_p': 0.1\} is not valid; valid: a Params",
        ),
        (lambda: simulate(scenario="roll+15", params="worst"), r"params='worst' is not valid; valid: a Params"),
        (lambda: simulate(scenario="roll+15", design_params=3), r"design_params=3 is not valid"),
        (lambda: simulate_batch(scenario="roll+15", params=[1, 2]), r"params\[0\]=1 is not valid; valid: a Params"),
        (lambda: simulate_batch(scenario="roll+15", params=Params()), r"params=Params\(.*valid: a sequence of Params"),
        (
            lambda: simulate_batch(scenario="roll+15", params=[Params()] * 2, seeds=[1.5, 2]),
            r"seeds\[0\]=1.5 is not valid",
        ),
        (
            lambda: simulate_batch(scenario="roll+15", params=[Params()] * 2, seeds=[1, -2]),
            r"seeds\[1\]=-2 is not valid",
        ),
        (lambda: simulate_batch(scenario="roll+15", params=[Params()], seeds=7), r"seeds=7 is not valid"),
        (lambda: sweep(scenario="roll+15", samples=1, out=""), r"out='' is not a folder name"),
        (lambda: sweep(scenario="roll+15", samples=1, out="  "), r"out='  ' is not a folder name"),
        (lambda: sweep(scenario="roll+15", samples=1, out=5), r"out=5 is not valid; valid: a folder path"),
    ],
)
def test_api_refuses_wrong_types_with_input_error(call, needle, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=needle):
        call()
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


def test_numpy_numbers_accepted_as_python_numbers():
    for duration in (np.int64(2), np.float32(2.0), 2, 2.0):
        opts = resolve_options(scenario="roll+15", duration=duration, seed=np.int64(3))
        assert opts.duration == 2.0
        assert opts.n == 2000
        assert opts.seed == 3
        assert type(opts.seed) is int
    runs = simulate_batch(scenario="roll+15", params=[Params()], seeds=[np.int64(4)], duration=np.int64(2))
    assert runs[0].info.seed == 4
    assert type(runs[0].info.seed) is int
