"""``heli-mj tune``: a reproducible, resumable search that improves a bad tuning; the shipped ``robust``
tuning on unseen plants; bad input refused with exit 2 before any work."""

import json
import tomllib

import numpy as np
import pytest

from controllers.tuning import AxisTuning, Tuning, load_tuning, tuning_names
from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE
from heli_mj.tune.defaults import SAMPLE_SEED, VALIDATION_SEED
from heli_mj.tune.score import LINEAR_FAIL, Box, Plan, evaluate, linear_screen, sample_points
from heli_mj.tune.search import search, to_tuning, to_vector
from heli_mj.tune.validate import check_points, random_points

#: A deliberately bad start: roll's control weight 100x Table 3's and its integral penalty 1/100 of it,
#: so the roll step crawls (it has not settled within the short run at any damping).
BAD = Tuning(
    name="bad",
    description="deliberately sluggish roll",
    roll=AxisTuning(rho=10.0, r_ww=1.0, r_vv=0.01, int_penalty=1.0),
    pitch=AxisTuning(rho=0.15, r_ww=10.0, r_vv=0.2, int_penalty=20.0),
)


def tiny_plan():
    """One 6-s roll case on the locked rig, the corners and the nominal plant, a 3 x 3 linear screen."""
    return Plan.make(scenarios=["roll+15"], travel="locked", samples=0, linear_n=3, duration=6.0)


def tiny_search(tmp_path, name, *, budget, resume=False):
    return search(
        plan=tiny_plan(),
        baseline=BAD,
        budget=budget,
        seed=3,
        span=2.0,
        popsize=1,
        log=tmp_path / name,
        resume=resume,
        nominal=False,
    )


def test_vector_round_trip():
    t = load_tuning("table3")
    back = to_tuning(to_vector(t), name="x")
    for axis in ("roll", "pitch"):
        for key, value in t.axis(axis).as_dict().items():
            assert getattr(back.axis(axis), key) == pytest.approx(value, rel=1e-12)


def test_linear_screen_sees_table3_unstable_at_low_roll_damping():
    """The report's finding: Table 3 goes unstable at the low-damping edge; the screen must say so."""
    plan = Plan.make(linear_n=5)
    screen = linear_screen(plan=plan, tuning=load_tuning("table3"))
    assert screen.unstable > 0
    assert 0.3 < screen.max_real < 0.6  # the report's +0.449 1/s pair (continuous loop), here of the discrete loop
    assert evaluate(plan=plan, tuning=load_tuning("table3"), targets=None).value >= LINEAR_FAIL


def test_tiny_search_improves_a_bad_tuning_and_is_reproducible(tmp_path):
    a = tiny_search(tmp_path, "a.jsonl", budget=10)
    assert a.baseline.stage == "nonlinear"
    assert a.baseline.failures == a.baseline.runs == 5  # fails everywhere
    assert a.best.value < a.baseline.value
    assert a.best.failures < a.baseline.failures
    b = tiny_search(tmp_path, "b.jsonl", budget=10)
    np.testing.assert_array_equal(a.best_x, b.best_x)
    la = [json.loads(line) for line in (tmp_path / "a.jsonl").read_text().splitlines()]
    lb = [json.loads(line) for line in (tmp_path / "b.jsonl").read_text().splitlines()]
    assert len(la) == 11  # the header and every evaluation
    assert [r.get("x") for r in la] == [r.get("x") for r in lb]
    assert [r["score"]["value"] for r in la[1:]] == [r["score"]["value"] for r in lb[1:]]


def test_resume_answers_logged_candidates_and_continues(tmp_path):
    part = tiny_search(tmp_path, "r.jsonl", budget=4)
    assert part.flown == 4
    with open(tmp_path / "r.jsonl", "a") as fh:
        fh.write('{"kind": "eval", "n": 5, "x": [0.1')  # a line cut by a hard kill
    resumed = tiny_search(tmp_path, "r.jsonl", budget=8, resume=True)
    assert resumed.evaluations == 8
    assert resumed.flown == 4  # the first four came from the log
    fresh = tiny_search(tmp_path, "f.jsonl", budget=8)
    np.testing.assert_array_equal(resumed.best_x, fresh.best_x)
    assert resumed.best.value == fresh.best.value
    evals = [json.loads(line) for line in (tmp_path / "r.jsonl").read_text().splitlines()][1:]
    assert len(evals) == 8


