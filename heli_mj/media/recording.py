"""A rerun recording (``.rrd``) of one run: the 3-D rig, the signals, the run's text, a layout.

:func:`record` turns a :class:`~heli_mj.sim.result.Result` into a rerun recording on the
``sim_time`` timeline (a duration timeline, seconds of simulation time). Every time
series is sent in bulk with ``rr.send_columns`` (one call per entity), never sample
by sample. :func:`read_recording` reads an ``.rrd`` back (tests, notebooks).

Entities
--------

======================================  =====  ==============================================
entity path                             unit   source
======================================  =====  ==============================================
``rig``                                 m      static: view coordinates (right-handed, z up)
``rig/<body>/.../<body>``               m      ``Transform3D`` of each body relative to its
                                               parent body (MuJoCo's kinematic tree, world
                                               omitted: ``rig/pedestal/yoke/boom/heli``);
                                               static for bodies without joints, per frame
                                               (decimated to ``rate_3d_hz``) for bodies with
                                               joints, from ``qpos`` by ``mj_kinematics``
``rig/<body path>/<geom>``              m      static shapes of the visual geoms (group 2:
                                               boxes, capsules, cylinders, spheres,
                                               ellipsoids; planes skipped) at their pose in
                                               their body, coloured by material or rgba;
                                               an unnamed geom is ``<type><k>`` (``box0``)
``rig/<body path>/thrust_<rotor>``      m      ``Arrows3D`` from the rotor site along its z
                                               axis, ``thrust_scale`` m per N (per frame)
``signals/roll/measured``               deg    ``phi_meas``
``signals/roll/reference``              deg    ``phi_ref``
``signals/roll/estimate``               deg    ``est_phi``
``signals/pitch/measured``              deg    ``theta_meas``
``signals/pitch/reference``             deg    ``theta_ref``
``signals/pitch/estimate``              deg    ``est_theta``
``signals/travel/measured``             deg    ``psi_meas``
``signals/travel/reference``            deg    ``psi_ref`` (the coupled ``travel-*`` designs')
``inputs/V_cyc``, ``inputs/V_coll``     V      the report's inputs as applied
``inputs/V_front``, ``inputs/V_back``   V      rotor voltages as applied
``estimator/error/{phi,theta}``         deg    true - estimate
``estimator/error/{phi,theta}_dot``     deg/s  true - estimate
``estimator/error/omega_{cyc,coll}``    rad/s  true - estimate
``rotors/omega_{front,back}``           rad/s  rotor speeds
``info/{scenario,tuning,specs}``        text   markdown rendering of ``result.info``'s
                                               ``scenario`` and ``tuning`` and of the
                                               ``specs`` passed to :func:`record`
                                               (``"not given"`` when absent)
======================================  =====  ==============================================

Angles (and angular rates of the joints) are logged in **degrees** (deg, deg/s), the
unit a person reads off a plot; rotor speeds stay in rad/s. A signal missing from the
result, or all NaN (e.g. estimates when no estimator ran), is not logged; the
estimator errors are skipped the same way.

The signals are plotted at display rate (:data:`PLOT_RATE_HZ`, 100 Hz, with every sample where
a reference or the stop contact changes kept, :func:`plot_samples`) and the 3-D poses at 60 Hz;
every alarm is kept. The run's every sample is in its NPZ.

The blueprint (layout, :func:`heli_mj.media.blueprint.rig_blueprint`) is sent with the recording
as the application's default blueprint: the 3-D view and the text documents on the left,
time-series views on the right, only those with data (an LQR run has no estimator errors, a
locked rig no travel), each legend in the corner its curves leave empty. In an ``.rrd`` file it
is stored as a separate *blueprint store* (``RrdReader.blueprints()``) holding ``/viewport``,
``/container/<id>`` and ``/view/<id>`` entities; :func:`read_recording` returns its views.

The ``info/scenario`` document is the scenario as flown: its ``tuning`` and ``controller`` are
the run's (``--tuning``, ``--controller``), not the scenario file's defaults.
"""

from __future__ import annotations

import dataclasses
import os
import re
import uuid
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_stop, check_writable
from heli_mj.media.blueprint import rig_blueprint
from heli_mj.media.markdown import cell, to_markdown
from heli_mj.media.rerun_switch import RERUN_OFF
from heli_mj.plant import names
from heli_mj.plant.model import Travel, build_model, named
from heli_mj.sim.result import Result

