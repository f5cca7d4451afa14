"""Video and picture rendering: frames read back, validation and bounds, nothing half-written."""

from __future__ import annotations

import os

os.environ["MUJOCO_GL"] = "egl"
os.environ["RERUN_ANALYTICS"] = "0"

import argparse
import gc
import math
import warnings
from pathlib import Path

import imageio_ffmpeg
import mediapy
import mujoco
import numpy as np
import pytest
from _synthetic import synthetic_result

from heli_mj.cli import flight
from heli_mj.errors import InputError
from heli_mj.media import gl, video
from heli_mj.media.picture import render_picture
from heli_mj.media.video import (
    CRF,
    MAX_FRAMES,
    MAX_PIXELS,
    check_frame_budget,
    draw_overlay,
    frame_times,
    open_renderer,
    profile_render,
    render_video,
)
from heli_mj.plant.model import build_model
from heli_mj.sim.result import Result

DURATION = 2.0
FPS = 15
W, H = 320, 240


def read_frames(path: Path) -> np.ndarray:
    """Every frame of a video, ``(n, height, width, 3)`` uint8 (imageio-ffmpeg's reader).

    imageio-ffmpeg 0.8 leaves its pipes to the garbage collector: collected here, their
    ResourceWarning silenced (the suite turns warnings into errors).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = next(reader)
        width, height = meta["size"]
        frames = [np.frombuffer(frame, dtype=np.uint8).reshape(height, width, 3) for frame in reader]
        del reader
        gc.collect()
    return np.stack(frames)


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
    return read_frames(path)


def _short(result: Result, n: int) -> Result:
    return Result(signals={k: v[:n] for k, v in result.signals.items()}, qpos=result.qpos[:n])


def test_frame_count_and_size(frames: np.ndarray) -> None:
    expected = math.floor(DURATION * FPS) + 1
    assert frames.shape == (expected, H, W, 3)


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


def test_frames_are_the_renders(result: Result, frames: np.ndarray) -> None:
    """The encoded frame k is the render at t_k (only H.264's loss between them), not a stale buffer."""
    model = build_model()
    data = mujoco.MjData(model)
    with open_renderer(model, width=W, height=H, quality="fast") as renderer:
        assert isinstance(renderer, mujoco.Renderer)
        for k in (0, FPS, 2 * FPS):
            data.qpos[:] = result.qpos[round(k / FPS / 0.001)]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="tracking")
            expected = renderer.render().astype(np.float64)
            assert np.abs(frames[k] - expected).mean() < 2.0


def test_still_is_the_video_frame(result: Result, frames: np.ndarray, tmp_path: Path) -> None:
    path = video.render_still(
        result=result, path=tmp_path / "still.png", time_s=1.0, width=W, height=H, overlay=False, quality="fast"
    )
    still = mediapy.read_image(path).astype(np.float64)
    assert still.shape == (H, W, 3)
    assert np.abs(still - frames[FPS]).mean() < 2.0  # t = 1 s is frame 15 at 15 fps
    assert [p.name for p in tmp_path.iterdir()] == ["still.png"]


