"""Regenerating the README's measured blocks from the code (never pasted by hand).

A block is the text between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``.
``python tools/readme.py [--block NAME ...]`` (from the repository's root) recomputes each
block and rewrites ``README.md`` atomically. A tool of the repository, not of the installed
package.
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
    from heli_mj.sim.cases import fly
    from heli_mj.sim.scenario import table2_names
    from heli_mj.tables import metrics_table

    cases = [fly(scenario=n, travel=rig) for rig in ("locked", "free") for n in table2_names()]
    return "```\n" + metrics_table(cases=cases) + "\n```"


def gallery_block() -> str:
    """``heli-mj report``'s gallery: a few figures and the claims; rebuilds ``docs/gallery/``."""
    from heli_mj.report import gallery_block as block

    return block(out_dir=Path("docs/gallery"))


STILL = Path("docs/gallery/still-pitch+15-roll20-free.png")


def still_block() -> str:
    """A still from the video of ``pitch+15-roll20`` on the free rig (t = 12 s), rendered by the video code."""
    from heli_mj.media.video import render_still
    from heli_mj.plant.model import build_model
    from heli_mj.plant.params import Params
    from heli_mj.sim.cases import fly

    case = fly(scenario="pitch+15-roll20", travel="free")
    scene = build_model(params=Params(**case.result.metadata["params"]), travel="free")
    STILL.parent.mkdir(parents=True, exist_ok=True)
    render_still(result=case.result, path=STILL, time_s=12.0, model=scene, width=800, height=450)
    return (
        f"![a frame of the pitch+15-roll20 video, free rig, t = 12 s]({STILL.as_posix()})\n\n"
        "*A frame of `heli-mj simulate pitch+15-roll20 --travel free --video x.mp4` at t = 12 s "
        "(the tracking camera rides on the yoke, so the rig seems still while the room turns: the held "
        "20° roll has spun the rig up).*"
    )


#: Block name -> the function that computes its content.
BLOCKS: dict[str, Callable[[], str]] = {
    "run-table": run_table_block,
    "gallery": gallery_block,
    "still": still_block,
}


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


def main(argv: list[str] | None = None) -> int:
    """``python tools/readme.py [--file README.md] [--block NAME ...]``."""
    import argparse
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(description="regenerate the README's measured blocks from the code")
    parser.add_argument("--file", default="README.md")
    parser.add_argument("--block", action="append", default=None, choices=list(BLOCKS), help="only this block")
    args = parser.parse_args(argv)
    path = Path(args.file)
    if not path.is_file():
        parser.error(f"--file {args.file!r} does not exist; pass the project's README.md")
    done = update_readme(path=path, names=args.block or None)
    print(f"updated {', '.join(done)} in {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
