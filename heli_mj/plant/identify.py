"""Identification: fit a rig's parameters to a recorded run by least squares on the simulated trajectory.

The run is a :class:`~heli_mj.logs.Run` (read from a log by :mod:`heli_mj.logs`: heli-mj's own CSV, whose
columns :data:`REQUIRED_COLUMNS` are, or a rig's ``.csv``, ``.mat``, ``.parquet`` log):

==================  =====  ===============================================================
column              unit   meaning
==================  =====  ===============================================================
``time_s``          s      sample time, uniform spacing, a whole number of physics steps
``roll_meas_deg``   deg    measured roll (encoder), the fitted output
``pitch_meas_deg``  deg    measured pitch (encoder), the fitted output
``V_front``         V      front rotor voltage applied over the sample (zero-order hold)
``V_back``          V      back rotor voltage applied over the sample
==================  =====  ===============================================================

The rig is replayed open loop from the first sample (rates zero, each rotor at the steady state of its first
voltage, travel at zero) with the recorded voltages; :func:`identify` minimises the roll and pitch residuals
(rad) over the chosen :class:`~heli_mj.plant.params.Params` fields (and a curve rig's curve fields,
:mod:`heli_mj.plant.curve_fields`) with ``scipy.optimize.least_squares``, and
gives each estimate a 95 % confidence interval that holds under the encoders' correlated errors (the sandwich of
:mod:`heli_mj.plant.fit_intervals`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import scipy.optimize
import scipy.stats
from numpy.typing import NDArray

from heli_mj.budget import check_replay
from heli_mj.errors import InputError
from heli_mj.files import check_stop
from heli_mj.logs import MIN_SAMPLES, Run, RunFileError, read_log
from heli_mj.plant import names
from heli_mj.plant.curve_fields import check_together, curve_fields, is_curve_field, unseen, with_curves
from heli_mj.plant.fit_check import AXES, FitCheck, NoiseFloor, check_fit, estimated_floor
from heli_mj.plant.fit_intervals import sandwich_intervals, sensor_intervals
from heli_mj.plant.model import Travel, build_model, indices, step
from heli_mj.plant.params import LAG_FIELDS, RIG_FIELDS, Params
from heli_mj.plant.thrust_curve import model_curves

__all__ = [
    "MIN_SAMPLES",
    "REQUIRED_COLUMNS",
    "Fit",
    "Progress",
    "Run",
    "RunFileError",
    "fit_fields",
    "identify",
    "read_run",
    "replay",
]

#: The columns of a heli-mj run's CSV identification reads (other logs: :mod:`heli_mj.logs`).
REQUIRED_COLUMNS: tuple[str, ...] = ("time_s", "roll_meas_deg", "pitch_meas_deg", "V_front", "V_back")


def read_run(path: str | Path, *, step: float | None = None) -> Run:
    """Read a run log (a heli-mj run's CSV, or any log :func:`heli_mj.logs.read_log` reads by its built-in
    names; ``step``: resample uneven time stamps to whole physics steps, s); :class:`RunFileError` naming a
    missing column, a bad row, too few samples, or uneven time stamps without ``step``."""
    log = read_log(path, step=step)
    if not log.uniform:
        raise RunFileError(f"run file {path}: time stamps are uneven; give step= (the physics step) to resample")
    return log.run


def replay(
    *,
    params: Params,
    run: Run,
    model: mujoco.MjModel | None = None,
    travel: Travel,
    initial: tuple[float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The rig's roll and pitch (rad) at the run's sample times, flown open loop with the run's voltages.

    ``travel`` is the rig the run was recorded on (``"free"`` or ``"locked"``, required): the travel joint's
    inertia and coupling change roll and pitch, so a run must be replayed on its own rig. The replay
    starts at rest at ``initial`` (roll, pitch in rad; default the run's first measured angles).
    """
    m = model if model is not None else build_model(params=params, travel=travel, scene=False)
    per_sample = round(run.dt / m.opt.timestep)
    if per_sample < 1 or abs(per_sample * m.opt.timestep - run.dt) > 1e-9:
        raise RunFileError(f"the run's sample time {run.dt:g} s is not a whole number of {m.opt.timestep:g} s steps")
    idx = indices(m)
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, idx.key_hover)
    data.qpos[:] = 0.0
    roll0, pitch0 = initial if initial is not None else (run.roll[0], run.pitch[0])
    data.qpos[idx.qpos[names.JOINT_ROLL]] = roll0
    data.qpos[idx.qpos[names.JOINT_PITCH]] = pitch0
    data.qvel[:] = 0.0
    for k, v in zip(idx.rotor_act, (run.V_front[0], run.V_back[0]), strict=True):
        if m.na:
            data.act[k] = v
    qr, qp = idx.qpos[names.JOINT_ROLL], idx.qpos[names.JOINT_PITCH]
    cf, cb = idx.rotor_ctrl
    curves = model_curves(model=m, actuators=idx.rotor_ctrl)
    if curves is not None:  # a thrust-curve rig's rotors take their force as the control: the voltages mapped
        run = dataclasses.replace(
            run,
            V_front=np.array([curves[0].force(float(v)) for v in run.V_front]),
            V_back=np.array([curves[1].force(float(v)) for v in run.V_back]),
        )
    if idx.loss_ctrl is None:  # no state fed back into a control: MuJoCo's own rollout steps it, in C
        return _rollout(m, data, run=run, per_sample=per_sample, columns=(cf, cb), qpos=(qr, qp))
    roll = np.empty(len(run.time))
    pitch = np.empty(len(run.time))
    for i in range(len(run.time)):
        roll[i] = data.qpos[qr]
        pitch[i] = data.qpos[qp]
        data.ctrl[cf] = run.V_front[i]
        data.ctrl[cb] = run.V_back[i]
        step(model=m, data=data, idx=idx, nstep=per_sample)
    return roll, pitch


