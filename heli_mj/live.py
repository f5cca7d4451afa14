"""Flying the rig live: the closed loop one step at a time, paced to the wall clock, in MuJoCo's viewer.

:func:`live_loop` builds a :class:`LiveLoop`: the scenario's rig (with the scene's floor and
lights) in the trimmed start :func:`heli_mj.sim.setup.prepare_runs` makes, and the production
controllers, the :class:`~controllers.compensator.Compensator` records ``prepare_runs`` builds
(per axis, or one coupled MIMO record for ``travel-lqservo`` / ``travel-dofb``), run through
their public methods (``initial_state``, ``output``, ``update``) and bound to the rig by their
signal names, as the compiled kernel binds them. Each :meth:`LiveLoop.step` is one physics step
in the kernel's order (:mod:`heli_mj.sim.kernel`): at a control tick, read the encoders
(quantised, with the scenario's noise) and the true state, compute each record's
``u = H z + D [r; y]``, sum per channel and add the design point's input, mix, saturate each
rotor at the amplifier limit, advance the records with the applied inputs (the frozen states
held where the amplifier changed that channel), hold the rotor voltages; then
:func:`heli_mj.plant.model.step` (which feeds the K_v actuator the travel rate). With no key
pressed and no push, the loop's trajectory is the kernel's (``tests/test_live.py``).

:func:`fly_live` opens ``mujoco.viewer.launch_passive`` on that loop and runs it in real time.

Keys (GLFW codes, handled by ``key_callback``; MuJoCo's viewer binds most letters, digits
and the function keys, so the references sit on the arrow and paging keys):

===============  ==================================================
key              effect
===============  ==================================================
Up / Down        pitch reference +5 / -5 deg
Right / Left     roll reference +5 / -5 deg
Page Up / Down   travel reference +15 / -15 deg
Home             all offsets back to 0 (the scenario's references)
===============  ==================================================

The offsets add to the scenario's own references (its steps still happen at their times). A
controller follows only the references it has (:attr:`LiveLoop.follows`): the per-axis designs
(``lqr``, ``lqservo``, ``dofb``) follow roll and pitch, and travel goes where roll takes it; the
coupled designs (``--controller travel-dofb`` or ``travel-lqservo``, free rig) follow pitch and
travel, and steer travel with roll themselves. A key for a reference the controller does not
follow moves only the reference shown and streamed.

Pushing the rig: double-click a body to select it, then Ctrl + right-drag (force) or Ctrl +
left-drag (torque). The passive viewer turns the drag into ``data.xfrc_applied`` in
``viewer.sync()`` (``mjv_applyPerturbForce``), which the next physics steps feel.

Streaming: with ``connect`` / ``spawn`` / ``rrd`` the loop logs to a rerun recording as it
flies, in :mod:`heli_mj.media.recording`'s conventions (application ``heli_mj``, timeline
``sim_time``, the rig's geoms under ``rig/``, ``signals/<axis>/{measured,reference,estimate}``
in deg, ``inputs/<V>`` in V, the same blueprint), at :data:`STREAM_HZ`.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from heli_mj.errors import InputError
from heli_mj.files import atomic_path, check_stop
from heli_mj.plant.mixer import mix_ratio, unmix_ratio
from heli_mj.plant.model import Indices, build_model, indices, step
from heli_mj.plant.params import Params
from heli_mj.sim.kernel import (  # the kernel's codes: bind as production does
    CHANNEL_NAMES,
    MEASURE_NAMES,
    REFERENCE_NAMES,
)
from heli_mj.sim.setup import SAT_TOL, RunOptions, prepare_runs, resolve_options

__all__ = [
    "CHANNEL_NAMES",
    "KEYS",
    "MEASURE_NAMES",
    "REFERENCE_NAMES",
    "STREAM_HZ",
    "LiveLoop",
    "LiveSummary",
    "fly_live",
    "live_loop",
    "require_display",
]

#: GLFW key code -> (axis, reference step in rad); ``None`` axis: reset every offset.
KEYS: dict[int, tuple[str | None, float]] = {
    265: ("pitch", math.radians(5.0)),  # GLFW_KEY_UP
    264: ("pitch", -math.radians(5.0)),  # GLFW_KEY_DOWN
    262: ("roll", math.radians(5.0)),  # GLFW_KEY_RIGHT
    263: ("roll", -math.radians(5.0)),  # GLFW_KEY_LEFT
    266: ("travel", math.radians(15.0)),  # GLFW_KEY_PAGE_UP
    267: ("travel", -math.radians(15.0)),  # GLFW_KEY_PAGE_DOWN
    268: (None, 0.0),  # GLFW_KEY_HOME
}

#: How often the viewer is synced and the rerun stream logged, Hz (wall clock).
STREAM_HZ = 30.0
#: The loop falls behind the wall clock by at most this much before it stops catching up, s.
MAX_LAG_S = 0.25

_JOINTS = ("roll", "pitch", "travel")


def require_display() -> None:
    """Raise :class:`~heli_mj.errors.InputError` unless ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise InputError(
            "--live needs a display and DISPLAY (or WAYLAND_DISPLAY) is not set; run it on a desktop, or under a "
            "virtual X server: xvfb-run -s '-screen 0 1280x720x24' heli-mj fly SCENARIO --live"
        )


