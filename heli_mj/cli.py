"""The ``heli-mj`` command line: a thin layer that parses arguments and calls pure functions.

Exit codes: 0 ran; 1 ran with ``--strict`` and a spec failed; 2 bad input (the
message on stderr names the bad value and what would be valid).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from typing import Any

from heli_mj import __version__

__all__ = ["main"]


class CliError(Exception):
    """Bad input from the command line (exit code 2)."""


def _params(args: argparse.Namespace) -> Any:
    from heli_mj.plant.params import preset

    overrides = {}
    for flag, field in (("lp", "L_p"), ("mq", "M_q")):
        value = getattr(args, flag, None)
        if value is not None:
            overrides[field] = value
    return preset(args.preset, **overrides)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _out_folder(text: str) -> Any:
    """``--out`` as a writable folder, created now (before any work) so a bad path fails first."""
    from pathlib import Path

    from heli_mj.files import ensure_folder

    try:
        return ensure_folder(Path(text))
    except ValueError as exc:
        raise CliError(f"--out: {exc}") from None


def _print_json(obj: Any) -> None:
    from heli_mj.sim.cases import json_default

    print(json.dumps(obj, indent=2, default=json_default))


# ----- info ------------------------------------------------------------------------------------


def cmd_info(args: argparse.Namespace) -> int:
    import mujoco

    from heli_mj.plant.model import build_model, model_path
    from heli_mj.plant.params import describe_fields

    p = _params(args)
    model = build_model(params=p)
    if args.json:
        _print_json(
            {
                "params": p.as_dict(),
                "derived": p.derived(),
                "model": {
                    "path": str(model_path()),
                    "nq": model.nq,
                    "nv": model.nv,
                    "na": model.na,
                    "nu": model.nu,
                    "timestep": model.opt.timestep,
                    "joints": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, i) for i in range(model.njnt)],
                    "actuators": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(model.nu)],
                    "sensors": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(model.nsensor)],
                    "cameras": [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)],
                },
            }
        )
        return 0
    print(f"heli-mj parameters (preset {args.preset})")
    values = p.as_dict()
    for row in describe_fields():
        v = values[row["name"]]
        shown = f"{math.degrees(v):.4g} deg" if row["unit"] == "rad" else f"{v:.6g} {row['unit']}"
        print(f"  {row['name']:<13} {shown:<22} {row['description']}  [{row['source']}]")
    print("derived")
    units = {
        "omega_coll0": "rad/s",
        "V_coll0": "V",
        "K_v": "N s/rad",
        "rotor_speed_per_volt": "(rad/s)/V",
        "cyc_mix": "",
        "pitch_natural_frequency": "rad/s",
        "travel_coupling": "1/s^2",
    }
    for k, v in p.derived().items():
        print(f"  {k:<24} {v:.6g} {units[k]}")
    print(f"model {model_path()}")
    print(
        f"  nq={model.nq} nv={model.nv} na={model.na} nu={model.nu} timestep={model.opt.timestep:g} s "
        f"integrator={mujoco.mjtIntegrator(model.opt.integrator).name}"
    )
    return 0


# ----- trim --------------------------------------------------------------------------------------


def cmd_trim(args: argparse.Namespace) -> int:
    from heli_mj.plant.trim import hover_trim

    p = _params(args)
    t = hover_trim(pitch=math.radians(args.pitch_deg), roll=math.radians(args.roll_deg), params=p, travel=args.travel)
    out = {
        "V_cyc": t.V_cyc,
        "V_coll": t.V_coll,
        "V_front": t.V_front,
        "V_back": t.V_back,
        "omega_coll0": t.omega_coll,
        "pitch_deg": args.pitch_deg,
        "roll_deg": args.roll_deg,
        "residual_qacc": t.residual_qacc,
        "travel_qacc": t.travel_qacc,
        "travel": args.travel,
    }
    if args.json:
        _print_json(out)
        return 0
    print(f"hover trim at pitch {args.pitch_deg:g} deg, roll {args.roll_deg:g} deg ({args.travel} travel)")
    for k in ("V_cyc", "V_coll", "V_front", "V_back"):
        print(f"  {k:<8} {out[k]: .6f} V")
    print(
        f"  omega_coll {t.omega_coll:.4f} rad/s   residual |qacc| {t.residual_qacc:.2e} rad/s^2"
        f"   travel qacc {t.travel_qacc:.4g} rad/s^2"
    )
    return 0


# ----- linearize ---------------------------------------------------------------------------------


def cmd_linearize(args: argparse.Namespace) -> int:
    import numpy as np

    from heli_mj.linear.analysis import analyze_all
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize

    p = _params(args)
    lin = linearize(params=p, travel=args.travel)
    an = analytic_model(params=p)
    keep = [an.state_index(s) for s in lin.model.states]
    A_an, B_an = an.A[np.ix_(keep, keep)], an.B[keep]
    analysis = {k: v.as_dict() for k, v in analyze_all(model=lin.model).items()}
    if args.json:
        _print_json(
            {
                "states": list(lin.model.states),
                "inputs": list(lin.model.inputs),
                "A": lin.model.A,
                "B": lin.model.B,
                "A_analytic": A_an,
                "B_analytic": B_an,
                "dt": lin.dt,
                "A_discrete": lin.A_discrete,
                "B_discrete": lin.B_discrete,
                "native_states": list(lin.native_states),
                "native_inputs": list(lin.native_inputs),
                "eigenvalues": [[float(e.real), float(e.imag)] for e in lin.model.eigenvalues()],
                "analysis": analysis,
                "travel": lin.travel,
                "params": {"L_p": p.L_p, "M_q": p.M_q},
            }
        )
        return 0
    from heli_mj.tables import linearization_table

    print(linearization_table(lin=lin, A_analytic=A_an, B_analytic=B_an, analysis=analysis))
    return 0


# ----- design ------------------------------------------------------------------------------------


def cmd_design(args: argparse.Namespace) -> int:
    from controllers.analysis import design_axis
    from controllers.tuning import load_tuning
    from heli_mj.linear.analytic import analytic_model
    from heli_mj.linear.linearize import linearize
    from heli_mj.tables import design_table

    p = _params(args)
    tuning = load_tuning(args.tuning)
    lm = linearize(params=p, travel=args.travel).model if args.model == "mujoco" else analytic_model(params=p)
    out = {}
    for axis in ("roll", "pitch"):
        d = design_axis(plant=lm.subsystem(axis).ss(), controller=args.controller, tuning=tuning.axis(axis))
        out[axis] = d.as_dict()
    meta = {
        "controller": args.controller,
        "tuning": tuning.name,
        "preset": args.preset,
        "model": args.model,
        "travel": args.travel,
    }
    if args.json:
        _print_json({**out, **meta})
        return 0
    print(design_table(designs=out, meta=meta))
    return 0


# ----- scenarios, simulate, run -------------------------------------------------------------------


def cmd_scenarios(args: argparse.Namespace) -> int:
    from heli_mj.sim.scenario import load_scenario, scenario_names

    rows = [load_scenario(n).as_dict() for n in scenario_names()]
    if args.json:
        _print_json(rows)
        return 0
    from heli_mj.tables import format_table

    print(
        format_table(
            header=["name", "group", "controller", "tuning", "rig", "duration", "description"],
            rows=[
                [
                    r["name"],
                    r["group"],
                    r["controller"],
                    r["tuning"],
                    r["travel"],
                    f"{r['duration_s']:g} s",
                    r["description"],
                ]
                for r in rows
            ],
            align="lllllrl",
        )
    )
    return 0


def _sim_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kw: dict[str, Any] = {"params": _params(args)}
    for name in ("tuning", "duration", "control_period", "seed"):
        value = getattr(args, name, None)
        if value is not None:
            kw[name] = value
    if getattr(args, "quantize", False):
        kw["quantize"] = True
    if getattr(args, "noise_deg", None) is not None:
        kw["noise_deg"] = args.noise_deg
    return kw


def cmd_simulate(args: argparse.Namespace) -> int:

    from heli_mj.sim.cases import fly, write_outputs
    from heli_mj.tables import metrics_table

    _check_media_args(args)
    out_dir = _out_folder(args.out) if args.out is not None else None
    case = fly(scenario=args.scenario, travel=args.travel, **_sim_kwargs(args))
    written = []
    if out_dir is not None:
        written = write_outputs(case=case, out_dir=out_dir)
    written += _write_media(args, case)
    if args.json:
        _print_json(case.metrics.as_dict())
    else:
        print(metrics_table(cases=[case]))
        if case.result.status != "ok":
            print(f"run stopped early: {case.result.status}")
        for path in written:
            print(f"wrote {path}")
    return 1 if (args.strict and not case.metrics.passed) else 0


def _check_media_args(args: argparse.Namespace) -> None:
    """Validate the recording and video options before any simulation (bad values: exit 2)."""
    from pathlib import Path

    from heli_mj.files import check_writable

    if getattr(args, "rrd", None):
        path = Path(args.rrd)
        if path.suffix != ".rrd":
            raise CliError(f"--rrd {args.rrd!r} must end in .rrd")
        check_writable(path)
    if getattr(args, "video", None) or getattr(args, "videos", True):
        from heli_mj.media.video import VIDEO_SUFFIXES, check_camera, check_quality, check_size
        from heli_mj.plant.model import build_model

        if getattr(args, "video", None):
            path = Path(args.video)
            if path.suffix.lower() not in VIDEO_SUFFIXES:
                raise CliError(f"--video {args.video!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
            check_writable(path)
        if not (math.isfinite(args.fps) and args.fps > 0):
            raise CliError(f"--fps {args.fps!r} must be a positive number of frames per second")
        check_quality(args.quality)
        scene = build_model()
        check_camera(scene, args.camera)
        check_size(scene, width=args.width, height=args.height, even=True)


def _write_media(args: argparse.Namespace, case: Any, out_dir: Any = None) -> list[Any]:
    """Write the recording and the video asked for (``simulate``: --rrd/--video; ``run``: both per case)."""
    from pathlib import Path

    from heli_mj.plant.model import build_model

    written: list[Any] = []
    result = case.result
    result.metadata["specs"] = {k: vars(v) for k, v in case.metrics.specs.items()}
    rrd = Path(out_dir) / f"{case.stem}.rrd" if out_dir is not None and args.rrds else getattr(args, "rrd", None)
    video = Path(out_dir) / f"{case.stem}.mp4" if out_dir is not None and args.videos else getattr(args, "video", None)
    spawn, connect = getattr(args, "spawn", False), getattr(args, "connect", None)
    scene = None
    if rrd or spawn or connect or video:
        from heli_mj.plant.params import Params

        scene = build_model(params=Params(**result.metadata["params"]), travel=case.travel)
    if rrd or spawn or connect:
        from heli_mj.media.recording import record

        out = record(result=result, path=rrd, model=scene, spawn=spawn, connect=connect)
        if out is not None:
            written.append(out)
    if video:
        from heli_mj.media.video import render_video

        written.append(
            render_video(
                result=result,
                path=video,
                model=scene,
                fps=args.fps,
                width=args.width,
                height=args.height,
                camera=args.camera,
                overlay=not args.no_overlay,
                quality=args.quality,
            )
        )
    return written


def cmd_view(args: argparse.Namespace) -> int:
    import shutil
    import subprocess
    from pathlib import Path

    path = Path(args.file)
    if not path.is_file() or path.suffix != ".rrd":
        raise CliError(f"{args.file!r} is not an .rrd file")
    viewer = shutil.which("rerun")
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if viewer is None or not has_display or args.print_only:
        where = viewer or "the 'rerun' command (installed with rerun-sdk)"
        print(
            f"no display here: to inspect {path}, run on a machine with a screen:\n  rerun {path}\n"
            f"(the viewer is {where}; the web viewer: rerun --web-viewer {path})"
        )
        return 0
    return subprocess.call([viewer, str(path)])


def cmd_picture(args: argparse.Namespace) -> int:
    from pathlib import Path

    from heli_mj.media.picture import render_picture
    from heli_mj.plant.model import model_dir

    target = Path(args.out) if args.out else model_dir() / "quanser_3dof.png"
    render_picture(
        path=target,
        camera=args.camera,
        width=args.width,
        height=args.height,
        pitch_deg=args.pitch_deg,
        roll_deg=args.roll_deg,
    )
    print(f"wrote {target}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    import time

    from heli_mj.sim.cases import fly, write_json, write_outputs
    from heli_mj.sim.scenario import table2_names
    from heli_mj.tables import metrics_table

    out = _out_folder(args.out)
    _check_media_args(args)
    cases = []
    names_ = table2_names()
    total = len(names_) * len(args.travel)
    start = time.perf_counter()
    videos = args.videos
    args.videos = False  # videos are rendered below, in parallel, once every case has flown
    for rig in args.travel:
        for name in names_:
            k = len(cases) + 1
            print(f"[{k}/{total}] {name} ({rig} travel) ...", end="", flush=True)
            t0 = time.perf_counter()
            case = fly(scenario=name, travel=rig, **_sim_kwargs(args))
            write_outputs(case=case, out_dir=out)
            _write_media(args, case, out_dir=out)
            cases.append(case)
            verdict = "pass" if case.metrics.passed else "FAIL"
            print(f" {verdict} ({time.perf_counter() - t0:.1f} s)")
    args.videos = videos
    if videos:
        _render_videos(args, cases, out)
    summary = {
        "cases": [{"scenario": c.scenario.name, "travel": c.travel, **c.metrics.as_dict()} for c in cases],
        "passed": {rig: all(c.metrics.passed for c in cases if c.travel == rig) for rig in args.travel},
        "wall_time_s": time.perf_counter() - start,
    }
    write_json(obj=summary, path=out / "summary.json")
    print()
    print(metrics_table(cases=cases))
    kinds = ["csv", "npz", "json"] + (["rrd"] if args.rrds else []) + (["mp4"] if args.videos else [])
    print(
        f"\nwrote {out}/<scenario>-<travel>.{{{','.join(kinds)}}} and {out / 'summary.json'} "
        f"in {time.perf_counter() - start:.0f} s"
    )
    return 1 if (args.strict and not all(c.metrics.passed for c in cases)) else 0


def _render_one(job: dict[str, Any]) -> str:
    """Render one case's video in a worker process (module-level, so it pickles)."""
    from heli_mj.media.video import render_video
    from heli_mj.plant.model import build_model
    from heli_mj.plant.params import Params

    result = job["result"]
    scene = build_model(params=Params(**result.metadata["params"]), travel=job["travel"])
    render_video(result=result, path=job["path"], model=scene, **job["options"])
    return str(job["path"])


