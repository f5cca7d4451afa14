"""Your own controller on the rig: a :mod:`controllers.protocol` controller flown on any scenario, rig, fault set
and sweep, in the one compiled tick.

Every run is prepared as an :data:`~heli_mj.sim.scenario.EXTERNAL` flight (no compensator: the scenario's
rig, faults, disturbances, sensor model and monitor as for a shipped design) and flown at one of two speeds:

* a **Python controller** (:class:`~controllers.protocol.Controller`): per control tick,
  :func:`heli_mj.sim.kernel.measure` reads the encoders the tick will read (the tick's own sensing,
  :func:`heli_mj.sim.tick.measure`, ahead of it), the controller's ``step`` answers,
  :func:`heli_mj.sim.kernel.hold_command` holds its two voltages, and :func:`heli_mj.sim.kernel.advance` flies
  one control period. The command is applied at the tick whose readings it answered (no added delay). The
  runs of a batch fly one after the other (the controller holds Python's lock).
* a **compiled controller** (:class:`~controllers.protocol.CompiledController`): its ``step`` (``numba.njit``)
  is wrapped in a C entry (``numba.cfunc`` of :data:`heli_mj.sim.intrinsics.USER_SIGNATURE`) whose address the
  flight packs; the tick's ``_command`` calls it at every control tick inside the compiled loop, beside the
  compensators' sum. A batch is :func:`heli_mj.sim.batch.simulate_resolved`'s: every core, bit-identical alone
  or batched.

A Python and a compiled controller computing the same law fly the same run, bit for bit (tested). A
controller's ``reset`` refuses a run it cannot fly by raising ``ValueError`` (bad input: exit 2). The results
are :class:`~heli_mj.sim.result.Result` records whose ``info.controller`` names the controller; the cases
(:func:`fly_controller`) carry the scenario's metrics and specs, so any score reads them as it reads a
shipped design's.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from controllers.protocol import CompiledController, Context, Controller, check_controller, is_compiled
from controllers.protocol import load_controller as _load
from heli_mj.errors import InputError
from heli_mj.files import check_stop
from heli_mj.plant.params import Params
from heli_mj.sim.arguments import check_plants, check_seed, per_run
from heli_mj.sim.batch import make_result, simulate_resolved
from heli_mj.sim.cases import Case
from heli_mj.sim.faults import MAX_ALARMS
from heli_mj.sim.metrics import compute_metrics
from heli_mj.sim.result import Result
from heli_mj.sim.scenario import EXTERNAL, Scenario
from heli_mj.sim.setup import SIGNALS, Prepared, RunOptions, _linearization, prepare_runs, resolve_options, timestep_of

__all__ = [
    "attach_controller",
    "controller_name",
    "fly_controller",
    "fly_controller_batch",
    "fly_controller_options",
    "resolve_controller",
    "simulate_controller",
]

#: What a controller argument may be: an object following the protocol, or its ``"module:object"`` name.
ControllerLike = Controller | CompiledController | str


def resolve_controller(*, controller: Any) -> Controller | CompiledController:
    """The controller object of ``controller`` (a ``"module:object"`` name is imported; ``InputError`` if not one)."""
    if isinstance(controller, str):
        try:
            return _load(spec=controller)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
    try:
        check_controller(controller=controller, name=type(controller).__name__)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    return controller


def controller_name(*, controller: Any) -> str:
    """How a run names its controller: the ``"module:object"`` it was given by, else ``module:ClassName``."""
    if isinstance(controller, str):
        return controller
    cls = type(controller)
    return f"{cls.__module__}:{cls.__qualname__}"


def _context(*, prep: Prepared, opts: RunOptions, i: int, params: Params, design_params: Params) -> Context:
    """Run ``i``'s :class:`~controllers.protocol.Context` (the plant and model: ``design_params``', as a design's)."""
    inp, trim = prep.inputs, prep.trims[i]
    plant = {
        k: float(v)
        for k, v in design_params.as_dict().items()
        if isinstance(v, numbers.Real) and not isinstance(v, bool)
    }
    plant |= design_params.derived()
    vmax = inp.vmax_sim[i] if inp.vmax_sim is not None else inp.vmax
    return Context(
        period=opts.period,
        t0=float(prep.datas[i].time),
        travel=opts.travel,
        r0=(float(inp.r0["roll"][i]), float(inp.r0["pitch"][i]), float(inp.r0["travel"][i])),
        trim=(float(trim.V_cyc), float(trim.V_coll)),
        V_coll0=float(design_params.V_coll0),
        v_max=float(vmax),
        mixer_ratio=float(params.cyc_mix),
        plant=plant,
        model=_linearization(design_params, opts.travel).model.ss(),
    )


