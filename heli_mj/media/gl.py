"""Which OpenGL backend renders offscreen (MuJoCo's ``MUJOCO_GL``), settled before any work.

MuJoCo reads the environment variable ``MUJOCO_GL`` once, when ``mujoco`` is first
imported: ``egl`` (headless GPU or Mesa's software EGL), ``osmesa`` (Mesa's software
OSMesa), ``glfw`` / ``glx`` / unset (a window system: needs a display), ``disable``
(no rendering). Three faults of that variable used to surface late or fatally; this
module turns each into a decision made before any simulation:

=============================  =================================================================
``MUJOCO_GL``                  what happens
=============================  =================================================================
unknown (``bogus``)            ``import mujoco`` itself would raise, breaking every command.
                               :func:`prepare_environment` (run first by the CLI's ``main``, before
                               anything imports ``mujoco``) replaces it with ``disable``, so
                               commands that do not render work; :func:`check_backend` then
                               refuses rendering with an :class:`~heli_mj.errors.InputError`
                               naming the value (the CLI: exit 2, one line).
``osmesa``, no OSMesa library  :func:`prepare_environment` switches to ``egl`` when Mesa's
                               EGL library loads (the documented fallback; :func:`fallback_note`
                               says so), else leaves it and :func:`check_backend` refuses.
``glfw`` (or unset after       creating a context without a display aborts the process (exit
``mujoco`` was imported)       134, in C). :func:`check_backend` refuses when neither
                               ``DISPLAY`` nor ``WAYLAND_DISPLAY`` is set, naming ``MUJOCO_GL``
                               and the offscreen values, and never tries glfw then.
``disable`` / ``off`` ...      MuJoCo chooses no context; rendering takes the fallbacks (EGL,
                               then OSMesa), as before.
=============================  =================================================================

:func:`check_backend` ends with a probe: it creates (and frees) a 16 x 16 OpenGL context
of the configured backend, else of the fallbacks (:data:`BACKENDS`: EGL, then OSMesa),
and remembers the class that worked for :func:`context_class` (about 30 ms once per
process with Mesa's software EGL). A backend whose library is loaded but cannot start
(no EGL device, a driver fault) is therefore found before the simulation too.

Only :func:`prepare_environment` changes the environment, and only for a value that
cannot work (an unknown name, or ``osmesa`` without its library); a valid value is left
as it is.
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import warnings
from collections.abc import Callable
from typing import Any

from heli_mj.errors import InputError

__all__ = [
    "BACKENDS",
    "OFFSCREEN",
    "check_backend",
    "context_class",
    "fallback_note",
    "has_display",
    "library_loads",
    "prepare_environment",
]

#: The values of ``MUJOCO_GL`` that render without a display (what messages offer).
OFFSCREEN: tuple[str, ...] = ("egl", "osmesa")
#: What MuJoCo (``mujoco/rendering/classic/gl_context.py``) accepts on Linux, lower-cased.
_DISABLED = ("disable", "disabled", "off", "false", "0")
_WINDOWED = ("", "enable", "enabled", "on", "true", "1", "glfw", "glx")
_ACCEPTED = _DISABLED + _WINDOWED + OFFSCREEN
#: Window-system context classes (need a display).
_NEEDS_DISPLAY = ("glfw",)

_STATE: dict[str, Any] = {"rejected": None, "note": None, "class": None}
_LOCK = threading.Lock()


def _accepted() -> tuple[str, ...]:
    if sys.platform == "win32":
        return (*_DISABLED, *_WINDOWED, "wgl")
    if sys.platform == "darwin":
        return (*_DISABLED, *_WINDOWED, "cgl")
    return _ACCEPTED


def library_loads(name: str) -> bool:
    """Whether the shared library ``lib<name>.so`` (or ``.so.9`` ... ``.so.0``) can be loaded.

    The same names PyOpenGL tries (``OpenGL.platform.ctypesloader``), so ``True`` means
    PyOpenGL's ``name`` platform finds its library.
    """
    if not sys.platform.startswith("linux"):
        return True  # nothing to probe cheaply; the context probe decides
    base = f"lib{name}.so"
    for filename in (base, *(f"{base}.{i}" for i in range(9, -1, -1))):
        try:
            ctypes.CDLL(filename, mode=ctypes.RTLD_GLOBAL)
        except OSError:
            continue
        return True
    return False


def has_display() -> bool:
    """Whether a window system is reachable: ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def prepare_environment() -> None:
    """Make ``MUJOCO_GL`` importable before ``mujoco`` reads it (run by ``import heli_mj``).

    Does nothing once ``mujoco`` is imported (it has read the variable) or when
    ``MUJOCO_GL`` is unset. An unknown value (``import mujoco`` would raise) is replaced
    with ``disable`` and kept for :func:`check_backend`'s message. ``osmesa`` without the
    OSMesa library becomes ``egl`` when EGL's library loads and ``PYOPENGL_PLATFORM`` is
    unset or ``osmesa`` (it is set to ``egl`` too); :func:`fallback_note` then says so.
    """
    if "mujoco" in sys.modules:
        return
    raw = os.environ.get("MUJOCO_GL")
    if raw is None:
        return
    value = raw.lower().strip()
    if value not in _accepted():
        _STATE["rejected"] = raw
        os.environ["MUJOCO_GL"] = "disable"
        return
    platform = os.environ.get("PYOPENGL_PLATFORM", "").lower().strip()
    if value == "osmesa" and platform in ("", "osmesa") and not library_loads("OSMesa") and library_loads("EGL"):
        os.environ["MUJOCO_GL"] = "egl"
        if platform:
            os.environ["PYOPENGL_PLATFORM"] = "egl"
        _STATE["note"] = "MUJOCO_GL='osmesa' but the OSMesa library (libOSMesa) is not installed: rendering with EGL"


