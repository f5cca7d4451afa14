"""Metadata as markdown: the text documents a recording shows (:mod:`heli_mj.media.recording`'s ``info/*``)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

__all__ = ["cell", "to_markdown"]


def cell(value: Any) -> str:
    """One value as the text of a markdown table cell (floats to 6 significant digits, ``|`` escaped, one line)."""
    if isinstance(value, float):
        text = f"{value:.6g}"
    elif isinstance(value, list | tuple):
        text = ", ".join(cell(v) for v in value)
    elif isinstance(value, Mapping):
        text = json.dumps(value, default=str)
    else:
        text = str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _scalar(value: Any) -> bool:
    return not isinstance(value, Mapping)


def to_markdown(value: Any, *, title: str, level: int = 2) -> str:
    """Render a metadata value as markdown: a dict of scalars as a two-column table, a dict of
    flat dicts as one table (a row per key, a column per inner key), deeper dicts as sections."""
    head = f"{'#' * level} {title}\n\n"
    if value is None:
        return head + "not given\n"
    if not isinstance(value, Mapping):
        return head + cell(value) + "\n"
    if not value:
        return head + "(empty)\n"
    if all(_scalar(v) for v in value.values()):
        rows = "".join(f"| {cell(k)} | {cell(v)} |\n" for k, v in value.items())
        return head + "| name | value |\n|---|---|\n" + rows
    if all(isinstance(v, Mapping) and all(_scalar(x) for x in v.values()) for v in value.values()):
        cols: list[str] = []
        for v in value.values():
            cols += [str(c) for c in v if str(c) not in cols]
        lines = ["| | " + " | ".join(cell(c) for c in cols) + " |", "|---" * (len(cols) + 1) + "|"]
        for k, v in value.items():
            flat = {str(c): x for c, x in v.items()}
            lines.append(f"| {cell(k)} | " + " | ".join(cell(flat.get(c, "")) for c in cols) + " |")
        return head + "\n".join(lines) + "\n"
    parts = [head.rstrip("\n") + "\n"]
    flat = {k: v for k, v in value.items() if _scalar(v)}
    if flat:
        parts.append(to_markdown(flat, title="values", level=level + 1))
    for k, v in value.items():
        if not _scalar(v):
            parts.append(to_markdown(v, title=str(k), level=level + 1))
    return "\n".join(parts)