__all__ = [
    "APPLICATION_ID",
    "TIMELINE",
    "Recording",
    "View",
    "body_paths",
    "log_rig_geoms",
    "model_for",
    "nearest_samples",
    "plot_samples",
    "read_recording",
    "record",
    "relative_pose",
    "to_markdown",
]

#: rerun application id of heli-mj recordings (blueprints are per application id).
APPLICATION_ID = "heli_mj"
#: The timeline every temporal entity is logged on (duration, seconds of simulation time).
TIMELINE = "sim_time"
#: Default thrust-arrow length per newton of thrust, m/N.
THRUST_SCALE = 0.05
#: Sample rate of the plotted signals, Hz: what a viewer draws (a plot is a few hundred pixels wide);
#: every sample is in the run's NPZ.
PLOT_RATE_HZ = 100.0
#: A change of a reference's slope per sample below this, rad, is round-off, not an event (a 1-deg/s
#: ramp moves 1.7e-5 rad per 1-ms sample).
_EVENT_TOL = 1e-12
#: What a rerun application id may be (rerun renames any other, adding a hash).
_APP_ID = re.compile(r"[A-Za-z0-9_.:\[\] -]{1,180}")
#: Port of a viewer started with ``spawn=True``.
SPAWN_PORT = 9876

_DEG = 180.0 / np.pi
_VISUAL_GROUP = 2
_GEOM_NAMES = {
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
}

# (entity, signal, scale, legend name, colour)
_MEASURED = (31, 119, 180)
_REFERENCE = (90, 90, 90)
_ESTIMATE = (255, 127, 14)
_SIGNALS: tuple[tuple[str, str, float, str, tuple[int, int, int]], ...] = (
    ("signals/roll/measured", "phi_meas", _DEG, "phi measured (deg)", _MEASURED),
    ("signals/roll/reference", "phi_ref", _DEG, "phi reference (deg)", _REFERENCE),
    ("signals/roll/estimate", "est_phi", _DEG, "phi estimate (deg)", _ESTIMATE),
    ("signals/pitch/measured", "theta_meas", _DEG, "theta measured (deg)", _MEASURED),
    ("signals/pitch/reference", "theta_ref", _DEG, "theta reference (deg)", _REFERENCE),
    ("signals/pitch/estimate", "est_theta", _DEG, "theta estimate (deg)", _ESTIMATE),
    ("signals/travel/measured", "psi_meas", _DEG, "psi measured (deg)", _MEASURED),
    ("signals/travel/reference", "psi_ref", _DEG, "psi reference (deg)", _REFERENCE),
    ("inputs/V_cyc", "V_cyc", 1.0, "V_cyc (V)", (44, 160, 44)),
    ("inputs/V_coll", "V_coll", 1.0, "V_coll (V)", (214, 39, 40)),
    ("inputs/V_front", "V_front", 1.0, "V_front (V)", (148, 103, 189)),
    ("inputs/V_back", "V_back", 1.0, "V_back (V)", (140, 86, 75)),
    ("rotors/omega_front", "omega_front", 1.0, "omega_front (rad/s)", (148, 103, 189)),
    ("rotors/omega_back", "omega_back", 1.0, "omega_back (rad/s)", (140, 86, 75)),
)
# estimator error: state, scale, unit
_ERRORS: tuple[tuple[str, float, str], ...] = (
    ("phi", _DEG, "deg"),
    ("phi_dot", _DEG, "deg/s"),
    ("omega_cyc", 1.0, "rad/s"),
    ("theta", _DEG, "deg"),
    ("theta_dot", _DEG, "deg/s"),
    ("omega_coll", 1.0, "rad/s"),
)
_INFO_KEYS = ("scenario", "tuning", "specs")


# ----- the recording ----------------------------------------------------------------------


