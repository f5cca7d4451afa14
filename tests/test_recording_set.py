"""One ``.rrd`` for many runs (``heli-mj run --one-rrd``): each run its own recording, data and layout, read back."""

from __future__ import annotations

import os

os.environ["MUJOCO_GL"] = "egl"
os.environ["RERUN_ANALYTICS"] = "0"

import json
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from _synthetic import synthetic_result

from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.media.recording import Recording, read_recording, record
from heli_mj.media.recording_set import application_id, read_recordings, recording_count, recording_set
from heli_mj.sim.result import Result


@pytest.fixture(scope="module")
def runs() -> dict[str, Result]:
    """Two free-rig runs that differ (bias held 0.3 s or 0.8 s) and a locked LQR run (no estimator, no travel)."""
    from heli_mj.sim.cases import fly

    locked = fly(scenario="roll+15", travel="locked", controller="lqr", tuning="robust", duration=1.5)
    return {
        "roll+15-free": synthetic_result(duration=1.5, bias_s=0.3),
        "pitch+15-free": synthetic_result(duration=1.5, bias_s=0.8),
        "roll+15-locked": locked.result,
    }


@pytest.fixture(scope="module")
def one(runs: dict[str, Result], tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("set") / "run.rrd"
    with recording_set(path) as rrd:
        for name, result in runs.items():
            rrd.add(result=result, name=name)
        assert rrd.names == list(runs)
        assert not path.exists()  # the file appears whole, when the set ends
    return path


@pytest.fixture(scope="module")
def back(one: Path) -> dict[str, Recording]:
    return {str(r.name): r for r in read_recordings(one)}


def test_each_run_is_its_own_recording(one: Path, back: dict[str, Recording], runs: dict[str, Result]) -> None:
    assert [p.name for p in one.parent.iterdir()] == ["run.rrd"]  # no part file left beside it
    assert recording_count(one) == len(runs)
    assert set(back) == set(runs)
    assert len({r.recording_id for r in back.values()}) == len(runs)
    assert {r.application_id for r in back.values()} == {application_id(n) for n in runs}
    assert application_id("roll+15-locked") == "heli_mj:roll_15-locked"


def test_the_file_announces_only_the_runs_stores(one: Path, runs: dict[str, Result]) -> None:
    # rerun's own reader of the stream (`rerun rrd print`): every store the file announces, data or not (the
    # viewer lists an announced recording even with no data, as "<unknown>")
    import sys

    text = subprocess.run(
        [sys.executable, "-m", "rerun", "rrd", "print", str(one)], capture_output=True, text=True, check=True
    ).stdout
    stores = set(re.findall(r'StoreId\(\s*(Recording|Blueprint),\s*"([^"]*)",\s*"([^"]*)"', text))
    recordings = {(app, rid) for kind, app, rid in stores if kind == "Recording"}
    assert {app for app, _ in recordings} == {application_id(n) for n in runs}
    assert len(recordings) == len(runs)  # one recording id each, and no collector's of its own
    assert {app for kind, app, _ in stores if kind == "Blueprint"} == {application_id(n) for n in runs}


def test_each_recording_holds_its_runs_data(back: dict[str, Recording], runs: dict[str, Result], tmp_path) -> None:
    for name, result in runs.items():
        alone = read_recording(record(result=result, path=tmp_path / f"{name}.rrd"))  # the run's file of its own
        for entity in ("signals/roll/measured", "inputs/V_front", "rotors/omega_back"):
            t, v = back[name].scalars(entity)
            t1, v1 = alone.scalars(entity)
            np.testing.assert_array_equal(t, t1)
            np.testing.assert_array_equal(v, v1)
        assert back[name].entities == alone.entities
        assert back[name].text("info/specs") == alone.text("info/specs")
    a, b = back["roll+15-free"].scalars("inputs/V_front"), back["pitch+15-free"].scalars("inputs/V_front")
    assert not np.array_equal(a[1], b[1])  # two runs, not one run twice


def _left_panel(path: Path, app: str) -> list[object]:
    """The state(s) of the left panel (the recordings list) in ``app``'s layouts in ``path``."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    states: list[object] = []
    for store in (s for s in reader.blueprints() if s.application_id == app):
        for chunk in reader.stream(store=store).to_chunks():
            if chunk.entity_path == "/blueprint_panel":
                states += chunk.to_record_batch().column("PanelBlueprint:state").to_pylist()
    return states


def test_each_recording_has_its_own_layout(one: Path, back: dict[str, Recording], runs, tmp_path) -> None:
    import rerun.blueprint as rrb

    free = {v.name for v in back["roll+15-free"].views}
    locked = {v.name for v in back["roll+15-locked"].views}
    assert "travel psi (deg)" in free
    assert "travel psi (deg)" not in locked  # the locked rig: no travel view
    assert any("estimator" in n for n in free)
    assert not any("estimator" in n for n in locked)  # LQR: no estimator
    for name in runs:  # the recordings list open in the set; a file of one run keeps it collapsed
        assert _left_panel(one, application_id(name)) == [[rrb.PanelState.Expanded.value]]
    alone = record(result=runs["roll+15-free"], path=tmp_path / "alone.rrd")
    assert _left_panel(alone, "heli_mj") == [[rrb.PanelState.Collapsed.value]]


def test_the_file_reads_as_one_recording_by_application(one: Path, runs: dict[str, Result]) -> None:
    got = read_recording(one, application_id=application_id("roll+15-locked"))
    assert got.name == "roll+15-locked"
    assert "travel psi (deg)" not in {v.name for v in got.views}  # its own layout, not the free runs'
    with pytest.raises(InputError, match="no recording of application 'nope'"):
        read_recording(one, application_id="nope")


def test_a_failed_set_leaves_nothing(runs: dict[str, Result], tmp_path: Path) -> None:
    path = tmp_path / "run.rrd"

    def fail_after_one() -> None:
        with recording_set(path) as rrd:
            rrd.add(result=runs["roll+15-free"], name="a")
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        fail_after_one()
    assert list(tmp_path.iterdir()) == []


def test_bad_names_and_paths_are_refused_before_any_work(runs: dict[str, Result], tmp_path: Path) -> None:
    with recording_set(tmp_path / "run.rrd") as rrd:
        rrd.add(result=runs["roll+15-free"], name="roll+15")
        with pytest.raises(InputError, match=r"is in .* already"):
            rrd.add(result=runs["pitch+15-free"], name="roll_15")  # the same application id
        with pytest.raises(InputError, match="non-empty string"):
            rrd.add(result=runs["pitch+15-free"], name=" ")
    assert recording_count(tmp_path / "run.rrd") == 1
    with pytest.raises(InputError, match=r"must end in \.rrd"), recording_set(tmp_path / "run.txt"):
        pass
    with pytest.raises(InputError, match="application_id="):
        record(result=runs["roll+15-free"], path=tmp_path / "x.rrd", application_id="heli/mj")
    (tmp_path / "empty.rrd").write_bytes(b"")
    with pytest.raises(InputError, match="not a rerun recording"):
        recording_count(tmp_path / "empty.rrd")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.rrd", "run.rrd"]


def test_run_one_rrd_writes_every_case_into_one_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    argv = ["run", "--out", str(out), "--duration", "1.5", "--travel", "locked", "--no-video", "--one-rrd"]
    assert main(argv) == 0
    assert f"{out / 'run.rrd'} (every case its own recording)" in capsys.readouterr().out
    assert not [p.name for p in out.iterdir() if p.suffix == ".rrd" and p.name != "run.rrd"]
    summary = json.loads((out / "summary.json").read_text())
    assert "run.rrd" in summary["files"]
    names = {f"{c['scenario']}-{c['travel']}" for c in summary["cases"]}
    got = {str(r.name): r for r in read_recordings(out / "run.rrd")}
    assert len(names) == 6
    assert set(got) == names
    for name, rec in got.items():  # each case's own run: its reference is its scenario's
        t, v = rec.scalars("signals/pitch/measured")
        assert t[-1] == pytest.approx(1.5), name
        assert np.isfinite(v).all(), name
    assert main(["run", "--out", str(tmp_path / "x"), "--one-rrd", "--no-rrd"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_view_streams_a_file_of_many_recordings(one: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    viewer = tmp_path / "rerun"
    viewer.write_text("#!/bin/sh\n")
    viewer.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setenv("DISPLAY", ":0")
    calls: list[tuple[list[str], object]] = []

    def call(argv: list[str], stdin: object = None) -> int:
        calls.append((argv, getattr(stdin, "name", None)))
        return 0

    monkeypatch.setattr(subprocess, "call", call)
    assert main(["view", str(one)]) == 0
    assert calls == [([str(viewer), "-"], str(one))]  # `rerun -` with the file on stdin: every recording listed
    assert main(["view", str(one), "--print-only"]) == 0
    assert f"rerun - < {one}" in capsys.readouterr().out


def test_a_stopped_run_leaves_no_recording_file_nor_part(tmp_path: Path, monkeypatch) -> None:
    from heli_mj import campaign
    from heli_mj.files import Interrupted

    flown: list[str] = []
    real_fly = campaign.fly

    def fly_two_then_stop(**kwargs):
        if len(flown) == 2:
            raise Interrupted(signal.SIGINT)
        flown.append(kwargs["scenario"])
        return real_fly(**kwargs)

    monkeypatch.setattr(campaign, "fly", fly_two_then_stop)
    out = tmp_path / "out"
    with pytest.raises(Interrupted):
        campaign.run_campaign(
            out=out,
            travels=["locked"],
            options={"duration": 1.5},
            rig="report",
            holder="test",
            one_rrd=True,
            videos=False,
        )
    assert flown == ["roll+15", "roll-15"]
    assert not [p for p in tmp_path.rglob("*") if p.suffix == ".rrd" or ".part" in p.name]


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["run", "--duration", "1.5", "--travel", "locked", "--no-video", "--one-rrd"], "pass --no-rrd"),
        (["run", "--duration", "1.5", "--travel", "locked", "--no-video"], "pass --no-rrd"),
        (["simulate", "roll+15", "--duration", "1.5"], "drop --rrd"),
    ],
)
def test_a_recording_with_rerun_switched_off_is_refused_before_any_work(
    tmp_path: Path, monkeypatch, capsys, argv: list[str], hint: str
) -> None:
    """``RERUN=off``: a command asked to record exits 2 saying so before flying (it flew a case, then stopped on a
    RuntimeError traceback, exit 1); without a recording it runs."""
    monkeypatch.setenv("RERUN", "off")
    out = tmp_path / "out"
    extra = ["--rrd", str(tmp_path / "x.rrd")] if argv[0] == "simulate" else ["--out", str(out)]
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert "rerun logging is disabled (environment variable RERUN=off)" in err
    assert hint in err
    assert not out.exists()
    assert not (tmp_path / "x.rrd").exists()
