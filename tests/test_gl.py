"""The OpenGL backend (``MUJOCO_GL``): faults of the environment refused before any work, in one line.

``import mujoco`` reads ``MUJOCO_GL``, so each case runs the real command line in a fresh
interpreter (``python -m heli_mj.cli``) with the variable set, and checks the exit code,
a one-line message naming the value, no traceback, and that nothing was simulated
(``--out`` stays empty: the run's files are written only after flying).
"""

from __future__ import annotations

import os

os.environ["MUJOCO_GL"] = "egl"
os.environ["RERUN_ANALYTICS"] = "0"

import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from heli_mj.errors import InputError
from heli_mj.media import gl, video
from heli_mj.plant.model import build_model

#: A 2-s run (the scenario's step is at 1 s) rendered at a tiny size: the cheapest real video.
SIMULATE = ["simulate", "roll+15", "--duration", "2", "--width", "32", "--height", "24", "--fps", "10"]


def _cli(args: list[str], *, mujoco_gl: str | None, display: bool = False) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    if not display:
        env.pop("DISPLAY", None)
        env.pop("WAYLAND_DISPLAY", None)
    if mujoco_gl is not None:
        env["MUJOCO_GL"] = mujoco_gl
    env["RERUN_ANALYTICS"] = "0"
    return subprocess.run(
        [sys.executable, "-m", "heli_mj.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def _refused(proc: subprocess.CompletedProcess[str], *, names: tuple[str, ...]) -> str:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    for name in names:
        assert name in lines[0]
    return lines[0]


def test_bogus_value_does_not_break_info() -> None:
    proc = _cli(["info", "--json"], mujoco_gl="bogus")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert '"cameras"' in proc.stdout


@pytest.mark.parametrize(
    ("value", "names"),
    [
        ("bogus", ("MUJOCO_GL='bogus'", "egl", "osmesa")),
        ("glfw", ("MUJOCO_GL='glfw'", "display", "DISPLAY", "egl", "osmesa")),
    ],
)
def test_rendering_refused_before_simulating(tmp_path: Path, value: str, names: tuple[str, ...]) -> None:
    out = tmp_path / "out"
    proc = _cli([*SIMULATE, "--video", str(tmp_path / "run.mp4"), "--out", str(out)], mujoco_gl=value)
    message = _refused(proc, names=names)
    assert message.startswith("heli-mj simulate: error:")
    assert not (tmp_path / "run.mp4").exists()
    assert not out.exists() or not any(out.iterdir())  # refused before flying: no run files
    assert proc.stdout == ""


def test_glfw_refused_by_run_before_flying(tmp_path: Path) -> None:
    proc = _cli(["run", "--out", str(tmp_path / "out")], mujoco_gl="glfw")
    _refused(proc, names=("MUJOCO_GL='glfw'", "egl", "osmesa"))
    assert "[1/" not in proc.stdout  # no case flown


def test_bogus_value_does_not_stop_a_run_without_video(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _cli(["simulate", "roll+15", "--duration", "2", "--out", str(out)], mujoco_gl="bogus")
    assert proc.returncode == 0, proc.stderr
    assert any(out.iterdir())


def test_osmesa_falls_back_or_renders(tmp_path: Path) -> None:
    """MUJOCO_GL=osmesa renders: with OSMesa if its library loads, else through EGL (with a note)."""
    video = tmp_path / "run.mp4"
    proc = _cli([*SIMULATE, "--video", str(video)], mujoco_gl="osmesa")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert video.stat().st_size > 0
    if not gl.library_loads("OSMesa"):
        assert "note: MUJOCO_GL='osmesa'" in proc.stderr
        assert "EGL" in proc.stderr


def test_no_backend_names_mujoco_gl_and_each_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    class Broken:
        __module__ = "mujoco.egl"

        def __init__(self, *_: object) -> None:
            raise RuntimeError("no EGL device")

    def not_installed() -> type:
        raise ImportError("not installed")

    monkeypatch.setitem(gl._STATE, "class", None)
    monkeypatch.setattr(gl, "_configured", lambda: ("egl", Broken))
    monkeypatch.setattr(gl, "BACKENDS", {"egl": not_installed, "osmesa": not_installed})
    with pytest.raises(InputError, match="MUJOCO_GL='egl': RuntimeError: no EGL device") as err:
        gl.check_backend()
    message = str(err.value)
    assert "osmesa: ImportError: not installed" in message
    assert "\n" not in message


def test_working_backend_is_probed_once(monkeypatch: pytest.MonkeyPatch) -> None:
    made = []

    class Counting:
        __module__ = "mujoco.egl"

        def __init__(self, width: int, height: int) -> None:
            made.append((width, height))

        def make_current(self) -> None:
            pass

        def free(self) -> None:
            pass

    monkeypatch.setitem(gl._STATE, "class", None)
    monkeypatch.setattr(gl, "_configured", lambda: ("egl", Counting))
    assert gl.check_backend() is Counting
    assert gl.check_backend() is Counting
    assert gl.context_class() is Counting
    assert made == [(16, 16)]


def test_glfw_without_display_is_never_tried(monkeypatch: pytest.MonkeyPatch) -> None:
    class Glfw:
        __module__ = "mujoco.glfw"

        def __init__(self, *_: object) -> None:
            raise AssertionError("glfw was tried without a display (it aborts the process)")

    monkeypatch.setitem(gl._STATE, "class", None)
    monkeypatch.setattr(gl, "_configured", lambda: ("", Glfw))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match=r"MUJOCO_GL=unset .* selects glfw, which needs a display"):
        gl.check_backend()


def test_the_probe_works_here() -> None:
    assert gl.check_backend().__module__ in ("mujoco.egl", "mujoco.osmesa")
    assert mujoco.__version__


def test_renderer_uses_the_probed_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    """mujoco.Renderer is built on :func:`gl.context_class`'s class (a fallback when the configured backend
    cannot start), and MuJoCo's own choice is put back afterwards."""
    from mujoco.rendering.classic import gl_context

    real = gl.check_backend()
    made = []

    class Probed(real):  # type: ignore[misc,valid-type]
        def __init__(self, width: int, height: int) -> None:
            made.append((width, height))
            super().__init__(width, height)

    monkeypatch.setitem(gl._STATE, "class", Probed)
    configured = gl_context.GLContext
    model = build_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with video.open_renderer(model, width=32, height=24, quality="fast") as renderer:
        renderer.update_scene(data, camera="overview")
        image = renderer.render()
    assert made == [(32, 24)]
    assert image.shape == (24, 32, 3)
    assert float(image.std()) > 5.0  # the rig drawn, not an empty buffer
    assert gl_context.GLContext is configured