_CHANNEL_AXIS = {"V_cyc": "roll", "V_coll": "pitch"}


@dataclass
class LiveLoop:
    """One closed-loop run advanced a physics step at a time (see the module notes).

    Attributes
    ----------
    model, data
        The rig (with the scene when built so) and its state; ``data.xfrc_applied`` is honoured.
    idx
        Its element addresses.
    compensators
        The production controller records, by key (``roll`` and ``pitch`` for the per-axis
        designs, ``travel`` for a coupled one), each naming the rig signals it follows
        (:data:`REFERENCE_NAMES`), reads (:data:`MEASURE_NAMES`) and drives (:data:`CHANNEL_NAMES`).
    opts
        The run's resolved options (scenario, rig, tuning, period, sensors).
    params
        The plant's parameters.
    u_design, omega0
        Per axis (``roll``: ``V_cyc``, ``omega_cyc``; ``pitch``: ``V_coll``, ``omega_coll``) the design
        point's input (V) and rotor speed (rad/s); the compensators work in deviations from them.
    quant
        Encoder step per joint (rad; roll, pitch, travel; 0: not quantised).
    r0, u0
        The bumpless start: the initial reference per :data:`REFERENCE_NAMES` entry (rad) and the
        trim's deviation input per :data:`CHANNEL_NAMES` entry (V).
    z
        Per compensator its state (entries named by ``Compensator.states``).
    offsets
        Reference offsets the user added, rad, by axis: ``roll``, ``pitch``, ``travel``.
    last
        The latest control tick's values: ``phi_meas``, ``theta_meas``, ``psi_meas``,
        ``phi_ref``, ``theta_ref``, ``psi_ref`` (rad), ``V_cyc``, ``V_coll``, ``V_front``,
        ``V_back`` (V, as applied), ``est_phi``, ``est_theta`` (rad; NaN without an estimate).
    k
        Physics steps taken.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    idx: Indices
    compensators: dict[str, Compensator]
    opts: RunOptions
    params: Params
    u_design: dict[str, float]
    omega0: dict[str, float]
    quant: tuple[float, float, float]
    r0: dict[str, float]
    u0: dict[str, float]
    z: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    offsets: dict[str, float] = field(default_factory=lambda: dict.fromkeys(REFERENCE_NAMES, 0.0))
    last: dict[str, float] = field(default_factory=dict)
    k: int = 0
    _rng: np.random.Generator | None = None
    _pending: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        for key, comp in self.compensators.items():
            for kind, names_, valid in (
                ("reference", comp.references, REFERENCE_NAMES),
                ("measure", comp.measures, MEASURE_NAMES),
                ("output", comp.outputs, CHANNEL_NAMES),
            ):
                bad = [n for n in names_ if n not in valid]
                if bad:
                    raise InputError(
                        f"the {key!r} compensator's {kind} {bad[0]!r} is not one the rig has; valid: {', '.join(valid)}"
                    )
        self._rng = np.random.default_rng(self.opts.seed) if self.opts.noise > 0 else None
        self._vmax = float(self.model.actuator_ctrlrange[self.idx.rotor_ctrl[0], 1])
        self._ratio = float(self.params.cyc_mix)
        self._w = float(self.params.rotor_speed_per_volt)
        mv = self._signals()
        self._pending = mv  # the first tick reads the same encoders (and noise) as the bumpless start
        for key, comp in self.compensators.items():
            self.z[key] = comp.initial_state(
                r=[self.r0[n] for n in comp.references],
                y=self._pick(comp, mv),
                u=[self.u0[n] for n in comp.outputs],
            )

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def follows(self) -> tuple[str, ...]:
        """The references the compensators follow (of :data:`REFERENCE_NAMES`, in its order)."""
        used = {n for c in self.compensators.values() for n in c.references}
        return tuple(n for n in REFERENCE_NAMES if n in used)

    def reference(self, axis: str) -> float:
        """The reference of ``axis`` (``roll``, ``pitch``, ``travel``) now, rad: the scenario's plus the offset."""
        return self.opts.scenario.reference(axis, self.time) + self.offsets[axis]

    def press(self, keycode: int) -> None:
        """Apply a key of :data:`KEYS` (others are ignored): step a reference offset or reset them."""
        action = KEYS.get(int(keycode))
        if action is None:
            return
        axis, delta = action
        if axis is None:
            for a in REFERENCE_NAMES:
                self.offsets[a] = 0.0
        else:
            self.offsets[axis] += delta

    def _signals(self) -> NDArray[np.float64]:
        """Every :data:`MEASURE_NAMES` signal now: the encoders (quantised, noisy), then the true state."""
        d, idx = self.data, self.idx
        mv = np.zeros(len(MEASURE_NAMES))
        noise = self._rng.normal(0.0, self.opts.noise, size=3) if self._rng is not None else None
        for j, joint in enumerate(_JOINTS):
            if joint not in idx.qpos:
                continue  # the locked rig has no travel: its encoder and state read 0
            v = float(d.qpos[idx.qpos[joint]])
            q = self.quant[j]
            if q > 0:
                v = float(np.rint(v / q) * q)
            if noise is not None:
                v += float(noise[j])
            mv[j] = v
            mv[3 + j] = d.qpos[idx.qpos[joint]]
            mv[6 + j] = d.qvel[idx.dof[joint]]
        # A static-thrust rig's rotors have no state: their controls stand where the activations are (w = 0).
        src, adr = (d.ctrl, idx.rotor_ctrl) if self.model.na == 0 else (d.act, idx.rotor_act)
        af, ab = float(src[adr[0]]), float(src[adr[1]])
        mv[9] = self._w * (af - ab) - self.omega0["roll"]
        mv[10] = self._w * (af + ab) - self.omega0["pitch"]
        return mv

    @staticmethod
    def _pick(comp: Compensator, mv: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([mv[MEASURE_NAMES.index(n)] for n in comp.measures])

    def step(self) -> None:
        """One physics step (a control tick first where one falls due)."""
        if self.k % self.opts.every == 0:
            self._tick()
        step(model=self.model, data=self.data, idx=self.idx)
        self.k += 1

    def _tick(self) -> None:
        mv = self._pending if self._pending is not None else self._signals()
        self._pending = None
        refs = {a: self.reference(a) for a in REFERENCE_NAMES}
        ys, u_cmd = {}, dict.fromkeys(CHANNEL_NAMES, 0.0)
        for key, comp in self.compensators.items():
            ys[key] = self._pick(comp, mv)
            u = np.atleast_1d(comp.output(z=self.z[key], r=[refs[n] for n in comp.references], y=ys[key]))
            for name, value in zip(comp.outputs, u, strict=True):
                u_cmd[name] += float(value)
        v_cyc = self.u_design["roll"] + u_cmd["V_cyc"]
        v_coll = self.u_design["pitch"] + u_cmd["V_coll"]
        vf, vb = (float(v) for v in mix_ratio(V_cyc=v_cyc, V_coll=v_coll, ratio=self._ratio))
        vf_a, vb_a = min(max(vf, -self._vmax), self._vmax), min(max(vb, -self._vmax), self._vmax)
        v_cyc_a, v_coll_a = (float(v) for v in unmix_ratio(V_front=vf_a, V_back=vb_a, ratio=self._ratio))
        applied = {"V_cyc": v_cyc_a, "V_coll": v_coll_a}
        saturated = {
            "V_cyc": abs(applied["V_cyc"] - v_cyc) > SAT_TOL,
            "V_coll": abs(applied["V_coll"] - v_coll) > SAT_TOL,
        }
        est: dict[str, float] = {}
        for key, comp in self.compensators.items():
            for name, iz in zip(comp.estimates, comp.estimate, strict=True):
                est[name] = float(self.z[key][iz])
            self.z[key] = comp.update(
                z=self.z[key],
                r=[refs[n] for n in comp.references],
                y=ys[key],
                u_applied=[applied[n] - self.u_design[_CHANNEL_AXIS[n]] for n in comp.outputs],
                saturated=[saturated[n] for n in comp.outputs],
            )
        self.data.ctrl[self.idx.rotor_ctrl[0]] = vf_a
        self.data.ctrl[self.idx.rotor_ctrl[1]] = vb_a
        self.last = {
            "phi_meas": float(mv[0]),
            "theta_meas": float(mv[1]),
            "psi_meas": float(mv[2]),
            "phi_ref": refs["roll"],
            "theta_ref": refs["pitch"],
            "psi_ref": refs["travel"],
            "V_cyc": applied["V_cyc"],
            "V_coll": applied["V_coll"],
            "V_front": vf_a,
            "V_back": vb_a,
            "est_phi": est.get("phi", math.nan),
            "est_theta": est.get("theta", math.nan),
        }

    def finite(self) -> bool:
        """Whether the state is finite (a diverged run stops)."""
        d = self.data
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and np.isfinite(d.act).all())


