"""A video of a recorded run, rendered offscreen from its trajectory (never simulated again).

:func:`render_video` replays ``result.qpos``: output frame ``k`` shows the rig at
``t_k = t_0 + k / fps``, ``k = 0 ... floor(duration * fps)`` (so a run of ``duration``
seconds gives ``floor(duration * fps) + 1`` frames, the first at the first sample),
with ``qpos`` interpolated linearly between the two samples around ``t_k``
(hinge and slide joints; other joint types take the nearest sample), then
``mj_forward`` and a render. Each frame is rendered into one reused buffer
(``mujoco.Renderer.render(out=...)``) and streamed to mediapy's ``VideoWriter``
(``add_image``: ffmpeg from ``imageio-ffmpeg`` unless mediapy finds one; H.264 by libx264,
:data:`CRF` 20, preset ``veryfast``, one encoder thread: :data:`CODEC`,
:data:`ENCODER_ARGS`), so memory does not grow with the length of the run; the file is
written under a temporary name beside ``path`` and renamed on success.

Rendering is offscreen with ``mujoco.Renderer`` (:func:`open_renderer`). The OpenGL backend
is MuJoCo's ``MUJOCO_GL`` (importing this module changes no environment variable; the
``heli-mj`` command sets ``egl`` if unset), checked and probed by
:func:`heli_mj.media.gl.check_backend` before any work, falling back to EGL, then OSMesa,
if the configured backend cannot create a context.

Bounds (checked before any work, :func:`check_video`): ``fps`` in :data:`FPS_RANGE`,
width and height even and between :data:`MIN_SIZE` and the model's offscreen buffer
(1920 x 1080 in the shipped scene), at most :data:`MAX_FRAMES` frames and
:data:`MAX_PIXELS` pixels (frames x width x height: 20 min of 640 x 480 at 30 fps,
about 15 min of CPU at the figures below), so neither memory nor time runs away.

Cost per 640 x 480 frame at 30 fps on the 2-core test machine (Mesa's software GL through
EGL, no GPU), as :func:`profile_render` measures it, ms per frame, medians of runs
alternated back to back (load average 2.2-2.6: the machine was shared with other jobs):
a hand-written pipeline (MuJoCo's ``mjr_*`` calls and an ffmpeg pipe, same settings) and
this one (``mujoco.Renderer``, mediapy's ``VideoWriter``). Both write byte-identical files.

=================================  =========  =========  =========  =========
stage                              3 s hand   3 s lib    20 s hand  20 s lib
=================================  =========  =========  =========  =========
scene (mj_forward, update_scene)   0.16       0.15       0.17       0.23
render (mjr_render, finish)        19.3       ..         16.8       ..
read (readPixels, flip)            0.74       ..         0.63       ..
render + read (Renderer.render)    20.1       19.2       17.4       15.6
overlay                            0.78       0.71       0.77       0.69
encode (pipe write / add_image)    1.55       1.63       0.94       1.58
ffmpeg CPU (other process)         5.1        4.9        7.4        7.4
CPU, all processes                 25.4       24.6       26.3       26.1
wall                               25.3       24.4       19.8       18.6
=================================  =========  =========  =========  =========

("hand": the hand-written pipeline, "lib": this one; 6 runs each of the first 3 s of the
20-s ``pitch+15-roll20`` free-rig run, 2 of the whole run; a single run's figures vary by
10-20 % with the load, CPU per frame too.) ``mujoco.Renderer.render`` draws and reads in
one call (".."), so :func:`profile_render` reports them as one ``render`` stage.

``quality="fast"`` turns off shadows, reflections and multisample anti-aliasing (the
largest single saving: 4x MSAA doubles software rendering); ``quality="high"`` keeps all
three (and the model's ``offsamples``), 10-20x slower per frame. Opening a renderer
costs 0.2-0.4 s (MuJoCo uploading textures and fonts).
"""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
import threading
import time as _time
from collections.abc import Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import mujoco
import numpy as np
from numpy.typing import NDArray