def test_overlay_draws_text(frames: np.ndarray, result: Result, tmp_path: Path) -> None:
    path = render_video(result=_short(result, 201), path=tmp_path / "overlay.mp4", fps=FPS, width=W, height=H)
    with_text = read_frames(path).astype(np.float64)
    assert with_text.shape[0] == math.floor(0.2 * FPS) + 1
    corner = np.s_[: H // 8, : W // 3]
    assert np.abs(with_text[0][corner] - frames[0][corner]).mean() > 10.0
    body = np.s_[H // 2 :, :]
    assert np.abs(with_text[0][body] - frames[0][body]).mean() < 2.0


def _pil_overlay(frame: np.ndarray, lines: list[str]) -> np.ndarray:
    """The overlay composited over the whole frame with PIL (the reference the fast one must match)."""
    from PIL import Image, ImageDraw, ImageFont

    size = max(10, frame.shape[0] // 28)
    font = ImageFont.load_default(size=size)
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    pad, gap = size // 2, size // 4
    box_w = int(max(draw.textlength(line, font=font) for line in lines)) + 2 * pad
    box_h = pad * 2 + len(lines) * size + (len(lines) - 1) * gap
    draw.rectangle([0, 0, box_w, box_h], fill=(0, 0, 0, 140))
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * (size + gap)), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


@pytest.mark.parametrize("shape", [(480, 640), (240, 320), (24, 32)])
def test_overlay_matches_pil(shape: tuple[int, int]) -> None:
    frame = (np.random.default_rng(1).random((*shape, 3)) * 255).astype(np.uint8)
    lines = ["t = 12.34 s", "roll +15.0 deg  pitch -1.2 deg  travel +35.2 deg"]
    expected = _pil_overlay(frame.copy(), lines).astype(np.int16)
    got = frame.copy()
    assert draw_overlay(got, lines) is got  # drawn in place
    assert np.abs(got.astype(np.int16) - expected).max() <= 2
    assert np.abs(got.astype(np.int16) - frame).max() > 100  # text drawn


def _args(**over: object) -> argparse.Namespace:
    base = {
        "command": "simulate",
        "scenario": "roll+15",
        "duration": None,
        "rrd": None,
        "video": None,
        "videos": False,
        "fps": 30.0,
        "width": 640,
        "height": 480,
        "camera": "tracking",
        "quality": "fast",
    }
    return argparse.Namespace(**{**base, **over})


@pytest.mark.parametrize(
    ("over", "match"),
    [
        ({"fps": 1e9}, r"fps=1000000000\.0 .*from 1 to 240"),
        ({"fps": 0.5}, "fps=0.5"),
        ({"fps": 241.0}, "fps=241"),
        ({"width": 8}, "width=8 .*16"),
        ({"height": 2000}, "height=2000.*1080"),
        ({"fps": 240.0, "width": 1920, "height": 1080, "duration": 30.0}, r"7201 frames.*fps <= "),
        ({"duration": 3600.0}, r"108001 frames.*at most 36000"),
    ],
)
def test_cli_refuses_video_options_before_simulating(tmp_path: Path, over: dict, match: str) -> None:
    """``_check_media_args`` (run before any simulation) refuses each bound with an InputError."""
    args = _args(video=str(tmp_path / "run.mp4"), **over)
    with pytest.raises(InputError, match=match):
        flight._check_media_args(args)
    assert list(tmp_path.iterdir()) == []


def test_cli_accepts_the_defaults(tmp_path: Path) -> None:
    flight._check_media_args(_args(video=str(tmp_path / "run.mp4")))
    flight._check_media_args(_args(command="run", scenario=None, videos=True))


def test_frame_budget() -> None:
    assert check_frame_budget(duration_s=20.0, fps=30.0, width=640, height=480) == 601
    assert check_frame_budget(duration_s=(MAX_FRAMES - 1) / 30, fps=30.0, width=640, height=480) == MAX_FRAMES
    with pytest.raises(InputError, match=f"at most {MAX_FRAMES} frames"):
        check_frame_budget(duration_s=MAX_FRAMES / 30, fps=30.0, width=640, height=480)
    big = MAX_PIXELS // (1920 * 1080)
    with pytest.raises(InputError, match=f"at most {big} frames"):
        check_frame_budget(duration_s=big / 30, fps=30.0, width=1920, height=1080)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"camera": "nope"}, "overview, tracking"),
        ({"camera": -1}, "valid"),
        ({"width": 0}, "width=0"),
        ({"height": -2}, "height=-2"),
        ({"width": 14}, "width=14 .*from 16"),
        ({"width": 4000}, "width=4000.*1920"),
        ({"height": 2000}, "height=2000.*1080"),
        ({"width": 321}, "even"),
        ({"width": 320.0}, "int"),
        ({"fps": 0}, "fps"),
        ({"fps": 1e9}, "from 1 to 240"),
        ({"fps": float("nan")}, "fps=nan"),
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
    with pytest.raises(InputError, match=match):
        render_video(result=result, **args)
    assert list(tmp_path.iterdir()) == []