def record(
    *,
    result: Result,
    path: str | Path | None = None,
    model: mujoco.MjModel | None = None,
    spawn: bool = False,
    connect: str | None = None,
    rate_3d_hz: float = 60.0,
    rate_plot_hz: float | None = PLOT_RATE_HZ,
    thrust_scale: float = THRUST_SCALE,
    timeout_s: float = 10.0,
    specs: Mapping[str, Any] | None = None,
    application_id: str = APPLICATION_ID,
    name: str | None = None,
    recordings_panel: bool = False,
) -> Path | None:
    """Turn a run into a rerun recording: 3-D rig, signals, text and a ready layout.

    Parameters
    ----------
    result
        The run. ``result.qpos`` must be ``(n x model.nq)``; the signals are those of
        :data:`heli_mj.sim.result.UNITS` (missing or all-NaN signals are skipped).
    path
        Write an ``.rrd`` file here (atomically: a temporary file beside it, renamed
        when complete). ``None``: no file (then ``spawn`` or ``connect`` is required).
    model
        The compiled rig the run came from (geometry, kinematics). Default: the rig of
        ``result.info`` (its travel and plant parameters), or for a result without
        :class:`~heli_mj.sim.result.RunInfo` the nominal rig, free or locked by ``qpos``'s width.
    spawn
        Start a rerun viewer process (port 9876) and stream the recording to it.
    connect
        Stream to a running viewer at this gRPC URL
        (e.g. ``"rerun+http://127.0.0.1:9876/proxy"``).
    rate_3d_hz
        Frame rate of the 3-D poses and thrust arrows, Hz. Frames are the samples
        nearest to ``t0 + k / rate_3d_hz``.
    rate_plot_hz
        Sample rate of the plotted signals, Hz (:func:`plot_samples`: the samples nearest
        to ``t0 + k / rate_plot_hz`` and every event: each sample where a reference or the
        stop contact jumps or turns, the one before it, and each signal's extremes); ``None``: every sample. The run's
        every sample stays in its NPZ (:meth:`~heli_mj.sim.result.Result.save_npz`).
    thrust_scale
        Thrust-arrow length per newton, m/N.
    timeout_s
        How long to wait for the data to reach the file or the viewer, s.
    specs
        The run's specs for the ``info/specs`` document, by name: each a
        :class:`~heli_mj.sim.metrics.SpecResult` (or a mapping of its fields), e.g.
        ``fly(...).metrics.specs``; ``None``: "not given".
    application_id
        The recording's rerun application id. The viewer keeps one layout per application id, so runs
        that share a viewer or a file and need their own layouts need their own ids
        (:mod:`heli_mj.media.recording_set`).
    name
        The recording's name in the viewer's recordings panel (``None``: its start time).
    recordings_panel
        Open the viewer's left panel, the list of recordings, instead of leaving it collapsed.

    Returns
    -------
    pathlib.Path or None
        ``path`` once written, or ``None`` when only streaming.

    Raises
    ------
    InputError
        No destination, a folder that is missing or unwritable, a ``qpos`` that does not
        fit the model, a non-positive rate, scale or timeout, or a result without samples.
    InputError
        Also ``spawn``/``connect``: the viewer could not be reached within ``timeout_s`` (a
        file asked for with ``path`` is written first and kept).
    RuntimeError
        rerun logging is disabled (``RERUN=off``).
    """
    if path is None and not spawn and connect is None:
        raise InputError("record() has nowhere to send the recording: give path=, spawn=True or connect=URL")
    _check_options(
        rate_3d_hz=rate_3d_hz,
        rate_plot_hz=rate_plot_hz,
        thrust_scale=thrust_scale,
        timeout_s=timeout_s,
        connect=connect,
        application_id=application_id,
        name=name,
    )
    if result.n < 1:
        raise InputError("result has no samples; nothing to record")
    model = model_for(result=result, model=model)
    target = Path(path) if path is not None else None
    if target is not None:
        if target.suffix != ".rrd":
            raise InputError(f"path={str(target)!r} must end in .rrd")
        check_writable(target)

    os.environ.setdefault("RERUN_ANALYTICS", "0")
    import rerun as rr

    plots = _plot_series(result=result, rate_hz=rate_plot_hz)
    blueprint = rig_blueprint(
        model,
        timeline=TIMELINE,
        series={entity: (t, v) for entity, (_, _, t, v) in plots.items()},
        recordings_panel=recordings_panel,
    )
    recording_id = uuid.uuid4().hex

    def send(sinks: list[Any], *, live: bool) -> None:
        rec = rr.RecordingStream(application_id, recording_id=recording_id, send_properties=False)
        if not rr.is_enabled(rec):
            raise RuntimeError(RERUN_OFF)
        try:
            if name is not None:
                rec.send_recording_name(name)
            if live and spawn:
                rec.spawn(port=SPAWN_PORT, connect=False)
            rec.set_sinks(*sinks, default_blueprint=blueprint)
            if live:
                # A running viewer may hold an older layout for this application: replace it.
                rec.send_blueprint(blueprint, make_active=True, make_default=True)
            _log_rig(rec, result=result, model=model, rate_3d_hz=float(rate_3d_hz), thrust_scale=float(thrust_scale))
            _log_signals(rec, plots=plots)
            _log_info(rec, result=result, specs=specs)
            _log_alarms(rec, result=result)
            rec.flush(timeout_sec=float(timeout_s))
        finally:
            rec.disconnect()

    if target is not None:
        with atomic_path(target, suffix=".rrd") as tmp:
            send([rr.FileSink(tmp)], live=False)
    urls: list[str] = []
    if spawn:
        urls.append(f"rerun+http://127.0.0.1:{SPAWN_PORT}/proxy")
    if connect is not None and connect not in urls:
        urls.append(connect)
    if urls:
        try:
            send([rr.GrpcSink(url) for url in urls], live=True)
        except RuntimeError as err:
            raise InputError(
                f"could not stream the recording to {', '.join(urls)} (is a rerun viewer listening there?): {err}"
            ) from err
    return target


