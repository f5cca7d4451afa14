"""A controller you give, flown in the kernel as a shipped design is: your gains, your compensator, a gains file.

:func:`given_controller` turns what a user has into a :class:`GivenController`, the records the kernel
flies (:class:`~controllers.compensator.Compensator`, named for the rig's signals), which
:func:`heli_mj.sim.simulate.simulate`, :func:`heli_mj.sim.batch.simulate_batch` and :func:`heli_mj.fly` take
as ``gains=``. It accepts

* a gains file as ``heli-mj design --export`` writes it (``.json`` or ``.mat``, :mod:`heli_mj.sim.gains_file`):
  its blocks flown as written, at the file's period (the run's control period must be it);
* designs (:class:`controllers.lq.Design`: your gains through :func:`controllers.given.given_gains`, or a
  shipped design), by block: ``{"roll": ..., "pitch": ...}`` on each axis's plant, or ``{"travel": ...}``
  (or the design alone) on the free rig's 8-state plant; discretised at the run's control period;
* compensator records (:func:`controllers.given.given_compensator`, or any design's ``discretise``): by
  block, a per-axis record with its local names (``r``, ``y``, ``x<i>``, ``u``) bound to its axis's
  signals, a record with the rig's names (e.g. ``roll``, ``phi_meas``, ``V_cyc``) as it is.

Between them the records must drive both channels, ``V_cyc`` and ``V_coll``, once each. A file's
operating point (``V_coll0``, ``omega_coll``) must be the design point the run adds the outputs to (the rig
the file was made for): else the run is refused naming both values.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.compensator import Compensator
from controllers.discrete import zoh
from controllers.lq import Design
from heli_mj.errors import InputError
from heli_mj.linear.linearize import linearize
from heli_mj.plant import names
from heli_mj.plant.model import Travel
from heli_mj.plant.params import Params
from heli_mj.sim.gains_file import read_gains, write_gains
from heli_mj.sim.setup import bind_axis

__all__ = ["GivenController", "closed_loop_poles", "given_controller"]

#: The label a run records for a controller given as objects (a file's is ``gains:<file name>``).
GIVEN_LABEL = "given"


@dataclass(frozen=True, eq=False)
class GivenController:
    """The records a user's controller flies as, by block; what the run path reads of it.

    Attributes
    ----------
    name : str
        Where it came from (``gains:<file>`` for a file, ``given`` otherwise); :attr:`label` is what a run records.
    designs : Mapping[str, Design]
        Continuous designs, by block (``roll``, ``pitch``; ``travel``): discretised at the run's period.
    records : Mapping[str, Compensator]
        Discrete records named for the rig, by block: flown at their own period.
    operating_point : Mapping[str, float]
        The design point a file's records work about (``V_coll``, V; ``omega_coll``, rad/s); empty: the run's.
    """

    name: str
    designs: Mapping[str, Design] = field(default_factory=dict)
    records: Mapping[str, Compensator] = field(default_factory=dict)
    operating_point: Mapping[str, float] = field(default_factory=dict)
    _feedback: bool = field(default=False, init=False, repr=False)
    _coupled: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "designs", MappingProxyType(dict(self.designs)))
        object.__setattr__(self, "records", MappingProxyType(dict(self.records)))
        periods = {c.period for c in self.records.values()}
        if len(periods) > 1:
            raise InputError(f"the given records have periods {sorted(periods)} s; give them one period")
        # the compiled tick's names: numba set up only when flown
        from heli_mj.sim.tick import CHANNEL_NAMES, MEASURE_NAMES, REFERENCE_NAMES

        bound = self._bound(period=self.period or 1e-3)
        for key, c in bound.items():
            for kind, have, valid in (
                ("references", c.references, REFERENCE_NAMES),
                ("measures", c.measures, MEASURE_NAMES),
                ("outputs", c.outputs, CHANNEL_NAMES),
            ):
                bad = [v for v in have if v not in valid]
                if bad:
                    raise InputError(f"{self.name}: {key}.{kind} has {bad[0]!r}; valid: {', '.join(valid)}")
        # What the run path asks of it, read once (a design's record discretised here only for its names).
        object.__setattr__(self, "_feedback", any(m.endswith("_meas") for c in bound.values() for m in c.measures))
        object.__setattr__(self, "_coupled", any("travel" in c.references for c in bound.values()))
        driven = [o for c in bound.values() for o in c.outputs]
        for ch in CHANNEL_NAMES:
            if driven.count(ch) != 1:
                raise InputError(
                    f"the given controller drives {ch} {driven.count(ch)} times (its outputs: {driven}); "
                    f"valid: every channel ({', '.join(CHANNEL_NAMES)}) exactly once"
                )

    @property
    def label(self) -> str:
        """The controller a run records: :attr:`name`, as ``travel-<name>`` when it follows travel (as the coupled
        designs' names say: the metrics leave its roll, an inner variable, unheld)."""
        return f"travel-{self.name}" if self.coupled else self.name

    @property
    def period(self) -> float | None:
        """The records' period, s (``None``: only continuous designs, flown at the run's period)."""
        return next(iter(self.records.values())).period if self.records else None

    @property
    def output_feedback(self) -> bool:
        """Whether a record reads the encoders (``*_meas``): the sensor model (noise, counts) applies."""
        return bool(self._feedback)

    @property
    def coupled(self) -> bool:
        """Whether a record follows the travel reference (a free-rig travel controller)."""
        return bool(self._coupled)

    def _bound(self, *, period: float) -> dict[str, Compensator]:
        out = {key: _bind(key, d.discretise(period=period)) for key, d in self.designs.items()}
        return out | {key: _bind(key, c) for key, c in self.records.items()}

    def compensators(self, *, period: float, params: Params) -> dict[str, Compensator]:
        """The records the kernel flies at control period ``period`` (s), about ``params``' design point.

        Raises
        ------
        InputError
            A record's period is not ``period``, or a file's operating point is not ``params``'.
        """
        if self.period is not None and not math.isclose(self.period, period, rel_tol=1e-9):
            raise InputError(
                f"the given records run at a period of {self.period:g} s; the run's control period is {period:g} s "
                f"(fly them with control_period={self.period:g} / --control-period {self.period:g})"
            )
        design_point = {"V_coll": params.V_coll0, "omega_coll": params.omega_coll0}
        for key, value in self.operating_point.items():
            if key in design_point and not math.isclose(value, design_point[key], rel_tol=1e-9, abs_tol=1e-12):
                raise InputError(
                    f"{self.label}: operating_point.{key}={value!r} is not this rig's design point "
                    f"{design_point[key]!r}; fly the file on the rig it was made for (--rig / params=)"
                )
        return self._bound(period=period)

    def save(self, *, path: Path | str, params: Params, period: float | None = None) -> None:
        """Write the records at ``period`` (default theirs; s) about ``params``' design point as a gains file.

        The file :func:`given_controller` (and ``heli-mj simulate --gains FILE``) reads back; the format of
        ``heli-mj design --export`` (:mod:`heli_mj.sim.gains_file`).
        """
        T = period if period is not None else self.period
        if T is None:
            raise InputError("period=None: these gains are continuous; give the period to write them at (s)")
        write_gains(path=path, blocks=self.compensators(period=T, params=params), params=params, label=self.label)


def _bind(key: str, comp: Compensator) -> Compensator:
    """A per-axis record with local names (reference ``r``) bound to ``key``'s signals; a rig-named one as is."""
    if comp.references == ("r",):
        if key not in names.AXES:
            raise InputError(
                f"block {key!r} has a per-axis record (reference 'r'); valid blocks for it: {', '.join(names.AXES)}"
            )
        return bind_axis(comp=comp, axis=key)
    return comp


def given_controller(value: Any) -> GivenController:
    """What a user has as a :class:`GivenController` (see the module notes for what is accepted).

    Raises
    ------
    InputError
        A file that is not an exported gains file or whose blocks are bad (naming the key), an object of
        another kind, or records that do not drive both channels once.
    """
    if isinstance(value, GivenController):
        return value
    if isinstance(value, str | os.PathLike):
        read, point = read_gains(Path(value))
        return GivenController(name=f"gains:{Path(value).name}", records=read, operating_point=point)
    if isinstance(value, Compensator):
        return GivenController(name=GIVEN_LABEL, records={"given": value})
    if isinstance(value, Design):
        return GivenController(name=GIVEN_LABEL, designs={"travel": value})
    if isinstance(value, Mapping):
        designs: dict[str, Design] = {}
        records: dict[str, Compensator] = {}
        for key, item in value.items():
            if isinstance(item, Compensator):
                records[str(key)] = item
            elif isinstance(item, Design):
                designs[str(key)] = item
            else:
                raise InputError(
                    f"gains[{key!r}] is a {type(item).__name__}; valid: a Compensator record or a design "
                    "(controllers.given.given_gains / given_compensator)"
                )
        return GivenController(name=GIVEN_LABEL, designs=designs, records=records)
    raise InputError(
        f"gains={type(value).__name__} is not valid; valid: a gains file (.json/.mat as design --export writes), "
        "a design or Compensator, or a mapping of them by block (roll, pitch / travel)"
    )


def closed_loop_poles(
    *, gains: GivenController, params: Params, travel: Travel = "free", period: float | None = None
) -> NDArray[np.complex128]:
    """The discrete closed loop's poles (``|z| < 1``: stable) of ``gains`` around ``params``' MuJoCo linearisation.

    The plant ``x+ = A_d x + B_d u`` is the rig's linearisation (:func:`heli_mj.linear.linearize`) held over the
    period (zero-order hold); each record ``j`` measures ``y_j = M_j x`` (a state by name, or ``<output>_meas`` an
    output of ``C``) and drives its channels ``S_j u_j``, at reference zero:

    .. math::

        u = \\sum_j S_j (H_j z_j + D^y_j M_j x), \\qquad
        z_j^+ = \\Phi_j z_j + G^y_j M_j x + G^u_j S_j^T u, \\qquad x^+ = A_d x + B_d u

    Returns the eigenvalues of that loop (state ``[x, z_1, z_2, ...]``), sorted by magnitude, largest first.

    Raises
    ------
    InputError
        A record measures a signal the linearisation has no row for (e.g. ``psi`` on the locked rig).
    """
    T = period if period is not None else (gains.period or 1e-3)
    comps = gains.compensators(period=T, params=params)
    lm = linearize(params=params, travel=travel).model
    Ad, Bd = zoh(a=lm.A, b=lm.B, period=T)
    C, n = np.asarray(lm.C), Ad.shape[0]
    states, outputs, channels = list(lm.states), list(lm.outputs), list(lm.inputs)
    blocks = []
    for key, c in comps.items():
        rows = []
        for m in c.measures:
            if m in states:
                rows.append(np.eye(n)[states.index(m)])
            elif m.endswith("_meas") and m.removesuffix("_meas") in outputs:
                rows.append(C[outputs.index(m.removesuffix("_meas"))])
            else:
                raise InputError(
                    f"block {key!r} measures {m!r}; the {travel} rig's linear model has {states + outputs}"
                )
        M = np.array(rows).reshape(c.ny, n)
        S = np.zeros((len(channels), c.nu))
        for k, o in enumerate(c.outputs):
            S[channels.index(o), k] = 1.0
        blocks.append((c, M, S))
    nzs = [c.nz for c, _, _ in blocks]
    Ux = sum((S @ c.D[:, c.nr :] @ M for c, M, S in blocks), np.zeros((len(channels), n)))
    Uz = np.hstack([S @ c.H for c, _, S in blocks]) if sum(nzs) else np.zeros((len(channels), 0))
    top = np.hstack([Ad + Bd @ Ux, Bd @ Uz])
    rows_z = []
    start = 0
    for (c, M, S), nz in zip(blocks, nzs, strict=True):
        Gu = c.G[:, c.nr + c.ny :] @ S.T
        own = np.zeros((nz, Uz.shape[1]))
        own[:, start : start + nz] = c.Phi
        rows_z.append(np.hstack([c.G[:, c.nr : c.nr + c.ny] @ M + Gu @ Ux, own + Gu @ Uz]))
        start += nz
    Acl = np.vstack([top, *rows_z])
    poles = np.linalg.eigvals(Acl)
    return poles[np.argsort(-np.abs(poles), kind="stable")]
