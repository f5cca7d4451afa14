"""A JSON-lines journal read back line by line: the sweep's sample journal and tune's search log.

A journal is a header line, then one JSON record a line, appended as work finishes (and flushed), so a
kill leaves at most its last line cut short. :func:`read_journal` reads one back for a resume: the
bytes through the one decoder of input files (:func:`controllers.schema.read_bytes`,
:func:`controllers.schema.decode_text`, per line), then JSON, then the caller's check of each record
(a :class:`~controllers.schema.Schema` and the facts it must agree with: its index in range, its point
the one at that index). A line that fails any step is *dropped*, with the reason (the work it recorded is
done again); a header that fails refuses the resume. Nothing is coerced: ``9.7`` or ``"10"`` where an
index belongs is a bad line, not index 9 or 10.

:func:`rewrite` puts back only the header and the kept lines (atomically, so a dropped line cannot
come back after a kill) and only when a line was dropped: a journal read without a drop is not
written, and :func:`check_appendable` refuses one that cannot be appended to before any work.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from controllers.schema import decode_text, describe, read_bytes
from heli_mj.errors import InputError
from heli_mj.files import atomic_path, signals_deferred

__all__ = ["Journal", "LineError", "check_appendable", "json_value", "read_journal", "record_line", "rewrite"]

T = TypeVar("T")
M = TypeVar("M", bound=BaseModel)


class LineError(ValueError):
    """A journal line that cannot be used: the message says why (the line is dropped)."""


@dataclass
class Journal:
    """A journal read back: its header, the kept records with their lines, and what was dropped.

    Attributes
    ----------
    path : Path
        The file.
    header : Any
        The first line's JSON value, as the caller's header check returned it.
    header_line : bytes
        The first line as it was (kept on a rewrite).
    records : list of (bytes, object)
        Each kept line, as it was, with the caller's checked record.
    dropped : list of str
        ``"line N: why"`` for each dropped line, in file order.
    """

    path: Path
    header: Any
    header_line: bytes
    records: list[tuple[bytes, Any]] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)

    def note(self) -> str:
        """One line saying what was dropped (``""``: nothing)."""
        if not self.dropped:
            return ""
        shown = "; ".join(self.dropped[:3]) + (f"; and {len(self.dropped) - 3} more" if len(self.dropped) > 3 else "")
        return f"resume: dropped {len(self.dropped)} bad line(s) of {self.path} ({shown}); their work is done again"


def _text(raw: bytes, *, name: str, what: str) -> str:
    return decode_text(raw, name=name, what=what, error=LineError, form="JSON lines")


def _json(raw: bytes, *, name: str, what: str) -> Any:
    return json_value(_text(raw, name=name, what=what))


def json_value(text: str) -> Any:
    """``text``'s JSON value; :class:`LineError` if it is not JSON."""
    try:
        return json.loads(text)
    except ValueError as exc:
        raise LineError(f"not JSON ({exc})") from None


def record_line(text: str, *, model: type[M], what: str) -> tuple[M, dict[str, Any]]:
    """``text`` read as one record of the pydantic ``model`` (strict), with its JSON object as written;
    :class:`LineError` if it is not JSON, not an object (``what`` names the record: ``"a sample record"``) or not a
    valid record (naming the field and value)."""
    value = json_value(text)
    if not isinstance(value, dict):
        raise LineError(f"{value!r:.60} is not {what} (a JSON object)")
    try:
        return model.model_validate_json(text, strict=True), value
    except ValidationError as exc:
        raise LineError(describe(exc, model=model, source="")) from None


def read_journal(
    path: Path,
    *,
    what: str,
    header: Callable[[Any], Any],
    record: Callable[[str], T],
    key: Callable[[T], Any] | None = None,
) -> Journal:
    """``path`` read back line by line (see the module).

    Parameters
    ----------
    path
        The journal.
    what
        What it is, for messages (``"sweep journal"``, ``"search log"``).
    header
        Checks the first line's JSON value; returns it (or what the caller keeps of it); raises
        :class:`~heli_mj.errors.InputError` to refuse the resume (another sweep, not a journal).
    record
        Checks one later line's text (UTF-8 decoded; JSON to the caller's schema,
        :meth:`pydantic.BaseModel.model_validate_json` in strict mode or :func:`json_value`); returns
        the record kept; raises :class:`LineError` (or any ``ValueError``) saying why the line is dropped.
    key
        The identity of a record (a sample's index): a later line with a key seen before is dropped.

    Raises
    ------
    InputError
        The file cannot be read, is empty, or its first line is not UTF-8 JSON or fails ``header``.
    """
    name = str(path)
    raw = read_bytes(path, what=what, error=InputError)
    lines = raw.split(b"\n")
    if not raw.strip():
        raise InputError(f"resume: {name} is empty, not a heli-mj {what}; start afresh without --resume")
    try:
        head = header(_json(lines[0], name=name, what=what))
    except LineError as exc:
        raise InputError(f"resume: {name} is not a heli-mj {what}: its first line is {exc}") from None
    journal = Journal(path=path, header=head, header_line=lines[0])
    seen: set[Any] = set()
    body = lines[1:]
    for number, line in enumerate(body, start=2):
        last = number == len(body) + 1
        if last and not line:
            break  # the end of the last complete line
        if last:
            journal.dropped.append(f"line {number}: cut short (no end of line)")
            continue
        try:
            rec = record(_text(line, name=name, what=what))
            k = key(rec) if key is not None else None
            if k is not None and k in seen:
                raise LineError(f"a second record of {k!r}")
        except ValueError as exc:  # LineError, InputError, pydantic's message through a Schema check
            journal.dropped.append(f"line {number}: {str(exc).splitlines()[0]:.200}")
            continue
        if k is not None:
            seen.add(k)
        journal.records.append((line, rec))
    return journal


def check_appendable(path: Path, *, what: str) -> None:
    """``InputError`` naming ``path`` unless it can be opened for appending (a read-only journal, say)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    except OSError as exc:
        raise InputError(
            f"resume: cannot write the {what} {path}: {exc.strerror or exc}; make it writable or start afresh"
        ) from None
    os.close(fd)


def rewrite(journal: Journal) -> bool:
    """Put back the header and the kept lines, atomically, if a line was dropped; whether it wrote."""
    if not journal.dropped:
        return False
    with signals_deferred(), atomic_path(journal.path) as tmp, open(tmp, "wb") as fh:
        fh.write(b"\n".join([journal.header_line, *(line for line, _ in journal.records)]) + b"\n")
    return True