def _check_options(
    *,
    rate_3d_hz: Any,
    rate_plot_hz: Any,
    thrust_scale: Any,
    timeout_s: Any,
    connect: str | None,
    application_id: Any,
    name: Any,
) -> None:
    """:func:`record`'s numbers, URL and names, checked before any work (:class:`InputError` naming the value)."""
    if not (isinstance(rate_3d_hz, int | float) and np.isfinite(rate_3d_hz) and rate_3d_hz > 0):
        raise InputError(f"rate_3d_hz={rate_3d_hz!r} must be a positive number of Hz")
    if rate_plot_hz is not None and not (
        isinstance(rate_plot_hz, int | float) and np.isfinite(rate_plot_hz) and rate_plot_hz > 0
    ):
        raise InputError(f"rate_plot_hz={rate_plot_hz!r} must be a positive number of Hz, or None for every sample")
    if not (isinstance(thrust_scale, int | float) and np.isfinite(thrust_scale) and thrust_scale > 0):
        raise InputError(f"thrust_scale={thrust_scale!r} must be a positive length per newton (m/N)")
    if not (isinstance(timeout_s, int | float) and timeout_s > 0):
        raise InputError(f"timeout_s={timeout_s!r} must be a positive number of seconds")
    if connect is not None and not connect.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise InputError(
            f"connect={connect!r} is not a rerun gRPC URL; valid schemes: rerun://, rerun+http://, "
            "rerun+https:// (e.g. 'rerun+http://127.0.0.1:9876/proxy')"
        )
    if not (isinstance(application_id, str) and _APP_ID.fullmatch(application_id)):
        raise InputError(
            f"application_id={application_id!r} is not valid; valid: 1 to 180 ASCII letters, digits and _-.:[] or "
            "spaces (rerun's names)"
        )
    if name is not None and not (isinstance(name, str) and name.strip()):
        raise InputError(f"name={name!r} must be a non-empty string (or None)")


def model_for(*, result: Result, model: mujoco.MjModel | None) -> mujoco.MjModel:
    """``model``, or the scene model the run came from; checks ``qpos``'s shape against it.

    Without ``model``: the rig of ``result.info.travel`` built with ``result.info.params``, so
    the geometry (boom length, rotor spacing) is the run's; for a result without
    :class:`~heli_mj.sim.result.RunInfo`, the nominal rig chosen by ``qpos``'s width (3 free, 2 locked).
    """
    qpos = np.asarray(result.qpos)
    if model is None:
        if result.info is not None:
            model = build_model(params=result.info.params, travel=result.info.travel)
        else:
            widths: dict[int, Travel] = {3: "free", 2: "locked"}
            rig = widths.get(qpos.shape[1]) if qpos.ndim == 2 else None
            if rig is None:
                raise InputError(
                    f"result.qpos has shape {qpos.shape}; expected (n x 3) for the free rig or (n x 2) "
                    "for the locked rig (or pass model=)"
                )
            model = build_model(travel=rig)
    if qpos.shape != (result.n, model.nq):
        raise InputError(f"result.qpos has shape {qpos.shape}; the model needs ({result.n}, {model.nq})")
    return model


def _log_alarms(rec: Any, *, result: Result) -> None:
    """The health monitor's alarms on the timeline: a text log entry and a marker (a point on ``alarms/markers``)."""
    import rerun as rr

    alarms = getattr(result, "alarms", ())
    if not alarms:
        return
    rec.log("alarms/markers", rr.SeriesPoints(names=["alarm"], markers=["cross"], marker_sizes=[6.0]), static=True)
    for j, a in enumerate(alarms):
        rec.set_time(TIMELINE, duration=a.time_s)
        rec.log("alarms/log", rr.TextLog(f"{a.kind} {a.axis} value={a.value:.4g}", level=rr.TextLogLevel.WARN))
        rec.log("alarms/markers", rr.Scalars(float(j + 1)))