def _render_videos(args: argparse.Namespace, cases: list[Any], out: Any) -> None:
    """Render every case's video on all cores (one EGL context per worker process)."""
    import concurrent.futures
    import multiprocessing

    options = {
        "fps": args.fps,
        "width": args.width,
        "height": args.height,
        "camera": args.camera,
        "overlay": not args.no_overlay,
        "quality": args.quality,
    }
    jobs = [{"result": c.result, "travel": c.travel, "path": out / f"{c.stem}.mp4", "options": options} for c in cases]
    workers = max(1, min(len(jobs), os.cpu_count() or 1))
    print(f"rendering {len(jobs)} videos on {workers} processes ...", flush=True)
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for k, path in enumerate(pool.map(_render_one, jobs), start=1):
            print(f"  [{k}/{len(jobs)}] {path}", flush=True)


# ----- sweep -------------------------------------------------------------------------------------


def cmd_sweep(args: argparse.Namespace) -> int:
    import sys as _sys

    from heli_mj.sim.cases import write_json
    from heli_mj.sim.sweep import MAX_SWEEP_POINTS, parse_range, sweep

    grid = args.lp is not None or args.mq is not None
    if grid and args.samples is not None:
        raise CliError("give either a grid (--lp/--mq) or --samples, not both")
    if not grid and args.samples is None:
        raise CliError("give a grid (--lp A:B:N and/or --mq A:B:N) or --samples N")
    if args.samples is not None and not 1 <= args.samples <= MAX_SWEEP_POINTS:
        raise CliError(f"--samples {args.samples} must be between 1 and {MAX_SWEEP_POINTS}")
    if args.seed < 0:
        raise CliError(f"--seed {args.seed} must be a non-negative integer")
    if args.chunk_size < 1:
        raise CliError(f"--chunk-size {args.chunk_size} must be at least 1")
    lp = parse_range(text=args.lp, name="lp") if args.lp else None
    mq = parse_range(text=args.mq, name="mq") if args.mq else None
    out = _out_folder(args.out) if args.out else None

    def progress(done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total)
        print(f"\rsweep [{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="", file=_sys.stderr, flush=True)
        if done == total:
            print(file=_sys.stderr)

    res = sweep(
        scenario=args.scenario,
        travel=args.travel,
        tuning=args.tuning,
        lp=lp,
        mq=mq,
        samples=args.samples,
        seed=args.seed,
        duration=args.duration,
        metric=args.metric,
        chunk_size=args.chunk_size,
        progress=progress,
    )
    written = []
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        stem = f"sweep-{res.scenario}-{res.travel}"
        res.write_csv(out / f"{stem}.csv")
        written.append(out / f"{stem}.csv")
        if res.write_parquet(out / f"{stem}.parquet"):
            written.append(out / f"{stem}.parquet")
        if res.write_heatmap(out / f"{stem}.png"):
            written.append(out / f"{stem}.png")
        summary = {k: v for k, v in res.as_dict().items() if k != "samples"}
        write_json(obj=summary, path=out / f"{stem}.json")
        written.append(out / f"{stem}.json")
    if args.json:
        _print_json(res.as_dict())
        return 0
    w = res.as_dict()["worst"]
    value = "never settled / stopped early" if w["value"] is None else f"{w['value']:.4g}"
    print(
        f"{res.scenario} ({res.travel} travel): {res.n_samples} samples in {res.wall_time_s:.1f} s, "
        f"pass rate {res.pass_rate:.1%}"
    )
    print(f"worst {w['axis']} {w['metric']}: {value} at L_p={w['params']['L_p']:.4g}, M_q={w['params']['M_q']:.4g}")
    for path in written:
        print(f"wrote {path}")
    return 0


# ----- report ------------------------------------------------------------------------------------


def cmd_report(args: argparse.Namespace) -> int:

    from heli_mj.report import build_report

    out = _out_folder(args.out)
    print(f"heli-mj report{' --quick' if args.quick else ''} -> {out}/")
    report = build_report(out=out, quick=args.quick, progress=print)
    print("\nclaims of the course report, checked\n")
    print(report.claims_table())
    print("\nrobustness of the Table 3 design (designed at nominal damping)\n")
    print(report.robustness_table())
    print(
        f"\nwrote {len(report.figures)} figures, {out / 'report.md'} and {out / 'report.json'} "
        f"in {report.timings['total']:.1f} s"
    )
    return 0


# ----- parser ------------------------------------------------------------------------------------


def _add_params(p: argparse.ArgumentParser, *, damping: bool = False) -> None:
    p.add_argument(
        "--preset", choices=("nominal", "worst"), default="nominal", help="parameter preset (default nominal)"
    )
    if damping:
        p.add_argument("--lp", type=_finite, default=None, help="roll damping L_p, N m s/rad (report range 0.02..0.2)")
        p.add_argument("--mq", type=_finite, default=None, help="pitch damping M_q, N m s/rad (report range 0.1..0.9)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="heli-mj", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"heli-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="parameters, derived values and a model summary")
    _add_params(p, damping=True)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("trim", help="hover trim voltages at a pitch and roll")
    p.add_argument("--pitch-deg", type=_finite, default=0.0)
    p.add_argument("--roll-deg", type=_finite, default=0.0)
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    _add_params(p, damping=True)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("linearize", help="linear model from mjd_transitionFD beside the report's")
    _add_params(p, damping=True)
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("design", help="design roll and pitch controllers on the linear model")
    p.add_argument("--controller", choices=("lqr", "lqservo", "lqe", "dofb"), default="dofb")
    p.add_argument("--tuning", default="table3", help="a shipped tuning name or a TOML file (default table3)")
    p.add_argument(
        "--model",
        choices=("mujoco", "analytic"),
        default="mujoco",
        help="design on the MuJoCo linearisation (default) or the report's analytic model",
    )
    p.add_argument("--travel", choices=("free", "locked"), default="free")
    _add_params(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("simulate", help="fly one scenario in closed loop on the MuJoCo rig")
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    _add_sim_options(p)
    p.add_argument("--out", default=None, help="write <scenario>-<travel>.csv/.npz/.json into this folder")
    p.add_argument("--strict", action="store_true", help="exit 1 if a spec fails")
    p.add_argument("--json", action="store_true")
    _add_media_options(p)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("run", help="every Table 2 case on both rigs, with files under ./out/")
    p.add_argument("--out", default="out", help="output folder (default ./out)")
    p.add_argument("--travel", nargs="+", choices=("free", "locked"), default=["locked", "free"])
    _add_sim_options(p)
    p.add_argument("--strict", action="store_true", help="exit 1 if any spec fails")
    _add_run_media_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sweep", help="fly a scenario over a grid or random samples of the damping ranges")
    p.add_argument("scenario")
    p.add_argument("--travel", choices=("free", "locked"), default=None)
    p.add_argument("--tuning", default=None)
    p.add_argument("--lp", default=None, metavar="A:B:N", help="grid over L_p (report range 0.02:0.2)")
    p.add_argument("--mq", default=None, metavar="A:B:N", help="grid over M_q (report range 0.1:0.9)")
    p.add_argument("--samples", type=int, default=None, help="random samples over both ranges instead of a grid")
    p.add_argument("--seed", type=int, default=0, help="sampling and noise seed (default 0)")
    p.add_argument("--duration", type=_finite, default=None)
    p.add_argument("--metric", default="settling_time_s", help="ranking metric of the commanded axis")
    p.add_argument("--chunk-size", type=int, default=64, help="samples per batch (default 64)")
    p.add_argument("--out", default=None, help="write CSV (and Parquet), a summary JSON and a heat map here")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("view", help="open a recording in the rerun viewer (or say how, without a display)")
    p.add_argument("file", help="an .rrd file")
    p.add_argument("--print-only", action="store_true", help="only print how to open it")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("picture", help="render the model README's picture (models/quanser_3dof/quanser_3dof.png)")
    p.add_argument("--out", default=None, help="PNG path (default: the model folder's quanser_3dof.png)")
    p.add_argument("--camera", default="overview")
    p.add_argument("--width", type=int, default=960)
    p.add_argument("--height", type=int, default=540)
    p.add_argument("--pitch-deg", type=_finite, default=10.0)
    p.add_argument("--roll-deg", type=_finite, default=15.0)
    p.set_defaults(func=cmd_picture)

    p = sub.add_parser("report", help="the course report's figures, tables and claims, recomputed (PNG + report.md)")
    p.add_argument("--out", default="report", help="output folder (default ./report)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer MuJoCo runs and a 5-point robustness study on two cases (well under a minute)",
    )
    p.set_defaults(func=cmd_report)
    return parser


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tuning", default=None, help="a shipped tuning name or a TOML file (default: the scenario's)")
    p.add_argument("--duration", type=_finite, default=None, help="seconds (default: the scenario's)")
    p.add_argument("--control-period", type=_finite, default=None, help="controller period, s (default 0.001)")
    p.add_argument("--quantize", action="store_true", help="quantise the sensors to the encoders' resolution")
    p.add_argument("--noise-deg", type=_finite, default=None, help="Gaussian sensor noise, standard deviation, deg")
    p.add_argument("--seed", type=int, default=None, help="noise seed")
    _add_params(p, damping=True)


def _add_video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fps", type=_finite, default=30.0, help="video frames per second (default 30)")
    p.add_argument("--width", type=int, default=640, help="video width, px (default 640)")
    p.add_argument("--height", type=int, default=480, help="video height, px (default 480)")
    p.add_argument("--camera", default="tracking", help="camera: tracking (default, follows travel) or overview")
    p.add_argument(
        "--quality",
        choices=("fast", "high"),
        default="fast",
        help="fast: no shadows or reflections (default); high: both, ~6x slower per frame",
    )
    p.add_argument("--no-overlay", action="store_true", help="no time and angle text on the video")


def _add_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``simulate``."""
    p.add_argument("--rrd", default=None, help="write a rerun recording (.rrd) of the run")
    p.add_argument("--spawn", action="store_true", help="stream the recording to a new rerun viewer")
    p.add_argument("--connect", default=None, metavar="URL", help="stream the recording to a running rerun viewer")
    p.add_argument("--video", default=None, help="render the run offscreen to a video (.mp4)")
    _add_video_options(p)
    p.set_defaults(videos=False, rrds=False)


def _add_run_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``run`` (both on by default)."""
    p.add_argument("--no-rrd", dest="rrds", action="store_false", help="skip the .rrd recordings")
    p.add_argument("--no-video", dest="videos", action="store_false", help="skip the .mp4 videos")
    _add_video_options(p)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``heli-mj`` console script."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    # The matrices here are at most 8 x 8: a multi-threaded BLAS only adds overhead (and fights
    # mujoco.batch's threads). Takes effect when numpy is first imported, i.e. below.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (CliError, ValueError, KeyError, OSError) as exc:  # OSError: missing, unwritable, refused
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"heli-mj {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