@functools.lru_cache(maxsize=32)
def _entry(step: Any) -> Any:
    """The C entry (``numba.cfunc``, :data:`heli_mj.sim.intrinsics.USER_SIGNATURE`) calling a compiled ``step``."""
    import numba  # deferred (start-up): numba is needed once a compiled controller flies

    from heli_mj.sim.intrinsics import USER_SIGNATURE

    @numba.cfunc(USER_SIGNATURE)
    def entry(t: float, ub: Any, us: Any, ns: int) -> None:
        b = numba.carray(ub, 8)
        step(t, b[0:3], b[3:6], numba.carray(us, ns), b[6:8])

    return entry


def _reset(controller: Any, context: Context) -> Any:
    """``controller.reset(context=context)``; a controller refusing the run (``ValueError``) is bad input."""
    try:
        return controller.reset(context=context)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def _state_of(controller: CompiledController, context: Context) -> NDArray[np.float64]:
    """A compiled controller's state for a new run (its ``reset``), checked: a 1-D float64 array."""
    s = _reset(controller, context)
    arr = np.asarray(s)
    if arr.ndim != 1 or arr.dtype != np.float64:
        raise InputError(
            f"{type(controller).__name__}.reset returned {type(s).__name__} {getattr(arr, 'shape', '')} "
            f"{getattr(arr, 'dtype', '')}; a compiled controller's reset returns its state, a 1-D float64 array"
        )
    return np.ascontiguousarray(arr).copy()


def attach_controller(
    *,
    prep: Prepared,
    controller: CompiledController,
    options: RunOptions,
    params: Sequence[Params],
    design_params: Params,
) -> None:
    """Hand a compiled controller to prepared runs: its C entry and, per run, the state its ``reset`` returns.

    ``prep`` is :func:`~heli_mj.sim.setup.prepare_runs`' of ``options`` (``controller="external"``) for
    ``params``; :func:`heli_mj.sim.kernel.run` then flies the controller inside the compiled tick.
    """
    if not is_compiled(controller):
        raise InputError(f"{type(controller).__name__}.step is not a numba.njit function; it cannot fly compiled")
    prep.user_entry = _entry(controller.step)
    prep.user_states = [
        _state_of(controller, _context(prep=prep, opts=options, i=j, params=params[j], design_params=design_params))
        for j in range(len(prep.models))
    ]


def simulate_controller(
    *,
    controller: ControllerLike,
    options: RunOptions,
    params: Sequence[Params],
    design_params: Params,
    seeds: Sequence[int],
    initial_offsets: Sequence[tuple[float, float]] | None = None,
    nthread: int = 0,
    keep_qpos: bool = False,
    name: str | None = None,
) -> list[Result]:
    """Fly ``controller`` on ``len(params)`` runs of resolved options (the one path of a protocol controller).

    Parameters
    ----------
    controller
        A :mod:`controllers.protocol` controller, or its ``"module:object"`` name.
    options
        The run's options, resolved with ``controller="external"`` (:func:`~heli_mj.sim.setup.resolve_options`).
    params
        One plant per run (N >= 1).
    design_params
        What the controller is told it flies (:attr:`Context.plant`, :attr:`Context.model`).
    seeds
        One measurement-noise seed per run.
    initial_offsets
        Per run ``(roll, pitch)`` offsets of the initial trimmed attitude, rad.
    nthread
        Threads flying a compiled controller's runs (0: every core); a Python controller's fly in this thread.
    keep_qpos
        Keep each run's ``(n, nq)`` trajectory.
    name
        What ``info.controller`` says (default :func:`controller_name` of ``controller``).

    Returns
    -------
    list of Result
        In the order of ``params``.
    """
    ctrl = resolve_controller(controller=controller)
    if options.scenario.controller != EXTERNAL:
        raise InputError(
            f"options resolved for controller {options.scenario.controller!r}; a protocol controller flies options "
            f"resolved with controller={EXTERNAL!r}"
        )
    name = name if name is not None else controller_name(controller=controller)
    plist, dp = list(params), design_params
    if is_compiled(ctrl):
        compiled: CompiledController = ctrl  # type: ignore[assignment]  # is_compiled: step is a dispatcher

        def attach(prep: Prepared, lo: int) -> None:
            attach_controller(
                prep=prep,
                controller=compiled,
                options=options,
                params=plist[lo : lo + len(prep.models)],
                design_params=dp,
            )

        results = simulate_resolved(
            opts=options,
            params=plist,
            design_params=dp,
            seeds=seeds,
            initial_offsets=initial_offsets,
            nthread=nthread,
            keep_qpos=keep_qpos,
            prepared=attach,
        )
    else:
        results = _fly_python(
            ctrl=ctrl,  # type: ignore[arg-type]
            opts=options,
            params=plist,
            design_params=dp,
            seeds=list(seeds),
            initial_offsets=initial_offsets,
            keep_qpos=keep_qpos,
        )
    for res in results:
        assert res.info is not None
        res.info = dataclasses.replace(res.info, controller=name)
    return results


