"""Output folders as one consistent set: one writer at a time, stale locks taken over, temporary files
removed on any exit, a re-run replacing the previous set whole, and ``run``'s one default video."""

from __future__ import annotations

import concurrent.futures
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from heli_mj.cli import main
from heli_mj.files import (
    LOCK_NAME,
    STAGING_PREFIX,
    FolderBusyError,
    Interrupted,
    atomic_path,
    folder_lock,
    output_set,
    raise_on_signals,
    wait_results,
)

ENV = {**os.environ, "MUJOCO_GL": "egl", "RERUN_ANALYTICS": "0", "OPENBLAS_NUM_THREADS": "1"}


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def holder(tmp_path):
    """Another process holding ``tmp_path / "out"``'s lock until the test ends."""
    out = tmp_path / "out"
    out.mkdir()
    code = textwrap.dedent(
        f"""
        import sys, time
        from pathlib import Path
        from heli_mj.files import folder_lock
        with folder_lock(Path({str(out)!r}), command="heli-mj run --out elsewhere-held"):
            print("held", flush=True)
            sys.stdin.read()
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ENV
    )
    assert proc.stdout.readline().strip() == "held"
    yield out, proc.pid
    proc.stdin.close()
    assert proc.wait(20) == 0
    proc.stdout.close()
    assert not (out / LOCK_NAME).exists()  # released on exit


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--no-video"],
        ["simulate", "roll+15", "--travel", "locked", "--duration", "2"],
        ["sweep", "roll+15", "--travel", "locked", "--samples", "2", "--duration", "2"],
        ["report", "--quick"],
    ],
    ids=lambda argv: argv[0],
)
def test_second_writer_refused_naming_the_holder(holder, capsys, argv):
    out, pid = holder
    before = listing(out)
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"pid {pid}" in err
    assert "'heli-mj run --out elsewhere-held'" in err
    assert "started 20" in err  # the holder's start time, ISO 8601
    assert listing(out) == before  # nothing written, nothing removed


def test_lock_names_its_holder_and_is_reentrant(tmp_path):
    with folder_lock(tmp_path, command="heli-mj run --out x") as lock:
        record = json.loads((tmp_path / LOCK_NAME).read_text())
        assert record["pid"] == os.getpid()
        assert record["command"] == "heli-mj run --out x"
        assert record["started"].endswith("+00:00")
        with folder_lock(tmp_path, command="nested") as inner:  # a command calling a locking API
            assert inner is lock
        assert (tmp_path / LOCK_NAME).exists()
    assert not (tmp_path / LOCK_NAME).exists()


def test_stale_lock_is_taken_over(tmp_path, capsys):
    """A lock whose holder died (and the staging it left) does not block the next writer."""
    out = tmp_path / "out"
    out.mkdir()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    stale = {"pid": gone.pid, "command": "heli-mj run --out out", "started": "2026-01-01T00:00:00+00:00"}
    (out / LOCK_NAME).write_text(json.dumps(stale))
    (out / f"{STAGING_PREFIX}abc").mkdir()
    (out / f"{STAGING_PREFIX}abc" / "roll+15-locked.csv").write_text("half")
    assert main(["simulate", "roll+15", "--travel", "locked", "--duration", "2", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"took over the lock of {str(out)!r} left by pid {gone.pid}" in err
    assert listing(out) == ["roll+15-locked.csv", "roll+15-locked.json", "roll+15-locked.npz"]


def test_live_lock_refuses_even_an_api_sweep(holder):
    from heli_mj.sim.sweep import sweep

    out, pid = holder
    with pytest.raises(FolderBusyError, match=f"pid {pid}"):
        sweep(scenario="roll+15", travel="locked", samples=2, duration=2.0, out=out)


def stage(outset, **files: str) -> None:
    for name, text in files.items():
        with atomic_path(outset.staging / name) as tmp:
            tmp.write_text(text)


def test_a_set_replaces_the_previous_one_whole(tmp_path):
    out = tmp_path / "out"
    with output_set(out, command="first") as s:
        stage(s, **{"a.csv": "1", "b.csv": "1", "a.mp4": "video"})
        s.commit(summary={"run": 1})
    (out / "notes.txt").write_text("the user's")  # not part of any set: left alone
    with output_set(out, command="second") as s:
        stage(s, **{"a.csv": "2", "b.csv": "2"})
        s.commit(summary={"run": 2})
    assert listing(out) == ["a.csv", "b.csv", "notes.txt", "summary.json"]  # the old video went with its set
    summary = json.loads((out / "summary.json").read_text())
    assert summary == {"run": 2, "status": "complete", "files": ["a.csv", "b.csv", "summary.json"]}
    assert (out / "a.csv").read_text() == "2"


def test_a_set_that_fails_before_commit_changes_nothing(tmp_path):
    out = tmp_path / "out"
    with output_set(out, command="first") as s:
        stage(s, **{"a.csv": "1"})
        s.commit(summary={"run": 1})
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def second_run() -> None:
        with output_set(out, command="second") as s:
            stage(s, **{"a.csv": "2"})
            raise RuntimeError("simulation failed")

    with pytest.raises(RuntimeError):
        second_run()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no staging folder, no lock either


def test_a_commit_cut_short_leaves_a_summary_marked_incomplete(tmp_path, monkeypatch):
    """If moving the files in fails part-way, summary.json says "incomplete" and lists the set being written."""
    from heli_mj import files

    out = tmp_path / "out"
    with output_set(out, command="first") as s:
        stage(s, **{"a.csv": "1", "b.csv": "1"})
        s.commit(summary={"run": 1})
    real = os.replace

    def replace(src, dst):
        if Path(src).name == "b.csv":
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(files.os, "replace", replace)

    def second_run() -> None:
        with output_set(out, command="second") as s:
            stage(s, **{"a.csv": "2", "b.csv": "2"})
            s.commit(summary={"run": 2})

    with pytest.raises(OSError, match="No space"):
        second_run()
    summary = json.loads((out / "summary.json").read_text())
    assert summary == {"status": "incomplete", "files": ["a.csv", "b.csv"]}


@pytest.mark.parametrize("ending", ["sys.exit(0)", "os.kill(os.getpid(), signal.SIGTERM); check_stop()"])
def test_temporary_files_are_removed_on_any_exit(tmp_path, ending):
    """A temporary file from atomic_path is removed at exit and on SIGTERM (under raise_on_signals)."""
    code = textwrap.dedent(
        f"""
        import os, signal, sys
        from pathlib import Path
        from heli_mj.files import Interrupted, atomic_path, check_stop, raise_on_signals
        try:
            with raise_on_signals():
                held = atomic_path(Path({str(tmp_path / "x.csv")!r}))
                tmp = held.__enter__()  # entered, never left: only the registry knows it
                tmp.write_text("half")
                with atomic_path(Path({str(tmp_path / "y.csv")!r})) as tmp2:
                    tmp2.write_text("half")
                    print(tmp, tmp2, flush=True)
                    {ending}
        except Interrupted as exc:
            sys.exit(exc.exit_code)
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, env=ENV)
    temps = [Path(p) for p in proc.stdout.split()]
    assert len(temps) == 2, proc.stderr
    assert proc.returncode in (0, 143), proc.stderr
    assert "Traceback" not in proc.stderr
    assert listing(tmp_path) == []


