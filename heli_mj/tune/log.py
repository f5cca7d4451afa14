"""A search's log (``log.jsonl``) read back for ``tune --resume``, line by line (:func:`read_log`).

The log is a header ``{"kind": "header", "version": .., "plan": .., "baseline": .., "bounds": .., "seed": ..,
"popsize": .., "nominal_targets": ..}``, then one line per scored candidate::

    {"kind": "eval", "n": k, "x": [log10 weights], "score": {...}}

A line is kept only if it is exactly that (:class:`EvalLine`, strict: nothing coerced, ``score`` the
:class:`~heli_mj.tune.score.Score` record the search writes) and ``x`` is a candidate of this search (as
many weights as its bounds, each within them). Anything else is dropped, said on stderr, and that
candidate scored again if the optimiser asks for it (:mod:`heli_mj.sim.journal`); a header that is not a
search's, or another search's, refuses the resume.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any

from controllers.schema import Choice, Number, Schema
from heli_mj.errors import InputError
from heli_mj.progress import echo
from heli_mj.sim.journal import LineError, check_appendable, read_journal, record_line, rewrite
from heli_mj.tune.score import Score

__all__ = ["EvalLine", "read_log"]

Key = tuple[float, ...]


class EvalLine(Schema):
    """One scored candidate as the log holds it."""

    kind: Annotated[str, Choice("eval")]
    """The line's kind."""
    n: Annotated[int, Number(ge=1, integer=True)]
    """The evaluation's number (1-based)."""
    x: list[Annotated[float, Number()]]
    """The candidate's log10 weights."""
    score: Score
    """Its score."""


def _header(value: Any, *, path: Path) -> dict[str, Any]:
    if not isinstance(value, dict) or value.get("kind") != "header":
        raise InputError(f"--resume: {path} does not start with a search header line")
    return value


def _eval_reader(bounds: Sequence[tuple[float, float]]) -> Callable[[str], tuple[Key, Score]]:
    def check(text: str) -> tuple[Key, Score]:
        line, _ = record_line(text, model=EvalLine, what="an evaluation record")
        if len(line.x) != len(bounds):
            raise LineError(f"x has {len(line.x)} weights; this search has {len(bounds)}")
        outside = [i for i, (v, (lo, hi)) in enumerate(zip(line.x, bounds, strict=True)) if not lo <= v <= hi]
        if outside:
            raise LineError(
                f"x[{outside[0]}]={line.x[outside[0]]!r} is outside this search's bounds {bounds[outside[0]]}"
            )
        return tuple(line.x), line.score

    return check


def read_log(path: Path, *, header: dict[str, Any]) -> dict[Key, Score]:
    """The scores of a log whose header matches ``header`` (``InputError`` naming what differs), by candidate.

    ``header`` is this search's header without ``kind``; its ``bounds`` are the candidates' bounds. Bad
    lines are dropped (the log rewritten without them, a line on stderr saying which and why); a log
    that cannot be appended to is refused before any work.
    """
    journal = read_journal(
        path,
        what="search log",
        header=lambda value: _header(value, path=path),
        record=_eval_reader([tuple(b) for b in header["bounds"]]),
    )
    head = journal.header
    for k, v in header.items():
        if json.loads(json.dumps(head.get(k))) != json.loads(json.dumps(v)):
            raise InputError(
                f"--resume: the log was made with {k}={head.get(k)!r:.200}, this search has {k}={v!r:.200}"
            )
    check_appendable(path, what="search log")
    if journal.dropped:
        echo(journal.note(), err=True)
        rewrite(journal)
    cache: dict[Key, Score] = {}
    for _, (key, score) in journal.records:
        cache.setdefault(key, score)
    return cache
