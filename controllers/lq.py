"""The one controller layer: LQ servo, Kalman filter, DOFB and their discretisation on a MIMO plant.

Every design in :mod:`controllers` is made here. One record per law: the LQ servo
(:class:`controllers.regulator.LqServoDesign`) and the DOFB (:class:`controllers.output_feedback.DofbDesign`)
hold ``K`` as ``(inputs, states)`` whatever the plant. The report's per-axis designs
(:mod:`controllers.regulator`, :mod:`controllers.estimator`, :mod:`controllers.output_feedback`)
are the one-channel case (one input, one measured output, one tracked output); the free
rig's coupled designs (:mod:`controllers.coupled`) the two-channel case on the 8-state model.
The factory functions only check their arguments and name their signals.

Vectors
-------
On a :class:`Plant` with ``n`` states, ``nu`` inputs, ``ny`` measured outputs of which ``m`` are
tracked (:attr:`Plant.tracked`):

================  ==========  ==============================================================
vector            length      entries (unit)
================  ==========  ==============================================================
``x``             n           the plant's states, :attr:`Plant.states` (rad, rad/s)
``u``             nu          the plant's inputs, :attr:`Plant.inputs` (V, deviations)
``y``             ny          the measured outputs, :attr:`Plant.outputs` (rad)
``r``             m           one reference per tracked output (rad)
``xi``            m           the integrated errors, :math:`\\dot\\xi = r - C_{tr} x` (rad s)
``z``             n + m       the servo's augmented state ``[x, xi]``
``[x_hat, xi]``   n + m       the DOFB compensator's state (state units, rad s)
================  ==========  ==============================================================

python-control does the numerical work: :func:`control.lqr` with ``integral_action`` (the
augmentation), :func:`control.lqe` (the filter Riccati equation), :func:`control.c2d` (the
zero-order hold). What is hand-written is the block algebra of the DOFB compensator and
closed loop (the report's q7.m), written out because it is what the report teaches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers._checks import frozen, sorted_poles
from controllers.compensator import Compensator
from controllers.errors import DesignInputError

__all__ = [
    "Design",
    "FullState",
    "Gains",
    "Margins",
    "NamedSystem",
    "Plant",
    "Servo",
    "ServoAndFilter",
    "channel_index",
    "closed_around",
    "compensator_loop",
    "dofb_system",
    "error_dynamics",
    "input_loop",
    "kalman",
    "loop_margins",
    "named_plant",
    "one_channel_plant",
    "servo",
    "servo_closed_loop",
]


@dataclass(frozen=True, eq=False)
class NamedSystem:
    """A continuous, strictly proper linear model ``x' = A x + B u``, ``y = C x``, with named signals.

    The one record of a named linear model: a design's :class:`Plant` is one, and so is the rig's
    linearisation (:class:`heli_mj.linear.statespace.LinearModel`).

    Attributes
    ----------
    A : (n, n) array
    B : (n, nu) array
    C : (ny, n) array
    states, inputs, outputs : tuple of str
        The names of the entries of ``x``, ``u``, ``y``, in order.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def ss(self) -> control.StateSpace:
        """The model as a python-control ``StateSpace`` (``D = 0``) with its state, input and output names."""
        return control.ss(
            self.A,
            self.B,
            self.C,
            np.zeros((self.C.shape[0], self.B.shape[1])),
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )


@dataclass(frozen=True, eq=False)
class Plant(NamedSystem):
    """A design's plant: a :class:`NamedSystem` whose tracked outputs have references and integral action.

    Attributes
    ----------
    tracked : (m,) int array
        Rows of ``C`` (indices into :attr:`outputs`) with a reference and integral action.
    """

    tracked: NDArray[np.int64]

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def C_tracked(self) -> NDArray[np.float64]:
        """``(m, n)`` rows of ``C`` giving the tracked outputs."""
        return self.C[self.tracked, :]

    @property
    def input(self) -> str:
        """The one input's name (a one-channel plant)."""
        return self.inputs[0]

    @property
    def output(self) -> str:
        """The one measured output's name (a one-channel plant)."""
        return self.outputs[0]


