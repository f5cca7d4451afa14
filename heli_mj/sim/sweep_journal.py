"""What a line of a sweep's sample journal must be, to be resumed from (:func:`sample_reader`).

The journal (``sweep-<scenario>-<travel>.samples.jsonl``, :func:`heli_mj.sim.sweep.sweep_files`) is a
header ``{"sweep": {...identity...}}``, then one line per finished sample::

    {"index": i, "params": {"L_p": .., "M_q": ..}, "seed": s, "metrics": {...}, "passed": b, "status": ".."}

A line is kept only if it is exactly that (:class:`SampleLine`, strict: no key missing or unknown, no
value coerced, ``metrics`` the :class:`~heli_mj.sim.metrics.Metrics` record a run writes) *and* it is
the sample of this sweep at its index: ``0 <= i < n_points``, its point the sweep's ``i``-th, its seed
the sweep's seed plus ``i``, ``passed`` and ``status`` those of its metrics. Anything else is dropped
and that sample flown again (:mod:`heli_mj.sim.journal`), so a resumed sweep holds each point once,
with its own result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Annotated, Any

from controllers.schema import Number, Schema, Text
from heli_mj.errors import InputError
from heli_mj.sim.journal import LineError, record_line
from heli_mj.sim.metrics import Metrics

__all__ = ["SampleLine", "SamplePoint", "check_header", "sample_reader"]


class SamplePoint(Schema):
    """A sample's plant: its damping."""

    L_p: Annotated[float, Number(ge=0.0, unit="N m s/rad")]
    """Roll damping, N m s/rad."""
    M_q: Annotated[float, Number(ge=0.0, unit="N m s/rad")]
    """Pitch damping, N m s/rad."""


class SampleLine(Schema):
    """One finished sample as the journal holds it."""

    index: Annotated[int, Number(ge=0, integer=True)]
    """The sample's place among the sweep's points (0-based)."""
    params: SamplePoint
    """Its point."""
    seed: Annotated[int, Number(ge=0, integer=True)]
    """Its noise seed."""
    metrics: Metrics
    """Its run's metrics (:meth:`heli_mj.sim.metrics.Metrics.as_dict`)."""
    passed: bool
    """Whether every spec passed."""
    status: Annotated[str, Text("a run status (ok, diverged, ...)")]
    """The run's status."""


def check_header(value: Any, *, path: str) -> dict[str, Any]:
    """The identity a journal's header line holds (``{"sweep": {...}}``); ``InputError`` if it is not one."""
    if not isinstance(value, dict) or set(value) != {"sweep"} or not isinstance(value["sweep"], dict):
        raise InputError(f"resume: {path!r} is not a heli-mj sweep journal (its first line is {value!r:.80})")
    return value["sweep"]


def sample_reader(
    *, points: Sequence[dict[str, float]], seeds: Sequence[int]
) -> Callable[[str], tuple[int, dict[str, Any]]]:
    """A line checker for :func:`heli_mj.sim.journal.read_journal`: ``(index, record)`` of a good line.

    The record is the line's sample without its index, as :func:`heli_mj.sim.sweep.run_chunk` made it.
    """

    def check(text: str) -> tuple[int, dict[str, Any]]:
        line, value = record_line(text, model=SampleLine, what="a sample record")
        i = line.index
        if i >= len(points):
            raise LineError(f"index={i} is outside the sweep's {len(points)} points (valid: 0 to {len(points) - 1})")
        point = {"L_p": line.params.L_p, "M_q": line.params.M_q}
        if point != points[i]:
            raise LineError(f"params={point} is not the sweep's point {i}, {points[i]}")
        if line.seed != seeds[i]:
            raise LineError(f"seed={line.seed} is not sample {i}'s seed {seeds[i]}")
        if line.passed != line.metrics.passed or line.status != line.metrics.status:
            raise LineError(
                f"passed={line.passed}, status={line.status!r} differ from its metrics' "
                f"({line.metrics.passed}, {line.metrics.status!r})"
            )
        del value["index"]  # the rest is the sample as written: what an uninterrupted sweep holds
        return i, value

    return check