# ----- 3-D rig ----------------------------------------------------------------------------


def body_paths(model: mujoco.MjModel) -> dict[int, str]:
    """Entity path of each body (world omitted): ``rig/<body>/<child>/...`` down the tree."""
    paths = {0: "rig"}
    for b in range(1, model.nbody):
        name = model.body(b).name or f"body{b}"
        paths[b] = f"{paths[int(model.body_parentid[b])]}/{name}"
    return paths


def _xyzw(quat_wxyz: NDArray) -> NDArray:
    return np.asarray(quat_wxyz)[..., [1, 2, 3, 0]]


def _rgba8(rgba: NDArray) -> list[int]:
    return [round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgba]


def log_rig_geoms(rec: Any, model: mujoco.MjModel, paths: Mapping[int, str]) -> None:
    """Log every visual geom of ``model`` once (static), under its body's entity path (``paths``)."""
    import rerun as rr

    counts: dict[tuple[int, str], int] = {}
    for g in range(model.ngeom):
        gtype = int(model.geom_type[g])
        if int(model.geom_group[g]) != _VISUAL_GROUP or gtype not in _GEOM_NAMES:
            continue
        body = int(model.geom_bodyid[g])
        kind = _GEOM_NAMES[gtype]
        name = model.geom(g).name
        if not name:
            k = counts.get((body, kind), 0)
            counts[(body, kind)] = k + 1
            name = f"{kind}{k}"
        mat = int(model.geom_matid[g])
        color = _rgba8(model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g])
        pos, quat, size = model.geom_pos[g], model.geom_quat[g], model.geom_size[g]
        xyzw = _xyzw(quat)
        # What every shape takes; the closed ones are drawn filled.
        common: dict[str, Any] = {"quaternions": [xyzw], "colors": [color]}
        filled: dict[str, Any] = {**common, "fill_mode": rr.components.FillMode.Solid}
        shape: Any
        if gtype == mujoco.mjtGeom.mjGEOM_BOX:
            shape = rr.Boxes3D(half_sizes=[size], centers=[pos], **filled)
        elif gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
            # rerun's capsule runs from its translation along +z for `length`.
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            start = pos - rot.reshape(3, 3)[:, 2] * size[1]
            shape = rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[start], **common)
        elif gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
            shape = rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos], **filled)
        else:
            half = [size[0]] * 3 if gtype == mujoco.mjtGeom.mjGEOM_SPHERE else size
            shape = rr.Ellipsoids3D(half_sizes=[half], centers=[pos], **filled)
        rec.log(f"{paths[body]}/{name}", shape, static=True)


def nearest_samples(time: NDArray, t: NDArray) -> NDArray[np.intp]:
    """Index of the sample of ``time`` (increasing) nearest to each of ``t``."""
    n = time.shape[0]
    if n == 1:
        return np.zeros(t.shape[0], dtype=np.intp)
    right = np.clip(np.searchsorted(time, t), 1, n - 1)
    left = right - 1
    return np.where(t - time[left] <= time[right] - t, left, right)


def _frame_indices(time: NDArray, rate_hz: float) -> NDArray[np.intp]:
    """Indices of the samples nearest to ``t0 + k / rate_hz`` (unique, increasing)."""
    t0, t1 = float(time[0]), float(time[-1])
    grid = t0 + np.arange(int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1) / rate_hz
    return np.unique(nearest_samples(time, grid))