def fallback_note() -> str | None:
    """A one-line note when :func:`prepare_environment` switched backend, else ``None``."""
    return _STATE["note"]


def _egl_context() -> type:
    from mujoco.egl import GLContext

    return GLContext


def _osmesa_context() -> type:
    from mujoco.osmesa import GLContext

    return GLContext


#: Fallback backends, in order: name -> loader of its ``GLContext`` class.
BACKENDS: dict[str, Callable[[], type]] = {"egl": _egl_context, "osmesa": _osmesa_context}


def _backend_name(cls: type) -> str:
    """``"egl"``, ``"osmesa"``, ``"glfw"``... from the module of a MuJoCo ``GLContext`` class."""
    module = getattr(cls, "__module__", "") or ""
    return module.rsplit(".", 1)[-1] if module.startswith("mujoco.") else module


def _configured() -> tuple[str, Any]:
    """``MUJOCO_GL`` as MuJoCo read it at import, and the ``GLContext`` class it chose (or ``None``)."""
    import mujoco  # noqa: F401  (reads MUJOCO_GL)
    from mujoco.rendering.classic import gl_context

    read = getattr(gl_context, "_MUJOCO_GL", None)
    if read is None:
        read = os.environ.get("MUJOCO_GL", "").lower().strip()
    return str(read), getattr(gl_context, "GLContext", None)


def _probe(cls: type) -> None:
    """Create and free a 16 x 16 context of ``cls`` (warnings, e.g. glfw's errors, raise)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        context = cls(16, 16)
        try:
            context.make_current()
        finally:
            context.free()


def _ignore(info: Any) -> None:
    """An ``unraisablehook`` that drops the report (a stop signal is a flag, never an exception here)."""


def check_backend() -> type:
    """Raise :class:`~heli_mj.errors.InputError` unless an offscreen OpenGL context can start here.

    Checks, in order: an unknown ``MUJOCO_GL`` (kept by :func:`prepare_environment`); a
    window-system backend (glfw) without ``DISPLAY`` / ``WAYLAND_DISPLAY`` (never tried: it
    would abort the process); then the probe of the configured backend (none when
    ``MUJOCO_GL`` is ``disable``, ``off``, ...), else of each of :data:`BACKENDS`. Every
    message is one line naming ``MUJOCO_GL``'s value and the valid ones (``egl``, ``osmesa``).

    Returns
    -------
    type
        The ``GLContext`` class that started (cached: later calls return it at once).
    """

    valid = " or ".join(f"MUJOCO_GL={v}" for v in OFFSCREEN)
    rejected = _STATE["rejected"]
    if rejected is not None:
        raise InputError(
            f"MUJOCO_GL={rejected!r} is not an OpenGL backend; to render offscreen set {valid} (glfw needs a display)"
        )
    read, current = _configured()
    with _LOCK:
        if _STATE["class"] is not None:
            return _STATE["class"]
        name = _backend_name(current) if current is not None else ""
        if name in _NEEDS_DISPLAY and not has_display():
            shown = repr(read) if read else "unset (mujoco was imported before it was set), which"
            raise InputError(
                f"MUJOCO_GL={shown} selects {name}, which needs a display, and neither DISPLAY nor "
                f"WAYLAND_DISPLAY is set; to render offscreen set {valid}"
            )
        failures: list[str] = []
        candidates: list[tuple[str, Callable[[], type]]] = list(BACKENDS.items())
        if current is not None:  # else MUJOCO_GL turned MuJoCo's own choice off: the fallbacks only
            candidates.insert(0, (f"MUJOCO_GL={read!r}", lambda: current))
        tried: set[type] = set()
        hook = sys.unraisablehook
        sys.unraisablehook = _ignore  # a half-made context's __del__ (OSMesa's) complains otherwise
        try:
            for label, load in candidates:
                try:
                    cls = load()
                    if cls in tried:
                        continue
                    tried.add(cls)
                    if _backend_name(cls) in _NEEDS_DISPLAY and not has_display():
                        continue
                    _probe(cls)
                except Exception as err:  # noqa: BLE001  (any failure to start: this backend cannot render here)
                    failures.append(f"{label}: {type(err).__name__}: {' '.join(str(err).split())}")
                    continue
                _STATE["class"] = cls
                return cls
        finally:
            sys.unraisablehook = hook
    raise InputError(
        "could not create an offscreen OpenGL context; tried " + "; ".join(failures) + f". Set {valid} before "
        "mujoco is imported, with Mesa's EGL (libegl1) or OSMesa (libosmesa6) installed"
    )


def context_class() -> type:
    """The ``GLContext`` class to render with (:func:`check_backend`'s, probed once per process)."""
    cls = _STATE["class"]
    return cls if cls is not None else check_backend()
