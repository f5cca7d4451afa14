"""The result of one closed-loop run: named arrays with units, the trajectory, metadata.

Signals (each an array of shape ``(n,)`` sampled at every physics step, SI units):

=================================  ======  =================================================
name                               unit    meaning
=================================  ======  =================================================
``time``                           s       simulation time
``phi``, ``theta``, ``psi``        rad     true roll, pitch, travel (joint positions)
``phi_dot``, ``theta_dot``,        rad/s   true joint rates
``psi_dot``
``omega_cyc``, ``omega_coll``      rad/s   true cyclic / collective rotor speed
``omega_front``, ``omega_back``    rad/s   true rotor speeds
``phi_meas``, ``theta_meas``,      rad     what the controller sees (jointpos sensors, after
``psi_meas``                               optional quantisation and noise)
``phi_ref``, ``theta_ref``         rad     references
``est_<state>``                    (unit   the estimator's estimate of each axis state, as a
                                   of the  deviation from the design point added back
                                   state)  (``est_phi``, ``est_phi_dot``, ``est_omega_cyc``,
                                           ``est_theta``, ...); NaN where no estimator runs
``V_cyc``, ``V_coll``              V       the report's inputs, as applied (after the mixer's
                                           saturation, mapped back)
``V_front``, ``V_back``            V       rotor voltages as applied (saturated at +-24 V)
``thrust_front``, ``thrust_back``  N       rotor thrusts (including the K_v loss)
``stop_contact``                   1       1.0 while a hardware stop pushes on a joint
=================================  ======  =================================================

``qpos`` has shape ``(n, nq)``: the MuJoCo configuration at every sample, so a
video or a 3-D recording can be made from the run without simulating again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["UNITS", "Result"]

UNITS: dict[str, str] = {
    "time": "s",
    "phi": "rad",
    "theta": "rad",
    "psi": "rad",
    "phi_dot": "rad/s",
    "theta_dot": "rad/s",
    "psi_dot": "rad/s",
    "omega_cyc": "rad/s",
    "omega_coll": "rad/s",
    "omega_front": "rad/s",
    "omega_back": "rad/s",
    "phi_meas": "rad",
    "theta_meas": "rad",
    "psi_meas": "rad",
    "phi_ref": "rad",
    "theta_ref": "rad",
    "est_phi": "rad",
    "est_phi_dot": "rad/s",
    "est_omega_cyc": "rad/s",
    "est_theta": "rad",
    "est_theta_dot": "rad/s",
    "est_omega_coll": "rad/s",
    "V_cyc": "V",
    "V_coll": "V",
    "V_front": "V",
    "V_back": "V",
    "thrust_front": "N",
    "thrust_back": "N",
    "stop_contact": "1",
}


@dataclass
class Result:
    """One run. ``signals`` maps the names of :data:`UNITS` to ``(n,)`` arrays.

    ``status`` is ``"ok"`` or the reason the run stopped early (``"unstable: ..."``,
    ``"nan: ..."``); an early-stopped run holds only the samples before the stop.
    """

    signals: dict[str, NDArray[np.float64]]
    qpos: NDArray[np.float64]
    metadata: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"

    @property
    def time(self) -> NDArray[np.float64]:
        """Sample times, s."""
        return self.signals["time"]

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.signals["time"].shape[0])

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.signals)}") from None

    @property
    def units(self) -> dict[str, str]:
        """Unit of each signal."""
        return {k: UNITS.get(k, "") for k in self.signals}

    def save_npz(self, path: str | Path) -> None:
        """Write every array and the metadata (as JSON) to ``path`` atomically."""
        from heli_mj.files import atomic_path

        arrays = {f"signal_{k}": v for k, v in self.signals.items()}
        with atomic_path(Path(path)) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                qpos=self.qpos,
                metadata=np.array(json.dumps(self.metadata, default=str)),
                status=np.array(self.status),
                **arrays,
            )

    @classmethod
    def load_npz(cls, path: str | Path) -> Result:
        """Read a file written by :meth:`save_npz`."""
        with np.load(Path(path), allow_pickle=False) as z:
            signals = {k[len("signal_") :]: z[k] for k in z.files if k.startswith("signal_")}
            return cls(
                signals=signals, qpos=z["qpos"], metadata=json.loads(str(z["metadata"])), status=str(z["status"])
            )
