"""A built wheel carries the MJCF files and tunings, and finds them when installed from it."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(out)],
        check=True,
    )
    (path,) = out.glob("heli_mj-*.whl")
    return path


def test_wheel_carries_models(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("quanser_3dof.xml", "scene.xml", "README.md", "LICENSE"):
        assert f"heli_mj/models/quanser_3dof/{f}" in names
    assert "heli_mj/py.typed" in names
    assert any(n.startswith("controllers/tunings/") and n.endswith(".toml") for n in names)


def test_installed_wheel_loads_its_own_model(wheel, tmp_path):
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = (
        "import heli_mj.plant.model as m; from heli_mj.plant.trim import hover_trim; "
        "print(m.model_dir()); print(hover_trim().V_coll)"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, check=True
    )
    folder, v_coll = res.stdout.split()
    assert Path(folder).is_relative_to(target)
    assert float(v_coll) == pytest.approx(0.8208, rel=1e-3)
