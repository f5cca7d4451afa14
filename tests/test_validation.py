"""Bad input refused before any work, with the value named (issue 11, items 2, 5 and 6).

Each test here failed on the code of issue 11: a sweep built its whole grid before counting
it, allocated a chunk's records without a bound, ``--connect`` was checked after the files
were written, the API took reversed ranges and empty point lists, ``Params`` took fractional
encoder counts and any gravity, a binary scenario file's error did not name it, the
``allow_out_of_range`` hint showed where it cannot help, ``--out ""`` wrote into the current
folder, a reference step could go past the hardware stops and the JSON duration was the
accumulated MuJoCo time.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
import tracemalloc

import pytest

from heli_mj import budget
from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.plant import names
from heli_mj.plant.params import OUT_OF_RANGE_HINT, Params, describe_fields
from heli_mj.sim.cases import fly
from heli_mj.sim.scenario import ScenarioError, load_scenario, parse_scenario
from heli_mj.sim.setup import MAX_DURATION, resolve_options
from heli_mj.sim.sweep import MAX_SWEEP_POINTS, check_range, grid_points, parse_range, sweep


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``heli-mj argv`` in-process: (exit code, stdout, stderr); argparse's exits count as exit codes."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


# ----- item 2: numbers validated before any work, with bounds where memory or time scale --------


def test_sweep_grid_counted_from_its_axes_before_any_point_is_built():
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"100000 x 100000 = 10000000000 points is more than the 100000"):
        sweep(scenario="roll+15", lp=(0.02, 0.2, 100_000), mq=(0.1, 0.9, 100_000))
    with pytest.raises(InputError, match=r"100000 x 100000"):
        grid_points(lp=(0.02, 0.2, 100_000), mq=(0.1, 0.9, 100_000))
    assert time.perf_counter() - start < 2.0  # 10^10 points would take hours (and all the memory)


def test_cli_sweep_grid_product_refused(capsys):
    code, _, err = _cli(["sweep", "roll+15", "--lp", "0.02:0.2:100000", "--mq", "0.1:0.9:100000"], capsys)
    assert code == 2
    assert "100000 x 100000" in err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--samples", "64", "--duration", "3600"], r"chunk_size=64 .*3600 s.*GiB limit"),
        (["--samples", "3000", "--chunk-size", "3000"], r"chunk_size=3000 .*GiB limit; at most \d+ simulation"),
    ],
)
def test_cli_sweep_memory_refused_before_allocating(argv, needle, capsys, tmp_path):
    code, _, err = _cli(["sweep", "roll+15", *argv], capsys)
    assert code == 2, err
    assert "Traceback" not in err
    assert re.search(needle, err), err


def test_sweep_api_refuses_a_chunk_beyond_the_memory_limit():
    fit = budget.largest_nsim(duration=20.0, timestep=0.001)
    assert 1 <= fit < 3000
    with pytest.raises(InputError, match=rf"chunk_size=3000 .*at most {fit} simulation"):
        sweep(scenario="roll+15", samples=3000, chunk_size=3000)
    # A chunk no larger than the points it holds: 10 samples in a chunk of 3000 are 10 runs.
    budget.check_record(duration=20.0, timestep=0.001, nsim=10, what="x")


def test_memory_estimate_bounds_the_measured_peak():
    """The estimate must not undercount (tracemalloc sees NumPy's allocations)."""
    from heli_mj.sim.batch import simulate_batch
    from heli_mj.sim.simulate import simulate

    simulate(scenario="roll+15", duration=2.0)  # warm caches (model, linearisation, designs)
    duration = 3.0
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        simulate(scenario="roll+15", duration=duration)
        single = tracemalloc.get_traced_memory()[1] - base
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        simulate_batch(scenario="roll+15", params=[Params()] * 4, duration=duration)
        batch = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert single <= budget.record_bytes(duration=duration, timestep=0.001, nsim=1, qpos_floats=len(names.JOINTS))
    assert batch <= budget.record_bytes(duration=duration, timestep=0.001, nsim=4)
    # ...and the longest run accepted fits the limit (so a single run is bounded by its duration).
    assert (
        budget.record_bytes(duration=MAX_DURATION, timestep=0.001, qpos_floats=len(names.JOINTS))
        <= budget.MAX_RECORD_BYTES
    )


def test_connect_not_a_url_refused_before_any_file_is_written(tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = _cli(["simulate", "roll+15", "--duration", "2", "--out", str(out), "--connect", "not a url"], capsys)
    assert code == 2
    assert "--connect" in err
    assert "'not a url'" in err
    assert "rerun+http://" in err
    assert not out.exists()


@pytest.mark.parametrize(
    "url", ["rerun+http://127.0.0.1:9876/proxy", "rerun://localhost:9876", "rerun+https://viewer.example:443/proxy"]
)
def test_connect_accepts_rerun_urls(url):
    from heli_mj.cli import build_parser

    args = build_parser().parse_args(["simulate", "roll+15", "--connect", url])
    assert args.connect == url


@pytest.mark.parametrize(
    "url", ["http://127.0.0.1:9876/proxy", "rerun+http://127.0.0.1/proxy", "rerun+http://:9876", "rerun+http://h:99999"]
)
def test_connect_refuses_other_urls(url, capsys):
    code, _, err = _cli(["simulate", "roll+15", "--connect", url], capsys)
    assert code == 2
    assert "argument --connect" in err
    assert repr(url) in err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (
            ["simulate", "roll+15", "--duration", "0"],
            "argument --duration: duration=0 s is outside its valid range; valid: a finite number > 0 s",
        ),
        (["simulate", "roll+15", "--duration", "1e9"], "longer than the 3600 s"),
        (["simulate", "roll+15", "--control-period", "-0.01"], "argument --control-period: control_period=-0.01"),
        (
            ["simulate", "roll+15", "--noise-deg", "-1"],
            "argument --noise-deg: noise_deg=-1 deg is negative; valid: [0, 180] deg",
        ),
        (
            ["simulate", "roll+15", "--noise-deg", "1e308"],
            "argument --noise-deg: noise_deg=1e+308 deg is outside its valid range; valid: [0, 180] deg",
        ),
        (["simulate", "roll+15", "--noise-deg", "abc"], "argument --noise-deg: noise_deg='abc' is not a number"),
        (["simulate", "roll+15", "--seed", "-3"], "argument --seed: seed=-3 is negative; valid: an integer >= 0"),
        (
            ["simulate", "roll+15", "--seed", "1.5"],
            "argument --seed: seed=1.5 is not an integer; valid: an integer >= 0",
        ),
        (["simulate", "roll+15", "--lp", "nan"], "argument --lp: 'nan' is not a finite number"),
        (["simulate", "roll+15", "--video", "v.mp4", "--fps", "0"], "argument --fps: fps=0.0 must be a positive"),
        (["simulate", "roll+15", "--video", "v.mp4", "--width", "-640"], "argument --width: width=-640"),
        (["run", "--height", "2.5"], "argument --height: height='2.5' is not a whole number"),
        (["sweep", "roll+15", "--samples", "0"], "--samples 0 must be between 1 and 100000"),
        (["sweep", "roll+15", "--samples", "100001"], "--samples 100001 must be between 1 and 100000"),
        (["sweep", "roll+15", "--samples", "1.5"], "argument --samples: invalid int value: '1.5'"),
        (["sweep", "roll+15", "--samples", "4", "--chunk-size", "0"], "argument --chunk-size: chunk_size=0 must be"),
        (["sweep", "roll+15", "--samples", "4", "--seed", "-1"], "argument --seed: seed=-1"),
        (
            ["sweep", "roll+15", "--samples", "4", "--duration", "inf"],
            "argument --duration: duration=inf is not finite; valid: a finite number > 0 s",
        ),
        (["sweep", "roll+15", "--lp", "0.2:0.02:3"], "lp='0.2:0.02:3': A=0.2 is greater than B=0.02"),
        (["picture", "--width", "0"], "argument --width: width=0 must be at least 1"),
        # Negative numbers argparse took for options ("expected one argument", the value unnamed):
        (["simulate", "roll+15", "--mq", "-1e-5"], "argument --mq: M_q=-1e-5 N m s/rad is outside the report's range"),
        (["trim", "--pitch-deg", "-inf"], "argument --pitch-deg: '-inf' is not a finite number"),
        (["sweep", "roll+15", "--lp", "-0.1:0.2:3"], "lp='-0.1:0.2:3' leaves the report's range"),
    ],
)
def test_numeric_flags_checked_when_parsed(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = _cli(argv, capsys)
    assert code == 2
    assert needle in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"duration": "20"}, "duration='20' must be a number"),
        ({"control_period": "0.001"}, "control_period='0.001' must be a number"),
        ({"noise_deg": [1.0]}, r"noise_deg=\[1.0\] must be a number"),
        ({"duration": True}, "duration=True must be a number"),
        ({"quantize": "yes"}, "quantize='yes' must be True, False or None"),
        ({"scenario": None}, "scenario=None must be a Scenario"),
    ],
)
def test_run_options_refuse_non_numbers_by_name(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        resolve_options(**{"scenario": "roll+15", **kwargs})


@pytest.mark.parametrize(
    ("noise_deg", "needle"),
    [
        (1e308, r"noise_deg=1e\+308 deg is outside its valid range; valid: \[0, 180\] deg"),
        (-1.0, r"noise_deg=-1.0 deg is negative; valid: \[0, 180\] deg"),
        (float("nan"), r"noise_deg=nan is not finite; valid: \[0, 180\] deg"),
    ],
)
def test_run_options_check_the_noise_as_the_scenario_file_does(noise_deg, needle):
    """The API's noise is the scenario field's: 1e308 deg was a traceback (its square overflowed) before."""
    with pytest.raises(InputError, match=needle):
        resolve_options(scenario="roll+15", noise_deg=noise_deg)
    assert resolve_options(scenario="roll+15", noise_deg=180.0) is not None  # the edge still runs


# ----- item 5: API edges ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"points": []}, r"points=\[\] is empty"),
        ({"points": [{"L_p": 0.1}]}, r"points\[0\]=.*exactly the keys 'L_p' and 'M_q'"),
        ({"points": [{"L_p": 0.1, "M_q": 5.0}]}, r"points\[0\]=.*M_q=5.0"),
        ({"samples": 0}, r"samples=0 must be between 1 and 100000"),
        ({"samples": 2.5}, r"samples=2.5 must be a whole number"),
        ({"samples": 4, "chunk_size": 0}, r"chunk_size=0 must be at least 1"),
        ({"samples": 4, "seed": -1}, r"seed=-1 must be at least 0"),
        ({"samples": 4, "duration": -1.0}, r"duration=-1.0 must be a positive number"),
        ({"samples": 4, "duration": 7200.0}, r"duration=7200 s is longer than the 3600 s"),
        ({"samples": 4, "travel": "loose"}, r"loose"),
        ({"lp": (0.2, 0.02, 5)}, r"lp=\(0.2, 0.02, 5\): A=0.2 is greater than B=0.02"),
        ({"mq": (0.1, 0.9, 0)}, r"N=0 must be at least 1"),
        ({"lp": (0.0, 0.2, 3)}, r"leaves the report's range of L_p"),
        ({"lp": (0.02, 0.2, 2.5)}, r"N=2.5 must be a whole number"),
    ],
)
def test_sweep_api_refuses_bad_input(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        sweep(scenario="roll+15", **kwargs)


def test_api_and_cli_refuse_reversed_ranges_with_one_check():
    with pytest.raises(InputError) as api:
        check_range(value=(0.2, 0.02, 5), name="lp")
    with pytest.raises(InputError) as cli:
        parse_range(text="0.2:0.02:5", name="lp")
    assert str(api.value).split(": ", 1)[1] == str(cli.value).split(": ", 1)[1] == "A=0.2 is greater than B=0.02"


@pytest.mark.parametrize("bad", [None, 3, 1.5, ["roll+15"]])
def test_fly_refuses_a_missing_scenario_clearly(bad):
    with pytest.raises(InputError, match=re.escape(f"scenario={bad!r} must be a Scenario, a shipped scenario name")):
        fly(scenario=bad)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"counts_roll": 1.5}, r"counts_roll=1.5 is not a whole number"),
        ({"counts_pitch": 4096.0}, r"counts_pitch=4096.0 is not a whole number"),
        ({"counts_travel": True}, r"counts_travel=True is not a whole number"),
        ({"counts_roll": 0}, r"counts_roll=0 counts/rev is outside its valid range \[1, 16777216\]"),
        ({"g": 1e308}, r"g=1e\+308 m/s\^2 is outside its valid range \[9.7, 9.9\]"),
        ({"g": 0.0}, r"g=0.0 m/s\^2"),
        ({"K_tau": 1e300}, r"K_tau=1e\+300 N s/rad is outside its valid range \(0, 1\]"),
    ],
)
def test_params_refuse_impossible_values(kwargs, needle):
    with pytest.raises(InputError, match=needle):
        Params(**kwargs)


