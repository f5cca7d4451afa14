"""``scenarios``, ``simulate``, ``run``, ``fly``, ``view``: flying scenarios, and what a flight writes.

Library imports are deferred into the commands: each loads only what it uses (the simulator, the renderer).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from heli_mj.cli.common import CliError, holder, note_takeover, out_folder, params_of, print_json
from heli_mj.errors import InputError
from heli_mj.files import check_writable, output_set
from heli_mj.progress import echo
from heli_mj.progress import task as progress_task
from heli_mj.sim.scenario import CONTROLLER_HELP, EXTERNAL, load_scenario, scenario_names, table2_names

if TYPE_CHECKING:
    from heli_mj.sim.cases import Case
    from heli_mj.sim.setup import RunOptions

__all__ = ["cmd_fly", "cmd_run", "cmd_scenarios", "cmd_simulate", "cmd_view", "controllers_epilog"]


def controllers_epilog() -> str:
    """The controllers a scenario can fly (``controller = "..."``, ``simulate --controller``), one a line."""
    lines = ["controllers a scenario flies (scenario 'controller = ...', 'heli-mj simulate --controller NAME'):"]
    width = max(len(name) for name in CONTROLLER_HELP)
    lines += [f"  {name:<{width}} {text}" for name, text in CONTROLLER_HELP.items()]
    return "\n".join(lines)


def cmd_scenarios(args: argparse.Namespace) -> int:
    """``scenarios``: the shipped scenarios, and the controllers a scenario flies."""
    rows = [load_scenario(n).as_dict() for n in scenario_names()]
    if args.json:
        print_json(rows)
        return 0
    from heli_mj.tables import format_table  # deferred (start-up): python-control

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
    print()
    print(controllers_epilog())
    return 0


def _sim_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`heli_mj.sim.cases.fly`'s options from the command line (those given, and the parameters)."""
    kw: dict[str, Any] = {"params": params_of(args)}
    for name in ("tuning", "duration", "control_period", "seed"):
        value = getattr(args, name, None)
        if value is not None:
            kw[name] = value
    if getattr(args, "quantize", False):
        kw["quantize"] = True
    if getattr(args, "noise_deg", None) is not None:
        kw["noise_deg"] = args.noise_deg
    return kw


def _check_run(*, scenario: str, travel: str | None, kwargs: dict[str, Any]) -> RunOptions:
    """Resolve a run's options (scenario, rig, tuning, duration, period, sensors) now, before any work."""
    from heli_mj.sim.setup import resolve_options, timestep_of  # deferred (start-up): python-control

    options = {k: v for k, v in kwargs.items() if k != "params"}
    return resolve_options(scenario=scenario, travel=travel, timestep=timestep_of(kwargs["params"]), **options)


def cmd_simulate(args: argparse.Namespace) -> int:
    """``simulate``: one closed-loop run, its metrics, and the files, recording and video asked for."""
    from heli_mj.sim.cases import fly_options, write_outputs  # deferred (start-up): the simulator, python-control
    from heli_mj.tables import metrics_table

    kwargs = _sim_kwargs(args)
    own = args.controller is not None and ":" in args.controller  # module:object, your controller
    if own:
        from heli_mj.sim.user import resolve_controller  # deferred (start-up): the simulator

        if args.tuning is not None:
            raise CliError(f"--tuning sets a shipped design's weights; {args.controller!r} is a controller of your own")
        kwargs["controller"] = EXTERNAL
        controller = resolve_controller(controller=args.controller)  # imported and checked before any work
    elif args.controller is not None:
        kwargs["controller"] = args.controller
    if getattr(args, "gains", None) is not None:
        from heli_mj.sim.given import given_controller  # deferred (start-up): python-control, SciPy

        kwargs["gains"] = given_controller(args.gains)
    options = _check_run(scenario=args.scenario, travel=args.travel, kwargs=kwargs)  # resolved once
    if options.gains is not None:  # its period and operating point, checked before any work
        options.gains.compensators(period=options.period, params=kwargs["params"])
    _check_media_args(args)
    out_dir = out_folder(args.out) if args.out is not None else None
    with contextlib.ExitStack() as stack:  # --out: locked before flying; its three files moved in together
        outset = stack.enter_context(output_set(out_dir, command=holder(args))) if out_dir is not None else None
        if outset is not None:
            note_takeover(args, outset.lock)
        if own:
            from heli_mj.sim.user import fly_controller_options

            case = fly_controller_options(
                controller=controller, name=args.controller, options=options, params=kwargs["params"]
            )
        else:
            case = fly_options(options=options, params=kwargs["params"])
        written: list[Path] = []
        if outset is not None:
            write_outputs(case=case, out_dir=outset.staging)
            written = outset.commit()
        written += _write_media(args, case)  # --rrd / --video may point into --out: still locked
    if args.json:
        print_json(case.metrics.as_dict())
    else:
        print(metrics_table(cases=[case]))
        if case.result.status != "ok":
            print(f"run stopped early: {case.result.status}")
        for path in written:
            print(f"wrote {path}")
    return 1 if (args.strict and not case.metrics.passed) else 0