_SWALLOWING = """
import concurrent.futures, os, signal, sys, weakref
from heli_mj.files import Interrupted, check_stop, raise_on_signals, signals_deferred, wait_results

class Thing:
    pass

def callback(ref):  # the stop lands here, inside a weakref callback, where a raised exception would be lost
    os.kill(os.getpid(), signal.{sig})
    for i in range(100_000):
        pass

try:
    with raise_on_signals():
        thing = Thing()
        ref = weakref.ref(thing, callback)
        del thing
{body}
    print("finished")
except Interrupted as exc:
    print("stopped by", exc.signame, exc.exit_code)
check_stop()  # outside the block: no stop is left over
print("caller continues")
"""


@pytest.mark.parametrize(
    ("sig", "body", "expect"),
    [
        # a loop of safe points: it would never end if the stop were lost
        ("SIGTERM", "while True:\n    check_stop()", "stopped by SIGTERM 143"),
        # no safe point after the stop: the block's end raises it
        ("SIGTERM", "pass", "stopped by SIGTERM 143"),
        # a blocking wait on a future that never finishes: its safe points end it
        ("SIGTERM", "list(wait_results([concurrent.futures.Future()]))", "stopped by SIGTERM 143"),
        # a second Ctrl-C: still one stop, and none after the block
        ("SIGINT", "os.kill(os.getpid(), signal.SIGINT)\ncheck_stop()", "stopped by SIGINT 130"),
        # the clean-up a stop started is not stopped again, by the same stop or a later one
        (
            "SIGTERM",
            (
                "try:\n    check_stop()\nfinally:\n    os.kill(os.getpid(), signal.SIGTERM)\n    check_stop()\n"
                "    print('clean-up ran to its end')"
            ),
            "clean-up ran to its end\nstopped by SIGTERM 143",
        ),
        # no safe point inside a critical section raises: it ends, then the stop is raised
        (
            "SIGTERM",
            "with signals_deferred():\n    check_stop()\n    print('critical section ran to its end')",
            "critical section ran to its end\nstopped by SIGTERM 143",
        ),
    ],
    ids=["safe-point", "block-ends-at-once", "blocking-wait", "second-signal", "clean-up", "deferred"],
)
def test_a_stop_in_a_weakref_callback_is_raised_once_at_the_next_safe_point(sig, body, expect):
    """The handler only records the stop, so a weakref callback cannot swallow it; a safe point raises it once."""
    code = _SWALLOWING.replace("{sig}", sig).replace("{body}", textwrap.indent(body, " " * 8))
    proc = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, env=ENV, timeout=120
    )
    assert proc.stdout.strip() == f"{expect}\ncaller continues", proc.stdout + proc.stderr
    assert proc.stderr == ""  # nothing reported as ignored
    assert proc.returncode == 0


