"""heli-mj's benchmark: the physics floor, the closed loop single and batched, python-control.

Run from the repository root::

    python benchmarks/bench.py            # full run (its duration is printed at the end)
    python benchmarks/bench.py --quick    # fewer repeats, smaller batches; under ~3 minutes
    python benchmarks/bench.py --samples 512 --json bench.json
    python benchmarks/bench.py --quick --profile   # also cProfile the closed loop
    python benchmarks/bench.py --gym               # only row (h): the Gymnasium environments

Every number is measured in the same process and run with ``time.perf_counter``.
Each measurement is warmed up first (one untimed call, or a short one), then
repeated; the table shows the *best* of the repeats (the least disturbed by the
other load on a shared machine) and their median, and every ratio and target
uses the best. Rows are described in ``benchmarks/README.md``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("RERUN_ANALYTICS", "0")

import argparse
import cProfile
import io
import json
import math
import platform
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import gym_bench
import identify_speed
import mujoco
import nonlinear_reference as nlr
import numpy as np
from bench_schedule import schedule_cost
from controllers_bench import user_controllers
from mujoco import rollout

from controllers.tuning import load_tuning
from heli_mj.linear.linearize import linearize
from heli_mj.plant.model import build_model, indices
from heli_mj.plant.params import Params
from heli_mj.sim import kernel
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.result import Result
from heli_mj.sim.setup import design_controllers, prepare_runs, resolve_options
from heli_mj.sim.simulate import simulate
from heli_mj.sim.sweep import random_points, sweep

DURATION = 20.0  # s, every scenario timed here unless stated
SCENARIO = "roll+15"
SWEEP_SCENARIO = "pitch+15"
STEP_DEG = 15.0


# ----- measurement helpers ------------------------------------------------------------------


@dataclass
class Row:
    """One printed row: the best and median of ``samples`` (in ``unit``), and a note."""

    key: str
    label: str
    unit: str
    samples: list[float]
    note: str = ""
    extrapolated: bool = False

    @property
    def best(self) -> float:
        return min(self.samples)

    @property
    def median(self) -> float:
        return statistics.median(self.samples)

    def as_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "unit": self.unit,
            "best": self.best,
            "median": self.median,
            "samples": self.samples,
            "note": self.note,
            "extrapolated": self.extrapolated,
        }


@dataclass
class Bench:
    rows: dict[str, Row] = field(default_factory=dict)
    ratios: list[dict[str, Any]] = field(default_factory=list)
    targets: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def add(
        self,
        key: str,
        label: str,
        unit: str,
        samples: list[float],
        note: str = "",
        extrapolated: bool = False,
    ) -> Row:
        row = Row(key, label, unit, [float(s) for s in samples], note, extrapolated)
        self.rows[key] = row
        print(f"  measured {key}: {label}: {_fmt(row.best)} {unit}", flush=True)
        return row

    def ratio(self, key: str, label: str, value: float) -> None:
        self.ratios.append({"key": key, "label": label, "value": float(value)})

    def target(
        self,
        key: str,
        label: str,
        measured: float,
        limit: float,
        unit: str,
        *,
        at_least: bool = False,
        note: str = "",
    ) -> None:
        ok = measured >= limit if at_least else measured <= limit
        factor = (limit / measured if at_least else measured / limit) if measured > 0 else math.inf
        self.targets.append(
            {
                "key": key,
                "label": label,
                "measured": float(measured),
                "limit": float(limit),
                "unit": unit,
                "at_least": at_least,
                "passed": bool(ok),
                "miss_factor": None if ok else float(factor),
                "note": note,
            }
        )


def timed(fn: Callable[[], Any], *, repeats: int, warmup: int = 1) -> tuple[list[float], Any]:
    """Times (s) of ``repeats`` calls of ``fn`` after ``warmup`` untimed ones; the last value.

    The previous call's value is dropped before the next call, so a call never runs with
    the last one's output (for a batch, a gigabyte of signals) still held.
    """
    value = None
    for _ in range(warmup):
        value = None
        value = fn()
    times = []
    for _ in range(repeats):
        value = None
        t0 = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - t0)
    return times, value


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return str(x)
    a = abs(x)
    if a >= 1000:
        return f"{x:,.0f}"
    if a >= 100:
        return f"{x:.1f}"
    if a >= 10:
        return f"{x:.2f}"
    if a >= 0.01:
        return f"{x:.3f}"
    return f"{x:.3g}"


# ----- the machine --------------------------------------------------------------------------


def machine() -> dict[str, Any]:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count() or 1
    info = {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": affinity,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }
    for pkg in ("mujoco", "numpy", "scipy", "control", "heli-mj"):
        try:
            info[pkg] = version(pkg)
        except Exception:  # noqa: BLE001 - a missing distribution is printed, not fatal
            info[pkg] = "unknown"
    info["blas_threads_env"] = {
        k: os.environ.get(k, "unset") for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    }
    info["load_average_start"] = _loadavg()
    return info


def _loadavg() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


# ----- (a) the physics floor ----------------------------------------------------------------


def _hover_state(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The ``hover`` keyframe's full physics state and its controls."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, indices(model).key_hover)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state, data.ctrl.copy()


def physics_floor(
    b: Bench,
    *,
    nbatch: int,
    nthread: int,
    repeats: int,
    batch_repeats: int,
    again: bool = False,
) -> None:
    """Row (a); ``again``: the same measurement later in the run (rows ``a_single2``, ``a_batch2``)."""
    tag, when = ("2", " (again, after the sweep)") if again else ("", "")
    model = build_model(travel="free", scene=False)
    nstep = round(DURATION / model.opt.timestep)
    s0, ctrl = _hover_state(model)

    # Single trajectory, calling thread (Rollout(nthread=0)), outputs preallocated.
    data = mujoco.MjData(model)
    control = np.ascontiguousarray(np.broadcast_to(ctrl, (1, nstep, model.nu)))
    state = np.empty((1, nstep, s0.size))
    sens = np.empty((1, nstep, model.nsensordata))
    with rollout.Rollout(nthread=0) as ro:

        def single() -> None:
            ro.rollout(model, data, s0[None], control, state=state, sensordata=sens)

        times, _ = timed(single, repeats=repeats, warmup=1)
    b.add(
        f"a_single{tag}",
        f"mujoco.rollout, 1 model, 1 thread, {DURATION:g} s ({nstep} steps){when}",
        "µs/step",
        [t / nstep * 1e6 for t in times],
        note="free rig, nominal, hover keyframe, constant hover controls",
    )
    b.extra["a_final_state"] = state[0, -1].tolist()

    # A batch of initial states on all cores, in time segments (bounded memory).
    rng = np.random.default_rng(0)
    idx = indices(model)
    states0 = np.tile(s0, (nbatch, 1))
    # FULLPHYSICS = [time, qpos, qvel, act, ...]: small roll/pitch offsets, +-2 deg.
    states0[:, 1 + idx.qpos["roll"]] += np.radians(rng.uniform(-2.0, 2.0, nbatch))
    states0[:, 1 + idx.qpos["pitch"]] += np.radians(rng.uniform(-2.0, 2.0, nbatch))
    seg = min(nstep, 2000)
    nseg = nstep // seg
    datas = [mujoco.MjData(model) for _ in range(max(nthread, 1))]
    control_b = np.ascontiguousarray(np.broadcast_to(ctrl, (nbatch, seg, model.nu)))
    state_b = np.empty((nbatch, seg, s0.size))
    sens_b = np.empty((nbatch, seg, model.nsensordata))
    with rollout.Rollout(nthread=nthread) as ro:

        def batch(nsegments: int = nseg) -> None:
            x = states0
            for _ in range(nsegments):
                ro.rollout(model, datas, x, control_b, state=state_b, sensordata=sens_b)
                x = np.ascontiguousarray(state_b[:, -1])

        batch(1)  # warm-up: one segment
        times, _ = timed(batch, repeats=batch_repeats, warmup=0)
    b.add(
        f"a_batch{tag}",
        f"mujoco.rollout, {nbatch} initial states, {nthread} threads, {DURATION:g} s{when}",
        "µs/sim-step",
        [t / (nstep * nbatch) * 1e6 for t in times],
        note=f"roll, pitch offsets +-2 deg; {nseg} segments of {seg} steps",
    )


# ----- (b), (c): heli-mj's closed loop ------------------------------------------------------


def _kernel_only(*, duration: float, repeats: int) -> tuple[list[float], list[float]]:
    """``prepare_runs`` and ``kernel.run`` of one run timed apart: (setup times, loop times), s."""
    opts = resolve_options(scenario=SCENARIO, travel="free", duration=duration)
    p = Params()
    setups, loops = [], []
    for _ in range(repeats + 1):  # the first is a warm-up
        t0 = time.perf_counter()
        prep = prepare_runs(opts=opts, params=[p], design_params=p, seeds=[opts.seed])
        t1 = time.perf_counter()
        status = kernel.run(prep=prep, nthread=1)[3]
        t2 = time.perf_counter()
        assert status == ["ok"], status
        setups.append(t1 - t0)
        loops.append(t2 - t1)
    return setups[1:], loops[1:]


def single_run(b: Bench, *, repeats: int) -> Result:
    n = round(DURATION / 0.001)
    times, res = timed(
        lambda: simulate(scenario=SCENARIO, travel="free", duration=DURATION),
        repeats=repeats,
        warmup=1,
    )
    assert res.status == "ok", res.status
    b.add("b_wall", f"simulate({SCENARIO}, free), {DURATION:g} s, DOFB, warm", "s", times)
    b.add("b_step", "  per step", "µs/step", [t / n * 1e6 for t in times])
    setup, loops = _kernel_only(duration=DURATION, repeats=repeats)
    b.add("b_setup", "  of which setup (prepare_runs: build, trim, design, discretise)", "ms", [t * 1e3 for t in setup])
    b.add(
        "b_kernel",
        "  the compiled loop alone (kernel.run), per step",
        "µs/step",
        [t / (n + 1) * 1e6 for t in loops],
        note="setup excluded",
    )
    return res


def batch_run(b: Bench, *, params: list[Params], repeats: int) -> list[Result]:
    nsim = len(params)
    n = round(DURATION / 0.001)
    simulate_batch(scenario=SCENARIO, params=params[:4], travel="free", duration=1.5)  # warm-up
    times, res = timed(
        lambda: simulate_batch(scenario=SCENARIO, params=params, travel="free", duration=DURATION),
        repeats=repeats,
        warmup=0,
    )
    bad = [r.status for r in res if r.status != "ok"]
    b.add(
        "c_wall",
        f"simulate_batch({SCENARIO}), N = {nsim} plants (L_p, M_q uniform), all cores",
        "s",
        times,
        note=f"{len(bad)} runs stopped early" if bad else "",
    )
    b.add("c_step", "  per simulation-step", "µs/sim-step", [t / (n * nsim) * 1e6 for t in times])
    b.add("c_run", "  per run", "ms/run", [t / nsim * 1e3 for t in times])
    opts = resolve_options(scenario=SCENARIO, travel="free", duration=DURATION)
    setup, _ = timed(
        lambda: prepare_runs(opts=opts, params=params, design_params=Params(), seeds=[0] * nsim, keep_qpos=False),
        repeats=1,
        warmup=0,
    )
    b.add("c_setup", f"  of which setup ({nsim} models built, trimmed)", "s", setup)
    return res


def sixty_seconds(b: Bench, *, repeats: int) -> None:
    times, res = timed(lambda: simulate(scenario=SCENARIO, travel="free", duration=60.0), repeats=repeats, warmup=1)
    assert res.status == "ok", res.status
    b.add("t60_wall", f"simulate({SCENARIO}, free), 60 s (build, trim, design, run; warm)", "s", times)
    _, loops = _kernel_only(duration=60.0, repeats=repeats)
    b.add(
        "t60_kernel",
        "  the compiled loop alone, per step",
        "µs/step",
        [t / 60001 * 1e6 for t in loops],
        note="setup excluded",
    )


def compile_cost(b: Bench, *, repeats: int) -> None:
    """Cold compile (empty numba cache) and the warm start of ``heli-mj simulate``, each a fresh process."""
    exe = shutil.which("heli-mj")
    cli = [exe] if exe else [sys.executable, "-c", "import sys; from heli_mj.cli import main; sys.exit(main())"]
    cmd = [*cli, "simulate", SCENARIO, "--travel", "free", "--json"]
    probe = (
        "import time; t0 = time.perf_counter()\n"
        "from heli_mj.sim.simulate import simulate\n"
        "t1 = time.perf_counter(); simulate(scenario='roll+15', travel='free', duration=1.5)\n"
        "t2 = time.perf_counter(); simulate(scenario='roll+15', travel='free', duration=1.5)\n"
        "t3 = time.perf_counter(); print((t2 - t1) - (t3 - t2))\n"
    )

    def proc(args: list[str], env: dict[str, str]) -> tuple[float, str]:
        t0 = time.perf_counter()
        out = subprocess.run(args, env=env, capture_output=True, text=True, check=True)
        return time.perf_counter() - t0, out.stdout

    with tempfile.TemporaryDirectory(prefix="heli-numba-") as tmp:
        cold_env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
        wall, out = proc([sys.executable, "-c", probe], cold_env)
        b.add(
            "g_compile",
            "compile the kernel, empty cache (fresh process; first run minus second)",
            "s",
            [float(out.split()[-1])],
            note=f"process {wall:.1f} s",
        )
        with tempfile.TemporaryDirectory(prefix="heli-numba-") as tmp2:
            wall_cold, _ = proc(cmd, {**os.environ, "NUMBA_CACHE_DIR": tmp2})
        b.add(
            "g_cli_cold",
            f"heli-mj simulate {SCENARIO} --travel free (20 s), fresh process, empty cache",
            "s",
            [wall_cold],
        )
    warm_env = dict(os.environ)
    proc(cmd, warm_env)  # fills the cache where the package keeps it, if it was empty
    walls = [proc(cmd, warm_env)[0] for _ in range(repeats)]
    b.add("g_cli_warm", f"heli-mj simulate {SCENARIO} --travel free (20 s), fresh process, warm cache", "s", walls)


def score_standard(b: Bench, *, repeats: int) -> None:
    """``heli-mj score dofb`` on the standard set (68 runs), in a fresh process with a warm kernel cache."""
    cmd = [sys.executable, "-m", "heli_mj.cli", "score", "dofb", "--json"]
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        walls.append(time.perf_counter() - t0)
    card = json.loads(out.stdout)
    b.add("score_dofb", f"heli-mj score dofb, the standard set ({len(card['runs'])} runs), fresh process", "s", walls)
    b.extra["score_dofb"] = card["score"]


def sweep_1000(b: Bench, *, samples: int, chunk_size: int) -> None:
    t0 = time.perf_counter()
    res = sweep(
        scenario=SWEEP_SCENARIO,
        samples=samples,
        seed=0,
        duration=DURATION,
        chunk_size=chunk_size,
        travel="free",
    )
    wall = time.perf_counter() - t0
    bad = sum(s["status"] != "ok" for s in res.samples)
    note = f"chunk_size={chunk_size}; pass rate {res.pass_rate:.0%}" + (f"; {bad} stopped early" if bad else "")
    b.add(
        "sweep_wall",
        f"sweep({SWEEP_SCENARIO}, samples={samples}), {DURATION:g} s each",
        "s",
        [wall],
        note=note,
    )
    if samples != 1000:
        b.add(
            "sweep_1000",
            "  extrapolated to 1000 samples (linear in samples)",
            "s",
            [wall * 1000 / samples],
            extrapolated=True,
        )
    else:
        b.rows["sweep_1000"] = b.rows["sweep_wall"]


# ----- (d) python-control ----------------------------------------------------------------------


def python_control(
    b: Bench,
    *,
    single: Result,
    params: list[Params],
    repeats: dict[str, int],
    sweep_runs: dict[str, int],
) -> None:
    designs = design_controllers(controller="dofb", tuning=load_tuning("table3"), params=Params(), travel="free")
    nlr.simulate_reference(designs=designs, scenario=SCENARIO, duration=2.0, loop="combined")  # warm-up
    nsim = len(params)
    phi_ref = single["phi"]
    for loop, label in (
        ("combined", "one combined nlsys"),
        ("interconnect", "control.interconnect"),
    ):
        times, resp = timed(
            lambda loop=loop: nlr.simulate_reference(designs=designs, scenario=SCENARIO, duration=DURATION, loop=loop),
            repeats=repeats[loop],
            warmup=0,
        )
        b.add(
            f"d_{loop}_single",
            f"python-control input_output_response, {label}, {DURATION:g} s",
            "s",
            times,
            note="report's nonlinear eqs., continuous DOFB, RK45 (default)",
        )
        phi = np.asarray(resp.outputs[0])
        if phi.shape == phi_ref.shape:
            diff = phi - phi_ref
            rms = float(np.sqrt(np.mean(diff**2)) / math.radians(STEP_DEG))
            b.add(
                f"d_{loop}_rms",
                "  sanity: RMS(roll heli-mj - roll python-control) / 15 deg",
                "%",
                [100 * rms],
                note=f"max |diff| {math.degrees(float(np.max(np.abs(diff)))):.3f} deg",
            )
        k = sweep_runs[loop]
        sw = []
        for p in params[:k]:
            t0 = time.perf_counter()
            nlr.simulate_reference(designs=designs, scenario=SCENARIO, params=p, duration=DURATION, loop=loop)
            sw.append(time.perf_counter() - t0)
        mean = sum(sw) / len(sw)
        b.add(
            f"d_{loop}_sweep",
            f"  sweep of N = {nsim}: {k} runs timed (mean {mean:.2f} s) x {nsim}",
            "s",
            [mean * nsim],
            extrapolated=True,
            note="EXTRAPOLATED",
        )


# ----- (e), (f) -----------------------------------------------------------------------------


def design_times(b: Bench, *, repeats: int) -> None:
    import heli_mj.sim.setup as hs

    times, _ = timed(lambda: linearize(), repeats=repeats, warmup=1)
    b.add("e_linearize", "linearize() (free rig, level hover)", "ms", [t * 1e3 for t in times])
    tuning = load_tuning("table3")

    def design() -> Any:
        return design_controllers(controller="dofb", tuning=tuning, params=Params(), travel="free")

    times, _ = timed(design, repeats=repeats, warmup=1)
    b.add(
        "e_design",
        "design_controllers(dofb, table3), linearisation cached",
        "ms",
        [t * 1e3 for t in times],
        note="two LQ servos + two LQEs",
    )
    cache = getattr(hs, "_linearization", None)
    if cache is not None and hasattr(cache, "cache_clear"):

        def cold() -> Any:
            cache.cache_clear()
            return design()

        times, _ = timed(cold, repeats=repeats, warmup=0)
        b.add(
            "e_design_cold",
            "design_controllers(...) with its linearisation (cache cleared)",
            "ms",
            [t * 1e3 for t in times],
        )


def _head(res: Result, seconds: float) -> Result:
    n = int(np.searchsorted(res.time, res.time[0] + seconds + 1e-9, side="right"))
    return Result(
        signals={k: v[:n] for k, v in res.signals.items()},
        qpos=res.qpos[:n],
        info=res.info,
        status=res.status,
    )


def _one_rrd_cost(b: Bench, *, res: Result, folder: Path, repeats: int) -> None:
    """``run --one-rrd``: four runs as four recordings of one file against four files of one, in one run."""
    from heli_mj.media.recording import record
    from heli_mj.media.recording_set import recording_set

    def files() -> None:
        for k in range(4):
            record(result=res, path=folder / f"case{k}.rrd")

    def one_file() -> None:
        with recording_set(folder / "set.rrd") as rrd:
            for k in range(4):
                rrd.add(result=res, name=f"case{k}")

    alone = b.add("f_record_4files", "  4 runs, a file each", "s", timed(files, repeats=repeats, warmup=0)[0])
    together = b.add(
        "f_record_set4",
        "  4 runs, each its own recording of one file (run --one-rrd)",
        "s",
        timed(one_file, repeats=repeats, warmup=1)[0],
        note=f"file {(folder / 'set.rrd').stat().st_size / 1e6:.1f} MB",
    )
    b.ratio("f_set_over_files", "(f) 4 runs into one .rrd / into 4 .rrd files", together.best / alone.best)


def outputs_cost(b: Bench, *, res: Result, repeats: int, video_repeats: int) -> None:
    from heli_mj.media.recording import record
    from heli_mj.media.video import render_video

    run_wall = b.rows["b_wall"].best
    with tempfile.TemporaryDirectory(prefix="heli-bench-") as tmp:
        rrd = Path(tmp) / "run.rrd"
        times, _ = timed(lambda: record(result=res, path=rrd), repeats=repeats, warmup=1)
        b.add(
            "f_record",
            f"record() of the {DURATION:g}-s run ({res.n} samples)",
            "s",
            times,
            note=f"file {rrd.stat().st_size / 1e6:.1f} MB",
        )
        b.add(
            "f_record_pct",
            "  relative to the run's wall time (b)",
            "%",
            [100 * t / run_wall for t in times],
        )
        _one_rrd_cost(b, res=res, folder=Path(tmp), repeats=repeats)
        fps, seconds = 30, 3.0
        clip = _head(res, seconds)
        mp4 = Path(tmp) / "run.mp4"
        render_video(result=_head(res, 0.2), path=mp4, fps=fps, width=640, height=480)  # warm-up: GL context
        frames = math.floor(seconds * fps) + 1
        times, _ = timed(
            lambda: render_video(result=clip, path=mp4, fps=fps, width=640, height=480),
            repeats=video_repeats,
            warmup=0,
        )
        b.add(
            "f_video",
            f"render_video of {seconds:g} s at 640x480, {fps} fps ({frames} frames)",
            "s",
            times,
            note="end to end: renderer, overlay, ffmpeg",
        )
        b.add("f_video_frame", "  per frame", "ms/frame", [t / frames * 1e3 for t in times])
        frames20 = math.floor(DURATION * fps) + 1
        b.add(
            "f_video_20s",
            f"  the {DURATION:g}-s run's video ({frames20} frames)",
            "s",
            [t / frames * frames20 for t in times],
            extrapolated=True,
            note="EXTRAPOLATED from the 3-s clip",
        )
        b.add(
            "f_video_pct",
            "  relative to the run's wall time (b)",
            "%",
            [100 * t / frames * frames20 / run_wall for t in times],
            extrapolated=True,
        )


# ----- the profile ----------------------------------------------------------------------------

#: The compiled loop (physics and controllers together) and MuJoCo's step functions, by cProfile name.
_PHYSICS = ("advance", "mj_step1", "mj_step2", "mj_step")


def profile(label: str, fn: Callable[[], Any]) -> dict[str, Any]:
    """cProfile ``fn``: total, the share inside MuJoCo's step functions, and the top functions."""
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    st = pstats.Stats(pr)
    total = st.total_tt  # type: ignore[attr-defined]
    stats = st.stats  # type: ignore[attr-defined]
    physics = sum(v[2] for k, v in stats.items() if any(name in k[2] for name in _PHYSICS))
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(12)
    lines = [ln for ln in buf.getvalue().splitlines() if ln.strip()]
    start = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("ncalls")), 0)
    print(
        f"\nprofile: {label}: {total:.2f} s under cProfile, the compiled loop {physics:.2f} s "
        f"({100 * physics / total:.0f}%), the rest Python {100 * (1 - physics / total):.0f}%"
    )
    print("\n".join(lines[start : start + 13]))
    return {
        "label": label,
        "total_s": total,
        "physics_s": physics,
        "physics_share": physics / total,
    }


