"""Progress on the terminal: the one place every long piece of work reports how far it is (rich).

Work that may take more than about two seconds opens a :func:`task`: a bar when the amount of work
is known (``total``), else a spinner, both with the elapsed time, drawn on stderr by
:mod:`rich.progress` and refreshed by rich's own thread, so the line keeps moving while the work
blocks (numba compiling the closed loop, a batch flying in the compiled kernel)::

    from heli_mj import progress

    with progress.task("flying cases", total=len(runs), unit="cases") as bar:
        for run in runs:
            ...
            bar.advance(note=f"{name}: pass")

    with progress.task("Fig. 5-8 LQE"):  # no total: a spinner and the time so far
        ...

Tasks nest: a task opened while another is on screen is drawn as another line of the same display
and removed when its block ends; the display ends with the outermost task. Nothing is drawn, and a
task costs nothing, when stderr is not a terminal (a pipe, a file, a test's capture) or after
:func:`set_enabled` ``(False)`` (the command line calls it for ``--json``: its output is the document,
unchanged). stdout stays the command's: lines printed while a task is on screen appear above it
when stdout is the same terminal, and go to stdout untouched when it is redirected.

A command's own lines beside a task go through :func:`echo`: on the display's terminal each line is
printed whole above the live lines once it ends (``run``'s ``[3/16] pitch+15 (locked travel) ...``
and its verdict, written in two pieces, become one line), so the terminal shows one clean display;
anywhere else the text is written as ``print`` writes it, piece by piece, unchanged::

    progress.echo(f"[{k}/{n}] {name} ...", end="")
    progress.echo(" pass (0.4 s)")
    progress.echo("heat maps: 9x9 grid", err=True)  # a status line on stderr
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["Task", "echo", "enabled", "quiet", "set_enabled", "task"]

_lock = threading.Lock()
_forced: bool | None = None  # set_enabled(); None: on when stderr is a terminal
_display: Any = None  # the rich Progress on screen, while any task is open
_open = 0  # tasks open on it
_pending: dict[bool, str] = {}  # echo()'s unfinished line on the display's terminal, by stream (err or not)


def set_enabled(flag: bool | None) -> None:
    """Draw progress (``True``), never (``False``), or only when stderr is a terminal (``None``, the default)."""
    global _forced
    _forced = flag


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Draw nothing inside the block (``--json``: the output is the document alone), then as before."""
    global _forced
    before, _forced = _forced, False
    try:
        yield
    finally:
        _forced = before


def enabled() -> bool:
    """Whether a :func:`task` opened now would be drawn."""
    if _forced is not None:
        return _forced
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


class Task:
    """An open :func:`task`: tell it how far the work is (each call is cheap; rich redraws ten times a second)."""

    def __init__(self, display: Any = None, task_id: Any = None) -> None:
        self._display = display
        self._id = task_id

    def advance(self, steps: float = 1, *, note: str | None = None) -> None:
        """``steps`` more units done; ``note``: the text after the bar (e.g. the case just flown, the best so far)."""
        if self._display is not None:
            fields = {} if note is None else {"note": note}
            self._display.update(self._id, advance=steps, **fields)

    def update(self, *, completed: float | None = None, total: float | None = None, note: str | None = None) -> None:
        """Set the units done, the total (a spinner becomes a bar) or the note."""
        if self._display is not None:
            fields: dict[str, Any] = {} if note is None else {"note": note}
            if completed is not None:
                fields["completed"] = completed
            if total is not None:
                fields["total"] = total
            self._display.update(self._id, **fields)


@contextlib.contextmanager
def task(description: str, *, total: float | None = None, unit: str = "") -> Iterator[Task]:
    """Show ``description`` with a bar (``total`` units, e.g. ``unit="runs"``) or a spinner while the block runs.

    Parameters
    ----------
    description
        What is being done, as a person reads it ("compiling the closed loop, once, ~15 s").
    total
        How many units the work has (the bar's length); ``None``: unknown (a spinner).
    unit
        The units' name, shown after the count ("12/64 runs").

    Yields
    ------
    Task
        Advance it as the work goes; a no-op when nothing is drawn (:func:`enabled`).
    """
    if not enabled():
        yield Task()
        return
    global _display, _open
    with _lock:
        if _display is None:
            _display = _new_display()
            _display.start()
        display = _display
        _open += 1
        task_id = display.add_task(description, total=total, unit=unit, note="")
    try:
        yield Task(display, task_id)
    finally:
        with _lock:
            _open -= 1
            if _open == 0:
                for rest in _pending.values():  # an unfinished line (a stop mid-case) is not lost
                    _print_above(display, rest)
                _pending.clear()
                display.stop()
                _display = None
            else:
                display.remove_task(task_id)


def echo(text: str, *, end: str = "\n", err: bool = False) -> None:
    """Write the command's own text to stdout (``err``: stderr), beside any progress on screen.

    Parameters
    ----------
    text, end
        As :func:`print`'s (``end=""``: the line goes on in the next call).
    err
        Write to stderr (a status line) instead of stdout (the command's output).

    With a :func:`task` on screen and the stream on the display's terminal, the text is kept until its
    line ends and the whole line is then printed above the live lines (rich's console: no markup, no
    highlighting, wrapped by the terminal). Otherwise it is written at once, as
    ``print(text, end=end, file=stream, flush=True)``: a pipe, a file, ``--json`` or no task see the
    same bytes as before.
    """
    stream = sys.stderr if err else sys.stdout
    with _lock:
        display = _display
        if display is None or not _terminal(stream):
            print(text, end=end, file=stream, flush=True)
            return
        done, newline, rest = (_pending.pop(err, "") + text + end).rpartition("\n")
        if rest:
            _pending[err] = rest
        if newline:
            _print_above(display, done)


def _terminal(stream: Any) -> bool:
    """Whether ``stream`` (or the file rich redirects while a display is on screen) is a terminal."""
    stream = getattr(stream, "rich_proxied_file", stream)
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _print_above(display: Any, text: str) -> None:
    """``text`` as finished lines above the live display (printed as written: no markup, no highlighting)."""
    display.console.print(text, markup=False, highlight=False, emoji=False, soft_wrap=True)


def _new_display() -> Any:
    """A rich Progress on stderr: spinner, description, bar, count and unit, elapsed time, the note."""
    # deferred (start-up): rich is imported only when something is drawn
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    class Bar(BarColumn):
        """The bar, for work of a known size only (a spinner's line is its description and time)."""

        def render(self, task: Any) -> Any:
            return super().render(task) if task.total is not None else ""

    class Count(MofNCompleteColumn):
        """``done/total unit``, for work of a known size only."""

        def render(self, task: Any) -> Any:
            if task.total is None:
                return ""
            text = super().render(task)
            text.append(f" {task.fields['unit']}" if task.fields.get("unit") else "")
            return text

    stdout_isatty = getattr(sys.stdout, "isatty", None)
    return Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        Bar(bar_width=24),
        Count(),
        TimeElapsedColumn(),
        TextColumn("{task.fields[note]}"),
        console=Console(stderr=True),
        transient=True,  # the command prints its own summary; the bar leaves no trace behind it
        redirect_stdout=bool(stdout_isatty and stdout_isatty()),  # lines above the bar only on one terminal
        redirect_stderr=True,
        refresh_per_second=8,
    )