def _matrices(plant: object) -> tuple[NDArray[np.float64], ...]:
    """``A, B, C`` of a continuous, strictly proper, finite ``control.StateSpace`` (else a named error)."""
    if not isinstance(plant, control.StateSpace):
        raise TypeError(f"plant must be a control.StateSpace (e.g. control.ss(A, B, C, 0)); got {type(plant).__name__}")
    if not control.isctime(plant, strict=True):
        raise DesignInputError(f"plant must be continuous-time (dt=0); got dt={plant.dt!r}")
    A, B, C, D = (np.array(m, dtype=np.float64) for m in (plant.A, plant.B, plant.C, plant.D))
    if np.any(D != 0.0):
        raise DesignInputError(f"plant must be strictly proper (D = 0); got D={D.tolist()!r}")
    for label, mat in (("A", A), ("B", B), ("C", C)):
        if not np.all(np.isfinite(mat)):
            raise DesignInputError(f"plant.{label} has non-finite entries: {mat.tolist()!r}")
    return A, B, C


def one_channel_plant(plant: object) -> Plant:
    """A SISO ``control.StateSpace`` as the one-channel :class:`Plant` (its output tracked).

    Raises
    ------
    TypeError
        ``plant`` is not a ``control.StateSpace``.
    DesignInputError
        It is discrete-time, has more than one input or output, no states, a non-zero ``D`` or
        non-finite entries.
    """
    A, B, C = _matrices(plant)
    assert isinstance(plant, control.StateSpace)
    if (plant.ninputs, plant.noutputs) != (1, 1):
        raise DesignInputError(
            f"plant must be SISO (1 input, 1 output); got {plant.ninputs} inputs and "
            f"{plant.noutputs} outputs: take one axis, e.g. model.subsystem('roll').ss()"
        )
    if plant.nstates < 1:
        raise DesignInputError(f"plant must have at least one state; got nstates={plant.nstates}")
    return Plant(
        A=frozen(A),
        B=frozen(B),
        C=frozen(C),
        states=tuple(plant.state_labels),
        inputs=(plant.input_labels[0],),
        outputs=(plant.output_labels[0],),
        tracked=frozen([0], dtype=np.int64),
    )


def _order(kind: str, labels: Sequence[str], names: Sequence[str]) -> list[int]:
    names = tuple(names)
    if len(set(names)) != len(names):
        raise DesignInputError(f"{kind} names {names!r} repeat a name; give each {kind[:-1]} once")
    if len(names) != len(labels) or set(names) != set(labels):
        raise DesignInputError(
            f"the plant's {kind} {tuple(labels)!r} are not the named {kind} {names!r}: the coupled design needs "
            f"exactly these (e.g. linearize(travel='free').model.ss())"
        )
    return [list(labels).index(nm) for nm in names]


def named_plant(
    plant: object, *, states: Sequence[str], inputs: Sequence[str], outputs: Sequence[str], tracked: Sequence[str]
) -> Plant:
    """A MIMO ``control.StateSpace`` as a :class:`Plant`, rows and columns permuted into the named order.

    The plant's state, input and output labels must be exactly ``states``, ``inputs`` and
    ``outputs`` (in any order), and ``outputs`` must include every name in ``tracked``.
    """
    A, B, C = _matrices(plant)
    assert isinstance(plant, control.StateSpace)
    ix = _order("states", plant.state_labels, states)
    iu = _order("inputs", plant.input_labels, inputs)
    iy = _order("outputs", plant.output_labels, outputs)
    outputs = tuple(outputs)
    missing = [o for o in tracked if o not in outputs]
    if missing:
        raise DesignInputError(
            f"outputs {outputs!r} lack the tracked output(s) {missing!r}; valid: include {', '.join(tracked)}"
        )
    return Plant(
        A=frozen(A[np.ix_(ix, ix)]),
        B=frozen(B[np.ix_(ix, iu)]),
        C=frozen(C[np.ix_(iy, ix)]),
        states=tuple(states),
        inputs=tuple(inputs),
        outputs=outputs,
        tracked=frozen([outputs.index(o) for o in tracked], dtype=np.int64),
    )


