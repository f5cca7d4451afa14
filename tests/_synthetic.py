"""A synthetic closed-loop-looking :class:`~heli_mj.sim.result.Result` for the recording/video tests.

The free rig starts at the ``hover`` keyframe; a cyclic bias (``V_front = hover + dv``,
``V_back = hover - dv``) is held for ``bias_s`` seconds, then both rotors return to
hover voltage. The plant is stepped with :func:`heli_mj.plant.model.step` at its own
timestep (1 ms). Every signal of :data:`heli_mj.sim.result.UNITS` is filled: true
states from ``qpos``/``qvel``/``act``, measurements equal to the truth, constant
references, estimates equal to the truth plus a small constant offset, rotor
speeds ``act * rotor_speed_per_volt``, thrusts from ``data.actuator_force``.
"""

from __future__ import annotations

import functools
import os

import mujoco
import numpy as np

from controllers.tuning import load_tuning
from heli_mj.plant import names
from heli_mj.plant.mixer import unmix
from heli_mj.plant.model import build_model, indices, step
from heli_mj.plant.params import Params
from heli_mj.plant.trim import hover_trim
from heli_mj.sim.result import UNITS, Result, RunInfo
from heli_mj.sim.scenario import Scenario

#: Constant offsets added to the true state to make the "estimate" (unit of the state).
EST_OFFSET = {
    "phi": 0.01,
    "phi_dot": -0.02,
    "omega_cyc": 0.5,
    "theta": -0.005,
    "theta_dot": 0.01,
    "omega_coll": -0.3,
}
PHI_REF = 0.1
THETA_REF = 0.0


@functools.lru_cache(maxsize=4)
def _cached(duration: float, dv: float, bias_s: float) -> Result:
    params = Params()
    model = build_model(params=params, travel="free")
    idx = indices(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, idx.key_hover)
    mujoco.mj_forward(model, data)
    v_hover = 0.5 * params.V_coll0
    n = round(duration / model.opt.timestep) + 1
    rows: dict[str, list[float]] = {k: [] for k in UNITS}
    qpos = np.empty((n, model.nq))
    jf, jb = idx.rotor_ctrl
    af, ab = idx.rotor_act
    k_omega = params.rotor_speed_per_volt
    for i in range(n):
        if i > 0:
            step(model=model, data=data, idx=idx)
        bias = dv if data.time < bias_s else 0.0
        v_front, v_back = v_hover + bias, v_hover - bias
        qpos[i] = data.qpos
        phi = data.qpos[idx.qpos[names.JOINT_ROLL]]
        theta = data.qpos[idx.qpos[names.JOINT_PITCH]]
        psi = data.qpos[idx.qpos[names.JOINT_TRAVEL]]
        omega_f, omega_b = data.act[af] * k_omega, data.act[ab] * k_omega
        true = {
            "phi": phi,
            "theta": theta,
            "psi": psi,
            "phi_dot": data.qvel[idx.dof[names.JOINT_ROLL]],
            "theta_dot": data.qvel[idx.dof[names.JOINT_PITCH]],
            "psi_dot": data.qvel[idx.dof[names.JOINT_TRAVEL]],
            "omega_front": omega_f,
            "omega_back": omega_b,
            "omega_cyc": omega_f - omega_b,
            "omega_coll": omega_f + omega_b,
        }
        v_cyc, v_coll = unmix(V_front=v_front, V_back=v_back, params=params)
        row = {
            "time": data.time,
            **true,
            "phi_meas": phi,
            "theta_meas": theta,
            "psi_meas": psi,
            "phi_ref": PHI_REF,
            "theta_ref": THETA_REF,
            "psi_ref": 0.0,
            **{f"est_{k}": true[k] + off for k, off in EST_OFFSET.items()},
            "V_cyc": v_cyc,
            "V_coll": v_coll,
            "V_front": v_front,
            "V_back": v_back,
            "thrust_front": data.actuator_force[jf],
            "thrust_back": data.actuator_force[jb],
            "stop_contact": 0.0,
        }
        for k in UNITS:
            rows[k].append(float(row[k]))
        # The control applied over the next step.
        data.ctrl[jf], data.ctrl[jb] = v_front, v_back
    signals = {k: np.asarray(v, dtype=np.float64) for k, v in rows.items()}
    scenario = Scenario(
        name="synthetic roll kick",
        description=f"a cyclic bias of {dv:g} V for {bias_s:g} s, then hover voltage",
        duration=duration,
        controller="dofb",
        tuning="table3",
        travel="free",
        initial_roll=0.0,
        initial_pitch=0.0,
        steps=(),
    )
    info = RunInfo(
        scenario=scenario,
        tuning=load_tuning("table3"),
        controller="dofb",
        travel="free",
        params=params,
        design_params=params,
        control_period_s=float(model.opt.timestep),
        timestep_s=float(model.opt.timestep),
        quantize=False,
        noise_deg=0.0,
        seed=0,
        V_coll0=params.V_coll0,
        initial_trim=hover_trim(params=params),
        gains={},
        versions={},
    )
    return Result(signals=signals, qpos=qpos, info=info, status="ok")


def synthetic_result(*, duration: float = 2.0, dv: float = 0.3, bias_s: float = 0.5) -> Result:
    """A fresh copy of the cached synthetic run (callers may mutate it)."""
    r = _cached(float(duration), float(dv), float(bias_s))
    return Result(
        signals={k: v.copy() for k, v in r.signals.items()},
        qpos=r.qpos.copy(),
        info=r.info,
        status=r.status,
    )


_SHIM = """#!/bin/sh
# mediapy 1.2.7 reads videos with '-vsync', which ffmpeg 7+ removed: map it to '-fps_mode'.
real="$1"; shift
for arg in "$@"; do
  shift
  if [ "$skip" = 1 ]; then
    skip=0
    case "$arg" in 0) arg=passthrough;; 1) arg=cfr;; 2) arg=vfr;; esac
    set -- "$@" -fps_mode "$arg"
    continue
  fi
  if [ "$arg" = "-vsync" ]; then skip=1; continue; fi
  set -- "$@" "$arg"
done
exec "$real" "$@"
"""


def read_video(path: str | os.PathLike, *, folder: str | os.PathLike) -> np.ndarray:
    """``mediapy.read_video`` through a shim that makes mediapy 1.2.7 work with ffmpeg 9.

    The shim (a shell script written into ``folder``) rewrites ``-vsync`` to ``-fps_mode``;
    mediapy is pointed back at the real ffmpeg afterwards.
    """
    import stat
    from pathlib import Path

    import imageio_ffmpeg
    import mediapy

    real = imageio_ffmpeg.get_ffmpeg_exe()
    shim = Path(folder) / "ffmpeg-vsync-shim"
    shim.write_text(_SHIM.replace('real="$1"; shift', f'real="{real}"'))
    shim.chmod(shim.stat().st_mode | stat.S_IXUSR)
    mediapy.set_ffmpeg(str(shim))
    try:
        return mediapy.read_video(os.fspath(path))
    finally:
        mediapy.set_ffmpeg(real)
