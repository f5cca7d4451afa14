"""A scheduled compensator: records made at a grid of operating points, blended on one reference.

A design made at one trim holds only near it; the rig's travel loop, for one, loses its damping as the
boom leaves level (the hover thrust, and with it the roll-to-travel gain, changes with pitch). A
:class:`Schedule` keeps one :class:`~controllers.compensator.Compensator` per grid point ``s_i`` of a
scheduling variable, each made about its own trim and carried into the loop's coordinates
(:meth:`Compensator.about`: its trim feed-forward in ``h_0``, its state shifted so that an estimate
means the same at every point). The scheduling variable is one of the records' references ``r_s``
(the rig's pitch reference: known ahead, noise-free, and it moves the point only when the user
commands it) passed through :attr:`Schedule.smoothing` (:mod:`controllers.smoothing`: the expected pitch
``s_e``, where the loop's model puts the boom; re-blended per blend step). At each control tick the record
flown is the linear blend of the two neighbours:

.. math::

    s = \\mathrm{clip}(s_e, s_0, s_{n-1}), \\qquad s_i \\le s \\le s_{i+1}, \\qquad
    \\alpha = \\frac{s - s_i}{s_{i+1} - s_i}, \\qquad
    M(s) = (1 - \\alpha) M_i + \\alpha M_{i+1}

for every matrix and offset ``M`` of the record (``Phi``, ``G``, ``H``, ``D``, ``Z0``, ``h_0``, ``g_0``,
``s_0``; the freeze pattern is the same at every point). On a grid point the record flown is that
point's, exactly (``alpha`` is 0 or 1).

**Bumpless transfer.** Where the blend changes between ticks (the reference stepped or ramps), the
states :attr:`Schedule.bumpless` (the integrators, one per output channel) are re-solved so that the
output of this tick is what the previous tick's record gives on this tick's inputs, plus the change
of the trim feed-forward ``u*`` (:attr:`Schedule.feedforward`, blended as the records are):

.. math::

    H_B(s') z_B' = u(s) + u^*(s') - u^*(s) - D(s') w - h_0(s') - H_{\\bar B}(s') z_{\\bar B}, \\qquad
    u(s) = H(s) z + D(s) w + h_0(s)

(``B`` the bumpless states, ``H_B`` their columns of ``H``: ``-K_i``, square and invertible). A point
change moves the voltage by the trim's difference between the points and nothing else (the gains'
change and the new point's state offsets move none of it): the jump is bounded by
``|u*(s') - u*(s)|``, the new trim is applied at once, and the integrators carry only what the trims
do not. The one implementation flown is the compiled tick
(:mod:`heli_mj.sim.tick`); :meth:`Schedule.at` and :meth:`Schedule.transfer` are its equations in
NumPy, for tests and for readers of an exported schedule.

Vectors
-------
``grid`` ``(n,)``: the scheduling variable at each point, in its reference's unit (rad), strictly
increasing; ``points[i]``: the record made about ``grid[i]``; ``bumpless``: indices into ``z``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen
from controllers.compensator import Compensator
from controllers.errors import DesignInputError
from controllers.lq import Design, Gains, Margins, Plant
from controllers.smoothing import PASS_THROUGH, smoothing_filter

__all__ = ["BLENDED", "OperatingPoint", "Schedule", "ScheduledDesign", "integrator_states", "schedule"]

#: The record fields a schedule blends between grid points (the freeze pattern and the names are shared).
BLENDED = ("Phi", "G", "H", "D", "Z0", "output_offset", "update_offset", "start_offset")


@dataclass(frozen=True, eq=False)
class Schedule:
    """Compensator records at a grid of one reference's values, blended linearly (module notes).

    Attributes
    ----------
    variable : str
        The loop's reference scheduled on (e.g. ``pitch``; the records need not follow it: a roll loop
        scheduled on the pitch reference).
    grid : (n,) array
        Its value at each point (the reference's unit, rad), strictly increasing, ``n >= 1``.
    points : tuple of Compensator
        One record per grid point, in the loop's coordinates (:meth:`Compensator.about`): the same
        period, names, shapes and freeze pattern.
    bumpless : tuple of int
        The states re-solved when the blend changes (one per output channel; their columns of ``H``
        invertible at every point).
    feedforward : (n, nu) array
        Each point's trim input in the loop's coordinates (V): what a point change moves the output by.
    smoothing : (10,) array
        The filter from the reference to the value blended at, packed ``[F (2x2, row-major), g (2), x* (2), snap,
        blend step]``
        (:mod:`controllers.smoothing`: the expected pitch); default :data:`~controllers.smoothing.PASS_THROUGH`,
        the reference itself.
    """

    variable: str
    grid: NDArray[np.float64]
    points: tuple[Compensator, ...]
    bumpless: tuple[int, ...]
    feedforward: NDArray[np.float64]
    smoothing: NDArray[np.float64] = field(default_factory=lambda: np.array(PASS_THROUGH))

    def __post_init__(self) -> None:
        pts = tuple(self.points)
        if not pts or not all(isinstance(p, Compensator) for p in pts):
            raise DesignInputError("points must be one or more Compensator records")
        grid = np.asarray(self.grid, dtype=np.float64).reshape(-1)
        if grid.size != len(pts) or not np.isfinite(grid).all() or (np.diff(grid) <= 0).any():
            raise DesignInputError(
                f"grid={grid.tolist()!r} is not valid; valid: {len(pts)} finite values, strictly increasing"
            )
        first = pts[0]
        if not isinstance(self.variable, str) or not self.variable.isidentifier():
            raise DesignInputError(f"variable={self.variable!r} is not valid; valid: a reference's name, e.g. 'pitch'")
        same = ("period", "measures", "references", "outputs", "states", "estimate", "estimates")
        for i, p in enumerate(pts[1:], start=1):
            for name in same:
                if getattr(p, name) != getattr(first, name):
                    raise DesignInputError(f"points[{i}].{name}={getattr(p, name)!r} differs from points[0]'s")
            if not np.array_equal(p.freeze, first.freeze):
                raise DesignInputError(f"points[{i}].freeze differs from points[0]'s; a schedule shares one pattern")
        bump = tuple(int(b) for b in self.bumpless)
        if len(bump) != first.nu or len(set(bump)) != len(bump) or any(not 0 <= b < first.nz for b in bump):
            raise DesignInputError(
                f"bumpless={bump!r} is not valid; valid: {first.nu} distinct state indices (0 .. {first.nz - 1}), "
                "one per output channel"
            )
        for i, p in enumerate(pts):
            hb = p.H[:, list(bump)]
            if abs(np.linalg.det(hb)) < 1e-12 * max(1.0, float(np.abs(hb).max()) ** len(bump)):
                raise DesignInputError(
                    f"points[{i}]: H's columns {bump!r} are singular; the bumpless states must drive every channel"
                )
        ff = np.asarray(self.feedforward, dtype=np.float64)
        if ff.shape != (len(pts), first.nu) or not np.isfinite(ff).all():
            raise DesignInputError(f"feedforward has shape {ff.shape}; expected ({len(pts)}, {first.nu}), finite")
        sm = np.asarray(self.smoothing, dtype=np.float64)
        if (
            sm.shape != (len(PASS_THROUGH),)
            or not np.isfinite(sm).all()
            or np.abs(np.linalg.eigvals(sm[:4].reshape(2, 2))).max() >= 1.0
        ):
            raise DesignInputError(
                f"smoothing={sm.tolist()!r} is not valid; valid: 10 finite values [F (2x2), g (2), x* (2), snap, blend step], F stable "
                "(controllers.smoothing)"
            )
        object.__setattr__(self, "smoothing", frozen(sm))
        object.__setattr__(self, "grid", frozen(grid))
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "bumpless", bump)
        object.__setattr__(self, "feedforward", frozen(ff))

    # The record's names and sizes, shared by every point (so a loop binds a schedule as it binds a record).
    @property
    def period(self) -> float:
        """``T``, s."""
        return self.points[0].period

    @property
    def references(self) -> tuple[str, ...]:
        """The references' names."""
        return self.points[0].references

    @property
    def measures(self) -> tuple[str, ...]:
        """The measured signals' names."""
        return self.points[0].measures

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output channels' names."""
        return self.points[0].outputs

    @property
    def estimates(self) -> tuple[str, ...]:
        """The plant states the estimate holds."""
        return self.points[0].estimates

    @property
    def estimate(self) -> tuple[int, ...]:
        """Indices into ``z`` of the estimate."""
        return self.points[0].estimate

    @property
    def states(self) -> tuple[str, ...]:
        """The names of ``z``'s entries."""
        return self.points[0].states

    @property
    def nz(self) -> int:
        """Length of ``z``."""
        return self.points[0].nz

    @property
    def nu(self) -> int:
        """Output channels."""
        return self.points[0].nu

    def weights(self, value: float) -> tuple[int, float]:
        """``(i, alpha)``: the blend at ``value`` is ``(1 - alpha) points[i] + alpha points[i + 1]`` (clipped)."""
        g = self.grid
        if not math.isfinite(value):
            raise DesignInputError(f"value={value!r} must be finite")
        if g.size == 1 or value <= g[0]:
            return 0, 0.0
        if value >= g[-1]:
            return g.size - 2, 1.0
        i = int(np.searchsorted(g, value, side="right")) - 1
        return i, float((value - g[i]) / (g[i + 1] - g[i]))

    def trim(self, value: float) -> NDArray[np.float64]:
        """The trim feed-forward ``u*`` at ``value`` (V, ``(nu,)``), blended as the records are."""
        i, a = self.weights(float(value))
        ff = self.feedforward
        return ff[i] if a == 0.0 else (1.0 - a) * ff[i] + a * ff[i + 1]

    def at(self, value: float) -> Compensator:
        """The record flown where the scheduling variable is ``value``: the blend of its neighbours."""
        i, a = self.weights(float(value))
        if a == 0.0:
            return self.points[i]
        if a == 1.0:
            return self.points[i + 1]
        p, q = self.points[i], self.points[i + 1]
        return replace(p, **{f: (1.0 - a) * getattr(p, f) + a * getattr(q, f) for f in BLENDED})

    def transfer(self, *, z: ArrayLike, r: ArrayLike, y: ArrayLike, old: float, new: float) -> NDArray[np.float64]:
        """The state after the blend moves from ``old`` to ``new`` at a tick with inputs ``r``, ``y``.

        The :attr:`bumpless` entries re-solved so ``at(new).output(z', r, y) == at(old).output(z, r, y) +
        trim(new) - trim(old)`` (module notes); the others kept.
        """
        z = np.array(z, dtype=np.float64)
        a, b = self.at(old), self.at(new)
        u = np.atleast_1d(a.output(z=z, r=r, y=y)) + self.trim(new) - self.trim(old)
        bump = list(self.bumpless)
        rest = [j for j in range(self.nz) if j not in self.bumpless]
        rhs = u - b.D @ np.concatenate([np.atleast_1d(r), np.atleast_1d(y)]) - b.output_offset - b.H[:, rest] @ z[rest]
        z[bump] = np.linalg.solve(b.H[:, bump], rhs)
        return z


def integrator_states(comp: Compensator) -> tuple[int, ...]:
    """The states a record holds while a channel saturates (its integrators): a schedule's bumpless states."""
    return tuple(int(i) for i in np.flatnonzero(comp.freeze.any(axis=1)))


def schedule(
    *,
    variable: str,
    grid: Sequence[float],
    points: Sequence[Compensator],
    feedforward: ArrayLike,
    smoothing: ArrayLike = PASS_THROUGH,
) -> Schedule:
    """A :class:`Schedule` whose bumpless states are the records' integrators (:func:`integrator_states`).

    Raises
    ------
    DesignInputError
        Records without one integrator per channel (an LQR with N-bar has none: its switch cannot be
        made bumpless), or any check of :class:`Schedule`.
    """
    pts = tuple(points)
    if not pts:
        raise DesignInputError("points must be one or more Compensator records")
    bump = integrator_states(pts[0])
    if len(bump) != pts[0].nu:
        raise DesignInputError(
            f"the records have {len(bump)} integrators for {pts[0].nu} output channels; a scheduled design needs one "
            "per channel to change points without a bump (valid: LQ servo and DOFB designs, not an LQR with N-bar)"
        )
    return Schedule(
        variable=variable,
        grid=np.asarray(grid, dtype=np.float64),
        points=pts,
        bumpless=bump,
        feedforward=np.asarray(feedforward, dtype=np.float64),
        smoothing=np.asarray(smoothing, dtype=np.float64),
    )


@dataclass(frozen=True)
class OperatingPoint:
    """A design's operating point in the loop's coordinates, by signal name (see :meth:`Compensator.about`).

    Attributes
    ----------
    references : dict of str to float
        The references there (rad), e.g. ``{"pitch": 0.17}``.
    signals : dict of str to float
        The measured signals and plant states there (their units), deviations from the loop's point.
    outputs : dict of str to float
        The trim inputs there less the loop's (V): the point's feed-forward.
    """

    references: Mapping[str, float] = field(default_factory=dict)
    signals: Mapping[str, float] = field(default_factory=dict)
    outputs: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class ScheduledDesign:
    """One design per grid point of a scheduling reference, each made at its own trim; flown as a :class:`Schedule`.

    It is a :class:`controllers.lq.Design`: :attr:`plant`, :attr:`gains`, :attr:`poles` and :meth:`margins` are
    those of the point at the loop's operating point (:attr:`home`; every point's are in :attr:`designs`), and
    :meth:`discretise` gives the :class:`Schedule` of every point's record carried into the loop's coordinates.

    Attributes
    ----------
    variable : str
        The reference scheduled on (its name in the discrete records, e.g. ``pitch``).
    grid : (n,) array
        The scheduling variable at each point (rad), strictly increasing.
    designs : tuple of Design
        The design made at each point.
    points : tuple of OperatingPoint
        Each point in the loop's coordinates.
    home : int
        The point at the loop's operating point (its scheduling value nearest 0).
    names : dict
        Renames applied to each point's record before it is carried (``Compensator.named`` keywords;
        empty for records named for the rig already).
    smoothing_model : tuple of two tuples of complex
        The expected-pitch model's poles (rad/s) and residues (:func:`controllers.smoothing.dominant_modes` of
        the pitch loop), discretised with the records; empty: scheduled on the reference itself.
    """

    variable: str
    grid: NDArray[np.float64]
    designs: tuple[Design, ...]
    points: tuple[OperatingPoint, ...]
    names: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    smoothing_model: tuple[tuple[complex, ...], tuple[complex, ...]] = ((), ())

    def __post_init__(self) -> None:
        grid = np.asarray(self.grid, dtype=np.float64).reshape(-1)
        if not (grid.size == len(self.designs) == len(self.points)) or grid.size == 0:
            raise DesignInputError(
                f"grid has {grid.size} points, designs {len(self.designs)}, points {len(self.points)}; give one each"
            )
        object.__setattr__(self, "grid", frozen(grid))
        object.__setattr__(self, "designs", tuple(self.designs))
        object.__setattr__(self, "points", tuple(self.points))

    @property
    def home(self) -> int:
        """Index of the point nearest the loop's operating point (scheduling value 0)."""
        return int(np.argmin(np.abs(self.grid)))

    @property
    def plant(self) -> Plant:
        """The home point's plant."""
        return self.designs[self.home].plant

    @property
    def poles(self) -> NDArray[np.complex128]:
        """The home point's closed-loop poles (rad/s)."""
        return self.designs[self.home].poles

    @property
    def regulator_poles(self) -> NDArray[np.complex128]:
        """The home point's state-feedback poles (rad/s)."""
        return self.designs[self.home].regulator_poles

    @property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """The home point's estimator poles (rad/s)."""
        return self.designs[self.home].estimator_poles

    @property
    def gains(self) -> Gains:
        """The home point's gains."""
        return self.designs[self.home].gains

    def margins(self) -> tuple[Margins, ...]:
        """The home point's loop-at-a-time margins."""
        return self.designs[self.home].margins()

    def record(self, *, index: int, period: float) -> Compensator:
        """Point ``index``'s record at period ``T``, named (:attr:`names`) and carried into the loop's coordinates."""
        comp = self.designs[index].discretise(period=period)
        if self.names:
            nm = self.names
            comp = comp.named(
                references=nm.get("references"),
                outputs=nm.get("outputs"),
                measures={k: v for k, v in nm.get("measures", {}).items() if k in comp.measures},
                estimates={k: v for k, v in nm.get("estimates", {}).items() if k in comp.estimates},
            )
        pt = self.points[index]
        return comp.about(
            references={k: v for k, v in pt.references.items() if k in comp.references},
            signals={k: v for k, v in pt.signals.items() if k in comp.measures or k in comp.estimates},
            outputs={k: v for k, v in pt.outputs.items() if k in comp.outputs},
        )

    @property
    def closed_loop(self) -> object:
        """The home point's linear closed loop (what a run's linear prediction is made on)."""
        return self.designs[self.home].closed_loop  # type: ignore[attr-defined]

    def discretise(self, *, period: float) -> Schedule:
        """Every point's record at period ``T`` (:meth:`record`) as one :class:`Schedule` on :attr:`variable`."""
        recs = [self.record(index=i, period=period) for i in range(self.grid.size)]
        ff = [[float(p.outputs.get(o, 0.0)) for o in recs[0].outputs] for p in self.points]
        poles, residues = self.smoothing_model
        sm = smoothing_filter(poles=tuple(poles), residues=tuple(residues), period=period)
        return schedule(variable=self.variable, grid=self.grid.tolist(), points=recs, feedforward=ff, smoothing=sm)
