"""controllers/ is pure design code: it never imports MuJoCo, nor heli_mj at module level."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import controllers

PACKAGE = Path(controllers.__file__).parent
ALLOWED_TOP_LEVEL = {"numpy", "scipy", "control", "controllers", "pydantic", "pydantic_core"}


def _imports(tree: ast.AST) -> list[str]:
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module.split(".")[0])
    return names


def test_sources_import_only_numpy_scipy_control_pydantic_and_the_stdlib() -> None:
    files = sorted(PACKAGE.glob("*.py"))
    assert files
    for path in files:
        for name in _imports(ast.parse(path.read_text(encoding="utf-8"))):
            assert name not in {"mujoco", "heli_mj"}, f"{path.name} imports {name}"
            assert name in ALLOWED_TOP_LEVEL or name in sys.stdlib_module_names or name == "__future__", (
                f"{path.name} imports {name}"
            )


def test_importing_controllers_loads_neither_mujoco_nor_heli_mj() -> None:
    code = (
        "import sys, controllers; "
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'heli_mj')); "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stdout + out.stderr


def test_tuning_files_ship_inside_the_package() -> None:
    names = sorted(p.stem for p in (PACKAGE / "tunings").glob("*.toml"))
    assert names == sorted(controllers.tuning_names())
    assert (PACKAGE / "py.typed").is_file()