def test_a_stop_ends_a_blocking_wait_and_cancels_what_has_not_started():
    """wait_results under raise_on_signals: a SIGTERM ends the wait on a running future; the queued one never runs."""

    def stop_and_wait(futures: list[concurrent.futures.Future]) -> list[object]:
        os.kill(os.getpid(), signal.SIGTERM)
        return list(wait_results(futures))

    before, gate = signal.getsignal(signal.SIGTERM), threading.Event()
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as pool:
        running, queued = pool.submit(gate.wait, 120), pool.submit(int)
        try:
            with pytest.raises(Interrupted) as info, raise_on_signals():
                stop_and_wait([running, queued])
        finally:
            gate.set()
    assert info.value.exit_code == 143
    assert queued.cancelled()
    assert signal.getsignal(signal.SIGTERM) is before


def test_run_renders_one_video_by_default(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["run", "--out", str(out), "--travel", "locked", "--duration", "2", "--no-rrd", "--fps", "4"]
    assert main([*argv, "--width", "160", "--height", "120"]) == 0
    videos = [n for n in listing(out) if n.endswith(".mp4")]
    assert videos == ["pitch+15-roll20-locked.mp4"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["videos"] == videos
    assert sorted(summary["files"]) == listing(out)
    assert f"{out / 'pitch+15-roll20-locked.mp4'}" in capsys.readouterr().out


def test_sigterm_handler_is_restored_after_main(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["scenarios", "--json"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "roll+15", "--samples", "64", "--duration", "3600"],
        ["sweep", "roll+15", "--lp", "0.3:0.4:3"],
        ["run", "--duration", "0.0005"],
        ["run", "--fps", "1e9"],
    ],
)
def test_bad_input_creates_no_output_folder(tmp_path, capsys, argv):
    """Every argument is checked before ``--out`` is created: a refused command leaves nothing."""
    from heli_mj import cli

    out = tmp_path / "never"
    assert cli.main([*argv, "--out", str(out)]) == 2
    assert not out.exists()
    assert "error" in capsys.readouterr().err