def _log_rig(rec: Any, *, result: Result, model: mujoco.MjModel, rate_3d_hz: float, thrust_scale: float) -> None:
    import rerun as rr

    paths = body_paths(model)
    rec.log("rig", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    log_rig_geoms(rec, model, paths)

    frames = _frame_indices(np.asarray(result.time, dtype=np.float64), rate_3d_hz)
    nf = frames.shape[0]
    data = mujoco.MjData(model)
    xpos = np.empty((nf, model.nbody, 3))
    xquat = np.empty((nf, model.nbody, 4))
    for i, k in enumerate(frames):
        check_stop()  # a safe point between frames
        data.qpos[:] = result.qpos[k]
        mujoco.mj_kinematics(model, data)
        xpos[i], xquat[i] = data.xpos, data.xquat
    times = [rr.TimeColumn(TIMELINE, duration=np.asarray(result.time)[frames])]
    for b in range(1, model.nbody):
        parent = int(model.body_parentid[b])
        moving = int(model.body_jntnum[b]) > 0 or int(model.body_mocapid[b]) >= 0
        if not moving:
            rec.log(
                paths[b],
                rr.Transform3D(translation=model.body_pos[b], quaternion=rr.Quaternion(xyzw=_xyzw(model.body_quat[b]))),
                static=True,
            )
            continue
        trans, quat = relative_pose(xpos[:, parent], xquat[:, parent], xpos[:, b], xquat[:, b])
        rec.send_columns(
            paths[b],
            indexes=times,
            columns=rr.Transform3D.columns(translation=trans, quaternion=_xyzw(quat)),
        )

    for rotor, signal in ((names.ROTOR_FRONT, "thrust_front"), (names.ROTOR_BACK, "thrust_back")):
        site = named(model.site, rotor)
        if site is None or signal not in result.signals:
            continue
        sid = int(site.id)
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.site_quat[sid])
        axis = rot.reshape(3, 3)[:, 2]
        thrust = np.nan_to_num(np.asarray(result.signals[signal])[frames])
        entity = f"{paths[int(model.site_bodyid[sid])]}/thrust_{rotor}"
        rec.log(entity, rr.Arrows3D.from_fields(colors=[(255, 80, 0)], radii=[0.006]), static=True)
        rec.send_columns(
            entity,
            indexes=times,
            columns=rr.Arrows3D.columns(
                vectors=thrust[:, None] * thrust_scale * axis[None, :],
                origins=np.tile(model.site_pos[sid], (nf, 1)),
            ),
        )


def relative_pose(p_pos: NDArray, p_quat: NDArray, c_pos: NDArray, c_quat: NDArray) -> tuple[NDArray, NDArray]:
    """Pose of the child in the parent's frame: translations (n x 3) and quaternions (n x 4, wxyz).

    SciPy's :class:`~scipy.spatial.transform.Rotation` does the quaternion algebra (vectorised
    over the frames): ``R_rel = R_p^-1 R_c``, ``t_rel = R_p^-1 (p_c - p_p)``.
    """
    from scipy.spatial.transform import Rotation

    inv = Rotation.from_quat(_xyzw(p_quat)).inv()
    rel = inv * Rotation.from_quat(_xyzw(c_quat))
    return inv.apply(c_pos - p_pos), rel.as_quat()[..., [3, 0, 1, 2]]


# ----- signals ----------------------------------------------------------------------------


def _usable(values: NDArray | None) -> bool:
    return values is not None and values.size > 0 and bool(np.any(np.isfinite(values)))


#: One plotted signal: its legend label, colour, times (s) and values (the unit in its label).
Plot = tuple[str, tuple[int, int, int], NDArray[np.float64], NDArray[np.float64]]


def plot_samples(result: Result, *, rate_hz: float | None) -> NDArray[np.intp]:
    """The samples a recording plots: nearest to ``t0 + k / rate_hz``, and every event's (see :func:`record`).

    An event is a sample where a reference (``phi_ref``, ``theta_ref``, ``psi_ref``) or ``stop_contact``
    jumps or its slope changes (a step, a ramp's start and end): it and the sample before it are kept,
    so a step is drawn as a step and a ramp as a ramp. Each plotted signal's
    largest and smallest samples are kept too (a peak read off the plot is the run's). ``rate_hz=None``: all.
    """
    time = np.asarray(result.time, dtype=np.float64)
    if rate_hz is None:
        return np.arange(time.shape[0])
    keep = [_frame_indices(time, float(rate_hz)), np.array([time.shape[0] - 1])]
    for name in ("phi_ref", "theta_ref", "psi_ref", "stop_contact"):
        values = result.signals.get(name)
        if values is None or values.shape[0] < 3:
            continue
        slope = np.diff(np.nan_to_num(np.asarray(values, dtype=np.float64)))
        # a step, or a ramp's start or end: the slope changes (a ramp's own samples are drawn by the line)
        kink = np.flatnonzero(np.abs(np.diff(slope, prepend=0.0)) > _EVENT_TOL) + 1
        keep += [kink, kink - 1]
    for _, name, _, _, _ in _SIGNALS:  # each plotted signal's peaks: the plot's overshoot is the run's
        values = result.signals.get(name)
        if values is not None and _usable(values):
            keep.append(np.array([np.nanargmax(values), np.nanargmin(values)]))
    return np.unique(np.concatenate(keep))


