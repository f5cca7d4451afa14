"""A command's own lines beside the progress display: whole lines above it on a terminal, print elsewhere."""

from __future__ import annotations

import io
import re
import sys

import pytest

from heli_mj import progress
from heli_mj.cli import main

_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")


class _Terminal(io.StringIO):
    """stdout and stderr on one terminal (what rich draws on)."""

    def isatty(self) -> bool:
        return True


def _lines(raw: str) -> list[str]:
    """What the terminal keeps: the text between line ends and carriage returns, escapes removed."""
    return [part.rstrip() for part in re.split(r"[\r\n]", _ANSI.sub("", raw)) if part.strip()]


def _on_a_terminal(monkeypatch: pytest.MonkeyPatch) -> _Terminal:
    """stdout and stderr to one terminal (set in the test itself: pytest's capture resets them between phases)."""
    tty = _Terminal()
    monkeypatch.setattr(sys, "stdout", tty)
    monkeypatch.setattr(sys, "stderr", tty)
    return tty


def test_a_line_written_in_pieces_is_one_line_above_the_bar(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = _on_a_terminal(monkeypatch)
    with progress.task("flying the cases", total=2, unit="cases") as bar:
        progress.echo("[1/2] roll+15 (locked travel) ...", end="")
        progress.echo(" pass (0.4 s)")
        bar.advance(note="roll+15-locked: pass")
        progress.echo("heat maps: 2x2 grid", err=True)
    raw = terminal.getvalue()
    assert "[1/2] roll+15 (locked travel) ... pass (0.4 s)" in raw  # whole, and not highlighted by rich
    assert "heat maps: 2x2 grid" in raw
    lines = _lines(raw)
    assert "[1/2] roll+15 (locked travel) ... pass (0.4 s)" in lines
    assert "pass (0.4 s)" not in lines  # the verdict is not a line of its own
    assert "[1/2] roll+15 (locked travel) ..." not in lines


def test_an_unfinished_line_is_kept_when_the_display_ends(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = _on_a_terminal(monkeypatch)
    with progress.task("flying the cases", total=2):
        progress.echo("[2/2] pitch+15 (locked travel) ...", end="")
    assert "[2/2] pitch+15 (locked travel) ..." in _lines(terminal.getvalue())
    progress.echo("after", end="")  # no display: written at once
    assert terminal.getvalue().endswith("after")


def test_elsewhere_echo_writes_what_print_writes(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    progress.echo("[1/2] a ...", end="")
    progress.echo(" pass (0.1 s)")
    progress.echo("status", err=True)
    got = capsys.readouterr()
    assert got.out == "[1/2] a ... pass (0.1 s)\n"
    assert got.err == "status\n"
    tty = _Terminal()  # a bar on the terminal, stdout to a file: the file gets the bytes as print writes them
    monkeypatch.setattr(sys, "stderr", tty)
    with progress.task("flying", total=1):
        progress.echo("[1/1] a ...", end="")
        assert capsys.readouterr().out == "[1/1] a ..."
        progress.echo(" pass")
    assert capsys.readouterr().out == " pass\n"
    assert "flying" in tty.getvalue()


def test_run_case_lines_are_whole_above_the_bar(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    terminal = _on_a_terminal(monkeypatch)
    argv = ["run", "--out", str(tmp_path / "out"), "--duration", "1.5", "--travel", "locked", "--no-video", "--no-rrd"]
    assert main(argv) == 0
    lines = _lines(terminal.getvalue())
    cases = [
        line
        for line in lines
        if re.fullmatch(r"\[\d/6\] \S+ \(locked travel\) \.\.\. (pass|FAIL|n/a) \(\d+\.\d s\)", line)
    ]
    assert len(cases) == 6, lines
    assert not any(re.fullmatch(r"(pass|FAIL|n/a) \(\d+\.\d s\)", line) for line in lines)