from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_stop, check_writable
from heli_mj.media import gl
from heli_mj.media.gl import BACKENDS
from heli_mj.media.overlay import draw_overlay
from heli_mj.media.recording import model_for, nearest_samples
from heli_mj.plant import names
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import is_coupled

__all__ = [
    "BACKENDS",
    "CODEC",
    "CRF",
    "ENCODER_ARGS",
    "FPS_RANGE",
    "MAX_FRAMES",
    "MAX_PIXELS",
    "MIN_SIZE",
    "QUALITIES",
    "VIDEO_SUFFIXES",
    "Quality",
    "camera_names",
    "check_camera",
    "check_fps",
    "check_frame_budget",
    "check_quality",
    "check_size",
    "check_video",
    "draw_overlay",
    "frame_count",
    "frame_times",
    "open_renderer",
    "profile_render",
    "render_still",
    "render_video",
    "set_quality",
]

Quality = Literal["fast", "high"]
QUALITIES: tuple[str, ...] = get_args(Quality)
#: Containers that take H.264 from ffmpeg.
VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".mkv", ".mov")
#: Valid frames per second, inclusive (1/s).
FPS_RANGE: tuple[float, float] = (1.0, 240.0)
#: Smallest frame width and height, pixels.
MIN_SIZE = 16
#: Most frames in one video (20 min at 30 fps).
MAX_FRAMES = 36_000
#: Most pixels in one video, frames x width x height (MAX_FRAMES frames of 640 x 480).
MAX_PIXELS = MAX_FRAMES * 640 * 480
#: The video codec, as mediapy's ``VideoWriter`` names it (ffmpeg's ``-vcodec``): H.264, for
#: players everywhere (ffmpeg encodes it with libx264), 4:2:0 chroma (sizes are even).
CODEC = "h264"
#: libx264's constant rate factor (mediapy's ``crf``): 20, visually clean at this content.
CRF = 20
#: Further ffmpeg output options (mediapy's ``ffmpeg_args``): libx264's ``veryfast`` preset (half
#: the CPU of the default ``medium`` for a similar size at this content) and one encoder thread
#: (the software rasteriser uses the other cores).
ENCODER_ARGS: tuple[str, ...] = ("-preset", "veryfast", "-threads", "1")


# ----- validation -------------------------------------------------------------------------


def camera_names(model: mujoco.MjModel) -> list[str]:
    """Names of the model's cameras, in id order."""
    return [model.camera(i).name for i in range(model.ncam)]


def check_camera(model: mujoco.MjModel, camera: str) -> None:
    """Raise :class:`~heli_mj.errors.InputError` unless ``camera`` names one of the model's cameras."""
    valid = camera_names(model)
    if not isinstance(camera, str) or camera not in valid:
        raise InputError(f"camera={camera!r} is not a camera of the model; valid: {', '.join(valid) or '(none)'}")


def check_size(model: mujoco.MjModel, *, width: int, height: int, even: bool = False) -> None:
    """Raise :class:`~heli_mj.errors.InputError` unless ``width`` / ``height`` are ints (pixels) from
    :data:`MIN_SIZE` to the model's offscreen buffer.

    ``even``: also require even sizes (H.264 with 4:2:0 chroma needs them).
    """
    limits = {"width": int(model.vis.global_.offwidth), "height": int(model.vis.global_.offheight)}
    for name, value in (("width", width), ("height", height)):
        if not _positive_int(value) or value < MIN_SIZE:
            raise InputError(f"{name}={value!r} must be an int number of pixels from {MIN_SIZE} to {limits[name]}")
        if value > limits[name]:
            raise InputError(
                f"{name}={value!r} exceeds the model's offscreen buffer {name} {limits[name]} "
                f"(valid: {MIN_SIZE} to {limits[name]}; <visual><global off{name}=.../></visual>)"
            )
        if even and value % 2:
            raise InputError(f"{name}={value!r} must be even for an H.264 video")