# ----- printing -------------------------------------------------------------------------------


def print_table(b: Bench, info: dict[str, Any], mode: str, notes: list[str]) -> None:
    print()
    print(f"heli-mj benchmark ({mode})")
    print(
        f"machine: {info['cpu']}, {info['cores']} cores ({info['cores_usable']} usable), "
        f"python {info['python']}, mujoco {info['mujoco']}, numpy {info['numpy']}, "
        f"control {info['control']}, scipy {info['scipy']}"
    )
    blas = ", ".join(f"{k}={v}" for k, v in info["blas_threads_env"].items())
    print(f"thread settings: {blas}")
    print(f"load average (1, 5, 15 min) at start {info['load_average_start']}, at end {info.get('load_average_end')}")
    print(
        "statistic: best of n repeats after a warm-up (median beside it); time.perf_counter; "
        "ratios and targets use the best"
    )
    for n in notes:
        print(n)
    print()
    w = 76
    print(f"{'row':<7} {'measurement':<{w}} {'best':>10} {'median':>10}  {'unit':<12} {'n':>2}  note")
    groups = {
        "a": "(a)",
        "b": "(b)",
        "c": "(c)",
        "t": "(60 s)",
        "s": "(sweep)",
        "d": "(d)",
        "e": "(e)",
        "f": "(f)",
        "g": "(g)",
        "h": "(h)",
        "u": "(u)",
    }
    for key, row in b.rows.items():
        if key == "sweep_1000" and row is b.rows.get("sweep_wall"):
            continue
        tag = groups.get(key[0], "")
        med = _fmt(row.median) if len(row.samples) > 1 else ""
        print(
            f"{tag:<7} {row.label:<{w}} {_fmt(row.best):>10} {med:>10}  {row.unit:<12} "
            f"{len(row.samples):>2}  {row.note}"
        )
    print("\nratios")
    for r in b.ratios:
        print(f"  {r['label']:<96} {_fmt(r['value']):>8}")
    print("\ntargets")
    for t in b.targets:
        verdict = "PASS" if t["passed"] else f"MISS by {t['miss_factor']:.1f}x"
        rel = ">=" if t["at_least"] else "<="
        print(
            f"  {t['label']:<68} {_fmt(t['measured']):>9} {rel} {_fmt(t['limit']):<7} "
            f"{t['unit']:<12} "
            f"{verdict:<14} {t['note']}"
        )


