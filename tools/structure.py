"""The product's structure in numbers: lines, long functions, large files, import circles, local imports.

Run from the repository's root (``python tools/structure.py [--json]``). It reads the product
packages (``heli_mj``, ``controllers``) as source with :mod:`ast`, runs nothing of them, and prints

- product lines (every line of every ``.py`` file) and the number of files;
- files over 800 lines and functions (``def``, nested ones included) over 150 lines;
- the import graph between product modules (module-level imports only, ``TYPE_CHECKING`` blocks
  left out: they do not run) and its circles (strongly connected components of more than one
  module);
- the rooms (``controllers``, each folder of ``heli_mj``, each top-level module of it) that import each other in a
  circle, and the imports that tie them: an import that runs back up from a lower room to a higher one (none, where
  nothing imports upward);
- function-local imports of product modules, by file (they hide circles; each should buy start-up
  time).

A tool of the repository, not of the installed package.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("heli_mj", "controllers")
MAX_FILE_LINES = 800
MAX_FUNCTION_LINES = 150


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _resolve(module: str, node: ast.ImportFrom, *, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _targets(module: str, node: ast.Import | ast.ImportFrom, modules: set[str], *, is_package: bool) -> set[str]:
    """The product modules an import statement loads (the deepest known module of each name)."""

    def deepest(name: str) -> str | None:
        parts = name.split(".")
        for k in range(len(parts), 0, -1):
            if (candidate := ".".join(parts[:k])) in modules:
                return candidate
        return None

    if isinstance(node, ast.Import):
        return {m for a in node.names if (m := deepest(a.name))}
    base = _resolve(module, node, is_package=is_package)
    found = set()
    for a in node.names:
        m = deepest(f"{base}.{a.name}")
        # ``from pkg import submodule`` loads the submodule; ``from pkg import name`` runs pkg's __init__.
        if m is not None and m != base and m.startswith(f"{base}."):
            found.add(m)
        elif (b := deepest(base)) is not None:
            found.add(b)
    return found


def _walk_module_level(body: list[ast.stmt]) -> list[ast.Import | ast.ImportFrom]:
    out: list[ast.Import | ast.ImportFrom] = []
    for stmt in body:
        if isinstance(stmt, ast.Import | ast.ImportFrom):
            out.append(stmt)
        elif isinstance(stmt, ast.If) and not _is_type_checking(stmt):
            out += _walk_module_level(stmt.body) + _walk_module_level(stmt.orelse)
        elif isinstance(stmt, ast.Try):
            out += _walk_module_level(stmt.body)
            for h in stmt.handlers:
                out += _walk_module_level(h.body)
    return out


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _room(module: str) -> str:
    """The room a module stands in: ``controllers`` (one room), ``heli_mj.<folder>`` or ``heli_mj.<module>``."""
    parts = module.split(".")
    return parts[0] if parts[0] == "controllers" else ".".join(parts[:2])


def _room_circles(graph: dict[str, set[str]]) -> list[dict[str, object]]:
    """Rooms importing each other in a circle, each with the module imports between its rooms (``a -> b``)."""
    rooms: dict[str, set[str]] = defaultdict(set)
    for a, targets in graph.items():
        rooms[_room(a)] |= {_room(b) for b in targets} - {_room(a)}
    out: list[dict[str, object]] = []
    for circle in _circles(dict(rooms)):
        inside = set(circle)
        ties = sorted(
            f"{a} -> {b}"
            for a, targets in graph.items()
            for b in targets
            if _room(a) in inside and _room(b) in inside and _room(a) != _room(b)
        )
        out.append({"rooms": circle, "imports": ties})
    return out


def measure() -> dict[str, object]:
    """Every figure this tool prints, as a dictionary."""
    files = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))
    modules = {_module_name(p): p for p in files}
    lines = 0
    big_files: list[tuple[str, int]] = []
    long_functions: list[tuple[str, int]] = []
    local_imports: dict[str, int] = defaultdict(int)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    full: dict[str, set[str]] = {m: set() for m in modules}  # with function-local imports
    for module, path in modules.items():
        text = path.read_text(encoding="utf-8")
        n = len(text.splitlines())
        lines += n
        rel = str(path.relative_to(ROOT))
        if n > MAX_FILE_LINES:
            big_files.append((rel, n))
        tree = ast.parse(text)
        is_package = path.name == "__init__.py"
        for stmt in _walk_module_level(tree.body):
            graph[module] |= _targets(module, stmt, set(modules), is_package=is_package) - {module}
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long_functions.append((f"{rel}:{node.lineno} {node.name}", length))
                for inner in node.body:
                    for sub in ast.walk(inner):
                        if isinstance(sub, ast.Import | ast.ImportFrom) and (
                            t := _targets(module, sub, set(modules), is_package=is_package) - {module}
                        ):
                            local_imports[rel] += 1
                            full[module] |= t
    return {
        "product_lines": lines,
        "files": len(files),
        "files_over_800": big_files,
        "functions_over_150": long_functions,
        "import_circles": _circles(graph),
        "import_circles_with_local_imports": _circles({m: graph[m] | full[m] for m in modules}),
        "room_circles": _room_circles(graph),
        "local_product_imports": sum(local_imports.values()),
        "local_product_imports_by_file": dict(sorted(local_imports.items())),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    m = measure()
    if args.json:
        print(json.dumps(m, indent=2))
        return 0
    print(f"product lines: {m['product_lines']} in {m['files']} files ({', '.join(PACKAGES)})")
    for title, key in (("files over 800 lines", "files_over_800"), ("functions over 150 lines", "functions_over_150")):
        rows = m[key]
        assert isinstance(rows, list)
        print(f"{title}: {len(rows)}")
        for name, n in rows:
            print(f"  {n:5d}  {name}")
    circles = m["import_circles"]
    assert isinstance(circles, list)
    print(f"import circles: {len(circles)}")
    for c in circles:
        print(f"  {len(c)} modules: {', '.join(c)}")
    hidden = m["import_circles_with_local_imports"]
    assert isinstance(hidden, list)
    print(f"import circles counting function-local imports too: {len(hidden)}")
    for c in hidden:
        print(f"  {len(c)} modules: {', '.join(c)}")
    rooms = m["room_circles"]
    assert isinstance(rooms, list)
    print(f"rooms importing each other (an import runs back up): {len(rooms)}")
    for r in rooms:
        print(f"  {', '.join(r['rooms'])}:")
        for tie in r["imports"]:
            print(f"    {tie}")
    print(f"function-local imports of product modules: {m['local_product_imports']}")
    by_file = m["local_product_imports_by_file"]
    assert isinstance(by_file, dict)
    for rel, n in by_file.items():
        print(f"  {n:3d}  {rel}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