def _positive_int(value: object) -> bool:
    """A positive ``int`` (NumPy integers too; ``bool`` is not a size)."""
    integral = isinstance(value, int | np.integer) and not isinstance(value, bool)
    return integral and value > 0  # type: ignore[operator]


def check_quality(quality: str) -> None:
    """Raise :class:`~heli_mj.errors.InputError` unless ``quality`` is one of :data:`QUALITIES`."""
    if quality not in QUALITIES:
        raise InputError(f"quality={quality!r} is not a quality; valid: {', '.join(QUALITIES)}")


def check_fps(fps: float) -> None:
    """Raise :class:`~heli_mj.errors.InputError` unless ``fps`` (1/s) is a number within :data:`FPS_RANGE`."""
    lo, hi = FPS_RANGE
    number = isinstance(fps, int | float | np.integer | np.floating) and not isinstance(fps, bool)
    if not number or not (math.isfinite(fps) and lo <= fps <= hi):
        raise InputError(f"fps={fps!r} must be a number of frames per second from {lo:g} to {hi:g}")


def frame_count(*, duration_s: float, fps: float) -> int:
    """Frames of a video of a ``duration_s`` run at ``fps``: ``floor(duration_s * fps) + 1`` (no allocation)."""
    return math.floor(duration_s * fps + 1e-9) + 1