def test_too_many_frames_fail_before_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An hour-long run at 30 fps (108001 frames) is refused before anything is allocated or rendered."""
    long_run = synthetic_result(duration=DURATION)
    long_run = Result(
        signals={k: v[[0, -1]] for k, v in long_run.signals.items()} | {"time": np.array([0.0, 3600.0])},
        qpos=long_run.qpos[[0, -1]],
    )
    monkeypatch.setattr(video, "open_renderer", _must_not_render)
    with pytest.raises(InputError, match="108001 frames"):
        render_video(result=long_run, path=tmp_path / "run.mp4", width=W, height=H)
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


def test_encoder_failure_is_reported(result: Result, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """ffmpeg's own message surfaces, no file is left, and ffmpeg's pipes are closed (mediapy 1.2.7 leaves
    its stderr pipe open when ffmpeg fails: a ResourceWarning once collected)."""
    monkeypatch.setattr(video, "CODEC", "no-such-encoder")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(RuntimeError, match="Unknown encoder 'no-such-encoder'"):
            render_video(result=_short(result, 101), path=tmp_path / "run.mp4", fps=FPS, width=W, height=H)
        gc.collect()
    assert [str(w.message) for w in caught if issubclass(w.category, ResourceWarning)] == []
    assert list(tmp_path.iterdir()) == []


def test_encoder_settings_reach_libx264(result: Result, tmp_path: Path) -> None:
    """libx264 writes its options into the stream: CRF 20, one thread, and ``veryfast``'s motion search
    (``subme=2``, one reference frame, hexagon search; ``medium`` would be ``subme=7 ref=3``)."""
    path = render_video(result=_short(result, 201), path=tmp_path / "run.mp4", fps=FPS, width=W, height=H)
    data = path.read_bytes()
    start = data.index(b"x264 - core")
    options = data[start : data.index(b"\x00", start)].decode("ascii").split(" options: ")[1].split()
    assert f"crf={CRF:.1f}" in options
    assert {"threads=1", "subme=2", "ref=1", "me=hex", "rc=crf"} <= set(options)


def test_memory_does_not_grow_with_frames(result: Result, tmp_path: Path) -> None:
    """Frames are streamed: 4x the frames add less than 2 frames to the peak of Python's allocations."""
    import tracemalloc

    model = build_model()
    peaks = []
    for n in (501, 2001):  # 0.5 s (8 frames) and 2 s (31 frames)
        tracemalloc.start()
        try:
            render_video(result=_short(result, n), path=tmp_path / f"{n}.mp4", model=model, fps=FPS, width=W, height=H)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        peaks.append(peak)
    assert peaks[1] - peaks[0] < 2 * W * H * 3


def test_profile_render(result: Result) -> None:
    p = profile_render(result=result, duration_s=0.5, fps=FPS, width=W, height=H)
    stages = ("scene", "render", "overlay", "encode")  # render: mujoco.Renderer.render (draw, read and flip)
    assert set(p) == {f"{s}_ms" for s in (*stages, "ffmpeg_cpu", "cpu", "wall", "open", "finish")} | {
        "frames",
        "width",
        "height",
        "fps",
        "total_s",
        "bytes",
    }
    assert p["frames"] == math.floor(0.5 * FPS) + 1
    assert all(p[f"{stage}_ms"] > 0.0 for stage in (*stages, "ffmpeg_cpu", "open"))
    assert p["wall_ms"] >= sum(p[f"{stage}_ms"] for stage in stages)
    assert p["cpu_ms"] >= p["ffmpeg_cpu_ms"]
    assert p["total_s"] == pytest.approx(p["wall_ms"] * p["frames"] / 1e3)
    assert p["bytes"] > 1000


def test_fast_quality_has_no_multisampling() -> None:
    """ "fast" builds mujoco.Renderer's context without MSAA: the same picture as MSAA without shadows and
    reflections, but no blended edge colours; the model's own ``offsamples`` is left as it was."""
    model = build_model()
    samples = int(model.vis.quality.offsamples)
    assert samples > 0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    images = {}
    for quality in ("fast", "high"):
        with open_renderer(model, width=W, height=H, quality=quality) as renderer:
            assert bool(renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW]) == (quality == "high")
            video.set_quality(renderer, "fast")  # shadows and reflections off in both
            renderer.update_scene(data, camera="tracking")
            images[quality] = renderer.render().copy()
        assert int(model.vis.quality.offsamples) == samples
    fast, msaa = (images[q].astype(np.int16) for q in ("fast", "high"))
    assert 0.01 < np.abs(fast - msaa).mean() < 2.0  # the same scene, differing at edges only
    colours = {q: np.unique(images[q].reshape(-1, 3), axis=0).shape[0] for q in images}
    assert colours["fast"] < colours["high"]


def test_renderer_failure_restores_the_model(monkeypatch: pytest.MonkeyPatch) -> None:
    """mujoco.Renderer sees ``offsamples = 0`` for "fast"; the model's value and MuJoCo's context class come
    back even when the renderer cannot be made."""
    from mujoco.rendering.classic import gl_context

    model = build_model()
    samples, configured = int(model.vis.quality.offsamples), gl_context.GLContext
    seen = []

    def broken(m: mujoco.MjModel, **_: object) -> None:
        seen.append((int(m.vis.quality.offsamples), gl_context.GLContext))
        raise RuntimeError("no context")

    monkeypatch.setattr(mujoco, "Renderer", broken)
    with pytest.raises(RuntimeError, match="no context"):
        open_renderer(model, width=W, height=H, quality="fast")
    assert seen == [(0, gl.context_class())]
    assert int(model.vis.quality.offsamples) == samples
    assert gl_context.GLContext is configured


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
    with pytest.raises(InputError, match=match):
        render_picture(**{"path": "rig.png", **kwargs})
    assert list(tmp_path.iterdir()) == []