def _check_media_args(args: argparse.Namespace) -> None:
    """Validate the recording and video options before any simulation (bad values: exit 2)."""
    if getattr(args, "rrd", None) or getattr(args, "rrds", False):
        from heli_mj.media.rerun_switch import RERUN_OFF, rerun_enabled  # deferred (start-up): rerun

        if not rerun_enabled():
            raise CliError(f"{RERUN_OFF}, or {'drop --rrd' if getattr(args, 'rrd', None) else 'pass --no-rrd'}")
    if getattr(args, "rrd", None):
        path = Path(args.rrd)
        if path.suffix != ".rrd":
            raise CliError(f"--rrd {args.rrd!r} must end in .rrd")
        check_writable(path)
    if getattr(args, "video", None) or getattr(args, "videos", True):
        from heli_mj.media.gl import check_backend, fallback_note  # deferred (start-up): MuJoCo, the renderer
        from heli_mj.media.video import VIDEO_SUFFIXES, check_video
        from heli_mj.plant.model import build_model

        if getattr(args, "video", None):
            path = Path(args.video)
            if path.suffix.lower() not in VIDEO_SUFFIXES:
                raise CliError(f"--video {args.video!r} must end in one of {', '.join(VIDEO_SUFFIXES)}")
            check_writable(path)
        # The longest video asked for: --duration, else the scenario's (run: the longest Table 2 case).
        scenarios = [args.scenario] if getattr(args, "scenario", None) is not None else table2_names()
        duration = getattr(args, "duration", None)
        if duration is None:
            duration = max(load_scenario(name).duration for name in scenarios)
        frames = {"fps": args.fps, "width": args.width, "height": args.height, "camera": args.camera}
        check_video(model=build_model(), quality=args.quality, duration_s=duration, **frames)
        check_backend()  # MUJOCO_GL's value and a probe context: refused (exit 2) before any simulation
        if fallback_note():
            print(f"heli-mj {args.command}: note: {fallback_note()}", file=sys.stderr)


def _write_media(args: argparse.Namespace, case: Case) -> list[Path]:
    """Write ``simulate``'s recording (``--rrd``, ``--spawn``, ``--connect``) and video (``--video``)."""
    from heli_mj.plant.model import build_model  # deferred (start-up): MuJoCo, the renderer

    written: list[Path] = []
    stream = args.rrd or args.spawn or args.connect
    if not (stream or args.video):
        return written
    scene = build_model(params=case.info.params, travel=case.travel)
    if stream:
        from heli_mj.media.recording import record

        out = record(
            result=case.result,
            path=args.rrd,
            model=scene,
            spawn=args.spawn,
            connect=args.connect,
            specs=case.metrics.specs,
        )
        if out is not None:
            written.append(out)
    if args.video:
        from heli_mj.media.video import render_video

        with progress_task(f"rendering {args.video}"):  # seconds per simulated second at high quality
            written.append(render_video(result=case.result, path=args.video, model=scene, **_video_options(args)))
    return written