def check_frame_budget(*, duration_s: float, fps: float, width: int, height: int) -> int:
    """Raise :class:`~heli_mj.errors.InputError` if the video would exceed :data:`MAX_FRAMES` frames or
    :data:`MAX_PIXELS` pixels; return its frame count.

    Parameters
    ----------
    duration_s
        Length of the run, s (non-negative).
    fps
        Frames per second, 1/s (checked by :func:`check_fps` first).
    width, height
        Frame size, pixels.
    """
    frames = frame_count(duration_s=duration_s, fps=fps)
    pixels = frames * int(width) * int(height)
    if frames <= MAX_FRAMES and pixels <= MAX_PIXELS:
        return frames
    most = min(MAX_FRAMES, MAX_PIXELS // (int(width) * int(height)))
    fit = (most - 1) / duration_s if duration_s > 0 else math.inf
    raise InputError(
        f"fps={fps:g} over {duration_s:g} s at {width} x {height} makes {frames} frames ({pixels:.3g} pixels); "
        f"a video may have at most {MAX_FRAMES} frames and {MAX_PIXELS:.3g} pixels (frames x width x height), "
        f"so at this size at most {most} frames: use fps <= {math.floor(fit * 1000) / 1000:g}, a smaller "
        "size or a shorter run"
    )


def check_video(
    *,
    model: mujoco.MjModel,
    fps: float,
    width: int,
    height: int,
    camera: str = "tracking",
    quality: str = "fast",
    duration_s: float | None = None,
) -> int | None:
    """Every check of :func:`render_video`'s options, without rendering anything.

    Parameters
    ----------
    model
        The scene model (cameras, offscreen buffer size).
    fps
        Frames per second, 1/s, within :data:`FPS_RANGE`.
    width, height
        Frame size, pixels: even, :data:`MIN_SIZE` to the offscreen buffer.
    camera
        A camera of ``model``.
    quality
        One of :data:`QUALITIES`.
    duration_s
        Length of the run, s, when known: the frame budget (:func:`check_frame_budget`) is
        checked too. A non-finite or negative value is left to the duration's own check.

    Returns
    -------
    int or None
        The video's frame count (``None`` without ``duration_s``).

    Raises
    ------
    heli_mj.errors.InputError
        The first bad value, named, with its valid range.
    """
    check_fps(fps)
    check_quality(quality)
    check_camera(model, camera)
    check_size(model, width=width, height=height, even=True)
    if duration_s is None or not (math.isfinite(duration_s) and duration_s >= 0):
        return None
    return check_frame_budget(duration_s=float(duration_s), fps=float(fps), width=width, height=height)


# ----- the renderer -----------------------------------------------------------------------

#: Held while a renderer is made: the model's ``offsamples`` and MuJoCo's context class are
#: changed for the constructor and restored before anyone else reads them.
_RENDER_LOCK = threading.Lock()


def open_renderer(model: mujoco.MjModel, *, width: int, height: int, quality: str = "high") -> mujoco.Renderer:
    """A ``mujoco.Renderer`` of ``width x height`` on the probed backend, set up for ``quality``.

    The OpenGL context is of :func:`heli_mj.media.gl.context_class` (the configured
    ``MUJOCO_GL`` backend, else the fallback that started; MuJoCo's own choice is swapped in
    for the constructor only). ``quality="fast"``: the context is built without
    multisampling (``model.vis.quality.offsamples = 0`` while ``mujoco.Renderer`` creates its
    ``MjrContext``, restored at once), and shadows and reflections are off
    (:func:`set_quality`); ``"high"``: the model's ``offsamples``, shadows and reflections.

    Parameters
    ----------
    model
        The scene model.
    width, height
        Frame size, pixels (at most the model's offscreen buffer).
    quality
        One of :data:`QUALITIES`.

    Raises
    ------
    heli_mj.errors.InputError
        No backend could create an OpenGL context (:func:`heli_mj.media.gl.check_backend`:
        the message names ``MUJOCO_GL``, each backend tried and why it failed).
    """
    from mujoco.rendering.classic import gl_context

    cls = gl.context_class()
    with _RENDER_LOCK:
        samples, configured = int(model.vis.quality.offsamples), gl_context.GLContext
        if quality == "fast":
            model.vis.quality.offsamples = 0
        gl_context.GLContext = cls
        try:
            renderer = mujoco.Renderer(
                model, height=int(height), width=int(width), font_scale=mujoco.mjtFontScale.mjFONTSCALE_100
            )
        finally:
            gl_context.GLContext = configured
            model.vis.quality.offsamples = samples
    set_quality(renderer, quality)
    return renderer


def set_quality(renderer: mujoco.Renderer, quality: str) -> None:
    """``"fast"``: shadows and reflections off; ``"high"``: on (``renderer.scene``'s flags, which
    ``update_scene`` keeps)."""
    on = quality == "high"
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = on
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = on


# ----- frames -----------------------------------------------------------------------------


def frame_times(*, time: NDArray, fps: float) -> NDArray[np.float64]:
    """``t_0 + k / fps`` for ``k = 0 ... floor(duration * fps)`` (``duration = t_end - t_0``), s."""
    t0, t1 = float(time[0]), float(time[-1])
    return t0 + np.arange(frame_count(duration_s=t1 - t0, fps=fps)) / fps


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


def _overlay_lines(result: Result, k: int, t: float) -> list[str]:
    lines = [f"t = {t:.2f} s"]
    angles = [(name, key) for name, key in names.AXIS_ANGLE.items() if key in result.signals]
    if angles:
        lines.append(
            "  ".join(f"{name} {math.degrees(float(result.signals[key][k])):+.1f} deg" for name, key in angles)
        )
    info = result.info
    if "psi_ref" in result.signals and info is not None and is_coupled(info.controller):
        # A coupled design follows a travel reference: show it beside the angles.
        lines.append(f"travel reference {math.degrees(float(result.signals['psi_ref'][k])):+.1f} deg")
    # The health monitor's latest alarm raised by now (heli_mj.sim.faults).
    raised = [a for a in getattr(result, "alarms", ()) if a.time_s <= t]
    if raised:
        a = raised[-1]
        lines.append(f"ALARM {a.kind} {a.axis} at {a.time_s:.2f} s")
    return lines


#: The stages :func:`_frames` times (seconds summed over frames). ``render`` is
#: ``mujoco.Renderer.render``: ``mjr_render``, ``mjr_readPixels`` and the vertical flip, which
#: the library does in one call.
_STAGES = ("scene", "render", "overlay")


@dataclass(frozen=True)
class _View:
    """How a frame is drawn: :func:`render_video`'s ``camera``, ``width``, ``height``, ``overlay``
    and ``quality`` (checked before one is made)."""

    camera: str
    width: int
    height: int
    overlay: bool
    quality: str


def _frames(
    *,
    result: Result,
    model: mujoco.MjModel,
    times: NDArray[np.float64],
    view: _View,
    timings: dict[str, float] | None = None,
) -> Generator[NDArray[np.uint8], None, None]:
    """The rendered frames of ``result`` at ``times`` as ``view`` draws them (qpos interpolated,
    ``mj_forward``, render).

    Each frame is one reused ``(height, width, 3)`` buffer (``render(out=...)``): use it
    before asking for the next. ``timings``: seconds spent per stage (:data:`_STAGES`, plus
    ``"open"``) are added to it.
    """
    clock = _time.perf_counter
    time = np.asarray(result.time, dtype=np.float64)
    qpos = _interp_qpos(model, time, np.asarray(result.qpos, dtype=np.float64), times)
    nearest = nearest_samples(time, times)
    data = mujoco.MjData(model)
    frame = np.empty((int(view.height), int(view.width), 3), dtype=np.uint8)
    start = clock()
    renderer = open_renderer(model, width=view.width, height=view.height, quality=view.quality)
    spent = dict.fromkeys(_STAGES, 0.0)
    spent["open"] = clock() - start
    try:
        for k in range(times.shape[0]):
            check_stop()  # a safe point between frames
            c0 = clock()
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=view.camera)
            c1 = clock()
            renderer.render(out=frame)
            c2 = clock()
            if view.overlay:
                draw_overlay(frame, _overlay_lines(result, int(nearest[k]), float(times[k])))
            c3 = clock()
            spent["scene"] += c1 - c0
            spent["render"] += c2 - c1
            spent["overlay"] += c3 - c2
            yield frame
    finally:
        renderer.close()
        if timings is not None:
            for key, value in spent.items():
                timings[key] = timings.get(key, 0.0) + value


