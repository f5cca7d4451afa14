"""The product's structure stays as issue 21 left it: no import circles, no file over 800 lines, no function over 150.

``python tools/structure.py`` prints the same figures (and where the function-local imports are).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType


def _tool() -> ModuleType:
    path = Path(__file__).resolve().parents[1] / "tools" / "structure.py"
    spec = importlib.util.spec_from_file_location("structure_tool", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_import_circles_even_through_function_local_imports() -> None:
    m = _tool().measure()
    assert m["import_circles"] == []
    assert m["import_circles_with_local_imports"] == []


def test_no_product_file_over_800_lines_and_no_function_over_150() -> None:
    m = _tool().measure()
    assert m["files_over_800"] == []
    assert m["functions_over_150"] == []


def test_the_tool_finds_a_circle() -> None:
    """Two modules importing each other are a circle (so the tests above can fail)."""
    assert _tool()._circles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def test_nothing_imports_upward() -> None:
    """No folder (or top-level module) of the product imports one that imports it back: the gains-file format sits
    in ``sim/`` (``sim/given.py`` no longer imports ``heli_mj/export.py``), the size budget below ``plant/``, and
    ``plan/`` takes its limits from its caller (``sim/plans.py`` is where a plan meets a run)."""
    assert _tool().measure()["room_circles"] == []


def test_the_tool_finds_a_circle_of_rooms() -> None:
    """A module of one folder importing a module of another that imports the first back is a circle of rooms."""
    graph = {"heli_mj.sim.a": {"heli_mj.plant.b"}, "heli_mj.plant.c": {"heli_mj.sim.a"}, "heli_mj.plant.b": set()}
    assert _tool()._room_circles(graph) == [
        {
            "rooms": ["heli_mj.plant", "heli_mj.sim"],
            "imports": ["heli_mj.plant.c -> heli_mj.sim.a", "heli_mj.sim.a -> heli_mj.plant.b"],
        }
    ]