def _plot_series(*, result: Result, rate_hz: float | None) -> dict[str, Plot]:
    """Every signal the recording plots, by entity, at :func:`plot_samples` (missing or all-NaN ones left out)."""
    sig = result.signals
    rows = plot_samples(result, rate_hz=rate_hz)
    time = np.asarray(result.time, dtype=np.float64)[rows]
    out: dict[str, Plot] = {}
    for entity, name, scale, label, color in _SIGNALS:
        values = sig.get(name)
        if _usable(values):
            out[entity] = (label, color, time, np.asarray(values, dtype=np.float64)[rows] * scale)
    palette = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75))
    for (state, scale, unit), color in zip(_ERRORS, palette, strict=True):
        true, est = sig.get(state), sig.get(f"est_{state}")
        if not (_usable(true) and _usable(est)):
            continue
        error = (np.asarray(true, dtype=np.float64)[rows] - np.asarray(est, dtype=np.float64)[rows]) * scale
        out[f"estimator/error/{state}"] = (f"{state} true - estimate ({unit})", color, time, error)
    return out


def _log_signals(rec: Any, *, plots: Mapping[str, Plot]) -> None:
    import rerun as rr

    for entity, (label, color, time, values) in plots.items():
        rec.log(entity, rr.SeriesLines(names=[label], colors=[color], widths=[1.5]), static=True)
        rec.send_columns(
            entity, indexes=[rr.TimeColumn(TIMELINE, duration=time)], columns=rr.Scalars.columns(scalars=values)
        )


# ----- text -------------------------------------------------------------------------------


def _log_info(rec: Any, *, result: Result, specs: Mapping[str, Any] | None) -> None:
    import rerun as rr

    info = result.info
    docs: dict[str, Any] = {
        # the scenario as flown: the run's tuning, controller, rig and period, not the file's defaults
        "scenario": None
        if info is None
        else {
            **info.scenario.as_dict(),
            "tuning": info.tuning.name,
            "controller": info.controller,
            "travel": info.travel,
            "control_period_s": info.control_period_s,
        },
        "tuning": None if info is None else info.tuning.as_dict(),
        "specs": None if specs is None else {k: _fields(v) for k, v in specs.items()},
    }
    for key in _INFO_KEYS:
        text = to_markdown(docs[key], title=key)
        if key == "scenario":
            text += f"\n**status**: {cell(result.status)}, {result.n} samples\n"
        rec.log(f"info/{key}", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


def _fields(value: Any) -> Any:
    """A dataclass (e.g. a :class:`~heli_mj.sim.metrics.SpecResult`) as its fields; anything else as is."""
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) and not isinstance(value, type) else value


# ----- reading back -----------------------------------------------------------------------


@dataclass(frozen=True)
class View:
    """A view of a stored blueprint: rerun class (``"3D"``, ``"TimeSeries"``, ...), name, origin."""

    kind: str
    name: str
    origin: str