@dataclass(frozen=True)
class Margins:
    """Classical margins of a loop transfer function :math:`L(s)` (negative feedback).

    Attributes
    ----------
    gain_margin : float
        Factor by which the loop gain may change at the phase crossover (``inf``
        if the phase never crosses -180 deg; ``< 1`` is a gain-reduction margin).
    gain_margin_db : float
        ``20 log10(gain_margin)``, dB (``inf`` when ``gain_margin`` is).
    phase_margin_deg : float
        Phase margin, deg (``inf`` if ``|L|`` never crosses 1).
    phase_crossover_rad_s, gain_crossover_rad_s : float
        Frequencies of the two crossovers, rad/s (``nan`` where there is none).
    """

    gain_margin: float
    gain_margin_db: float
    phase_margin_deg: float
    phase_crossover_rad_s: float
    gain_crossover_rad_s: float


def loop_margins(*, loop: control.StateSpace) -> Margins:
    """Gain and phase margins of a SISO loop transfer function (``control.stability_margins``).

    .. math:: GM = \\frac{1}{|L(j\\omega_{pc})|},\\ \\angle L(j\\omega_{pc}) = -180^\\circ;
              \\qquad PM = 180^\\circ + \\angle L(j\\omega_{gc}),\\ |L(j\\omega_{gc})| = 1
    """
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(loop)
    gm = float(gm)
    gm_db = 20.0 * math.log10(gm) if math.isfinite(gm) and gm > 0.0 else math.inf
    return Margins(
        gain_margin=gm,
        gain_margin_db=gm_db,
        phase_margin_deg=float(pm),
        phase_crossover_rad_s=float(wpc),
        gain_crossover_rad_s=float(wgc),
    )


@dataclass(frozen=True, eq=False)
class Gains:
    """A design's gains, whatever its family (what a run's metadata records).

    Attributes
    ----------
    K : (nu, n + m) array
        State feedback on ``[x, xi]`` (``m = 0`` without integral action).
    L : (n, ny) array or None
        Estimator gain (output feedback only).
    Nbar : (nu, m) array or None
        Reference gain (the LQR with N-bar only).
    """

    K: NDArray[np.float64]
    L: NDArray[np.float64] | None = None
    Nbar: NDArray[np.float64] | None = None


@runtime_checkable
class Design(Protocol):
    """What every controller design is (per-axis and coupled): ask it, never switch on its type.

    ``plant`` is the plant it was made on; ``gains`` its :class:`Gains`; ``poles`` the closed
    loop's (rad/s, sorted), the union of ``regulator_poles`` and ``estimator_poles``; :meth:`margins` the loop-at-a-time margins at each plant input;
    :meth:`discretise` its discrete compensator at a period, the record the kernel flies.
    """

    @property
    def plant(self) -> Plant: ...

    @property
    def poles(self) -> NDArray[np.complex128]: ...

    @property
    def regulator_poles(self) -> NDArray[np.complex128]:
        """The state feedback's ``eig(A_aug - B_aug K)`` (rad/s, sorted)."""
        ...

    @property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """The estimator's ``eig(A - L C)`` (empty for a full-state law)."""
        ...

    @property
    def gains(self) -> Gains: ...

    def margins(self) -> tuple[Margins, ...]:
        """One :class:`Margins` per plant input, the loop broken there and the others closed."""
        ...

    def discretise(self, *, period: float) -> Compensator:
        """The design at period ``period`` (s) as a :class:`~controllers.compensator.Compensator`."""
        ...


# --------------------------------------------------------------------------- LQ servo