def test_resume_refuses_another_search(tmp_path):
    tiny_search(tmp_path, "r.jsonl", budget=1)
    with pytest.raises(InputError, match="seed"):
        search(plan=tiny_plan(), baseline=BAD, budget=2, seed=4, span=2.0, popsize=1, log=tmp_path / "r.jsonl",
               resume=True, nominal=False)  # fmt: skip


def test_shipped_robust_tuning_is_selectable_and_records_its_origin():
    assert "robust" in tuning_names()
    t = load_tuning("robust")
    assert "heli-mj tune" in t.description
    text = (load_tuning.__globals__["_tuning_dir"]() / "robust.toml").read_text()
    assert "# Made by: heli-mj tune" in text
    assert "Seed " in text
    tomllib.loads(text)


def test_robust_passes_unseen_points():
    """Twelve random plants the search never saw (another seed than its Sobol sample), all six cases."""
    plan = Plan.make()
    unseen = random_points(box=plan.box, n=12, seed=VALIDATION_SEED)
    assert not set(unseen) & set(plan.points)
    assert not set(unseen) & set(sample_points(box=plan.box, n=4, seed=SAMPLE_SEED))
    check = check_points(plan=plan, tuning=load_tuning("robust"), points=unseen)
    assert check.runs == 72
    assert check.runs_passed == check.runs, check.failures


def test_quanser_robust_passes_unseen_points_where_table3_does_not():
    """Quanser's rig: the shipped quanser-robust (``tune --rig quanser-standard``) on 12 unseen plants, all six
    cases; Table 3 fails some of the same runs (the search had something to find)."""
    from heli_mj.plant.rig import load_rig

    plan = Plan.make(base=load_rig("quanser-standard").params())
    unseen = random_points(box=plan.box, n=12, seed=VALIDATION_SEED)
    tuned = check_points(plan=plan, tuning=load_tuning("quanser-robust"), points=unseen)
    assert tuned.runs == 72
    assert tuned.runs_passed == tuned.runs, tuned.failures
    assert check_points(plan=plan, tuning=load_tuning("table3"), points=unseen).runs_passed < tuned.runs
    assert "--rig quanser-standard" in load_tuning("quanser-robust").description
    assert load_tuning("quanser-robust").rig == "quanser-standard"
    assert load_tuning("robust").rig == "report"


def test_robust_travel_passes_unseen_points():
    """The coupled design's searched [travel] table: the 30 deg travel step on 12 unseen plants, free rig."""
    plan = Plan.make(controller="travel-dofb")
    assert plan.travel == "free"
    assert [s.name for s in plan.scenarios] == ["travel+30"]
    tuning = load_tuning("robust-travel")
    assert tuning.roll == load_tuning("robust").roll
    assert tuning.travel != load_tuning("robust").travel
    check = check_points(plan=plan, tuning=tuning, points=random_points(box=plan.box, n=12, seed=VALIDATION_SEED))
    assert check.runs == 12
    assert check.runs_passed == check.runs, check.failures
    before = check_points(plan=plan, tuning=load_tuning("table3"), points=Box().corners())
    assert before.runs_passed < before.runs  # Table 3's [travel] table fails at the box's corners


