"""A video of a recorded run, rendered offscreen from its trajectory (never simulated again).

:func:`render_video` replays ``result.qpos``: output frame ``k`` shows the rig at
``t_k = t_0 + k / fps``, ``k = 0 ... floor(duration * fps)`` (so a run of ``duration``
seconds gives ``floor(duration * fps) + 1`` frames, the first at the first sample),
with ``qpos`` interpolated linearly between the two samples around ``t_k``
(hinge and slide joints; other joint types take the nearest sample), then
``mj_forward`` and a render. Frames are streamed to ffmpeg (mediapy's
``VideoWriter``, H.264, ffmpeg from ``imageio-ffmpeg``), so memory does not grow with the
length of the run, into a temporary file beside ``path`` renamed on success.

Rendering is offscreen with ``mujoco.Renderer``. The OpenGL backend is MuJoCo's
``MUJOCO_GL``; this module sets it to ``egl`` if unset (effective only if ``mujoco``
was not imported before), and falls back to EGL, then OSMesa, if the configured
backend cannot create a context.

Cost per 640 x 480 frame on the 2-core test machine (Mesa software GL through EGL,
no GPU), ``update_scene`` + ``render`` only, median of 20 frames: ``quality="fast"``
(no shadows, no reflections) 33-41 ms; ``quality="high"`` (shadows and the floor's
reflection) 206-244 ms, about 6x slower. Opening a renderer costs 0.3-0.4 s (1.2 s for
the first EGL context of a process). End to end with ffmpeg encoding and the overlay,
``"fast"`` takes about 61 ms per frame: a 20-s run at 30 fps (601 frames) in 37 s.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

os.environ.setdefault("MUJOCO_GL", "egl")

import math
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from numpy.typing import NDArray

from heli_mj.files import atomic_path, check_writable
from heli_mj.media.recording import model_for, nearest_samples
from heli_mj.sim.result import Result

__all__ = [
    "BACKENDS",
    "QUALITIES",
    "VIDEO_SUFFIXES",
    "Quality",
    "camera_names",
    "check_camera",
    "check_quality",
    "check_size",
    "draw_overlay",
    "frame_times",
    "open_renderer",
    "render_still",
    "render_video",
    "set_quality",
]

Quality = Literal["fast", "high"]
QUALITIES: tuple[str, ...] = ("fast", "high")
#: Containers that take H.264 from mediapy.
VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".mkv", ".mov")

_BACKEND_LOCK = threading.Lock()


# ----- validation -------------------------------------------------------------------------


def camera_names(model: mujoco.MjModel) -> list[str]:
    """Names of the model's cameras, in id order."""
    return [model.camera(i).name for i in range(model.ncam)]


def check_camera(model: mujoco.MjModel, camera: str) -> None:
    """Raise ``ValueError`` unless ``camera`` names one of the model's cameras."""
    valid = camera_names(model)
    if not isinstance(camera, str) or camera not in valid:
        raise ValueError(f"camera={camera!r} is not a camera of the model; valid: {', '.join(valid) or '(none)'}")


def check_size(model: mujoco.MjModel, *, width: int, height: int, even: bool = False) -> None:
    """Raise ``ValueError`` unless ``width``/``height`` are positive ints within the offscreen
    buffer.

    ``even``: also require even sizes (H.264 with 4:2:0 chroma needs them).
    """
    limits = {"width": int(model.vis.global_.offwidth), "height": int(model.vis.global_.offheight)}
    for name, value in (("width", width), ("height", height)):
        if not _positive_int(value):
            raise ValueError(f"{name}={value!r} must be a positive int number of pixels (at most {limits[name]})")
        if value > limits[name]:
            raise ValueError(
                f"{name}={value!r} exceeds the model's offscreen buffer {name} {limits[name]} "
                f"(<visual><global off{name}=.../></visual>)"
            )
        if even and value % 2:
            raise ValueError(f"{name}={value!r} must be even for an H.264 video")


def _positive_int(value: object) -> bool:
    """A positive ``int`` (NumPy integers too; ``bool`` is not a size)."""
    integral = isinstance(value, int | np.integer) and not isinstance(value, bool)
    return integral and value > 0  # type: ignore[operator]


def check_quality(quality: str) -> None:
    """Raise ``ValueError`` unless ``quality`` is one of :data:`QUALITIES`."""
    if quality not in QUALITIES:
        raise ValueError(f"quality={quality!r} is not a quality; valid: {', '.join(QUALITIES)}")


# ----- the renderer -----------------------------------------------------------------------


def _egl_context() -> type:
    from mujoco.egl import GLContext

    return GLContext


def _osmesa_context() -> type:
    from mujoco.osmesa import GLContext

    return GLContext


#: What a backend that cannot start raises (glfw reports through warnings).
_GL_ERRORS = (ImportError, OSError, RuntimeError, AttributeError, mujoco.FatalError, Warning)

#: Fallback backends, in order: name -> loader of its GLContext class.
BACKENDS: dict[str, Callable[[], type]] = {"egl": _egl_context, "osmesa": _osmesa_context}