@dataclass(frozen=True, eq=False)
class Servo:
    """The LQ servo's solution on the augmented plant (see :func:`servo`).

    Attributes
    ----------
    K : (nu, n + m) array
        ``[K_x, K_i]``; row ``i`` is plant input ``i``.
    P : (n + m, n + m) array
        Riccati solution.
    poles : (n + m,) complex array
        ``eig(A_aug - B_aug K)``, rad/s, sorted.
    A_aug : (n + m, n + m) array
    B_aug : (n + m, nu) array
    B_ref : (n + m, m) array
        How ``r`` enters ``z'`` (``[0; I]``).
    """

    K: NDArray[np.float64]
    P: NDArray[np.float64]
    poles: NDArray[np.complex128]
    A_aug: NDArray[np.float64]
    B_aug: NDArray[np.float64]
    B_ref: NDArray[np.float64]


def servo(*, plant: Plant, Q: ArrayLike, R: ArrayLike, integral: bool = True, what: str) -> Servo:
    """The LQ servo: ``control.lqr(A, B, Q, R, integral_action=-C_tr)`` on ``z = [x, xi]``.

    .. math::

        \\dot\\xi = r - C_{tr} x, \\qquad
        \\dot z = \\underbrace{\\begin{bmatrix} A & 0 \\\\ -C_{tr} & 0 \\end{bmatrix}}_{A_{aug}} z
          + \\underbrace{\\begin{bmatrix} B \\\\ 0 \\end{bmatrix}}_{B_{aug}} u
          + \\underbrace{\\begin{bmatrix} 0 \\\\ I_m \\end{bmatrix}}_{B_r} r,

        u = -K z = -K_x x - K_i \\xi, \\qquad K = R^{-1} B_{aug}^T P, \\qquad
        A_{aug}^T P + P A_{aug} - P B_{aug} R^{-1} B_{aug}^T P + Q = 0

    minimising :math:`J = \\int (z^T Q z + u^T R u)\\,dt` (python-control's convention, no 1/2).
    The integrators give zero steady-state error to constant references on any plant the loop
    still stabilises. With ``integral=False`` there is no ``xi`` (``m = 0``): the plain LQR.

    Parameters
    ----------
    plant
        The plant (its :attr:`Plant.tracked` rows are integrated).
    Q
        ``(n + m, n + m)`` weight on ``z`` (``(n, n)`` without integral action).
    R
        ``(nu, nu)`` weight on ``u``.
    integral
        Augment with the integrators (the LQ servo) or not (the LQR).
    what
        Names the design in the error raised when the Riccati equation has no stabilising solution.
    """
    n, m, nu = plant.n, plant.tracked.size if integral else 0, plant.B.shape[1]
    Qm, Rm = np.atleast_2d(np.asarray(Q, dtype=np.float64)), np.atleast_2d(np.asarray(R, dtype=np.float64))
    kwargs = {"integral_action": -np.asarray(plant.C_tracked)} if m else {}
    A_aug = np.block([[plant.A, np.zeros((n, m))], [-plant.C_tracked[:m], np.zeros((m, m))]])
    B_aug = np.vstack([plant.B, np.zeros((m, nu))])
    _check_stabilisable(A=A_aug, B=B_aug, what=what)
    try:
        K, P, poles = control.lqr(plant.A, plant.B, Qm, Rm, **kwargs)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignInputError(f"{what}: the Riccati equation has no stabilising solution ({exc})") from exc
    B_ref = np.vstack([np.zeros((n, m)), np.eye(m)])
    return Servo(
        K=frozen(np.asarray(K, dtype=np.float64)),
        P=frozen(P),
        poles=sorted_poles(poles),
        A_aug=frozen(A_aug),
        B_aug=frozen(B_aug),
        B_ref=frozen(B_ref),
    )


