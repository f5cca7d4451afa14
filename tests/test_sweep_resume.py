"""Sweeps keep finished samples: interrupted or failing mid-way, the folder holds a valid partial result,
and ``--resume`` / ``resume=True`` completes it to exactly the samples of an uninterrupted sweep."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap

import pytest

from heli_mj.cli import main
from heli_mj.errors import InputError
from heli_mj.sim import sweep as sweep_module
from heli_mj.sim.sweep import sweep, sweep_files

ENV = {**os.environ, "MUJOCO_GL": "egl", "RERUN_ANALYTICS": "0", "OPENBLAS_NUM_THREADS": "1"}
#: Six random samples in three chunks of two, 2-s runs: a few tenths of a second a chunk.
SPEC = {"scenario": "roll+15", "travel": "locked", "samples": 6, "seed": 3, "duration": 2.0, "chunk_size": 2}
ARGV = ["sweep", "roll+15", "--travel", "locked", "--samples", "6", "--seed", "3", "--duration", "2"]
ARGV += ["--chunk-size", "2"]


@pytest.fixture(scope="module")
def reference():
    """The same sweep, uninterrupted, in memory."""
    return sweep(**SPEC)


def same_samples(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert json.loads(json.dumps(g)) == json.loads(json.dumps(w))


def files(out):
    return sweep_files(folder=out, scenario="roll+15", travel="locked")


def assert_partial(out, *, done: int) -> None:
    """The folder's CSV, journal and summary hold the ``done`` finished samples, marked partial."""
    paths = files(out)
    summary = json.loads(paths["json"].read_text())
    assert summary["partial"] is True
    assert (summary["n_samples"], summary["n_total"]) == (done, 6)
    with open(paths["csv"], newline="") as fh:
        assert len(list(csv.DictReader(fh))) == done
    assert len(paths["samples"].read_text().splitlines()) == 1 + done  # header + one line a sample
    assert not paths["parquet"].exists()
    assert not paths["png"].exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary file, no lock


def test_sigterm_mid_sweep_keeps_finished_chunks_and_resume_completes(tmp_path, capsys, reference):
    """A real ``heli-mj sweep`` gets SIGTERM in its second chunk: exit 143, one line, 2 of 6 kept; --resume ends it."""
    out = tmp_path / "sw"
    # The signal comes from the kernel as from `kill`, at a known point: when the second chunk starts.
    driver = textwrap.dedent(
        f"""
        import os, signal, sys
        import heli_mj.sim.sweep as s
        calls = []
        real = s.run_chunk
        def run_chunk(task):
            calls.append(task)
            if len(calls) == 2:
                os.kill(os.getpid(), signal.SIGTERM)
            return real(task)
        s.run_chunk = run_chunk
        from heli_mj.cli import main
        sys.exit(main({[*ARGV, "--out", str(out)]!r}))
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", driver], check=False, capture_output=True, text=True, env=ENV, timeout=120
    )
    assert proc.returncode == 143, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith("\rsweep")]
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("heli-mj sweep: interrupted (SIGTERM); kept 2 of 6 samples"), proc.stderr
    assert "--resume" in last
    assert len(lines) <= 2  # the progress bar's line, then the message
    assert_partial(out, done=2)

    # A resume of another sweep is refused, naming what differs, and leaves the partial one as it was.
    other = [("4" if prev == "--seed" else a) for prev, a in zip(["", *ARGV], ARGV, strict=False)]
    assert main([*other, "--out", str(out), "--resume"]) == 2
    assert "seed: 3 there, 4 here" in capsys.readouterr().err
    assert_partial(out, done=2)

    assert main([*ARGV, "--out", str(out), "--resume", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["partial"] is False
    assert d["n_samples"] == d["n_total"] == 6
    same_samples(d["samples"], reference.samples)
    summary = json.loads(files(out)["json"].read_text())
    assert summary["partial"] is False
    assert summary["n_samples"] == 6
    with open(files(out)["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["L_p"]) for r in rows] == [s["params"]["L_p"] for s in reference.samples]


def test_error_in_a_later_chunk_keeps_the_earlier_ones(tmp_path, monkeypatch, reference):
    """API: an exception in chunk 3 leaves chunks 1-2 on disk; ``resume=True`` flies only the rest."""
    out = tmp_path / "sw"
    real = sweep_module.run_chunk
    flown: list[int] = []

    def failing(task):
        flown.append(len(task.points))
        if len(flown) == 3:
            raise RuntimeError("the cluster lost a worker")
        return real(task)

    monkeypatch.setattr(sweep_module, "run_chunk", failing)
    with pytest.raises(RuntimeError, match="lost a worker"):
        sweep(**SPEC, out=out)
    assert_partial(out, done=4)

    flown.clear()
    monkeypatch.setattr(sweep_module, "run_chunk", lambda task: (flown.append(len(task.points)), real(task))[1])
    res = sweep(**SPEC, out=out, resume=True)
    assert flown == [2]  # only the missing chunk was flown
    assert not res.partial
    same_samples(res.samples, reference.samples)
    assert {p.name for p in res.files} >= {files(out)[k].name for k in ("csv", "samples", "json")}


def test_torn_journal_line_is_dropped_on_resume(tmp_path, monkeypatch, reference):
    """A kill in the middle of writing a sample's line: resume drops the torn line and flies that sample again."""
    out = tmp_path / "sw"
    real = sweep_module.run_chunk
    calls = []

    def failing(task):
        calls.append(task)
        if len(calls) == 2:
            raise RuntimeError("stop")
        return real(task)

    monkeypatch.setattr(sweep_module, "run_chunk", failing)
    with pytest.raises(RuntimeError):
        sweep(**SPEC, out=out)
    journal = files(out)["samples"]
    text = journal.read_text()
    journal.write_text(text[: len(text) - 40])  # the second sample's line, cut short
    monkeypatch.setattr(sweep_module, "run_chunk", real)
    res = sweep(**SPEC, out=out, resume=True)
    same_samples(res.samples, reference.samples)
    assert len(journal.read_text().splitlines()) == 7


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"seed": 4}, "seed: 3 there, 4 here"),
        ({"duration": 3.0}, "scenario 'roll+15' (duration_s: 2.0 there, 3.0 here)"),
        ({"travel": "free"}, None),  # another rig is another sweep file: nothing to resume, a fresh start
        ({"samples": 5}, "n_points: 6 there, 5 here"),
        ({"tuning": "table3"}, None),  # the scenario's own tuning: the same sweep
    ],
)
def test_resume_checks_it_is_the_same_sweep(tmp_path, monkeypatch, change, needle):
    out = tmp_path / "sw"
    real = sweep_module.run_chunk
    monkeypatch.setattr(sweep_module, "run_chunk", lambda task: (_ for _ in ()).throw(RuntimeError("stop")))
    with pytest.raises(RuntimeError):
        sweep(**SPEC, out=out)  # a journal with its header and no sample yet
    monkeypatch.setattr(sweep_module, "run_chunk", real)
    spec = {**SPEC, **change, "chunk_size": 6}
    if needle is None:
        assert sweep(**spec, out=out, resume=True).n_samples == spec["samples"]
        return
    with pytest.raises(InputError) as info:
        sweep(**spec, out=out, resume=True)
    assert needle in str(info.value)
    assert "drop --resume" in str(info.value)


def test_resume_needs_out(capsys):
    with pytest.raises(InputError, match="needs out="):
        sweep(**SPEC, resume=True)
    assert main([*ARGV, "--resume"]) == 2
    assert "--resume needs --out" in capsys.readouterr().err