def _rollout(
    m: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    run: Run,
    per_sample: int,
    columns: tuple[int, int],
    qpos: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`replay`'s loop as one ``mujoco.rollout`` call (the same ``mj_step`` sequence, tested equal)."""
    from mujoco import rollout  # deferred: only replays of rigs with no K_v feedback use it

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, data, state, spec)
    n = len(run.time)
    ctrl = np.zeros((n * per_sample, m.nu))
    ctrl[:, columns[0]] = np.repeat(run.V_front, per_sample)
    ctrl[:, columns[1]] = np.repeat(run.V_back, per_sample)
    states, _ = rollout.rollout(m, data, state[None], ctrl[None])
    # state layout: time, then qpos; sample i is the state after i * per_sample steps
    at = np.concatenate([state[None], states[0, per_sample - 1 : (n - 1) * per_sample : per_sample]])
    return at[:, 1 + qpos[0]].copy(), at[:, 1 + qpos[1]].copy()


@dataclass(frozen=True)
class Fit:
    """Least-squares estimates: ``estimate`` and ``ci95`` (half-width) by field (the field's unit), the rms
    residual (rad), the replays run (``evaluations``, the Jacobian's included) and the solver's iterations
    (``iterations``, its function evaluations), the fitted ``params`` and the initial (roll, pitch)
    estimated with them (rad).

    ``ci95`` holds under an encoder's correlated errors (see :func:`identify`); ``ci95_sandwich`` is the
    residual's sandwich interval (lag window ``window`` samples) and ``ci95_white`` the white-noise interval
    ``sigma^2 (J^T J)^-1``, kept to show what the errors' correlation does to them. ``check`` is the
    residual against the measurement noise. ``residual`` is the last stage's, shape ``(2, n)``
    (row 0 roll, row 1 pitch; rad), ``jacobian`` its derivative by the fitted fields then the initial roll and
    pitch (shape ``(2 n, k + 2)``, each in its unit), ``seconds`` the fit's wall time.
    """

    estimate: dict[str, float]
    ci95: dict[str, float]
    residual_rms: float
    evaluations: int
    params: Params
    initial: tuple[float, float] = (0.0, 0.0)
    iterations: int = 0
    ci95_white: dict[str, float] = field(default_factory=dict)
    ci95_sandwich: dict[str, float] = field(default_factory=dict)
    window: float = 1.0
    residual: NDArray[np.float64] = field(default_factory=lambda: np.zeros((2, 0)), repr=False)
    seconds: float = 0.0
    jacobian: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    check: FitCheck | None = None