def _voltages(out: Any, *, ctrl: Controller, t: float) -> tuple[float, float]:
    """A Python controller's ``step`` answer as ``(V_cyc, V_coll)``; anything but two numbers is refused by value."""
    try:
        v_cyc, v_coll = out
        return float(v_cyc), float(v_coll)
    except (TypeError, ValueError):
        raise InputError(
            f"controller {type(ctrl).__name__}.step returned {out!r} at t={t:.4f} s; valid: two numbers, "
            "(V_cyc, V_coll) in V (controllers.protocol)"
        ) from None


def _fly_python(
    *,
    ctrl: Controller,
    opts: RunOptions,
    params: list[Params],
    design_params: Params,
    seeds: list[int],
    initial_offsets: Sequence[tuple[float, float]] | None,
    keep_qpos: bool,
) -> list[Result]:
    """Fly a Python controller's runs one after the other, one control period per kernel call."""
    from heli_mj.sim import kernel  # deferred (start-up): numba and the compiled tick

    if len(seeds) != len(params):
        raise InputError(f"seeds has {len(seeds)} entries; expected one per simulation ({len(params)})")
    prep = prepare_runs(
        opts=opts,
        params=params,
        design_params=design_params,
        seeds=seeds,
        initial_offsets=list(initial_offsets) if initial_offsets is not None else None,
        keep_qpos=keep_qpos,
    )
    inp, n, every = prep.inputs, opts.n, opts.every
    nsim, nq = len(params), prep.models[0].nq
    rec = np.full((len(SIGNALS), nsim, n + 1), np.nan)
    qrec = np.full((nsim, n + 1 if keep_qpos else 0, nq), np.nan)
    buf = np.empty((len(SIGNALS), 1, every))
    qbuf = np.empty((1, every if keep_qpos else 0, nq))
    flights = []
    for i in range(nsim):
        check_stop()  # a safe point before each run
        fl = kernel.flight(prep=prep, i=i)
        fl.last = n
        _reset(ctrl, _context(prep=prep, opts=opts, i=i, params=params[i], design_params=design_params))
        refs = np.stack([np.asarray(inp.refs[a])[:, i] for a in ("roll", "pitch", "travel")], axis=1)
        refs = np.ascontiguousarray(refs)
        refs.flags.writeable = False
        noise = np.ascontiguousarray(inp.noise[:, i : i + 1]) if inp.noise is not None else None
        t0, h = float(prep.datas[i].time), float(prep.models[i].opt.timestep)
        while fl.code == 0 and fl.k <= n:  # flying (Flight.code), steps left
            k = fl.k
            tr = k // every
            window = noise[tr : tr + 1] if noise is not None else None
            y = kernel.measure(flight=fl, noise=window)
            r = refs[tr]
            try:
                out = ctrl.step(t0 + k * h, y, r)
            except Exception as exc:
                exc.add_note(f"raised by the controller {type(ctrl).__name__}.step at t={t0 + k * h:.4f} s")
                raise
            v_cyc, v_coll = _voltages(out, ctrl=ctrl, t=t0 + k * h)
            kernel.hold_command(flight=fl, v_cyc=v_cyc, v_coll=v_coll)
            steps = min(every, n + 1 - k)
            kernel.advance(
                flight=fl,
                steps=steps,
                refs=refs[tr : tr + 1],
                noise=window,
                record=buf,
                qpos=qbuf,
            )
            rec[:, i, k : k + steps] = buf[:, 0, :steps]
            if keep_qpos:
                qrec[i, k : k + steps] = qbuf[0, :steps]
        flights.append(fl)
    prep.alarms = [fl.alarms for fl in flights]
    prep.alarms_dropped = [max(fl.alarm_count - MAX_ALARMS, 0) for fl in flights]
    sig = {name: rec[r] for r, name in enumerate(SIGNALS)}
    return [
        make_result(
            opts=opts,
            prep=prep,
            sim=i,
            sig=sig,
            qpos=qrec if keep_qpos else None,
            kept=fl.kept,
            status=fl.status,
            params=params[i],
            design_params=design_params,
            seed=seeds[i],
        )
        for i, fl in enumerate(flights)
    ]


