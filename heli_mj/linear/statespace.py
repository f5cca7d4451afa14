"""Continuous-time linear models in the report's coordinates, with names on every row and column.

A :class:`LinearModel` is ``x_dot = A x + B u``, ``y = C x``, whose state, input
and output vectors are named (see :mod:`heli_mj.plant.names` for the full model's
tables). Subsystems (roll, pitch, travel, as the report's scripts use them) are
extracted by name, never by index.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.lq import NamedSystem
from heli_mj.plant import names

__all__ = ["LinearModel"]

_UNITS = dict(zip(names.STATES, names.STATE_UNITS, strict=True)) | dict(
    zip(names.INPUTS, names.INPUT_UNITS, strict=True)
)


@dataclass(frozen=True)
class LinearModel(NamedSystem):
    """``x_dot = A x + B u``, ``y = C x`` with named vectors (:class:`controllers.lq.NamedSystem`), and its source.

    Attributes
    ----------
    A : (nx, nx) array
    B : (nx, nu) array
    C : (ny, nx) array
    states, inputs, outputs : tuple of str
        Names, in order; units in :attr:`units`.
    source : str
        Where the model came from (``"mujoco"``: ``mjd_transitionFD``; ``"analytic"``).
    """

    source: str

    def __post_init__(self) -> None:
        nx, nu, ny = len(self.states), len(self.inputs), len(self.outputs)
        for label, mat, shape in (("A", self.A, (nx, nx)), ("B", self.B, (nx, nu)), ("C", self.C, (ny, nx))):
            if mat.shape != shape:
                raise ValueError(f"{label} has shape {mat.shape}; expected {shape} for the named vectors")

    @property
    def units(self) -> dict[str, str]:
        """Unit of every state and input by name."""
        return {n: _UNITS.get(n, "") for n in (*self.states, *self.inputs)}

    def state_index(self, name: str) -> int:
        """Index of a state by name (``KeyError`` listing the valid names)."""
        try:
            return self.states.index(name)
        except ValueError:
            raise KeyError(f"state {name!r} not in {self.states}") from None

    def input_index(self, name: str) -> int:
        """Index of an input by name."""
        try:
            return self.inputs.index(name)
        except ValueError:
            raise KeyError(f"input {name!r} not in {self.inputs}") from None

    def entry(self, row: str, col: str) -> float:
        """``A[row, col]`` if ``col`` is a state, else ``B[row, col]``, by names."""
        i = self.state_index(row)
        if col in self.states:
            return float(self.A[i, self.state_index(col)])
        return float(self.B[i, self.input_index(col)])

    def eigenvalues(self) -> NDArray[np.complex128]:
        """Eigenvalues of ``A``, sorted by real part then imaginary part."""
        ev = np.linalg.eigvals(self.A).astype(np.complex128)
        return ev[np.lexsort((ev.imag, ev.real))]

    def subsystem(self, name: str) -> LinearModel:
        """The report's ``roll``, ``pitch`` or ``travel`` subsystem, taken by state names.

        Roll: states ``phi, phi_dot, omega_cyc``, input ``V_cyc``, output ``phi``.
        Pitch: ``theta, theta_dot, omega_coll``, ``V_coll``, ``theta``.
        Travel: ``psi, psi_dot``, driven (in the report) by roll, output ``psi``;
        here its input is ``phi`` (the coupling column of ``A``). A static-thrust rig's model has no
        rotor speeds, so its roll and pitch subsystems are ``phi, phi_dot`` and ``theta, theta_dot``.
        """
        if name not in names.SUBSYSTEMS:
            raise KeyError(f"subsystem {name!r} unknown; valid: {', '.join(names.SUBSYSTEMS)}")
        sub: Any = names.SUBSYSTEMS[name]
        rotor = {"omega_cyc", "omega_coll"}
        states = tuple(s for s in sub["states"] if s in self.states or s not in rotor)
        sub = {**sub, "states": states}
        idx = np.array([self.state_index(s) for s in sub["states"]], dtype=np.intp)
        A = self.A[np.ix_(idx, idx)]
        if sub["input"] is None:
            B = self.A[np.ix_(idx, np.array([self.state_index("phi")], dtype=np.intp))]
            inputs: tuple[str, ...] = ("phi",)
        else:
            B = self.B[np.ix_(idx, np.array([self.input_index(sub["input"])], dtype=np.intp))]
            inputs = (sub["input"],)
        out = sub["output"]
        C = np.zeros((1, len(idx)))
        C[0, sub["states"].index(out)] = 1.0
        return LinearModel(
            A=A, B=B, C=C, states=tuple(sub["states"]), inputs=inputs, outputs=(out,), source=self.source
        )

    def as_dict(self) -> dict[str, object]:
        """JSON-ready dict of the matrices and names."""
        return {
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "source": self.source,
        }