def servo_closed_loop(
    *, plant: Plant, servo: Servo, references: Sequence[str], integrators: Sequence[str]
) -> control.StateSpace:
    """The full-state servo's closed loop: state ``z = [x, xi]``, inputs ``r``, outputs ``[y, u]``.

    .. math:: \\dot z = (A_{aug} - B_{aug} K) z + B_r r, \\qquad
              \begin{bmatrix} y \\ u \\end{bmatrix} = \begin{bmatrix} C & 0 \\ -K_x & -K_i \\end{bmatrix} z
    """
    p, K = plant, servo.K
    m = servo.B_ref.shape[1]
    ny = p.C.shape[0]
    return control.ss(
        servo.A_aug - servo.B_aug @ K,
        servo.B_ref,
        np.vstack([np.hstack([p.C, np.zeros((ny, m))]), -K]),
        np.zeros((ny + K.shape[0], m)),
        states=[*p.states, *integrators],
        inputs=list(references),
        outputs=[*p.outputs, *p.inputs],
    )


def channel_index(channel: int, inputs: Sequence[str]) -> int:
    """``channel`` as an index into the plant's ``inputs`` (else a named error listing the valid ones)."""
    if isinstance(channel, bool) or not isinstance(channel, int | np.integer) or not 0 <= channel < len(inputs):
        valid = " or ".join(f"{i} ({name})" for i, name in enumerate(inputs))
        raise DesignInputError(f"channel={channel!r} is not valid; valid: {valid}")
    return int(channel)


def input_loop(*, A: ArrayLike, B: ArrayLike, K: ArrayLike, channel: int, name: str) -> control.StateSpace:
    """State feedback ``u = -K z`` on ``z' = A z + B u`` broken at input ``channel``, the others closed.

    .. math:: L_i(s) = K_i \\left(sI - A + \\textstyle\\sum_{j \\ne i} B_j K_j\\right)^{-1} B_i

    (row ``i`` of ``K``, column ``i`` of ``B``; negative-feedback convention). With one input
    it is the classical :math:`L(s) = K (sI - A)^{-1} B`.
    """
    A, B, K = (np.atleast_2d(np.asarray(v, dtype=np.float64)) for v in (A, B, K))
    others = [j for j in range(B.shape[1]) if j != channel]
    Aj = A - B[:, others] @ K[others, :]
    return control.ss(Aj, B[:, [channel]], K[[channel], :], np.zeros((1, 1)), inputs=[name], outputs=["Kz"])


# --------------------------------------------------------------------------- Kalman filter


def kalman(
    *, plant: Plant, r_ww: ArrayLike, r_vv: ArrayLike, what: str, r_dd: ArrayLike = ()
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128]]:
    """The steady-state Kalman filter (LQE): ``control.lqe(A, I, C, Q_N, R_vv)``.

    .. math::

        \\dot x = A x + B (u + w), \\quad y = C x + v, \\qquad
        \\dot{\\hat x} = A \\hat x + B u + L (y - C \\hat x), \\quad L = P C^T R_{vv}^{-1},

        A P + P A^T - P C^T R_{vv}^{-1} C P + Q_N = 0, \\qquad
        Q_N = \\tfrac12\\left(B R_{ww} B^T + (B R_{ww} B^T)^T\\right)

    with :math:`R_{ww} = \\mathrm{diag}(r_{ww})` on the inputs and
    :math:`R_{vv} = \\mathrm{diag}(r_{vv})` on the measured outputs; the error
    :math:`e = x - \\hat x` obeys :math:`\\dot e = (A - LC) e`. :math:`Q_N` is passed with the
    noise input matrix ``G = I`` and symmetrised exactly (python-control refuses a covariance
    that is not exactly symmetric). With ``r_dd`` (a :func:`disturbance_model`'s plant) the last
    ``len(r_dd)`` states are input disturbances ``d' = w_d`` of intensity ``diag(r_dd)``, added to
    :math:`Q_N`'s last diagonal entries.

    Returns
    -------
    L : (n, ny) array
    P : (n, n) array
        Steady-state error covariance.
    QN : (n, n) array
    poles : (n,) complex array
        ``eig(A - L C)``, sorted.
    """
    ww, vv = np.asarray(r_ww, dtype=np.float64).reshape(-1), np.asarray(r_vv, dtype=np.float64).reshape(-1)
    qn = plant.B @ np.diag(ww) @ plant.B.T
    qn = (qn + qn.T) / 2.0
    dd = np.asarray(r_dd, dtype=np.float64).reshape(-1)
    if dd.size:
        qn[plant.n - dd.size :, plant.n - dd.size :] += np.diag(dd)
    try:
        L, P, poles = control.lqe(plant.A, np.eye(plant.n), plant.C, qn, np.diag(vv))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignInputError(f"{what}: the filter Riccati equation has no stabilising solution ({exc})") from exc
    return frozen(np.asarray(L, dtype=np.float64)), frozen(P), frozen(qn), sorted_poles(poles)