def _use_bundled_ffmpeg(mediapy: Any) -> None:
    """Point mediapy at imageio-ffmpeg's binary unless it already finds an ffmpeg."""
    if not mediapy.video_is_available():
        import imageio_ffmpeg

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())


@contextlib.contextmanager
def _video_writer(path: Path, *, width: int, height: int, fps: float) -> Iterator[Any]:
    """mediapy's ``VideoWriter`` of ``path`` (:data:`CODEC`, :data:`CRF`, :data:`ENCODER_ARGS`,
    4:2:0 chroma), opened, closed on leaving, with its ffmpeg always reaped.

    mediapy 1.2.7's ``close`` raises ffmpeg's error (``RuntimeError``, its message included)
    before it releases the process, leaving ffmpeg's stderr pipe open (a ``ResourceWarning``
    later); on that path the process is ended and its pipes closed here.
    """
    import mediapy

    _use_bundled_ffmpeg(mediapy)
    writer = mediapy.VideoWriter(
        path,
        shape=(int(height), int(width)),
        fps=float(fps),
        codec=CODEC,
        crf=CRF,
        ffmpeg_args=list(ENCODER_ARGS),
        encoded_format="yuv420p",
    )
    try:
        with writer:
            yield writer
    finally:
        process = getattr(writer, "_popen", None)  # None once mediapy has released ffmpeg
        if process is not None:
            if process.poll() is None:
                process.kill()
            with contextlib.suppress(BrokenPipeError):
                process.__exit__(None, None, None)


# ----- the video --------------------------------------------------------------------------