def open_renderer(model: mujoco.MjModel, *, width: int, height: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``width x height``: the configured ``MUJOCO_GL`` backend, else EGL,
    else OSMesa.

    Raises
    ------
    RuntimeError
        No backend could create an OpenGL context; the message names ``MUJOCO_GL``, each
        backend tried and why it failed.
    """
    from mujoco.rendering.classic import gl_context

    configured = os.environ.get("MUJOCO_GL", "") or "(unset: glfw)"
    failures: list[str] = []
    current = getattr(gl_context, "GLContext", None)
    if current is not None:
        try:
            return mujoco.Renderer(model, height, width)
        except _GL_ERRORS as err:  # this backend cannot start: try the next one
            failures.append(f"MUJOCO_GL={configured}: {type(err).__name__}: {err}")
    for name, load in BACKENDS.items():
        try:
            cls = load()
        except _GL_ERRORS as err:
            failures.append(f"{name}: {type(err).__name__}: {err}")
            continue
        if cls is current:
            continue
        with _BACKEND_LOCK:
            saved = getattr(gl_context, "GLContext", None)
            gl_context.GLContext = cls
            try:
                return mujoco.Renderer(model, height, width)
            except _GL_ERRORS as err:
                failures.append(f"{name}: {type(err).__name__}: {err}")
            finally:
                gl_context.GLContext = saved
    raise RuntimeError(
        "could not create an offscreen OpenGL context for rendering; tried "
        + "; ".join(failures)
        + ". Set the environment variable MUJOCO_GL=egl (or osmesa) before importing mujoco, "
        "and install Mesa's EGL (libegl1) or OSMesa (libosmesa6)"
    )


def set_quality(renderer: mujoco.Renderer, quality: str) -> None:
    """``"fast"``: shadows and reflections off; ``"high"``: on (call after ``update_scene``)."""
    on = quality == "high"
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = on
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = on


# ----- frames -----------------------------------------------------------------------------


def frame_times(*, time: NDArray, fps: float) -> NDArray[np.float64]:
    """``t_0 + k / fps`` for ``k = 0 ... floor(duration * fps)`` (``duration = t_end - t_0``)."""
    t0, t1 = float(time[0]), float(time[-1])
    count = math.floor((t1 - t0) * fps + 1e-9) + 1
    return t0 + np.arange(count) / fps


def _interp_qpos(model: mujoco.MjModel, time: NDArray, qpos: NDArray, t: NDArray) -> NDArray:
    """``qpos`` at times ``t`` (len(t) x nq): linear for hinge/slide, nearest otherwise."""
    n = time.shape[0]
    if n == 1:
        return np.repeat(qpos[:1], t.shape[0], axis=0)
    right = np.clip(np.searchsorted(time, t), 1, n - 1)
    left = right - 1
    span = time[right] - time[left]
    w = np.clip(np.where(span > 0, (t - time[left]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    out = qpos[left] + w[:, None] * (qpos[right] - qpos[left])
    nearest = np.where(w <= 0.5, left, right)
    for j in range(model.njnt):
        if int(model.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            continue
        a = int(model.jnt_qposadr[j])
        width = 7 if int(model.jnt_type[j]) == mujoco.mjtJoint.mjJNT_FREE else 4
        out[:, a : a + width] = qpos[nearest, a : a + width]
    return out


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def draw_overlay(frame: NDArray[np.uint8], lines: list[str]) -> NDArray[np.uint8]:
    """Text lines in the top-left corner on a dark translucent box (PIL); returns a new frame."""
    from PIL import Image, ImageDraw

    height = frame.shape[0]
    size = max(10, height // 28)
    image = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    font = _font(size)
    pad, gap = size // 2, size // 4
    widths = [draw.textlength(line, font=font) for line in lines]
    box_h = pad * 2 + len(lines) * size + (len(lines) - 1) * gap
    draw.rectangle([0, 0, int(max(widths, default=0)) + 2 * pad, box_h], fill=(0, 0, 0, 140))
    for i, line in enumerate(lines):
        draw.text((pad, pad + i * (size + gap)), line, font=font, fill=(255, 255, 255, 255))
    return np.asarray(Image.alpha_composite(image, layer).convert("RGB"))


def _overlay_lines(result: Result, k: int, t: float) -> list[str]:
    lines = [f"t = {t:.2f} s"]
    angles = [
        (name, key) for name, key in (("roll", "phi"), ("pitch", "theta"), ("travel", "psi")) if key in result.signals
    ]
    if angles:
        lines.append(
            "  ".join(f"{name} {math.degrees(float(result.signals[key][k])):+.1f} deg" for name, key in angles)
        )
    return lines


# ----- the video --------------------------------------------------------------------------


def render_video(
    *,
    result: Result,
    path: str | Path,
    model: mujoco.MjModel | None = None,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str = "tracking",
    overlay: bool = True,
    quality: Quality = "fast",
) -> Path:
    """Render a run's recorded trajectory to a video file.

    Parameters
    ----------
    result
        The run; ``result.qpos`` is ``(n x model.nq)``, ``result.time`` increasing.
    path
        Output video (``.mp4``, ``.mkv`` or ``.mov``), written atomically.
    model
        The compiled rig (with scene) the run came from. Default: the nominal
        :func:`heli_mj.plant.model.build_model` (scene included), free or locked by ``qpos``'s width.
    fps
        Frames per second of the video (and of the sampling of the run).
        The video has ``floor(duration * fps) + 1`` frames.
    width, height
        Frame size in pixels: even, positive, at most the model's offscreen buffer
        (``model.vis.global_.offwidth`` x ``offheight``, 1920 x 1080 in the shipped scene).
    camera
        A named camera of the model: ``"tracking"`` (on the yoke, follows travel) or
        ``"overview"`` (fixed, in the scene).
    overlay
        Draw the time and the true roll, pitch and travel (deg) in the top-left corner.
    quality
        ``"fast"``: no shadows, no reflections (~40 ms to render a 640 x 480 frame on
        software GL); ``"high"``: both (~230 ms per frame).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        Unknown camera (the message lists the model's cameras), bad size, non-positive fps,
        unknown quality, a path with another suffix or in a missing / unwritable folder, or
        a ``qpos`` that does not fit the model. Raised before any rendering; no file is
        left behind on any failure.
    RuntimeError
        No OpenGL backend could be started (see :func:`open_renderer`).
    """
    target = Path(path)
    if target.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"path={str(target)!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
    check_writable(target)
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps={fps!r} must be a positive number of frames per second")
    check_quality(quality)
    model = model_for(result=result, model=model)
    check_camera(model, camera)
    check_size(model, width=width, height=height, even=True)
    time = np.asarray(result.time, dtype=np.float64)
    if time.shape[0] < 1:
        raise ValueError("result has no samples; nothing to render")
    if time.shape[0] > 1 and np.any(np.diff(time) <= 0):
        raise ValueError("result.time must be strictly increasing")

    import mediapy

    _use_bundled_ffmpeg(mediapy)
    times = frame_times(time=time, fps=float(fps))
    with (
        atomic_path(target, suffix=target.suffix) as tmp,
        mediapy.VideoWriter(tmp, shape=(height, width), fps=float(fps)) as writer,
    ):
        for frame in _frames(
            result=result,
            model=model,
            times=times,
            camera=camera,
            width=width,
            height=height,
            overlay=overlay,
            quality=quality,
        ):
            writer.add_image(frame)
        writer.close()
    return target


def _frames(
    *,
    result: Result,
    model: mujoco.MjModel,
    times: NDArray[np.float64],
    camera: str,
    width: int,
    height: int,
    overlay: bool,
    quality: str,
) -> Iterator[NDArray[np.uint8]]:
    """The rendered frames of ``result`` at ``times`` (qpos interpolated, ``mj_forward``, render)."""
    time = np.asarray(result.time, dtype=np.float64)
    qpos = _interp_qpos(model, time, np.asarray(result.qpos, dtype=np.float64), times)
    nearest = nearest_samples(time, times)
    data = mujoco.MjData(model)
    renderer = open_renderer(model, width=width, height=height)
    try:
        for k, t in enumerate(times):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            set_quality(renderer, quality)
            frame = renderer.render()
            if overlay:
                frame = draw_overlay(frame, _overlay_lines(result, int(nearest[k]), float(t)))
            yield frame
    finally:
        renderer.close()


def render_still(
    *,
    result: Result,
    path: str | Path,
    time_s: float,
    model: mujoco.MjModel | None = None,
    width: int = 640,
    height: int = 480,
    camera: str = "tracking",
    overlay: bool = True,
    quality: Quality = "high",
) -> Path:
    """One frame of a run's video at ``time_s`` (s), as a PNG (written atomically).

    The same rendering as :func:`render_video` (same camera, overlay and quality options).
    """
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise ValueError(f"path={str(target)!r} must end in .png")
    check_writable(target)
    check_quality(quality)
    model = model_for(result=result, model=model)
    check_camera(model, camera)
    check_size(model, width=width, height=height)
    t0, t1 = float(result.time[0]), float(result.time[-1])
    if not (t0 <= time_s <= t1):
        raise ValueError(f"time_s={time_s!r} is outside the run, [{t0:g}, {t1:g}] s")
    (frame,) = _frames(
        result=result,
        model=model,
        times=np.array([float(time_s)]),
        camera=camera,
        width=width,
        height=height,
        overlay=overlay,
        quality=quality,
    )
    import mediapy

    with atomic_path(target, suffix=".png") as tmp:
        mediapy.write_image(tmp, frame)
    return target


def _use_bundled_ffmpeg(mediapy: Any) -> None:
    """Point mediapy at imageio-ffmpeg's binary unless it already finds an ffmpeg."""
    if not mediapy.video_is_available():
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
