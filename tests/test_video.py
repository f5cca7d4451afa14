"""Video and picture rendering: frames read back, validation, nothing half-written."""

from __future__ import annotations

import os

os.environ["MUJOCO_GL"] = "egl"
os.environ["RERUN_ANALYTICS"] = "0"

import math
from pathlib import Path

import mediapy
import mujoco
import numpy as np
import pytest
from _synthetic import read_video, synthetic_result

from heli_mj.media import video
from heli_mj.media.picture import render_picture
from heli_mj.media.video import frame_times, render_video
from heli_mj.plant.model import build_model
from heli_mj.sim.result import Result

DURATION = 2.0
FPS = 15
W, H = 320, 240


@pytest.fixture(scope="module")
def result() -> Result:
    return synthetic_result(duration=DURATION)


@pytest.fixture(scope="module")
def frames(result: Result, tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    folder = tmp_path_factory.mktemp("video")
    path = render_video(
        result=result,
        path=folder / "run.mp4",
        fps=FPS,
        width=W,
        height=H,
        camera="tracking",
        overlay=False,
    )
    assert path == folder / "run.mp4"
    assert [p.name for p in folder.iterdir()] == ["run.mp4"]
    return np.asarray(read_video(path, folder=tmp_path_factory.mktemp("shim")))


def test_frame_count_and_size(frames: np.ndarray) -> None:
    expected = math.floor(DURATION * FPS) + 1
    assert abs(frames.shape[0] - expected) <= 1
    assert frames.shape[1:] == (H, W, 3)


def test_frame_times() -> None:
    t = frame_times(time=np.linspace(0.0, 2.0, 2001), fps=30)
    assert t.shape == (61,)
    assert t[-1] == pytest.approx(2.0)
    assert frame_times(time=np.array([0.0]), fps=30).shape == (1,)


def test_frames_not_blank(frames: np.ndarray) -> None:
    assert all(float(f.std()) > 10.0 for f in frames[:: max(1, len(frames) // 5)])


def test_frames_change_as_the_rig_rolls(frames: np.ndarray, result: Result) -> None:
    f = frames.astype(np.float64)
    k = FPS  # t = 1 s, roll ~ 8 deg
    assert abs(math.degrees(result["phi"][1000])) > 5.0
    still = np.abs(f[1] - f[0]).mean()  # t = 1/15 s: the rig has barely moved
    moved = np.abs(f[k] - f[0]).mean()
    assert moved > 0.4
    assert moved > 4 * still


def test_overlay_draws_text(frames: np.ndarray, result: Result, tmp_path: Path) -> None:
    short = Result(signals={k: v[:201] for k, v in result.signals.items()}, qpos=result.qpos[:201])
    path = render_video(result=short, path=tmp_path / "overlay.mp4", fps=FPS, width=W, height=H, overlay=True)
    with_text = np.asarray(read_video(path, folder=tmp_path)).astype(np.float64)
    assert with_text.shape[0] == math.floor(0.2 * FPS) + 1
    corner = np.s_[: H // 8, : W // 3]
    assert np.abs(with_text[0][corner] - frames[0][corner]).mean() > 10.0
    body = np.s_[H // 2 :, :]
    assert np.abs(with_text[0][body] - frames[0][body]).mean() < 2.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"camera": "nope"}, "overview, tracking"),
        ({"camera": -1}, "valid"),
        ({"width": 0}, "width=0"),
        ({"height": -2}, "height=-2"),
        ({"width": 4000}, "width=4000.*1920"),
        ({"height": 2000}, "height=2000.*1080"),
        ({"width": 321}, "even"),
        ({"width": 320.0}, "int"),
        ({"fps": 0}, "fps"),
        ({"quality": "ultra"}, "fast, high"),
        ({"path": "missing/run.mp4"}, "does not exist"),
        ({"path": "run.avi"}, r"\.mp4"),
    ],
)
def test_bad_arguments_fail_before_work(
    result: Result, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kwargs: dict, match: str
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(video, "open_renderer", _must_not_render)
    args = {"path": "run.mp4", "width": W, "height": H, **kwargs}
    with pytest.raises(ValueError, match=match):
        render_video(result=result, **args)
    assert list(tmp_path.iterdir()) == []


def _must_not_render(*_: object, **__: object) -> None:
    raise AssertionError("rendering started before validation finished")


def test_failure_mid_render_leaves_no_file(result: Result, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def broken_overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
        calls.append(1)
        if len(calls) > 2:
            raise RuntimeError("overlay broke")
        return frame

    monkeypatch.setattr(video, "draw_overlay", broken_overlay)
    with pytest.raises(RuntimeError, match="overlay broke"):
        render_video(result=result, path=tmp_path / "run.mp4", fps=FPS, width=W, height=H)
    assert list(tmp_path.iterdir()) == []


def test_no_backend_names_mujoco_gl(result: Result, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_gl(*_: object, **__: object) -> None:
        raise RuntimeError("no display")

    def no_backend() -> type:
        raise ImportError("not installed")

    monkeypatch.setattr(mujoco, "Renderer", no_gl)
    monkeypatch.setattr(video, "BACKENDS", {"egl": no_backend, "osmesa": no_backend})
    with pytest.raises(RuntimeError, match="MUJOCO_GL") as err:
        render_video(result=result, path=tmp_path / "run.mp4", width=W, height=H)
    assert "egl" in str(err.value)
    assert "osmesa" in str(err.value)
    assert list(tmp_path.iterdir()) == []


def test_qpos_must_fit_the_model(result: Result, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="qpos"):
        render_video(result=result, path=tmp_path / "run.mp4", model=build_model(travel="locked"))
    assert list(tmp_path.iterdir()) == []


def test_picture(tmp_path: Path) -> None:
    path = render_picture(path=tmp_path / "rig.png", width=W, height=180, quality="fast")
    image = mediapy.read_image(path)
    assert image.shape == (180, W, 3)
    assert float(image.std()) > 10.0
    assert [p.name for p in tmp_path.iterdir()] == ["rig.png"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"roll_deg": 40.0}, "roll stops"),
        ({"pitch_deg": -30.0}, "pitch stops"),
        ({"camera": "free"}, "overview, tracking"),
        ({"width": 5000}, "1920"),
        ({"path": "rig.jpg"}, r"\.png"),
    ],
)
def test_picture_bad_arguments(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kwargs: dict, match: str) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=match):
        render_picture(**{"path": "rig.png", **kwargs})
    assert list(tmp_path.iterdir()) == []