@dataclass
class Recording:
    """What an ``.rrd`` file holds, read back by :func:`read_recording`.

    ``temporal[entity][component]`` is ``(times, rows)``: times in seconds on
    :data:`TIMELINE` (sorted), rows the per-sample component values (lists as arrow
    gives them); ``static[entity][component]`` the last static value; ``views`` the
    views of the file's blueprint store(s). Entity paths have no leading ``/``;
    component names are rerun's, e.g. ``"Scalars:scalars"``, ``"Transform3D:translation"``.
    """

    application_id: str
    recording_id: str = ""
    temporal: dict[str, dict[str, tuple[NDArray[np.float64], list[Any]]]] = field(default_factory=dict)
    static: dict[str, dict[str, Any]] = field(default_factory=dict)
    views: list[View] = field(default_factory=list)
    blueprint_entities: list[str] = field(default_factory=list)

    @property
    def name(self) -> str | None:
        """The recording's name in the viewer (``record(name=...)``), or ``None``."""
        rows = self.static.get("__properties", {}).get("RecordingInfo:name")
        return str(rows[0]) if rows else None

    @property
    def entities(self) -> list[str]:
        """Every entity path of the recording store (sorted), excluding rerun's ``__properties``."""
        found = set(self.temporal) | set(self.static)
        return sorted(e for e in found if not e.startswith("__"))

    def scalars(self, entity: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(times, values)`` of a scalar time series, both ``(n,)``."""
        try:
            t, rows = self.temporal[entity]["Scalars:scalars"]
        except KeyError:
            raise KeyError(f"no scalar series at {entity!r}; entities: {', '.join(self.entities)}") from None
        return t, np.array([r[0] if r else np.nan for r in rows], dtype=np.float64)

    def column(self, entity: str, component: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(times, values)`` of a one-instance-per-row component, values ``(n x ...)``."""
        try:
            t, rows = self.temporal[entity][component]
        except KeyError:
            raise KeyError(f"no {component!r} at {entity!r}; entities: {', '.join(self.entities)}") from None
        return t, np.array([r[0] for r in rows], dtype=np.float64)

    def text(self, entity: str) -> str:
        """The text of a static ``TextDocument``."""
        try:
            return str(self.static[entity]["TextDocument:text"][0])
        except KeyError:
            raise KeyError(f"no text document at {entity!r}; entities: {', '.join(self.entities)}") from None


def _data_columns(batch: Any) -> dict[str, list[Any]]:
    out = {}
    for i, f in enumerate(batch.schema):
        if (f.metadata or {}).get(b"rerun:kind") == b"data":
            out[f.name] = batch.column(i).to_pylist()
    return out


def read_recording(path: str | Path, *, application_id: str | None = None) -> Recording:
    """Read an ``.rrd`` written by :func:`record` (or any rerun recording on :data:`TIMELINE`).

    Parameters
    ----------
    path
        The ``.rrd`` file.
    application_id
        Which recording of a file of many (:mod:`heli_mj.media.recording_set`) by its application id;
        ``None``: the file's first.

    Returns
    -------
    Recording
        Entities, per-entity samples (times in seconds), static values and blueprint views.
    """
    reader = open_rrd(path)
    stores = reader.recordings()
    if application_id is not None:
        stores = [s for s in stores if s.application_id == application_id]
        if not stores:
            found = ", ".join(s.application_id for s in reader.recordings())
            raise InputError(f"{str(path)!r} holds no recording of application {application_id!r}; it holds {found}")
    return read_store(reader, stores[0])


def open_rrd(path: str | Path) -> Any:
    """A :class:`rerun.chunk.RrdReader` of an ``.rrd`` file holding at least one recording store."""
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    from rerun.chunk import RrdReader

    p = Path(path)
    if not p.is_file():
        raise InputError(f"no recording at {str(p)!r}")
    reader = RrdReader(p)
    if not reader.recordings():
        raise InputError(f"{str(p)!r} holds no recording store")
    return reader


def read_store(reader: Any, store: Any) -> Recording:
    """One recording store of an open ``RrdReader`` (:func:`open_rrd`), with the views of its application's blueprints."""
    import pyarrow as pa

    out = Recording(application_id=store.application_id, recording_id=store.recording_id)
    parts: dict[str, dict[str, list[tuple[NDArray, list[Any]]]]] = {}
    for chunk in reader.stream(store=store).to_chunks():
        entity = chunk.entity_path.lstrip("/")
        batch = chunk.to_record_batch()
        columns = _data_columns(batch)
        if chunk.is_static:
            out.static.setdefault(entity, {}).update({k: v[-1] for k, v in columns.items() if v})
            continue
        if TIMELINE not in batch.schema.names:
            continue
        ns = batch.column(batch.schema.get_field_index(TIMELINE)).cast(pa.int64()).to_numpy()
        t = np.asarray(ns, dtype=np.float64) * 1e-9
        for comp, rows in columns.items():
            parts.setdefault(entity, {}).setdefault(comp, []).append((t, rows))
    for entity, comps in parts.items():
        for comp, pieces in comps.items():
            t = np.concatenate([pt for pt, _ in pieces])
            rows = [r for _, pr in pieces for r in pr]
            order = np.argsort(t, kind="stable")
            keep = [i for i in order if rows[i] is not None]
            out.temporal.setdefault(entity, {})[comp] = (t[keep], [rows[i] for i in keep])
    for blueprint in (b for b in reader.blueprints() if b.application_id == store.application_id):
        for chunk in reader.stream(store=blueprint).to_chunks():
            entity = chunk.entity_path.lstrip("/")
            out.blueprint_entities.append(entity)
            cols = _data_columns(chunk.to_record_batch())
            if "ViewBlueprint:class_identifier" in cols:

                def first(key: str, cols: dict[str, list[Any]] = cols) -> str:
                    rows = cols.get(key) or [None]
                    return str(rows[-1][0]) if rows[-1] else ""

                out.views.append(
                    View(
                        kind=first("ViewBlueprint:class_identifier"),
                        name=first("ViewBlueprint:display_name"),
                        origin=first("ViewBlueprint:space_origin"),
                    )
                )
    return out