# ----- main -----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and a 200-sample sweep (extrapolated)")
    ap.add_argument(
        "--samples",
        type=int,
        default=None,
        help="N of the batched closed loop (c) and of the python-control sweep (default 256)",
    )
    ap.add_argument("--json", type=Path, default=None, help="write every measured number to this file")
    ap.add_argument("--chunk-size", type=int, default=200, help="sweep chunk size (default 200)")
    ap.add_argument(
        "--profile",
        action="store_true",
        help="also cProfile the single and the batched closed loop",
    )
    ap.add_argument("--gym", action="store_true", help="only row (h): the Gymnasium environments against IP-v5")
    ap.add_argument("--user", action="store_true", help="only rows (u): your own controllers against the DOFB")
    args = ap.parse_args(argv)
    start = time.perf_counter()
    quick = args.quick
    nsim = args.samples if args.samples is not None else 256
    if nsim < 3:
        ap.error(f"--samples={nsim} must be at least 3")
    nthread = os.cpu_count() or 1
    mode = "quick" if quick else "full"
    rep = {
        "a": 3 if quick else 7,
        "a_batch": 1 if quick else 3,
        "b": 3 if quick else 5,
        "c": 1 if quick else 2,
        "t60": 1 if quick else 3,
        "e": 3 if quick else 7,
        "f": 2 if quick else 3,
        "video": 1 if quick else 2,
        "g": 2 if quick else 3,
    }
    sweep_samples = 200 if quick else 1000
    info = machine()
    print(f"heli-mj benchmark ({mode}) starting; the table is printed at the end", flush=True)
    b = Bench()
    if args.user:
        user_controllers(b, repeats=rep["b"])
        info["load_average_end"] = _loadavg()
        print_table(b, info, mode + ", rows (u) only", [])
        print(f"\ntotal wall time of this benchmark: {time.perf_counter() - start:.0f} s")
        return 0
    params = [Params(**pt) for pt in random_points(n=nsim, seed=0)]
    gym = {"n": nsim, "nthread": nthread, "rounds": 3 if quick else 5, "single_steps": 3000, "vector_steps": 40}
    if args.gym:
        gym_bench.gym_rows(b, **gym)
        info["load_average_end"] = _loadavg()
        print_table(b, info, f"{mode}, row (h) only", [])
        print(f"\ntotal wall time of this benchmark: {time.perf_counter() - start:.0f} s ({mode}, row (h) only)")
        return 0

    physics_floor(b, nbatch=nsim, nthread=nthread, repeats=rep["a"], batch_repeats=rep["a_batch"])
    res = single_run(b, repeats=rep["b"])
    batch_run(b, params=params, repeats=rep["c"])
    sixty_seconds(b, repeats=rep["t60"])
    sweep_1000(b, samples=sweep_samples, chunk_size=args.chunk_size)
    physics_floor(b, nbatch=nsim, nthread=nthread, repeats=rep["a"], batch_repeats=rep["a_batch"], again=True)
    python_control(
        b,
        single=res,
        params=params,
        repeats={"combined": 2 if quick else 3, "interconnect": 1 if quick else 3},
        sweep_runs={"combined": 3, "interconnect": 1 if quick else 3},
    )
    design_times(b, repeats=rep["e"])
    outputs_cost(b, res=res, repeats=rep["f"], video_repeats=rep["video"])
    compile_cost(b, repeats=rep["g"])
    schedule_cost(b, repeats=rep["b"])
    score_standard(b, repeats=1 if quick else 2)
    gym_bench.gym_rows(b, **gym)
    user_controllers(b, repeats=rep["b"])
    floor_us = min(b.rows["a_single"].best, b.rows["a_single2"].best)
    identify_speed.identify_times(b, repeats=1 if quick else 3, floor_us=floor_us)

    r = b.rows
    # The floor: the least disturbed of its measurements at the start and after the sweep.
    a1 = min(r["a_single"].best, r["a_single2"].best)
    ab = min(r["a_batch"].best, r["a_batch2"].best)
    steps60, steps20 = 60000, round(DURATION / 0.001)
    b.ratio("b_over_a", "(b) whole 20-s simulate() per step / floor per step (1 thread)", r["b_step"].best / a1)
    b.ratio("b_kernel_over_a", "(b) compiled loop alone per step / floor per step", r["b_kernel"].best / a1)
    b.ratio(
        "t60_over_floor",
        "(60 s) whole simulate() / (60000 x floor per step)",
        r["t60_wall"].best / (steps60 * a1 * 1e-6),
    )
    b.ratio("t60_kernel_over_a", "(60 s) compiled loop alone per step / floor per step", r["t60_kernel"].best / a1)
    b.ratio(
        "c_over_abatch",
        f"(c) batch per sim-step / rollout batch per sim-step ({nthread} threads)",
        r["c_step"].best / ab,
    )
    b.ratio("a_speedup", f"(a) rollout speed-up on {nthread} threads (1-thread / batch per sim-step)", a1 / ab)
    b.ratio(
        "c_speedup",
        "(c) vs (b): a run inside a batch / a run alone, wall per run",
        r["b_wall"].best / (r["c_wall"].best / nsim),
    )
    sweep_floor = sweep_samples * steps20 * ab * 1e-6
    b.ratio(
        "sweep_over_floor",
        f"(sweep) sweep of {sweep_samples} / {nthread}-thread rollout of the same steps ({sweep_floor:.1f} s)",
        r["sweep_wall"].best / sweep_floor,
    )
    pc_single = min(r["d_combined_single"].best, r["d_interconnect_single"].best)
    pc_sweep = min(r["d_combined_sweep"].best, r["d_interconnect_sweep"].best)
    for loop in ("combined", "interconnect"):
        b.ratio(
            f"d_single_{loop}",
            f"python-control single ({loop}) / heli-mj single (b): >1 = heli-mj faster",
            r[f"d_{loop}_single"].best / r["b_wall"].best,
        )
        b.ratio(
            f"d_sweep_{loop}",
            f"python-control sweep of {nsim} ({loop}, extrapolated) / heli-mj batch (c)",
            r[f"d_{loop}_sweep"].best / r["c_wall"].best,
        )
    b.ratio(
        "d_sweep_over_floor",
        f"python-control sweep of {nsim} (faster loop) / {nthread}-thread rollout of its steps (the best possible)",
        pc_sweep / (nsim * steps20 * ab * 1e-6),
    )
    recorded = (r["b_wall"].best + r["f_record"].best) / r["b_wall"].best
    b.ratio("f_recorded", "(f) recorded run (simulate + record) / unrecorded run", recorded)

    b.target(
        "t_60s",
        "whole 60-s simulate() (warm) <= 1.5 x (60000 x floor)",
        r["t60_wall"].best / (steps60 * a1 * 1e-6),
        1.5,
        "x floor",
    )
    b.target(
        "t_step",
        "per step, setup excluded (60-s run) <= 1.15 x floor",
        r["t60_kernel"].best / a1,
        1.15,
        "x floor",
    )
    b.target(
        "t_sweep",
        f"1000 x 20-s sweep on {nthread} cores <= 1.3 x {nthread}-thread rollout",
        r["sweep_1000"].best / (1000 * steps20 * ab * 1e-6),
        1.3,
        "x rollout",
        note="EXTRAPOLATED from 200 samples" if quick else "",
    )
    b.target(
        "t_pc_single",
        "faster than python-control for one run (its faster loop)",
        pc_single / r["b_wall"].best,
        3.0,
        "x",
        at_least=True,
    )
    b.target(
        "t_pc_sweep",
        f"faster than python-control per sweep (N = {nsim}, its faster loop)",
        pc_sweep / r["c_wall"].best,
        15.0,
        "x",
        at_least=True,
        note="python-control side extrapolated",
    )
    b.target("t_record", "recorded run (rerun) / unrecorded run", recorded, 3.0, "x")
    b.target(
        "t_schedule",
        "scheduled design's compiled loop per step <= 1.10 x the fixed design's",
        r["s_scheduled"].best / r["s_fixed"].best,
        1.10,
        "x fixed",
    )
    b.target(
        "t_score", f"heli-mj score dofb on the standard set, {nthread} cores <= 60 s", r["score_dofb"].best, 60.0, "s"
    )
    b.extra["python_control_single_best_s"] = pc_single

    prof = []
    if args.profile:
        prof.append(
            profile(
                f"simulate({SCENARIO}), {DURATION:g} s",
                lambda: simulate(scenario=SCENARIO, travel="free", duration=DURATION),
            )
        )
        prof.append(
            profile(
                f"simulate_batch({SCENARIO}), N = {nsim}, 2 s",
                lambda: simulate_batch(scenario=SCENARIO, params=params, travel="free", duration=2.0),
            )
        )

    info["load_average_end"] = _loadavg()
    total = time.perf_counter() - start
    notes = [
        f"N = {nsim} plants in (c) and the python-control sweep; sweep target measured on "
        f"{sweep_samples} samples" + (" and extrapolated" if sweep_samples != 1000 else ""),
        (
            f"floor for the ratios: the best of row (a) at the start and after the sweep, {_fmt(a1)} µs/step on "
            f"1 thread, {_fmt(ab)} µs/sim-step on {nthread}"
        ),
    ]
    print_table(b, info, mode, notes)
    print(f"\ntotal wall time of this benchmark: {total:.0f} s ({mode})")
    if args.json is not None:
        out = {
            "mode": mode,
            "machine": info,
            "n_samples": nsim,
            "sweep_samples": sweep_samples,
            "statistic": "best of repeats after warm-up (median also given)",
            "rows": {k: v.as_dict() for k, v in r.items()},
            "ratios": b.ratios,
            "targets": b.targets,
            "extra": b.extra,
            "profile": prof,
            "total_wall_s": total,
        }
        args.json.write_text(json.dumps(out, indent=2))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