def cmd_fly(args: argparse.Namespace) -> int:
    """``fly SCENARIO --live``: the closed loop in MuJoCo's viewer, in real time (:mod:`heli_mj.live`)."""
    from heli_mj.live import fly_live, live_loop, require_display  # deferred (start-up): MuJoCo, the simulator

    if not args.live:
        raise CliError("fly needs --live (MuJoCo's viewer, in real time); to fly a scenario offline use 'simulate'")
    require_display()  # before any work: one line naming DISPLAY, exit 2

    for flag, value, suffix in (("--rrd", args.rrd, ".rrd"), ("--screenshot", args.screenshot, ".png")):
        if value is not None:
            if Path(value).suffix != suffix:
                raise CliError(f"{flag} {value!r} must end in {suffix}")
            check_writable(Path(value))
    kwargs = {k: v for k, v in _sim_kwargs(args).items() if k != "duration"}
    loop = live_loop(scenario=args.scenario, travel=args.travel, controller=args.controller, **kwargs)
    summary = fly_live(
        loop=loop,
        duration=args.duration,
        rrd=args.rrd,
        spawn=args.spawn,
        connect=args.connect,
        screenshot=args.screenshot,
    )
    roll, pitch, travel = summary.final_deg
    print(
        f"flew {summary.sim_time_s:.2f} s in {summary.wall_time_s:.2f} s of wall time ({summary.frames} frames, "
        f"largest lag {summary.max_lag_s * 1e3:.0f} ms): roll {roll:.2f} deg, pitch {pitch:.2f} deg, "
        f"travel {travel:.2f} deg; {summary.status}"
    )
    for path in (summary.rrd, args.screenshot):
        if path is not None:
            print(f"wrote {path}")
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """``view``: open a recording in the rerun viewer, or say why it cannot here and how to open it."""
    path = Path(args.file)
    if not path.is_file() or path.suffix != ".rrd":
        raise CliError(f"{args.file!r} is not an .rrd file")
    from heli_mj.media.recording_set import recording_count  # deferred (start-up): rerun

    viewer = shutil.which("rerun")
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    # Several recordings (run --one-rrd): streamed on stdin, as a named file opens only the first (rerun's catalog)
    try:
        many = recording_count(path) > 1
    except InputError:  # a file rerun cannot read: the viewer says why as it opens it
        many = False
    arg = f"- < {path}" if many else str(path)  # what follows `rerun` on a command line
    how = f"  rerun {arg}\n" + (
        f"(streamed, so the viewer lists every recording; 'rerun {path}' opens only the first while rerun's "
        "Settings > Viewer catalog > 'Load files via Viewer catalog' is on)"
        if many
        else f"(or the web viewer, from any machine with a browser: rerun --web-viewer {path})"
    )
    if args.print_only:
        print(f"to open {path}:\n{how}")
        return 0
    if viewer is None:
        print(
            f"the rerun viewer is not on PATH here (it is the 'rerun' command rerun-sdk installs beside heli-mj: "
            f"activate the environment heli-mj is installed in, or run '{sys.executable} -m rerun {arg}'); "
            f"to open {path}:\n{how}"
        )
        return 0
    if not display:
        print(
            f"no display here (DISPLAY and WAYLAND_DISPLAY are unset): to open {path}, "
            f"run on a machine with a screen:\n{how}"
        )
        return 0
    if many:
        with path.open("rb") as stream:
            return subprocess.call([viewer, "-"], stdin=stream)
    return subprocess.call([viewer, str(path)])


def cmd_run(args: argparse.Namespace) -> int:
    """``run``: the campaign (:func:`heli_mj.campaign.run_campaign`), its metrics table and what it wrote."""
    from heli_mj.campaign import RUN_RECORDING, campaign_runs, run_campaign  # deferred (start-up): simulator, renderer
    from heli_mj.tables import metrics_table, not_applicable_note

    runs = campaign_runs(travels=args.travel)
    for name, travel in runs:  # every case's options and the media options checked before the folder exists
        _check_run(scenario=name, travel=travel, kwargs=_sim_kwargs(args))
    _check_media_args(args)
    out = out_folder(args.out)
    start = time.perf_counter()
    result = run_campaign(
        out=out,
        travels=args.travel,
        options=_sim_kwargs(args),
        rig=args.rig,
        holder=holder(args),
        rrds=args.rrds,
        one_rrd=args.one_rrd,
        csv=args.csv,
        videos=args.videos,
        all_videos=args.all_videos,
        video_options=_video_options(args),
        progress=lambda text: echo(text, end=""),  # whole lines above the bar on a terminal
        on_lock=lambda lock: note_takeover(args, lock),
    )
    cases, filmed = result.cases, result.filmed
    print()
    note = not_applicable_note(cases=cases)
    if note:  # said once, above the table, instead of on every such row
        print(note + "\n")
    print(metrics_table(cases=cases, explain_na=note is None))
    kinds = (["csv"] if args.csv else []) + ["npz", "json"] + (["rrd"] if args.rrds and not args.one_rrd else [])
    shown = "".join(f", {out / f'{c.stem}.mp4'}" for c in filmed) if len(filmed) < len(cases) else ""
    if filmed and not shown:
        kinds.append("mp4")
    shown += f", {out / RUN_RECORDING} (every case its own recording)" if args.rrds and args.one_rrd else ""
    print(
        f"\nwrote {out}/<scenario>-<travel>.{{{','.join(kinds)}}}{shown} and {out / 'summary.json'} "
        f"in {time.perf_counter() - start:.0f} s"
    )
    return 1 if (args.strict and not result.passed) else 0


def _video_options(args: argparse.Namespace) -> dict[str, Any]:
    """:func:`heli_mj.media.video.render_video`'s options from the command line."""
    return {
        "fps": args.fps,
        "width": args.width,
        "height": args.height,
        "camera": args.camera,
        "overlay": not args.no_overlay,
        "quality": args.quality,
    }