@dataclass(frozen=True)
class Progress:
    """Where a fit is, after each evaluation: horizon stage (1-based) of ``stages``, evaluations so far, the
    current cost ``0.5 sum r^2`` (rad^2) and the wall time, s."""

    stage: int
    stages: int
    evaluations: int
    cost: float
    seconds: float


#: The fit's growing horizons, as fractions of the run (see :func:`identify`).
HORIZONS: tuple[float, ...] = (0.1, 0.3, 1.0)
#: The last stage's relative step tolerance (``xtol``; ``ftol`` is its 1.25th power): a relative change of
#: 1e-7 in a field is far inside any interval a log gives (the tightest here: 4e-4 of L_p).
_TOLERANCE = 1e-7
#: The earlier stages only give the next a start: a looser tolerance.
_START_TOLERANCE = 1e-4
#: The relative step of the forward-difference Jacobian in the earlier stages (far from the optimum, where a
#: replay may run off) and in the last, whose Jacobian the intervals are built on: there a step of 1e-4 is too
#: coarse where the replay is very sensitive (a thrust curve's line over a long hold of Quanser's rig: its
#: forward difference was 10 % off the derivative and the intervals 4-6x too narrow); 1e-6 agrees with central
#: differences at 1e-6 and 1e-8.
_START_STEP, _STEP = 1e-4, 1e-6
#: The scale of the initial angles in the least-squares vector, rad (about an encoder count or two).
_ANGLE_SCALE = 0.01


#: Fields a replay of recorded voltages cannot tell: the amplifier and design limits and the stops.
NOT_FITTED: tuple[str, ...] = ("V_amplifier", "V_design", "pitch_min", "pitch_max", "roll_max")


def _fittable(base: Params, key: str, value: object) -> bool:
    """Whether ``identify`` may fit field ``key``: a number the rig's thrust model uses and its bodies do not fix.

    A rig carrying its own bodies (:attr:`Params.rig`) decides its masses and geometry (:data:`RIG_FIELDS`)
    in its file; static thrust has ``K_f`` and no lag fields (:data:`LAG_FIELDS`), a lag rig the reverse.
    Whole numbers (encoder counts) and the limits a replay never reaches (:data:`NOT_FITTED`) are not fitted.
    """
    if isinstance(value, bool) or not isinstance(value, float) or key in NOT_FITTED:
        return False
    if base.rig is not None and key in RIG_FIELDS:
        return False
    if key == "K_f" and curve_fields(rig=base.rig):
        return False  # a curve rig's K_f is only its curves' secant at hover: its curve fields are fitted instead
    return key not in (LAG_FIELDS if base.static else ("K_f",))


def fit_fields(*, base: Params, fit: tuple[str, ...]) -> dict[str, float]:
    """The fields ``identify`` may fit on ``base``'s rig, at their start (``Params``'s fittable fields, then a curve
    rig's curve fields, :mod:`heli_mj.plant.curve_fields`); :class:`InputError` naming a field of ``fit`` that is
    unknown, not fitted on this rig, or repeated, and the valid ones."""
    fields: dict[str, float] = {k: v for k, v in base.as_dict().items() if _fittable(base, k, v)}
    curves = curve_fields(rig=base.rig)
    fields |= curves
    unknown = [f for f in fit if f not in fields]
    if not fit:
        raise InputError(f"--fit names no field; valid: a comma-separated list of {', '.join(fields)}")
    if curves and "K_f" in unknown:
        raise InputError(
            f"--fit {','.join(fit)!r}: K_f is, on a thrust-curve rig, only its curves' secant at hover "
            f"({base.K_f:.6g} N/V), not a parameter of its thrust; fit its curves' fields (thrust.<rotor>.*) "
            f"instead; valid: {', '.join(fields)}"
        )
    stray = [f for f in unknown if is_curve_field(f)]
    if stray and not curves:
        raise InputError(
            f"--fit {','.join(fit)!r}: {', '.join(stray)} name a thrust curve's fields, and this rig has "
            f'{base.thrust_model} thrust, no curves ([thrust] model = "curve" has them); valid: {", ".join(fields)}'
        )
    if unknown:
        # A Params field this rig does not let the fit move (its thrust model's other fields, its own bodies, ...).
        fixed = [f for f in unknown if f in base.as_dict()]
        names = [f for f in unknown if f not in fixed]
        said = [f"unknown fields {names}"] if names else []
        if fixed:
            said.append(
                f"fields not fitted on this rig ({base.thrust_model} thrust{', its own bodies' if base.rig else ''}; "
                f"encoder counts, stops and limits never are) {fixed}"
            )
        raise InputError(f"--fit {','.join(fit)!r}: {'; '.join(said)}; valid: {', '.join(fields)}")
    repeated = sorted({f for f in fit if fit.count(f) > 1})
    if repeated:
        raise InputError(f"--fit {','.join(fit)!r} names {', '.join(repeated)} twice; name each field once")
    check_together(f for f in fit if f in curves)
    return fields


