"""Batched closed loops agree with single runs; sweeps are reproducible and find the physics' worst case."""

import concurrent.futures
import json

import numpy as np
import pytest

from heli_mj.cli import main
from heli_mj.plant.params import Params
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.simulate import simulate
from heli_mj.sim.sweep import grid_points, parse_range, random_points, sweep

PLANTS = [Params(L_p=0.05, M_q=0.3), Params(L_p=0.15, M_q=0.8), Params(), Params(m=1.2, M=3.6, L_p=0.02)]


@pytest.mark.parametrize("travel", ["free", "locked"])
def test_batch_equals_single_runs(travel):
    seeds = [1, 2, 3, 4]
    offsets = [(0.0, 0.0), (2.0, -1.0), (0.0, 0.0), (-3.0, 0.5)]
    kw = {"scenario": "roll+15", "travel": travel, "duration": 2.5, "noise_deg": 0.02, "quantize": True}
    batch = simulate_batch(params=PLANTS, seeds=seeds, initial_offsets_deg=offsets, keep_qpos=True, **kw)
    for p, s, off, b in zip(PLANTS, seeds, offsets, batch, strict=True):
        single = simulate(params=p, design_params=Params(), seed=s, **kw) if off == (0.0, 0.0) else None
        if single is None:
            continue
        assert b.status == single.status
        for key in single.signals:
            a, c = single[key], b[key]
            assert a.shape == c.shape, key
            np.testing.assert_allclose(c, a, rtol=1e-12, atol=1e-12, err_msg=key)
        np.testing.assert_allclose(b.qpos, single.qpos, rtol=1e-12, atol=1e-12)


def test_batch_initial_offsets_start_away_and_return():
    res = simulate_batch(
        scenario="roll+15",
        params=[Params(), Params()],
        travel="locked",
        duration=3.0,
        initial_offsets_deg=[(0.0, 0.0), (5.0, 0.0)],
    )
    assert res[1]["phi"][0] == pytest.approx(np.radians(5.0))
    assert res[0]["phi"][0] == pytest.approx(0.0)
    assert res[1]["phi_ref"][0] == pytest.approx(0.0)  # the reference follows the scenario


def test_batch_rejects_bad_input():
    with pytest.raises(ValueError, match="params is empty"):
        simulate_batch(scenario="roll+15", params=[])
    with pytest.raises(ValueError, match="seeds has 1 entries; expected one per simulation \\(2\\)"):
        simulate_batch(scenario="roll+15", params=[Params(), Params()], seeds=[1])


def test_grid_and_sampling_are_reproducible():
    pts = grid_points(lp=(0.02, 0.2, 3), mq=(0.1, 0.9, 2))
    assert len(pts) == 6
    assert pts[0] == {"L_p": 0.02, "M_q": 0.1}
    assert pts[-1] == {"L_p": 0.2, "M_q": 0.9}
    assert random_points(n=5, seed=3) == random_points(n=5, seed=3)
    assert random_points(n=5, seed=3) != random_points(n=5, seed=4)
    for p in random_points(n=50, seed=1):
        assert 0.02 <= p["L_p"] <= 0.2
        assert 0.1 <= p["M_q"] <= 0.9


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("0.3:0.2:5", "A=0.3 is greater than B=0.2"),
        ("0.02:0.2:0", "N=0 must be at least 1"),
        ("0.01:0.2:3", "leaves the report's range of L_p"),
        ("0.02:0.2", "must be A:B:N"),
        ("a:0.2:3", "must be A:B:N with numbers"),
    ],
)
def test_bad_ranges_fail_clearly(text, needle):
    with pytest.raises(ValueError, match=needle):
        parse_range(text=text, name="lp")


def test_worst_corner_is_least_damping():
    """Pitch step over the corners and centre: least pitch damping (M_q = 0.1) is the worst."""
    pts = [{"L_p": a, "M_q": b} for a in (0.02, 0.2) for b in (0.1, 0.9)] + [{"L_p": 0.11, "M_q": 0.5}]
    res = sweep(scenario="pitch+15", travel="locked", points=pts, duration=12.0, metric="overshoot_pct")
    assert res.worst["params"]["M_q"] == 0.1
    assert res.n_samples == 5
    by_mq = {s["params"]["M_q"]: s["metrics"]["axes"]["pitch"]["overshoot_pct"] for s in res.samples}
    assert by_mq[0.1] > by_mq[0.5]


def test_executor_path_gives_the_same_samples():
    pts = [{"L_p": 0.05, "M_q": 0.2}, {"L_p": 0.15, "M_q": 0.6}, {"L_p": 0.11, "M_q": 0.5}]
    local = sweep(scenario="roll+15", travel="locked", points=pts, duration=2.0, chunk_size=2)
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        mapped = sweep(
            scenario="roll+15", travel="locked", points=pts, duration=2.0, chunk_size=2, executor=pool, nthread=1
        )
    assert [s["params"] for s in local.samples] == [s["params"] for s in mapped.samples]
    assert [s["metrics"] for s in local.samples] == [s["metrics"] for s in mapped.samples]


def test_sweep_cli_json_and_files(tmp_path, capsys):
    code = main(
        [
            "sweep",
            "pitch+15",
            "--travel",
            "locked",
            "--lp",
            "0.02:0.2:2",
            "--mq",
            "0.1:0.9:2",
            "--duration",
            "3",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_samples"] == 4
    assert set(d["worst"]) >= {"params", "metric", "value"}
    assert len(d["samples"]) == 4
    assert {"params", "metrics", "passed"} <= set(d["samples"][0])
    assert 0.0 <= d["pass_rate"] <= 1.0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"sweep-pitch+15-locked.csv", "sweep-pitch+15-locked.json", "sweep-pitch+15-locked.png"} <= names


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["sweep", "pitch+15", "--lp", "0.3:0.2:5"], "A=0.3 is greater than B=0.2"),
        (["sweep", "pitch+15", "--mq", "0.1:0.9:0"], "N=0"),
        (["sweep", "pitch+15", "--samples", "0"], "--samples 0"),
        (["sweep", "pitch+15"], "give a grid"),
        (["sweep", "nope", "--samples", "2"], "unknown scenario 'nope'"),
    ],
)
def test_sweep_cli_bad_input_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
