"""The reference tick, one physics step at a time in NumPy: a test oracle of the compiled kernel.

Any :class:`~controllers.compensator.Compensator` record run through its public methods
(``initial_state``, ``output``, ``update``) and bound to the rig by its signal names, so it covers
what ``tests/oracle_engine.py`` cannot: the coupled MIMO designs (``travel-dofb``, ``travel-lqservo``)
and the static-thrust rig. Per physics step, in the kernel's order (:mod:`heli_mj.sim.tick`): at a
control tick read the encoders (quantised, with the run's pre-drawn noise) and the true state, compute
each record's ``u = H z + D [r; y]``, sum per channel and add the design point's input, mix, saturate
each rotor at the amplifier limit, advance the records with the applied inputs (the frozen states held
where the amplifier changed that channel), hold the rotor voltages; then
:func:`heli_mj.plant.model.step` (which feeds the K_v actuator the travel rate). No disturbances,
faults or monitor (the kernel's are tested in ``tests/test_faults.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from heli_mj.plant.mixer import mix_ratio, unmix_ratio
from heli_mj.plant.model import indices, step
from heli_mj.sim.kernel import CHANNEL_NAMES, MEASURE_NAMES, REFERENCE_NAMES
from heli_mj.sim.setup import SAT_TOL, Prepared

_JOINTS = ("roll", "pitch", "travel")
_CHANNEL_AXIS = {"V_cyc": "roll", "V_coll": "pitch"}


class ReferenceLoop:
    """Run 0 of ``prep`` flown a step at a time (``prep`` must not have been flown)."""

    def __init__(self, prep: Prepared) -> None:
        self.model, self.data = prep.models[0], prep.datas[0]
        self.idx = indices(self.model)
        self.inp = inp = prep.inputs
        self.comps: dict[str, Compensator] = dict(prep.compensators)
        self.u_design = dict(inp.u_design)
        self.omega0 = dict(inp.omega0)
        self.quant = tuple(float(q) for q in (inp.quant_sim[0] if inp.quant_sim is not None else inp.quant.values()))
        self.vmax = float(inp.vmax_sim[0]) if inp.vmax_sim is not None else float(inp.vmax)
        self.ratio = float(inp.cyc_mix[0])
        self.w = float(inp.w[0])
        self.k = 0
        self.last: dict[str, float] = {}
        mujoco.mj_forward(self.model, self.data)
        mv = self._signals(0)
        self.z = {
            key: c.initial_state(
                r=[float(inp.r0[n][0]) for n in c.references],
                y=self._pick(c, mv),
                u=[float(inp.u0[_CHANNEL_AXIS[n]][0]) for n in c.outputs],
            )
            for key, c in self.comps.items()
        }

    def _signals(self, tick: int) -> NDArray[np.float64]:
        """Every :data:`MEASURE_NAMES` signal now: the encoders (quantised, noisy), then the true state."""
        d, idx = self.data, self.idx
        mv = np.zeros(len(MEASURE_NAMES))
        for j, joint in enumerate(_JOINTS):
            if joint not in idx.qpos:
                continue  # the locked rig has no travel: its encoder and state read 0
            v = float(d.qpos[idx.qpos[joint]])
            q = self.quant[j]
            if q > 0:
                v = float(np.rint(v / q) * q)
            if self.inp.noise is not None:
                v += float(self.inp.noise[tick, 0, j])
            mv[j] = v
            mv[3 + j] = d.qpos[idx.qpos[joint]]
            mv[6 + j] = d.qvel[idx.dof[joint]]
        src, adr = (d.ctrl, idx.rotor_ctrl) if self.model.na == 0 else (d.act, idx.rotor_act)
        af, ab = float(src[adr[0]]), float(src[adr[1]])
        mv[9] = self.w * (af - ab) - self.omega0["roll"]
        mv[10] = self.w * (af + ab) - self.omega0["pitch"]
        return mv

    @staticmethod
    def _pick(comp: Compensator, mv: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([mv[MEASURE_NAMES.index(n)] for n in comp.measures])

    def step(self) -> None:
        """One physics step (a control tick first where one falls due)."""
        if self.k % self.inp.every == 0:
            self._tick(self.k // self.inp.every)
        step(model=self.model, data=self.data, idx=self.idx)
        self.k += 1

    def _tick(self, tick: int) -> None:
        mv = self._signals(tick)
        refs = {a: float(self.inp.refs[a][tick, 0]) for a in REFERENCE_NAMES}
        ys, u_cmd = {}, dict.fromkeys(CHANNEL_NAMES, 0.0)
        for key, comp in self.comps.items():
            ys[key] = self._pick(comp, mv)
            u = np.atleast_1d(comp.output(z=self.z[key], r=[refs[n] for n in comp.references], y=ys[key]))
            for name, value in zip(comp.outputs, u, strict=True):
                u_cmd[name] += float(value)
        v_cyc = self.u_design["roll"] + u_cmd["V_cyc"]
        v_coll = self.u_design["pitch"] + u_cmd["V_coll"]
        vf, vb = (float(v) for v in mix_ratio(V_cyc=v_cyc, V_coll=v_coll, ratio=self.ratio))
        vf_a, vb_a = min(max(vf, -self.vmax), self.vmax), min(max(vb, -self.vmax), self.vmax)
        v_cyc_a, v_coll_a = (float(v) for v in unmix_ratio(V_front=vf_a, V_back=vb_a, ratio=self.ratio))
        applied = {"V_cyc": v_cyc_a, "V_coll": v_coll_a}
        saturated = {"V_cyc": abs(v_cyc_a - v_cyc) > SAT_TOL, "V_coll": abs(v_coll_a - v_coll) > SAT_TOL}
        for key, comp in self.comps.items():
            self.z[key] = comp.update(
                z=self.z[key],
                r=[refs[n] for n in comp.references],
                y=ys[key],
                u_applied=[applied[n] - self.u_design[_CHANNEL_AXIS[n]] for n in comp.outputs],
                saturated=[saturated[n] for n in comp.outputs],
            )
        self.data.ctrl[self.idx.rotor_ctrl[0]] = vf_a
        self.data.ctrl[self.idx.rotor_ctrl[1]] = vb_a
        self.last = {"V_front": vf_a, "V_back": vb_a, "phi_meas": float(mv[0]), "theta_meas": float(mv[1])}