def identify(
    *,
    run: Run,
    base: Params,
    fit: tuple[str, ...],
    travel: Travel,
    progress: Callable[[Progress], None] | None = None,
    floor: NoiseFloor | None = None,
) -> Fit:
    """Fit the ``Params`` fields ``fit`` (e.g. ``("L_p", "M_q")``) to ``run``, starting from ``base``.

    On a thrust-curve rig ``fit`` may name its curves' fields too (``thrust.front.scale``, ``thrust.back.lin_neg``,
    ...: :mod:`heli_mj.plant.curve_fields`), each trial curve read back by the rig reader (continuous, increasing),
    and not ``K_f`` (there only the curves' secant at hover).

    ``travel`` is the rig the run was recorded on (see :func:`replay`; no default: a run fitted on the wrong
    travel joint gives wrong estimates, so the caller says which). Output-error least squares: the
    replayed angles against the measured ones,

    .. math:: \\hat p = \\arg\\min_{p,\\ \\phi_0,\\ \\theta_0}
              \\sum_k (\\phi_k(p) - \\phi^{meas}_k)^2 + (\\theta_k(p) - \\theta^{meas}_k)^2

    with the run's initial roll and pitch estimated alongside the fields (nuisance parameters): the first
    sample is a noisy, quantised reading, and on a rig with no restoring moment (Quanser's standard rig,
    whose roll is a double integrator) an offset in it persists through the whole replay. The fit grows
    its horizon (:data:`HORIZONS`: the first 10 %, 30 %, then all of the run, each stage starting from the
    last's estimate), so that a replay far from the truth cannot drift off into a wrong minimum before
    the data has pulled it close.

    The residual is checked against the measurement noise ``floor`` (:mod:`heli_mj.plant.fit_check`; default
    :func:`~heli_mj.plant.fit_check.estimated_floor` of the log): ``Fit.check``. The 95 % intervals are the
    sensors' (:func:`~heli_mj.plant.fit_intervals.sensor_intervals`: their count grid and noise drawn along
    the fitted trajectory), widened by the residual's excess over the floor when it has one; where the floor
    knows no count grid (an axis with step 0: noise added after quantisation hides it) they are at least the
    sandwich's (:func:`~heli_mj.plant.fit_intervals.sandwich_intervals`), which sees the residual's own
    correlation. An encoder's quantisation of a held angle is not white noise: the white-noise interval
    (``Fit.ci95_white``) is too narrow. ``progress`` is called after every evaluation.
    """
    fields = fit_fields(base=base, fit=fit)
    blind = unseen(params=base, fit=fit, voltages={"front": run.V_front, "back": run.V_back})
    if blind:
        said = "; ".join(f"{f} (V_{f.split('.')[1]} {lo:.3g} to {hi:.3g} V)" for f, (lo, hi) in blind.items())
        raise InputError(
            f"--fit {','.join(fit)!r}: the run's voltages never reach where {', '.join(blind)} act on the curve, "
            f"so the run cannot identify them (no residual depends on them): {said}; valid: leave them out, or fit "
            "them on a run whose rotor voltages reach that part of the curve"
        )
    k = len(fit)
    check_replay(samples=len(run.time), dt=run.dt, unknowns=k + 2, what="the run")  # before any replay
    # z = [fields / their scale (k), initial roll, pitch / 0.01 rad]
    x = np.array([float(fields[f]) for f in fit] + [run.roll[0], run.pitch[0]])
    scale = np.where(x != 0.0, np.abs(x), 1.0)
    scale[k:] = _ANGLE_SCALE

    def params_at(z: NDArray[np.float64]) -> Params:
        values = {f: float(v) for f, v in zip(fit, z[:k] * scale[:k], strict=True)}
        curves = {f: v for f, v in values.items() if is_curve_field(f)}
        own = {f: v for f, v in values.items() if f not in curves}
        return with_curves(params=base.replace(allow_out_of_range=True, **own), values=curves)

    n_all = len(run.time)
    stages = sorted({min(n_all, max(MIN_SAMPLES, round(h * n_all))) for h in HORIZONS})
    iterations = 0
    started = time.perf_counter()
    calls = [0]  # evaluations over all stages, for progress
    for stage, n in enumerate(stages, start=1):
        part = Run(*(getattr(run, c)[:n] for c in ("time", "roll", "pitch", "V_front", "V_back")))

        def residuals(z: NDArray[np.float64], part: Run = part, stage: int = stage) -> NDArray[np.float64]:
            check_stop()  # a safe point per evaluation of the fit
            try:
                p = params_at(z)
            except InputError:
                return np.full(2 * len(part.time), 1e3)
            initial = (float(z[k] * scale[k]), float(z[k + 1] * scale[k + 1]))
            roll, pitch = replay(params=p, run=part, travel=travel, initial=initial)
            r = np.concatenate([roll - part.roll, pitch - part.pitch])
            r = np.where(np.isfinite(r), r, 1e3)
            calls[0] += 1
            if progress is not None:
                progress(Progress(stage, len(stages), calls[0], 0.5 * float(r @ r), time.perf_counter() - started))
            return r

        last = stage == len(stages)
        tol, h = (_TOLERANCE, _STEP) if last else (_START_TOLERANCE, _START_STEP)
        sol = scipy.optimize.least_squares(residuals, x / scale, x_scale=1.0, diff_step=h, xtol=tol, ftol=tol**1.25)
        x = sol.x * scale
        iterations += int(sol.nfev)
    nr, nz = sol.fun.size, k + 2
    sigma2 = float(sol.fun @ sol.fun) / max(nr - nz, 1)
    J = sol.jac * (1.0 / scale)  # d residual / d parameter, in its own unit
    cov = sigma2 * np.linalg.pinv(J.T @ J)
    white = scipy.stats.t.ppf(0.975, max(nr - nz, 1)) * np.sqrt(np.diag(cov))
    sandwich, window = sandwich_intervals(jacobian=J, residual=sol.fun, axes=2, n_params=nz)
    residual = np.asarray(sol.fun, dtype=float).reshape(2, -1)
    fl = floor if floor is not None else estimated_floor(time=run.time, angles={"roll": run.roll, "pitch": run.pitch})
    check = check_fit(residual=residual, floor=fl)
    sensors = sensor_intervals(
        jacobian=J,
        model=np.vstack([run.roll, run.pitch]) + residual,
        step=np.array([fl.step[a] for a in AXES]),
        sigma=np.array([fl.sigma[a] for a in AXES]),
    )
    half = sensors * max(1.0, *check.ratio.values())
    if any(fl.step[a] == 0.0 for a in AXES):
        half = np.maximum(half, sandwich)
    return Fit(
        estimate={f: float(v) for f, v in zip(fit, x[:k], strict=True)},
        ci95={f: float(h) for f, h in zip(fit, half[:k], strict=True)},
        residual_rms=float(np.sqrt(np.mean(sol.fun**2))),
        evaluations=calls[0],
        iterations=iterations,
        params=params_at(sol.x),
        initial=(float(x[k]), float(x[k + 1])),
        ci95_white={f: float(h) for f, h in zip(fit, white[:k], strict=True)},
        ci95_sandwich={f: float(h) for f, h in zip(fit, sandwich[:k], strict=True)},
        window=window,
        residual=residual,
        check=check,
        seconds=time.perf_counter() - started,
        jacobian=J,
    )