def disturbance_model(plant: Plant) -> Plant:
    """``plant`` with a constant disturbance on each input as further states, the estimator's model of it.

    .. math::

        \\begin{bmatrix} \\dot x \\\\ \\dot d \\end{bmatrix} =
        \\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix}
        \\begin{bmatrix} x \\\\ d \\end{bmatrix} + \\begin{bmatrix} B \\\\ 0 \\end{bmatrix} u, \\qquad
        y = \\begin{bmatrix} C & 0 \\end{bmatrix} \\begin{bmatrix} x \\\\ d \\end{bmatrix}

    so a steady thrust or trim error ``d`` (V, one per input, named ``d_<input>``) is estimated instead of
    staying in the innovation ``y - C x_hat``.
    """
    n, nu, ny = plant.n, plant.B.shape[1], plant.C.shape[0]
    return Plant(
        A=frozen(np.block([[plant.A, plant.B], [np.zeros((nu, n + nu))]])),
        B=frozen(np.vstack([plant.B, np.zeros((nu, nu))])),
        C=frozen(np.hstack([plant.C, np.zeros((ny, nu))])),
        states=(*plant.states, *(f"d_{u}" for u in plant.inputs)),
        inputs=plant.inputs,
        outputs=plant.outputs,
        tracked=plant.tracked,
    )


def error_dynamics(*, plant: Plant, L: ArrayLike) -> control.StateSpace:
    """``e' = (A - L C) e`` with output ``C e`` (no input; for initial-condition responses)."""
    ny = plant.C.shape[0]
    return control.ss(
        plant.A - np.asarray(L) @ plant.C,
        np.zeros((plant.n, 1)),
        plant.C,
        np.zeros((ny, 1)),
        states=[f"e_{s}" for s in plant.states],
        inputs=["none"],
        outputs=[f"e_{o}" for o in plant.outputs],
    )


# --------------------------------------------------------------------------- DOFB


