"""A still picture of the rig at a chosen attitude (the model README's picture).

:func:`render_picture` builds the rig (with the scene), sets the joints to the given
travel, pitch and roll (no dynamics: ``mj_forward`` only), renders one frame offscreen
with shadows and reflections (``quality="high"`` of :mod:`heli_mj.media.video`) and writes a
PNG atomically. The model README's ``models/quanser_3dof/quanser_3dof.png`` is::

    render_picture(path="models/quanser_3dof/quanser_3dof.png")
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_writable
from heli_mj.media import gl
from heli_mj.media.video import (
    Quality,
    check_camera,
    check_quality,
    check_size,
    open_renderer,
)
from heli_mj.plant import names
from heli_mj.plant.model import Travel, build_model, indices
from heli_mj.plant.params import Params

__all__ = ["render_picture"]


def render_picture(
    *,
    path: str | Path,
    params: Params | None = None,
    camera: str = "overview",
    width: int = 960,
    height: int = 540,
    pitch_deg: float = 10.0,
    roll_deg: float = 15.0,
    travel_deg: float = 0.0,
    travel: Travel = "free",
    quality: Quality = "high",
) -> Path:
    """Render the rig at a fixed attitude to a PNG.

    Parameters
    ----------
    path
        Output ``.png``, written atomically.
    params
        Physical parameters (geometry follows them); default the nominal preset.
    camera
        A named camera of the model: ``"overview"`` (fixed, in the scene) or
        ``"tracking"`` (on the yoke).
    width, height
        Image size in pixels, positive and at most the offscreen buffer (1920 x 1080).
    pitch_deg, roll_deg, travel_deg
        Attitude shown, degrees (pitch: heli end up positive; roll: positive raises
        ``rotor_front``; travel: counter-clockwise from above). Pitch and roll must lie
        within the hardware stops. ``travel_deg`` is ignored by the locked rig.
    travel
        ``"free"`` or ``"locked"`` rig.
    quality
        ``"high"`` (shadows, reflections) or ``"fast"``.

    Returns
    -------
    pathlib.Path
        ``path``, the PNG written.

    Raises
    ------
    heli_mj.errors.InputError
        Unknown camera (lists the model's cameras), bad size, an angle outside its joint's
        range, a path that is not ``.png`` or is in a missing / unwritable folder, or no
        OpenGL backend that can start (:func:`heli_mj.media.gl.check_backend`); all before
        any rendering.
    """
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise InputError(f"path={str(target)!r} must end in .png")
    check_writable(target)
    check_quality(quality)
    model = build_model(params=params, travel=travel, scene=True)
    check_camera(model, camera)
    check_size(model, width=width, height=height)
    gl.check_backend()
    idx = indices(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    angles = {
        names.JOINT_PITCH: pitch_deg,
        names.JOINT_ROLL: roll_deg,
        names.JOINT_TRAVEL: travel_deg,
    }
    for joint, deg in angles.items():
        if joint not in idx.qpos:
            continue
        if isinstance(deg, bool) or not isinstance(deg, int | float) or not math.isfinite(deg):
            raise InputError(f"{joint}_deg={deg!r} must be a finite number of degrees")
        jnt = model.joint(joint)
        if jnt.limited[0]:
            lo, hi = np.rad2deg(jnt.range)
            if not lo <= deg <= hi:
                raise InputError(f"{joint}_deg={deg!r} is outside the {joint} stops [{lo:.1f}, {hi:.1f}] deg")
        data.qpos[idx.qpos[joint]] = math.radians(deg)
    mujoco.mj_forward(model, data)

    import mediapy

    with open_renderer(model, width=width, height=height, quality=quality) as renderer:
        renderer.update_scene(data, camera=camera)
        image = renderer.render().copy()
    with atomic_path(target, suffix=".png") as tmp:
        mediapy.write_image(tmp, image)
    return target
