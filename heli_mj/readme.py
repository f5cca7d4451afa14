"""Regenerating the README's measured blocks from the code (never pasted by hand).

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``.
``heli-mj readme`` recomputes each block and rewrites the file atomically.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

from heli_mj.files import atomic_path

__all__ = ["BLOCKS", "replace_block", "run_table_block", "update_readme"]


def replace_block(*, text: str, name: str, body: str) -> str:
    """``text`` with block ``name``'s content replaced by ``body`` (``ValueError`` if the markers are missing)."""
    pattern = re.compile(rf"(<!-- {re.escape(name)}:start -->\n)(.*?)(<!-- {re.escape(name)}:end -->)", re.DOTALL)
    if not pattern.search(text):
        raise ValueError(f"the README has no block {name!r} (<!-- {name}:start --> ... <!-- {name}:end -->)")
    return pattern.sub(lambda m: m.group(1) + body.rstrip("\n") + "\n" + m.group(3), text, count=1)


def run_table_block() -> str:
    """The ``heli-mj run`` metrics table of every Table 2 case on both rigs, as a code block."""
    from heli_mj.runner import fly
    from heli_mj.scenario import table2_names
    from heli_mj.tables import metrics_table

    cases = [fly(scenario=n, travel=rig) for rig in ("locked", "free") for n in table2_names()]
    return "```\n" + metrics_table(cases=cases) + "\n```"


#: Block name -> the function that computes its content.
BLOCKS: dict[str, Callable[[], str]] = {"run-table": run_table_block}


def update_readme(*, path: Path, names: list[str] | None = None) -> list[str]:
    """Recompute the named blocks (default all) in ``path``; returns the names updated."""
    text = path.read_text()
    chosen = names or list(BLOCKS)
    for name in chosen:
        if name not in BLOCKS:
            raise ValueError(f"unknown README block {name!r}; valid: {', '.join(BLOCKS)}")
        text = replace_block(text=text, name=name, body=BLOCKS[name]())
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return chosen