def dofb_system(
    *,
    plant: Plant,
    K: ArrayLike,
    L: ArrayLike,
    references: Sequence[str],
    integrators: Sequence[str],
    measured: Sequence[str],
    model: Plant | None = None,
) -> tuple[control.StateSpace, control.StateSpace]:
    """The DOFB compensator and its closed loop with the plant (block algebra written out, q7.m).

    ``model`` is the estimator's model of the plant (default ``plant``; :func:`disturbance_model`'s, whose
    disturbance states ``K`` does not feed back: their columns of ``K_x`` are 0); the equations below are
    written for ``model = plant``, and the closed loop is always the compensator around ``plant``.

    Compensator, state :math:`[\\hat x, \\xi]`, inputs :math:`[r, y]`, output :math:`u`:

    .. math::

        \\dot{\\hat x} = (A - B K_x - L C) \\hat x - B K_i \\xi + L y, \\qquad
        \\dot\\xi = r - S y, \\qquad u = -K_x \\hat x - K_i \\xi

    (``S`` selects the tracked outputs from ``y``, :math:`S C = C_{tr}`). Closed loop, state
    :math:`[x, \\hat x, \\xi]`, whose poles are the servo's and the filter's (separation):

    .. math::

        \\frac{d}{dt}\\begin{bmatrix} x \\\\ \\hat x \\\\ \\xi \\end{bmatrix} =
        \\begin{bmatrix} A & -B K_x & -B K_i \\\\
                         L C & A - B K_x - L C & -B K_i \\\\
                         -C_{tr} & 0 & 0 \\end{bmatrix}
        \\begin{bmatrix} x \\\\ \\hat x \\\\ \\xi \\end{bmatrix} +
        \\begin{bmatrix} 0 \\\\ 0 \\\\ I_m \\end{bmatrix} r

    Returns
    -------
    compensator : control.StateSpace
        States ``[<state>_hat, *integrators]``, inputs ``[*references, *measured]``, outputs
        the plant's inputs.
    closed_loop : control.StateSpace
        States ``[x, x_hat, xi]``, inputs ``references``, outputs ``[*plant.outputs, *plant.inputs]``.
    """
    p = plant
    e = p if model is None else model  # what the estimator models
    n, m, ny, nu = e.n, p.tracked.size, p.C.shape[0], p.B.shape[1]
    A, B, C = e.A, e.B, e.C
    K, L = np.asarray(K, dtype=np.float64), np.asarray(L, dtype=np.float64)
    Kx, Ki = K[:, :n], K[:, n:]
    S = np.zeros((m, ny))
    S[np.arange(m), p.tracked] = 1.0
    Ac = np.block([[A - B @ Kx - L @ C, -B @ Ki], [np.zeros((m, n)), np.zeros((m, m))]])
    Bc = np.block([[np.zeros((n, m)), L], [np.eye(m), -S]])
    Cc = np.hstack([-Kx, -Ki])
    comp_states = [*(f"{s}_hat" for s in e.states), *integrators]
    compensator = control.ss(
        Ac, Bc, Cc, np.zeros((nu, m + ny)), states=comp_states, inputs=[*references, *measured], outputs=list(p.inputs)
    )
    # State [x, x_hat, xi]: x' = A_p x + B_p u, u = Cc [x_hat; xi], [x_hat; xi]' = Ac [x_hat; xi] + Bc [r; C_p x].
    Acl = np.block([[p.A, p.B @ Cc], [Bc[:, m:] @ p.C, Ac]])
    Bcl = np.vstack([np.zeros((p.n, m)), Bc[:, :m]])
    Ccl = np.vstack([np.hstack([p.C, np.zeros((ny, n + m))]), np.hstack([np.zeros((nu, p.n)), Cc])])
    closed_loop = control.ss(
        Acl,
        Bcl,
        Ccl,
        np.zeros((ny + nu, m)),
        states=[*p.states, *comp_states],
        inputs=list(references),
        outputs=[*p.outputs, *p.inputs],
    )
    return compensator, closed_loop


class FullState:
    """What a full-state design (LQR, LQ servo) says of its poles: they are the regulator's.

    A mixin for the dataclasses holding ``poles``: no estimator, so its poles are empty.
    """

    poles: NDArray[np.complex128]

    @property
    def regulator_poles(self) -> NDArray[np.complex128]:
        """:attr:`poles` (full state: the closed loop is the state feedback's), rad/s."""
        return self.poles

    @property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """Empty (full state: no estimator)."""
        return np.zeros(0, dtype=np.complex128)


class ServoAndFilter:
    """What an output-feedback design reads off its two halves, ``servo`` and ``estimator``.

    A mixin for the dataclasses that hold them (the DOFB record, a given controller's gains): the
    regulator's poles ``eig(A_aug - B_aug K)`` and the filter's ``eig(A - L C)`` (the DOFB's closed-loop
    poles are both, by separation). Each gives its filter gain ``L`` as ``(n, ny)`` itself.
    """

    servo: Any
    estimator: Any

    @property
    def regulator_poles(self) -> NDArray[np.complex128]:
        """The servo's ``eig(A_aug - B_aug K)``, rad/s."""
        return self.servo.poles

    @property
    def estimator_poles(self) -> NDArray[np.complex128]:
        """The filter's ``eig(A - L C)``, rad/s."""
        return self.estimator.poles