def live_loop(
    *,
    scenario: str,
    travel: str | None = None,
    tuning: str | None = None,
    controller: str | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
    params: Params | None = None,
    design_params: Params | None = None,
    scene: bool = True,
) -> LiveLoop:
    """Build the step-at-a-time closed loop of a scenario, with the controllers ``simulate`` flies it with.

    Parameters
    ----------
    scenario
        A shipped scenario name or a ``.toml`` path.
    travel, tuning, controller, control_period, quantize, noise_deg, seed
        As :func:`heli_mj.sim.simulate.simulate` (``None``: the scenario's); ``control_period`` in s,
        ``noise_deg`` the sensor noise's standard deviation in deg.
    params
        The plant flown (default nominal).
    design_params
        The plant the controllers are designed for (default ``params``, as ``simulate``'s).
    scene
        Build the rig with the scene's floor, lights and cameras (for the viewer); the rig's
        physics is the same either way.
    """
    p = params if params is not None else Params()
    opts = resolve_options(
        scenario=scenario,
        travel=travel,
        tuning=tuning,
        controller=controller,
        control_period=control_period,
        quantize=quantize,
        noise_deg=noise_deg,
        seed=seed,
    )
    sc = opts.scenario
    if sc.disturbances or sc.faults:
        raise InputError(
            f"scenario {sc.name!r} has [[disturbances]] or [[faults]], which the live loop does not inject; "
            f"fly it with 'heli-mj simulate {sc.name}' (the compiled loop injects them)"
        )
    dp = design_params if design_params is not None else p
    prep = prepare_runs(opts=opts, params=[p], design_params=dp, seeds=[opts.seed], keep_qpos=False)
    model = build_model(params=p, travel=opts.travel, scene=scene)
    data = mujoco.MjData(model)
    src = prep.datas[0]  # the trimmed start prepare_runs made, copied onto the (scene) model's data
    data.qpos[:], data.qvel[:], data.act[:], data.ctrl[:] = src.qpos, src.qvel, src.act, src.ctrl
    data.time = src.time
    mujoco.mj_forward(model, data)
    inp = prep.inputs
    return LiveLoop(
        model=model,
        data=data,
        idx=indices(model),
        compensators=dict(prep.compensators),
        opts=opts,
        params=p,
        u_design=dict(inp.u_design),
        omega0=dict(inp.omega0),
        quant=(inp.quant["roll"], inp.quant["pitch"], inp.quant["travel"]),
        r0={a: float(inp.r0[a][0]) for a in REFERENCE_NAMES},
        u0={"V_cyc": float(inp.u0["roll"][0]), "V_coll": float(inp.u0["pitch"][0])},
    )