def test_every_param_has_a_finite_valid_range_and_its_far_side_is_refused():
    import numpy as np

    assert Params(counts_roll=np.int64(2048)).counts_roll == 2048
    for row in describe_fields():
        assert not row["range"].endswith("inf)"), row
        field = next(f for f in dataclasses.fields(Params) if f.name == row["name"])
        if "choices" in field.metadata:  # a name (thrust_model): anything but its choices is refused
            with pytest.raises(InputError, match=rf"{row['name']}='bogus' is not valid; valid: "):
                Params(**{row["name"]: "bogus"})
            continue
        hi = field.metadata["hi"]
        too_big = int(hi) * 10 + 10 if field.type == "int" else hi * 10 + 10
        with pytest.raises(InputError, match=rf"{row['name']}="):
            Params(**{row["name"]: too_big})


# ----- item 6: small ones -----------------------------------------------------------------------


def test_binary_scenario_file_error_names_the_file(tmp_path, capsys):
    path = tmp_path / "picture.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    with pytest.raises(ScenarioError, match=rf"{path.name}.*not UTF-8 text"):
        load_scenario(path)
    code, _, err = _cli(["simulate", str(path)], capsys)
    assert code == 2
    assert str(path) in err
    assert "Traceback" not in err


def test_out_of_range_hint_only_where_it_helps(capsys):
    with pytest.raises(InputError) as physical:
        Params(L_p=0.5)
    assert OUT_OF_RANGE_HINT in str(physical.value)
    assert Params(L_p=0.5, allow_out_of_range=True).L_p == 0.5
    for bad in ({"L_p": -0.1}, {"M_q": -1.0}, {"L_p": -0.1, "allow_out_of_range": True}):
        with pytest.raises(InputError) as negative:
            Params(**bad)
        assert "allow_out_of_range" not in str(negative.value)
        assert "negative" in str(negative.value)
    for flag, field, value in (("--lp", "L_p", "0.5"), ("--lp", "L_p", "-0.1"), ("--mq", "M_q", "0.05")):
        code, _, err = _cli(["simulate", "roll+15", flag, value], capsys)
        assert code == 2
        assert f"argument {flag}: {field}={value} N m s/rad is outside the report's range" in err
        assert "allow_out_of_range" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "roll+15", "--duration", "2", "--out", ""],
        ["simulate", "roll+15", "--duration", "2", "--out", "  "],
        ["simulate", "roll+15", "--duration", "2", "--rrd", ""],
        ["simulate", "roll+15", "--duration", "2", "--video", ""],
        ["run", "--out", ""],
        ["sweep", "roll+15", "--samples", "2", "--out", ""],
        ["report", "--out", ""],
    ],
)
def test_empty_paths_refused(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = _cli(argv, capsys)
    assert code == 2
    assert "is not a path" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("initial", "steps", "needle"),
    [
        ({}, [{"axis": "pitch", "size_deg": 40.0, "time_s": 1.0}], r"steps\[0\].size_deg=40 takes the pitch reference"),
        (
            {"pitch_deg": 20.0},
            [{"axis": "pitch", "size_deg": 10.0, "time_s": 1.0}, {"axis": "pitch", "size_deg": 10.0, "time_s": 2.0}],
            r"steps\[1\].size_deg=10 takes the pitch reference to 40 deg at t=2 s",
        ),
        ({}, [{"axis": "pitch", "size_deg": -30.0, "time_s": 1.0}], r"to -30 deg .*between -27.5 and 36 deg"),
        ({}, [{"axis": "roll", "size_deg": 32.0, "time_s": 1.0}], r"roll reference to 32 deg .*between -32 and 32"),
        ({"roll_deg": -35.0}, [], r"initial.roll_deg=-35 is outside the hardware stops"),
    ],
)
def test_reference_beyond_the_stops_refused_like_an_initial_angle(initial, steps, needle):
    data = {"duration_s": 5.0, "controller": "dofb", "initial": initial, "steps": steps}
    with pytest.raises(ScenarioError, match=needle):
        parse_scenario(data, name="x")