def compensator_loop(*, plant: Plant, compensator: control.StateSpace, channel: int, name: str) -> control.StateSpace:
    """A strictly proper compensator around ``plant``, broken at plant input ``channel`` (``r = 0``).

    State ``[x, z]``; input ``v`` into plant input ``channel``; output ``-u_channel`` as the
    compensator computes it, so closing ``v = u_channel`` is negative feedback on
    :math:`L_i(s)`; the plant's other inputs are the compensator's own.
    """
    p = plant
    Ac, Bc, Cc = (np.asarray(mat, dtype=np.float64) for mat in (compensator.A, compensator.B, compensator.C))
    Bcy = Bc[:, p.tracked.size :]
    others = [j for j in range(p.B.shape[1]) if j != channel]
    A = np.block([[p.A, p.B[:, others] @ Cc[others, :]], [Bcy @ p.C, Ac]])
    B = np.vstack([p.B[:, [channel]], np.zeros((Ac.shape[0], 1))])
    C = np.hstack([np.zeros((1, p.n)), -Cc[[channel], :]])
    return control.ss(A, B, C, np.zeros((1, 1)), inputs=[p.inputs[channel]], outputs=[name])


def closed_around(*, plant: Plant, compensator: control.StateSpace) -> control.StateSpace:
    """A strictly proper compensator (inputs ``[r, y]``) closed around ``plant`` (e.g. designed on nominal, flown on worst).

    .. math::

        \\frac{d}{dt}\\begin{bmatrix} x \\\\ z \\end{bmatrix} =
        \\begin{bmatrix} A_p & B_p C_c \\\\ B_{cy} C_p & A_c \\end{bmatrix}
        \\begin{bmatrix} x \\\\ z \\end{bmatrix} +
        \\begin{bmatrix} 0 \\\\ B_{cr} \\end{bmatrix} r

    (``B_cr``, ``B_cy`` the compensator's reference and measurement columns). States
    ``[x, z]``, inputs the compensator's references, outputs ``[*plant.outputs, *plant.inputs]``.
    """
    p = plant
    Ac, Bc, Cc = (np.asarray(mat, dtype=np.float64) for mat in (compensator.A, compensator.B, compensator.C))
    m, ny, n, nu = p.tracked.size, p.C.shape[0], p.n, p.B.shape[1]
    A = np.block([[p.A, p.B @ Cc], [Bc[:, m:] @ p.C, Ac]])
    B = np.vstack([np.zeros((n, m)), Bc[:, :m]])
    C = np.vstack([np.hstack([p.C, np.zeros((ny, Ac.shape[0]))]), np.hstack([np.zeros((nu, n)), Cc])])
    return control.ss(
        A,
        B,
        C,
        np.zeros((ny + nu, m)),
        states=[*p.states, *compensator.state_labels],
        inputs=list(compensator.input_labels[:m]),
        outputs=[*p.outputs, *p.inputs],
    )


def _check_stabilisable(*, A: NDArray[np.float64], B: NDArray[np.float64], what: str) -> None:
    """Refuse a pair ``(A, B)`` no feedback stabilises (PBH test): some mode with ``Re(lambda) >= 0`` has
    ``rank [lambda I - A, B] < n`` (an input matrix of zeros, say, with integral action)."""
    n = A.shape[0]
    scale = max(1.0, float(np.max(np.abs(A))), float(np.max(np.abs(B))) if B.size else 1.0)
    for lam in np.linalg.eigvals(A):
        if lam.real >= -1e-9:
            pbh = np.hstack([lam * np.eye(n) - A, B.astype(complex)])
            if np.linalg.matrix_rank(pbh, tol=1e-9 * scale) < n:
                raise DesignInputError(
                    f"{what}: the Riccati equation has no stabilising solution: the plant is not stabilisable, "
                    f"its mode at {lam.real:.4g}{lam.imag:+.4g}j (with integral action: an integrator's) cannot be "
                    "moved by any input; valid: a plant whose every unstable mode the input reaches (a rig whose "
                    "thrust has a non-zero slope at the design point)"
                )