@dataclass(frozen=True)
class LiveSummary:
    """How a live session went.

    Attributes
    ----------
    sim_time_s
        Simulated time flown, s.
    wall_time_s
        Wall-clock time of the session, s.
    steps
        Physics steps taken.
    frames
        Viewer syncs (frames shown).
    max_lag_s
        The largest lag of simulated time behind the wall clock after a frame's catch-up, s.
    status
        ``"ok"`` (duration reached or the viewer closed), or why the loop stopped (``"nan: ..."``).
    final_deg
        The last measured roll, pitch and travel, deg.
    rrd
        The recording written, if one was asked for.
    """

    sim_time_s: float
    wall_time_s: float
    steps: int
    frames: int
    max_lag_s: float
    status: str
    final_deg: tuple[float, float, float]
    rrd: Path | None


class _Stream:
    """The live rerun stream: geoms once, then the rig's poses and the signals every frame."""

    def __init__(self, *, model: mujoco.MjModel, rrd: Path | None, spawn: bool, connect: str | None) -> None:
        os.environ.setdefault("RERUN_ANALYTICS", "0")
        import rerun as rr

        from heli_mj.media import recording

        self.rr = rr
        self.model = model
        self.paths = recording.body_paths(model)
        self.relative_pose = recording.relative_pose
        blueprint = recording.rig_blueprint(model)
        self.rec = rr.RecordingStream(recording.APPLICATION_ID, send_properties=False)
        sinks: list[Any] = []
        if rrd is not None:
            sinks.append(rr.FileSink(str(rrd)))
        urls = []
        if spawn:
            self.rec.spawn(port=recording.SPAWN_PORT, connect=False)
            urls.append(f"rerun+http://127.0.0.1:{recording.SPAWN_PORT}/proxy")
        if connect is not None and connect not in urls:
            urls.append(connect)
        sinks += [rr.GrpcSink(url) for url in urls]
        self.rec.set_sinks(*sinks, default_blueprint=blueprint)
        if urls:
            self.rec.send_blueprint(blueprint, make_active=True, make_default=True)
        self.timeline = recording.TIMELINE
        self.rec.log("rig", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        recording.log_rig_geoms(self.rec, model, self.paths)
        self.moving = [b for b in range(1, model.nbody) if int(model.body_jntnum[b]) > 0]
        for b in range(1, model.nbody):
            if b not in self.moving:
                self.rec.log(
                    self.paths[b],
                    rr.Transform3D(
                        translation=model.body_pos[b], quaternion=rr.Quaternion(xyzw=model.body_quat[b][[1, 2, 3, 0]])
                    ),
                    static=True,
                )

    def log(self, loop: LiveLoop) -> None:
        rr, rec, d = self.rr, self.rec, loop.data
        rec.set_time(self.timeline, duration=float(d.time))
        for b in self.moving:
            parent = int(self.model.body_parentid[b])
            trans, quat = self.relative_pose(
                d.xpos[None, parent], d.xquat[None, parent], d.xpos[None, b], d.xquat[None, b]
            )
            rec.log(
                self.paths[b],
                rr.Transform3D(translation=trans[0], quaternion=rr.Quaternion(xyzw=quat[0][[1, 2, 3, 0]])),
            )
        last = loop.last
        for entity, key, scale in _STREAMED:
            value = last.get(key, math.nan)
            if math.isfinite(value):
                rec.log(entity, rr.Scalars(value * scale))

    def close(self) -> None:
        self.rec.flush(timeout_sec=10.0)
        self.rec.disconnect()


_DEG = 180.0 / math.pi
#: What the live stream logs every frame: entity, :attr:`LiveLoop.last` key, scale (rad -> deg, V -> V).
_STREAMED = (
    ("signals/roll/measured", "phi_meas", _DEG),
    ("signals/roll/reference", "phi_ref", _DEG),
    ("signals/roll/estimate", "est_phi", _DEG),
    ("signals/pitch/measured", "theta_meas", _DEG),
    ("signals/pitch/reference", "theta_ref", _DEG),
    ("signals/pitch/estimate", "est_theta", _DEG),
    ("signals/travel/measured", "psi_meas", _DEG),
    ("signals/travel/reference", "psi_ref", _DEG),
    ("inputs/V_cyc", "V_cyc", 1.0),
    ("inputs/V_coll", "V_coll", 1.0),
    ("inputs/V_front", "V_front", 1.0),
    ("inputs/V_back", "V_back", 1.0),
)


def fly_live(
    *,
    loop: LiveLoop,
    duration: float | None = None,
    rrd: str | Path | None = None,
    spawn: bool = False,
    connect: str | None = None,
    screenshot: str | Path | None = None,
    launch: Callable[..., Any] | None = None,
    say: Callable[[str], None] = print,
) -> LiveSummary:
    """Fly ``loop`` in MuJoCo's passive viewer in real time until the viewer closes or ``duration`` passes.

    Parameters
    ----------
    loop
        From :func:`live_loop`.
    duration
        Simulated seconds to fly (``None``: until the viewer window is closed).
    rrd, spawn, connect
        Also stream to a rerun ``.rrd`` file, a new viewer, and/or a running viewer at a gRPC URL.
    screenshot
        Write a PNG of the last frame: the viewer's scene from its camera with its options, rendered offscreen
        (``mujoco.Renderer``, 640 x 480).
    launch
        The viewer launcher (default ``mujoco.viewer.launch_passive``).
    say
        Where the session's note goes (the references the controller follows, the keys).

    Raises
    ------
    InputError
        No display (``DISPLAY`` unset), or a bad duration.
    """
    require_display()
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration={duration!r} must be a positive number of seconds")
    if launch is None:
        import mujoco.viewer

        launch = mujoco.viewer.launch_passive
    target = Path(rrd) if rrd is not None else None
    # The recording streams into a temporary file beside the target, renamed onto it once the stream has
    # flushed (the ``finally`` below closes it first): an interrupted or failed flight leaves no half-written
    # .rrd, and an older file at the target as it was.
    with atomic_path(target) if target is not None else contextlib.nullcontext(None) as temp:
        stream = (
            _Stream(model=loop.model, rrd=temp, spawn=spawn, connect=connect) if (temp or spawn or connect) else None
        )
        others = [a for a in REFERENCE_NAMES if a not in loop.follows]
        say(
            f"{loop.opts.scenario.controller} follows the {' and '.join(loop.follows)} references"
            + (f" ({' and '.join(others)}: shown only)" if others else "")
            + ". Keys: Up/Down pitch +-5 deg, Right/Left roll +-5 deg, PageUp/PageDown travel +-15 deg, Home resets; "
            "double-click a body, then Ctrl + right-drag to push it"
        )
        h = float(loop.model.opt.timestep)
        frame = 1.0 / STREAM_HZ
        frames, max_lag, status = 0, 0.0, "ok"
        t_start = time.perf_counter()
        try:
            with launch(loop.model, loop.data, key_callback=loop.press) as viewer:
                wall0, sim0 = time.perf_counter(), loop.time  # the clock starts once the window is up
                while viewer.is_running():
                    target_sim = sim0 + (time.perf_counter() - wall0)
                    if duration is not None:
                        target_sim = min(target_sim, sim0 + duration)
                    with viewer.lock():
                        while loop.time + 0.5 * h < target_sim:
                            loop.step()
                        ok = loop.finite()
                    lag = (time.perf_counter() - wall0) - (loop.time - sim0)
                    max_lag = max(max_lag, lag)
                    if lag > MAX_LAG_S:  # too slow for real time: let the wall clock go rather than spiral
                        wall0 += lag
                    if not ok:
                        status = f"nan: the state became non-finite at t={loop.time:.4f} s"
                        break
                    viewer.sync()
                    frames += 1
                    if stream is not None:
                        stream.log(loop)
                    if duration is not None and loop.time + 0.5 * h >= sim0 + duration:
                        break
                    check_stop()  # a safe point between frames
                    pause = wall0 + (loop.time - sim0) + frame - time.perf_counter()
                    time.sleep(max(0.0, min(pause, frame)))
                if screenshot is not None:
                    _screenshot(viewer, Path(screenshot))
        finally:
            _join_viewer()
            if stream is not None:
                stream.close()
    wall = time.perf_counter() - t_start
    final = tuple(math.degrees(loop.last.get(k, math.nan)) for k in ("phi_meas", "theta_meas", "psi_meas"))
    return LiveSummary(
        sim_time_s=loop.time,
        wall_time_s=wall,
        steps=loop.k,
        frames=frames,
        max_lag_s=max_lag,
        status=status,
        final_deg=(final[0], final[1], final[2]),
        rrd=target,
    )


def _join_viewer(timeout_s: float = 10.0) -> None:
    """Wait for the viewer's window thread to finish after the window is closed.

    ``launch_passive`` runs the window in a daemon thread that ``close()`` only asks to stop;
    left running while the interpreter shuts down, its GLFW teardown crashes the process.
    """
    import threading

    for thread in threading.enumerate():
        if thread is not threading.current_thread() and "_launch_internal" in thread.name:
            thread.join(timeout_s)


def _screenshot(viewer: Any, path: Path) -> None:
    """Save the viewer's scene, rendered offscreen from the viewer's camera, as a PNG."""
    import mediapy

    model = viewer.m
    with mujoco.Renderer(model, height=480, width=640) as renderer:
        with viewer.lock():
            renderer.update_scene(viewer.d, camera=viewer.cam, scene_option=viewer.opt)
        mediapy.write_image(str(path), renderer.render())