def _case(result: Result, opts: RunOptions) -> Case:
    metrics = compute_metrics(result=result, scenario=opts.scenario)
    return Case(scenario=opts.scenario, travel=metrics.travel, result=result, metrics=metrics)


def fly_controller(
    *,
    controller: ControllerLike,
    scenario: Scenario | str | Path,
    travel: str | None = None,
    params: Params | None = None,
    design_params: Params | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    seed: int | None = None,
) -> Case:
    """Fly ``scenario`` with your ``controller``: one run, its metrics and specs (as :func:`heli_mj.fly`).

    Parameters
    ----------
    controller
        A :mod:`controllers.protocol` controller (Python or compiled), or its ``"module:object"`` name.
    scenario
        A scenario, a shipped name or a TOML path: its rig, steps, faults, disturbances and sensor model.
    travel, duration, control_period, quantize, noise_deg, seed
        As :func:`heli_mj.sim.simulate.simulate` (the sensor model applies: the controller reads the encoders).
    params
        The plant flown (default nominal; a rig's ``load_rig(NAME).params()``).
    design_params
        What the controller is told it flies (:class:`~controllers.protocol.Context`; default ``params``).
    """
    p = params if params is not None else Params()
    return fly_controller_batch(  # the one-run case: one thread, the trajectory kept
        controller=controller,
        scenario=scenario,
        params=[p],
        travel=travel,
        design_params=design_params if design_params is not None else p,
        seeds=None if seed is None else [check_seed(seed)],
        duration=duration,
        control_period=control_period,
        quantize=quantize,
        noise_deg=noise_deg,
        nthread=1,
        keep_qpos=True,
    )[0]


def fly_controller_options(
    *, controller: ControllerLike, options: RunOptions, params: Params | None = None, name: str | None = None
) -> Case:
    """:func:`fly_controller` of options resolved already (``controller="external"``; the command line's path)."""
    p = params if params is not None else Params()
    ctrl = resolve_controller(controller=controller)
    res = simulate_controller(
        controller=ctrl,
        name=name if name is not None else controller_name(controller=controller),
        options=options,
        params=[p],
        design_params=p,
        seeds=[options.seed],
        nthread=1,
        keep_qpos=True,
    )[0]
    return _case(res, options)


def fly_controller_batch(
    *,
    controller: ControllerLike,
    scenario: Scenario | str | Path,
    params: Sequence[Params],
    travel: str | None = None,
    design_params: Params | None = None,
    seeds: Sequence[int] | None = None,
    initial_offsets_deg: Sequence[tuple[float, float]] | None = None,
    duration: float | None = None,
    control_period: float | None = None,
    quantize: bool | None = None,
    noise_deg: float | None = None,
    nthread: int = 0,
    keep_qpos: bool = False,
) -> list[Case]:
    """Fly ``scenario`` with ``controller`` on ``len(params)`` plants (a damping sweep, noise seeds, offsets).

    Parameters
    ----------
    params
        One plant per run (N >= 1).
    design_params
        What the controller is told it flies; default the nominal preset (a robustness study, as
        :func:`heli_mj.simulate_batch`).
    seeds
        One noise seed per run; default the scenario's for all.
    initial_offsets_deg
        Per run ``(roll, pitch)`` offsets of the initial trimmed attitude, deg.
    nthread
        Threads for a compiled controller (0: every core).
    keep_qpos
        Keep each run's ``(n, nq)`` trajectory (``Result.qpos``).

    Other parameters are :func:`fly_controller`'s. Returns the cases in the order of ``params``.
    """
    plist = check_plants(params)
    opts = resolve_options(
        scenario=scenario,
        travel=travel,
        duration=duration,
        control_period=control_period,
        quantize=quantize,
        noise_deg=noise_deg,
        timestep=timestep_of(plist[0]),
        controller=EXTERNAL,
    )
    ctrl = resolve_controller(controller=controller)  # checked before any work
    seed_list, offsets = per_run(
        n=len(plist), seeds=seeds, initial_offsets_deg=initial_offsets_deg, default_seed=opts.seed
    )
    results = simulate_controller(
        controller=ctrl,
        name=controller_name(controller=controller),
        options=opts,
        params=plist,
        design_params=design_params if design_params is not None else Params(),
        seeds=seed_list,
        initial_offsets=offsets,
        nthread=nthread,
        keep_qpos=keep_qpos,
    )
    return [_case(res, opts) for res in results]