def _check_run(result: Result) -> NDArray[np.float64]:
    time = np.asarray(result.time, dtype=np.float64)
    if time.shape[0] < 1:
        raise InputError("result has no samples; nothing to render")
    if time.shape[0] > 1 and np.any(np.diff(time) <= 0):
        raise InputError("result.time must be strictly increasing")
    return time


def _prepare(
    *, result: Result, model: mujoco.MjModel | None, fps: float, view: _View, duration_s: float | None
) -> tuple[mujoco.MjModel, NDArray[np.float64]]:
    """The scene model and the frame times of the first ``duration_s`` seconds of ``result``
    (default: all of it), every option checked (:func:`check_video`) and the backend probed."""
    model = model_for(result=result, model=model)
    time = _check_run(result)
    span = float(time[-1] - time[0]) if duration_s is None else min(float(duration_s), float(time[-1] - time[0]))
    v = view
    check_video(
        model=model, fps=fps, width=v.width, height=v.height, camera=v.camera, quality=v.quality, duration_s=span
    )
    gl.check_backend()
    return model, frame_times(time=time, fps=float(fps))[: frame_count(duration_s=span, fps=float(fps))]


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
        Frames per second of the video (and of the sampling of the run), 1/s, within
        :data:`FPS_RANGE`. The video has ``floor(duration * fps) + 1`` frames, at most
        :data:`MAX_FRAMES` and :data:`MAX_PIXELS` pixels in all.
    width, height
        Frame size in pixels: even, from :data:`MIN_SIZE` to the model's offscreen buffer
        (``model.vis.global_.offwidth`` x ``offheight``, 1920 x 1080 in the shipped scene).
    camera
        A named camera of the model: ``"tracking"`` (on the yoke, follows travel) or
        ``"overview"`` (fixed, in the scene).
    overlay
        Draw the time and the true roll, pitch and travel (deg) in the top-left corner (and the
        travel reference, deg, for a coupled ``travel-*`` design).
    quality
        ``"fast"``: no shadows, reflections or multisampling (~10 ms to render a 640 x 480
        frame on idle software GL); ``"high"``: all three (10-20x slower).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    heli_mj.errors.InputError
        Unknown camera (the message lists the model's cameras), bad size, fps out of range,
        too many frames or pixels, unknown quality, a path with another suffix or in a
        missing / unwritable folder, a ``qpos`` that does not fit the model, or no OpenGL
        backend that can start (:func:`heli_mj.media.gl.check_backend`). Raised before any
        rendering; no file is left behind on any failure.
    RuntimeError
        ffmpeg failed (its message included).
    """
    target = Path(path)
    if target.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"path={str(target)!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
    check_writable(target)
    check_fps(fps)
    check_quality(quality)
    view = _View(camera=camera, width=width, height=height, overlay=overlay, quality=quality)
    model, times = _prepare(result=result, model=model, fps=fps, view=view, duration_s=None)
    with atomic_path(target, suffix=target.suffix) as tmp:
        _encode(result=result, model=model, times=times, path=tmp, fps=float(fps), view=view)
    return target


def _encode(
    *,
    result: Result,
    model: mujoco.MjModel,
    times: NDArray[np.float64],
    path: Path,
    fps: float,
    view: _View,
    timings: dict[str, float] | None = None,
) -> None:
    """Render ``result`` at ``times`` as ``view`` draws it and stream the frames to mediapy's
    ``VideoWriter`` writing ``path``.

    ``timings`` (seconds summed over frames): the :func:`_frames` stages, ``"encode"`` (time
    in ``add_image``: the frame's bytes copied and written into ffmpeg's pipe) and ``"finish"``
    (ffmpeg finishing after the last frame).
    """
    clock = _time.perf_counter
    encode = 0.0
    frames = _frames(result=result, model=model, times=times, view=view, timings=timings)
    with contextlib.closing(frames), _video_writer(path, width=view.width, height=view.height, fps=fps) as writer:
        for frame in frames:
            c = clock()
            writer.add_image(frame)
            encode += clock() - c
        c = clock()
        writer.close()
        finish = clock() - c
    if timings is not None:
        timings["finish"] = timings.get("finish", 0.0) + finish
        timings["encode"] = timings.get("encode", 0.0) + encode


def profile_render(
    *,
    result: Result,
    model: mujoco.MjModel | None = None,
    duration_s: float | None = None,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str = "tracking",
    overlay: bool = True,
    quality: Quality = "fast",
) -> dict[str, float]:
    """Where :func:`render_video`'s time goes: the same pipeline, timed per stage.

    Renders the first ``duration_s`` seconds of ``result`` (default: all of it) exactly as
    :func:`render_video` does, encoding into a temporary file that is then deleted.

    Returns
    -------
    dict
        ``frames`` (count), ``width``, ``height``, ``fps``; per frame, ms: ``scene_ms``
        (qpos, ``mj_forward``, ``Renderer.update_scene``), ``render_ms``
        (``Renderer.render``: ``mjr_render``, ``mjr_readPixels`` and the flip, one library
        call, so there is no separate ``read_ms``), ``overlay_ms``, ``encode_ms``
        (``VideoWriter.add_image``: the frame's bytes copied and written into ffmpeg's pipe,
        blocking while the pipe is full), ``ffmpeg_cpu_ms`` (the encoder process's CPU time,
        spent in parallel), ``cpu_ms`` (CPU time of this process, the software rasteriser's
        threads included, plus ffmpeg's: what a frame costs a machine whose cores are busy),
        ``wall_ms`` (end to end, renderer opening and ffmpeg's finish included); once, ms:
        ``open_ms`` (renderer), ``finish_ms`` (ffmpeg after the last frame); ``total_s``
        (wall, s) and ``bytes`` (file size).
    """
    import resource  # POSIX: the encoder's CPU time

    view = _View(camera=camera, width=width, height=height, overlay=overlay, quality=quality)
    model, times = _prepare(result=result, model=model, fps=fps, view=view, duration_s=duration_s)
    timings: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="heli-mj-profile-") as folder:
        path = Path(folder) / "profile.mp4"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        own = _time.process_time()
        start = _time.perf_counter()
        _encode(result=result, model=model, times=times, path=path, fps=float(fps), view=view, timings=timings)
        total = _time.perf_counter() - start
        own = _time.process_time() - own
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        size = os.path.getsize(path)
    n = times.shape[0]
    child_cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    out: dict[str, float] = {"frames": n, "width": width, "height": height, "fps": float(fps)}
    for stage in (*_STAGES, "encode"):
        out[f"{stage}_ms"] = 1e3 * timings.get(stage, 0.0) / n
    out["ffmpeg_cpu_ms"] = 1e3 * child_cpu / n
    out["cpu_ms"] = 1e3 * (own + child_cpu) / n
    out["wall_ms"] = 1e3 * total / n
    out["open_ms"] = 1e3 * timings.get("open", 0.0)
    out["finish_ms"] = 1e3 * timings.get("finish", 0.0)
    out["total_s"] = total
    out["bytes"] = size
    return out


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
        raise InputError(f"path={str(target)!r} must end in .png")
    check_writable(target)
    check_quality(quality)
    model = model_for(result=result, model=model)
    check_camera(model, camera)
    check_size(model, width=width, height=height)
    t0, t1 = float(result.time[0]), float(result.time[-1])
    if not (t0 <= time_s <= t1):
        raise InputError(f"time_s={time_s!r} is outside the run, [{t0:g}, {t1:g}] s")
    gl.check_backend()
    view = _View(camera=camera, width=width, height=height, overlay=overlay, quality=quality)
    frames = _frames(result=result, model=model, times=np.array([float(time_s)]), view=view)
    frame = next(frames).copy()
    frames.close()
    import mediapy

    with atomic_path(target, suffix=".png") as tmp:
        mediapy.write_image(tmp, frame)
    return target