def test_box_validation():
    assert Box().lp == L_P_RANGE
    assert Box().mq == M_Q_RANGE
    with pytest.raises(InputError, match=r"0\.01"):
        Box(lp=(0.01, 0.2))
    with pytest.raises(InputError, match="LOW < HIGH"):
        Box(mq=(0.5, 0.5))
    with pytest.raises(InputError, match="empty"):
        Plan.make(scenarios=[])
    with pytest.raises(InputError, match="budget"):
        search(plan=tiny_plan(), budget=0)


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--lp", "0.01:0.2"], "0.01"),
        (["--mq", "0.1:1.5"], "1.5"),
        (["--lp", "0.2:0.02"], "0.2:0.02"),
        (["--lp", "abc"], "abc"),
        (["--scenarios"], "empty"),
        (["--scenarios", "no-such-case"], "no-such-case"),
        (["--scenarios", "travel+30"], "travel+30"),
        (["--controller", "travel-dofb", "--travel", "locked"], "travel='locked'"),
        (["--controller", "no-such-design"], "no-such-design"),
        (["--budget", "0"], "--budget 0"),
        (["--validate", "robust", "--points", "0"], "--points 0"),
    ],
)
def test_cli_refuses_bad_input_with_exit_2(tmp_path, capsys, argv, named):
    out = tmp_path / "out"
    code = main(["tune", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert named in err
    assert not out.exists()  # refused before any work


def test_interrupted_search_resumes_from_its_log(tmp_path):
    """SIGINT mid-search: exit 130 with the log kept; --resume answers the logged candidates and finishes."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "t"
    argv = [sys.executable, "-m", "heli_mj.cli", "tune", "--scenarios", "roll+15", "--duration", "6",
            "--samples", "0", "--linear-grid", "3", "--map-grid", "2", "--no-nominal", "--popsize", "1",
            "--seed", "5", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": "egl", "RERUN_ANALYTICS": "0"}
    proc = subprocess.Popen([*argv, "--budget", "400"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    log = out / "log.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not log.is_file() or len(log.read_text().splitlines()) < 4):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "continue with the same command and --resume" in err.decode()
    kept = len(log.read_text().splitlines()) - 1
    assert kept >= 3
    done = subprocess.run(
        [*argv, "--budget", str(kept + 2), "--resume"], check=False, env=env, capture_output=True, timeout=300
    )
    assert done.returncode == 0, done.stderr.decode()
    assert f"{kept + 2} candidates (2 flown now)" in done.stdout.decode()
    assert (out / "robust.toml").is_file()
    assert (out / "heatmap.png").is_file()


def test_a_plan_for_another_rig_designs_for_it_and_varies_its_damping():
    """``tune --rig``: the candidates are designed for the rig, and every point is the rig with its damping."""
    from heli_mj.plant.rig import load_rig
    from heli_mj.tune.score import fly_points

    base = load_rig("quanser-standard").params()
    plan = Plan.make(base=base, scenarios=["roll+15"], duration=4.0, samples=0, linear_n=2)
    assert plan.plant((0.05, 0.3)) == base.replace(L_p=0.05, M_q=0.3)
    assert not plan.has_nominal  # the rig's own damping (0, 0) lies outside the report's box
    assert plan.as_dict()["rig"]["rig"]["name"] == "quanser-standard"  # a resumed search must match the rig
    screen = linear_screen(plan=plan, tuning=load_tuning("table3"))
    assert screen.n == 4
    (outcome,) = fly_points(plan=plan, tuning=load_tuning("table3"), points=[(0.05, 0.3)])
    from heli_mj import fly

    alone = fly(scenario="roll+15", duration=4.0, travel="locked", params=plan.plant((0.05, 0.3)), design_params=base)
    assert outcome.passed == alone.metrics.passed
    assert outcome.settling_s["roll"] == alone.metrics.axes["roll"].settling_time_s
    code = main(["tune", "--rig", "no-such-rig", "--budget", "1"])
    assert code == 2


def test_a_searched_tuning_file_names_its_rig():
    """``tune --rig`` writes ``rig = ...`` into the tuning file, which reads back with it."""
    from controllers.tuning import parse_tuning
    from heli_mj.tune.search import tuning_toml

    t = to_tuning(to_vector(load_tuning("table3")), name="x", description="d", rig="quanser-standard")
    back = parse_tuning(tomllib.loads(tuning_toml(tuning=t, comments=[])), source="x.toml")
    assert back.rig == "quanser-standard"
    assert back.roll == t.roll
    report = to_tuning(to_vector(load_tuning("table3")), name="y", description="d")
    assert "rig =" not in tuning_toml(tuning=report, comments=[])