def test_steps_inside_the_stops_still_accepted():
    data = {
        "duration_s": 5.0,
        "controller": "dofb",
        "initial": {"pitch_deg": 30.0},
        "steps": [
            {"axis": "pitch", "size_deg": 10.0, "time_s": 1.0},
            {"axis": "pitch", "size_deg": -10.0, "time_s": 1.0},
        ],
    }
    sc = parse_scenario(data, name="x")  # +10 and -10 at the same instant: the reference stays at 30 deg
    assert sc.final_reference("pitch") == pytest.approx(math.radians(30.0))


def test_cli_refuses_a_scenario_file_stepping_past_a_stop(tmp_path, capsys):
    path = tmp_path / "far.toml"
    path.write_text('duration_s = 5.0\ncontroller = "dofb"\n[[steps]]\naxis = "roll"\nsize_deg = 35.0\ntime_s = 1.0\n')
    code, _, err = _cli(["simulate", str(path)], capsys)
    assert code == 2
    assert "steps[0].size_deg=35" in err
    assert "hardware stops" in err


def test_json_duration_is_step_count_times_timestep(capsys):
    code, out, _ = _cli(["simulate", "roll+15", "--json"], capsys)
    assert code == 0
    assert json.loads(out)["duration_s"] == 20.0
    assert '"duration_s": 20.0,' in out
    case = fly(scenario="roll+15", duration=2.5)
    assert case.metrics.duration_s == 2.5
    assert case.metrics.as_dict()["duration_s"] == 2.5


def test_sweep_max_points_is_the_single_limit():
    assert MAX_SWEEP_POINTS == 100_000
    assert len(grid_points(lp=(0.02, 0.2, 3), mq=(0.1, 0.9, 2))) == 6


def test_a_sweep_of_a_scenario_file_reports_its_worst_case(tmp_path, capsys):
    """A scenario given as a file (not a shipped name) is swept to the end: the ranking never reloads it by name."""
    import shutil

    from heli_mj import cli
    from heli_mj.sim.scenario import _scenario_dir

    mine = tmp_path / "my-step.toml"
    shutil.copyfile(str(_scenario_dir() / "pitch+15.toml"), mine)
    assert cli.main(["sweep", str(mine), "--samples", "2", "--duration", "2", "--travel", "locked"]) == 0
    out = capsys.readouterr().out
    assert "worst pitch" in out
