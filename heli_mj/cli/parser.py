"""The ``heli-mj`` command line: a thin layer that parses arguments and calls pure functions.

The parser: every command, its options, their help and the argument types that check a value
when the command line is parsed (:func:`build_parser`); the commands live beside it, by concept.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from urllib.parse import urlsplit

from controllers.schema import argument_type
from heli_mj import __version__
from heli_mj.cli.common import add_rig, path_text
from heli_mj.cli.completion import SHELLS, cmd_completion
from heli_mj.cli.design import cmd_design
from heli_mj.cli.envelope import add_arguments as add_envelope_arguments
from heli_mj.cli.envelope import cmd_envelope
from heli_mj.cli.flight import cmd_fly, cmd_run, cmd_scenarios, cmd_simulate, cmd_view, controllers_epilog
from heli_mj.cli.identify import cmd_identify, identify_options
from heli_mj.cli.plant import cmd_info, cmd_linearize, cmd_picture, cmd_trim
from heli_mj.cli.score import add_arguments as add_score_arguments
from heli_mj.cli.score import cmd_score
from heli_mj.cli.study import cmd_report, cmd_sweep, cmd_tune
from heli_mj.plant.params import L_P_RANGE, M_Q_RANGE
from heli_mj.sim.scenario import CONTROLLER_HELP, CONTROLLERS, ScenarioFile
from heli_mj.tune.command import add_arguments as add_tune_arguments

#: The scheduled designs (``<base>-scheduled``, :mod:`heli_mj.sim.schedule`), named without importing it.
_SCHEDULED = tuple(c for c in CONTROLLERS if c.endswith("-scheduled"))

__all__ = ["DESCRIPTION", "EPILOG", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    """The ``heli-mj`` parser: its commands in the order ``--help`` lists them, each calling its ``cmd_*``."""
    parser = argparse.ArgumentParser(
        prog="heli-mj", description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--version", action="version", version=f"heli-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text, add_options, command in _COMMANDS:
        p = sub.add_parser(name, help=help_text)
        add_options(p)
        p.set_defaults(func=command)
    for each in (parser, *sub.choices.values()):
        # argparse (before Python 3.13) reads "-1e-5", "-inf" as an option, so "--mq -1e-5" failed with
        # "expected one argument" instead of naming the value; take every negative number as a value.
        each._negative_number_matcher = _NEGATIVE_NUMBER
    return parser


#: ``heli-mj --help``'s text above the commands, written for a terminal.
DESCRIPTION = """\
heli-mj: a MuJoCo model of the Quanser 3-DOF helicopter (travel, pitch, roll) with the
controllers control courses teach on it (LQR, LQ servo, LQE, DOFB), designed on its
linearisation and flown in closed loop on the course report's test conditions.

Start here:
  heli-mj run                    every Table 2 case on both rigs, files under ./out/
  heli-mj simulate roll+15       one case, its metrics and specs (--rrd, --video to look)
  heli-mj design --controller lqr   gains, poles and margins
  heli-mj scenarios              the shipped scenarios and the controllers they fly"""

#: ``heli-mj --help``'s text below the commands.
EPILOG = """\
'heli-mj COMMAND --help' lists a command's options.
Exit codes: 0 ran; 1 a spec failed with --strict; 2 bad input (the message names the value
and what is valid) or the output folder is another process's; 130/143 stopped by Ctrl-C/SIGTERM.
Tab completion: eval "$(heli-mj completion bash)" (or zsh, fish)."""


#: A value starting with a negative number as typed: -5, -0.5, -.5, -1e-5, -1.5E+3, -inf, -nan, and a
#: sweep axis -0.1:0.2:5 (no command option looks like one).
_NEGATIVE_NUMBER = re.compile(r"^-((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan)(:\S*)?$", re.IGNORECASE)


# Argument types: each checks its value when the command line is parsed, before any work, so a bad
# value exits 2 with argparse's "argument --flag: ..." message naming the flag and the value.


def _controller_name(text: str) -> str:
    """``--controller``: a shipped design's name, or ``module:object`` (your controller; imported when flown)."""
    if text in CONTROLLER_HELP or (text.count(":") == 1 and all(text.split(":"))):
        return text
    raise argparse.ArgumentTypeError(
        f"invalid choice: {text!r} (choose from {', '.join(CONTROLLER_HELP)}, or module:object for your own)"
    )


def _own_controller(text: str) -> str:
    """``sweep --controller``: ``module:object`` (imported and checked before any work)."""
    if text.count(":") == 1 and all(text.split(":")):
        return text
    raise argparse.ArgumentTypeError(
        f"{text!r} is not module:object (your controller, e.g. controllers.examples.pid:PidCascade)"
    )


def _finite(text: str) -> float:
    """A finite number."""
    return _named_number("", text)


def _named_number(name: str, text: str) -> float:
    """``text`` as a finite float; the message names the value as the API does (``name=value``; no
    ``name``: the value alone)."""
    said = f"{name}={text!r}" if name else repr(text)
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{said} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{said} is not a finite number")
    return value


def _positive(name: str, unit: str = "") -> Callable[[str], float]:
    """A finite number > 0."""

    def parse(text: str) -> float:
        value = _named_number(name, text)
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name}={value!r} must be a positive number{unit}")
        return value

    return parse


def _seconds(name: str, field: str) -> Callable[[str], float]:
    """A run length or period, s: the scenario file's ``field`` (one definition) and at most the longest run."""
    check = argument_type(ScenarioFile, field, name=name)

    def parse(text: str) -> float:
        from heli_mj.sim.setup import MAX_DURATION  # deferred (start-up): python-control, only for a --duration

        value = float(check(text))
        if value > MAX_DURATION:
            raise argparse.ArgumentTypeError(f"{name}={value!r} s is longer than the {MAX_DURATION:g} s a run may last")
        return value

    return parse


def _whole(name: str, lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An integer type in ``[lo, hi]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is not a whole number") from None
        if value < lo or (hi is not None and value > hi):
            valid = f"between {lo} and {hi}" if hi is not None else f"at least {lo}"
            raise argparse.ArgumentTypeError(f"{name}={value!r} must be {valid}")
        return value

    return parse


def _damping(field: str) -> Callable[[str], float]:
    """``--lp``/``--mq``: a damping inside the report's range (the CLI has no way past it)."""

    def parse(text: str) -> float:
        lo, hi = {"L_p": L_P_RANGE, "M_q": M_Q_RANGE}[field]
        value = _finite(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{field}={text} N m s/rad is outside the report's range [{lo:g}, {hi:g}]")
        return value

    return parse


def _rerun_url(text: str) -> str:
    """``--connect``: a rerun viewer's gRPC URL, ``rerun+http://host:port/proxy`` (or rerun://, rerun+https://)."""
    schemes = ("rerun", "rerun+http", "rerun+https")
    example = "e.g. rerun+http://127.0.0.1:9876/proxy"
    try:
        url = urlsplit(text)
        port = url.port
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not a URL ({exc}); {example}") from None
    if url.scheme not in schemes:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a rerun URL; valid schemes: {', '.join(s + '://' for s in schemes)}; {example}"
        )
    if not url.hostname or port is None:
        raise argparse.ArgumentTypeError(f"{text!r} must name a host and a port; {example}")
    return text


# ----- the commands' arguments ------------------------------------------------------------


def _info_options(p: argparse.ArgumentParser) -> None:
    """``info``'s arguments."""
    _add_params(p, damping=True)
    _add_json(p)


def _trim_options(p: argparse.ArgumentParser) -> None:
    """``trim``'s arguments."""
    p.add_argument("--pitch-deg", type=_finite, default=0.0, help="pitch to hold, deg (default 0: boom level)")
    p.add_argument("--roll-deg", type=_finite, default=0.0, help="roll to hold, deg (default 0)")
    _add_travel(p, "the rig to trim: free travel (default) or travel locked")
    _add_params(p, damping=True)
    _add_json(p)


def _linearize_options(p: argparse.ArgumentParser) -> None:
    """``linearize``'s arguments."""
    _add_params(p, damping=True)
    _add_travel(p, "linearise the free rig (default; 8 states) or the travel-locked rig")
    _add_json(p)


def _design_options(p: argparse.ArgumentParser) -> None:
    """``design``'s arguments."""
    p.epilog = controllers_epilog()
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.add_argument(
        "--controller",
        choices=("lqr", "lqservo", "lqe", "dofb", "travel-lqservo", "travel-dofb", *_SCHEDULED),
        default="dofb",
        help="the design (default dofb; travel-*: the coupled free-rig designs; *-scheduled: scheduled on the pitch reference; see below)",
    )
    p.add_argument(
        "--tuning",
        default=None,
        help="a shipped tuning name or a TOML file (default: the rig's recommended tuning, its rig file's "
        "[rig] tuning, e.g. quanser-robust for quanser-standard; else table3)",
    )
    p.add_argument(
        "--model",
        choices=("mujoco", "analytic"),
        default="mujoco",
        help="design on the MuJoCo linearisation (default) or the report's analytic model",
    )
    _add_travel(
        p,
        "the rig whose linearisation the design is made on: free travel (default; the travel-* designs need it) "
        "or travel locked",
    )
    _add_params(p)
    p.add_argument(
        "--export",
        type=path_text,
        default=None,
        metavar="FILE",
        help="write the discrete compensator for the real rig to FILE.mat (MATLAB/Simulink) or FILE.json",
    )
    p.add_argument(
        "--rate-hz",
        type=_positive("rate_hz", " of samples per second"),
        default=None,
        help="the exported compensator's sample rate (with --export; default 1000 Hz)",
    )
    p.add_argument(
        "--gains",
        type=path_text,
        default=None,
        metavar="FILE",
        help="check a gains file (.json/.mat) instead of designing: its blocks and closed-loop poles on this rig",
    )
    _add_json(p)


def _scenarios_options(p: argparse.ArgumentParser) -> None:
    """``scenarios``'s arguments."""
    _add_json(p)


def _simulate_options(p: argparse.ArgumentParser) -> None:
    """``simulate``'s arguments."""
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    p.add_argument(
        "--controller",
        type=_controller_name,
        default=None,
        metavar="NAME|MODULE:OBJECT",
        help="fly with this design instead of the scenario's (travel-*: the free rig's coupled designs), or your own "
        "controller (module:object, controllers.protocol), e.g. controllers.examples.pid:PidCascade",
    )
    p.add_argument(
        "--gains",
        type=path_text,
        default=None,
        metavar="FILE",
        help="fly your own compensator: a .json/.mat gains file as 'design --export' writes (at its period)",
    )
    _add_sim_options(p)
    p.add_argument(
        "--out", type=path_text, default=None, help="write <scenario>-<travel>.csv/.npz/.json into this folder"
    )
    p.add_argument("--strict", action="store_true", help="exit 1 if a spec fails")
    _add_json(p)
    _add_media_options(p)


def _fly_options(p: argparse.ArgumentParser) -> None:
    """``fly``'s arguments."""
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    p.add_argument("--live", action="store_true", help="open MuJoCo's interactive viewer (needs a display)")
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    p.add_argument(
        "--controller",
        default=None,
        help="fly with another design, e.g. travel-dofb, or your compiled controller module:object "
        "(default: the scenario's)",
    )
    _add_sim_options(p)
    p._option_string_actions["--duration"].help = "simulated seconds to fly (default: until the window is closed)"
    p.add_argument("--rrd", type=path_text, default=None, help="also stream the flight to a rerun recording (.rrd)")
    p.add_argument("--spawn", action="store_true", help="also stream the flight to a new rerun viewer")
    p.add_argument("--connect", type=_rerun_url, default=None, metavar="URL", help="also stream to a running viewer")
    p.add_argument("--screenshot", type=path_text, default=None, help="save the viewer's last frame (.png)")


def _run_options(p: argparse.ArgumentParser) -> None:
    """``run``'s arguments."""
    p.add_argument("--out", type=path_text, default="out", help="output folder (default ./out)")
    p.add_argument(
        "--travel",
        nargs="+",
        choices=("free", "locked"),
        default=["locked", "free"],
        help="the rigs to fly Table 2 on, in order (default: locked free; the travel cases need free)",
    )
    _add_sim_options(p)
    p.add_argument("--strict", action="store_true", help="exit 1 if any spec fails")
    _add_run_media_options(p)


def _sweep_options(p: argparse.ArgumentParser) -> None:
    """``sweep``'s arguments."""
    p.add_argument("scenario", help="a shipped scenario name (see 'heli-mj scenarios') or a TOML file")
    add_rig(p)
    p.add_argument("--travel", choices=("free", "locked"), default=None, help="rig (default: the scenario's)")
    p.add_argument("--tuning", default=None, help="a shipped tuning name or a TOML file (default: the scenario's)")
    p.add_argument(
        "--controller",
        type=_own_controller,
        default=None,
        metavar="MODULE:OBJECT",
        help="sweep your own controller (controllers.protocol) instead of the scenario's design",
    )
    # --lp/--mq (parse_range) and --samples are checked by cmd_sweep, first thing, before any work.
    p.add_argument("--lp", default=None, metavar="A:B:N", help="grid over L_p (report range 0.02:0.2)")
    p.add_argument("--mq", default=None, metavar="A:B:N", help="grid over M_q (report range 0.1:0.9)")
    p.add_argument("--samples", type=int, default=None, help="random samples over both ranges instead of a grid")
    p.add_argument("--seed", type=_whole("seed", 0), default=0, help="sampling and noise seed (default 0)")
    p.add_argument(
        "--duration", type=_seconds("duration", "duration_s"), default=None, help="seconds (default: the scenario's)"
    )
    p.add_argument("--metric", default="settling_time_s", help="ranking metric of the commanded axis")
    p.add_argument(
        "--chunk-size",
        type=_whole("chunk_size", 1),
        default=64,
        help="samples per batch (default 64; memory scales with it)",
    )
    p.add_argument(
        "--out",
        type=path_text,
        default=None,
        help="keep the sweep here as it runs (CSV, sample journal, summary JSON; Parquet and heat map at the end)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the partial sweep in --out (same scenario, rig, tuning, duration, points and seed)",
    )
    p.add_argument(
        "--scheduler",
        type=path_text,
        default=None,
        metavar="ADDRESS",
        help="fly the chunks on the Dask distributed cluster of this scheduler (tcp://HOST:8786; "
        "needs the distributed extra here and heli-mj on every worker)",
    )
    p.add_argument(
        "--scheduler-timeout",
        type=_positive("scheduler_timeout", " of seconds"),
        default=10.0,
        metavar="SECONDS",
        help="how long to wait for the scheduler and a first worker (default 10 s)",
    )
    _add_json(p)


def _view_options(p: argparse.ArgumentParser) -> None:
    """``view``'s arguments."""
    p.add_argument("file", help="an .rrd file")
    p.add_argument("--print-only", action="store_true", help="only print how to open it")


def _picture_options(p: argparse.ArgumentParser) -> None:
    """``picture``'s arguments."""
    p.add_argument(
        "--out",
        type=path_text,
        default="quanser_3dof.png",
        help="PNG path (default ./quanser_3dof.png; the model README's is models/quanser_3dof/quanser_3dof.png)",
    )
    p.add_argument("--camera", default="overview", help="the model's camera: overview (default) or tracking")
    p.add_argument("--width", type=_whole("width", 1), default=960, help="picture width, px (default 960)")
    p.add_argument("--height", type=_whole("height", 1), default=540, help="picture height, px (default 540)")
    p.add_argument("--pitch-deg", type=_finite, default=10.0, help="the rig's pitch in the picture, deg (default 10)")
    p.add_argument("--roll-deg", type=_finite, default=15.0, help="the rig's roll in the picture, deg (default 15)")
    add_rig(p)


def _report_options(p: argparse.ArgumentParser) -> None:
    """``report``'s arguments."""
    p.add_argument("--out", type=path_text, default="report", help="output folder (default ./report)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="fewer MuJoCo runs, a 5-point robustness study on two cases, a 3 x 2 envelope and two controllers "
        "scored (well under a minute)",
    )


def _completion_options(p: argparse.ArgumentParser) -> None:
    """``completion``'s arguments."""
    p.description = (
        "Print the shell code that completes heli-mj's commands, options and choices (argcomplete). "
        "Add to ~/.bashrc: eval \"$(heli-mj completion bash)\" (zsh: ~/.zshrc, 'zsh'; fish: "
        "heli-mj completion fish | source)."
    )
    p.add_argument("shell", choices=SHELLS, help="the shell: bash, zsh or fish")


#: Every command: name, one-line help, its arguments and what it runs, in the order ``--help`` lists them.
_COMMANDS: tuple[
    tuple[str, str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]], ...
] = (
    ("info", "parameters, derived values and a model summary", _info_options, cmd_info),
    ("trim", "hover trim voltages at a pitch and roll", _trim_options, cmd_trim),
    ("linearize", "linear model from mjd_transitionFD beside the report's", _linearize_options, cmd_linearize),
    ("design", "design roll and pitch controllers on the linear model", _design_options, cmd_design),
    ("scenarios", "list the shipped scenarios", _scenarios_options, cmd_scenarios),
    ("simulate", "fly one scenario in closed loop on the MuJoCo rig", _simulate_options, cmd_simulate),
    ("fly", "fly a scenario live in MuJoCo's viewer, in real time (keys step the references)", _fly_options, cmd_fly),
    ("run", "every Table 2 case on both rigs, with files under ./out/", _run_options, cmd_run),
    ("sweep", "fly a scenario over a grid or random samples of the damping ranges", _sweep_options, cmd_sweep),
    (
        "envelope",
        "travel steps at every pitch on the nominal plant and the damping box's corners: table and figure",
        add_envelope_arguments,  # heli_mj.cli.envelope: its options beside what it runs
        cmd_envelope,
    ),
    ("view", "open a recording in the rerun viewer (or say how, without a display)", _view_options, cmd_view),
    ("picture", "render the model README's picture (a still of the rig, PNG)", _picture_options, cmd_picture),
    (
        "report",
        "the course report's figures, tables and claims, recomputed (report.html, report.md, PNGs)",
        _report_options,
        cmd_report,
    ),
    (
        "tune",
        "search tuning weights that pass every spec over the damping box (or --validate)",
        add_tune_arguments,  # heli_mj.tune.command: its options beside what it runs
        cmd_tune,
    ),
    (
        "identify",
        "fit rig parameters to a recorded run, check the fit against the sensors' noise, write the fitted rig",
        identify_options,  # heli_mj.cli.identify: its options beside what it runs
        cmd_identify,
    ),
    (
        "score",
        "fly a controller on the standard set (or --suite FILE): pass rate per group, worst case, one score",
        add_score_arguments,  # heli_mj.cli.score: its options beside what it runs
        cmd_score,
    ),
    ("completion", "print the shell code for tab completion (bash, zsh, fish)", _completion_options, cmd_completion),
)


# ----- options several commands share --------------------------------------------------


def _add_json(p: argparse.ArgumentParser) -> None:
    """``--json``: the result as one JSON document on stdout (and no progress on stderr)."""
    p.add_argument("--json", action="store_true", help="print the result as one JSON document (no table, no progress)")


def _add_travel(p: argparse.ArgumentParser, text: str) -> None:
    """``--travel free|locked`` (default free) with the command's own help."""
    p.add_argument("--travel", choices=("free", "locked"), default="free", help=text)


def _add_params(p: argparse.ArgumentParser, *, damping: bool = False) -> None:
    """``--preset`` and ``--rig`` (with ``damping``: ``--lp``, ``--mq``), read by :func:`~heli_mj.cli.common.params_of`."""
    p.add_argument(
        "--preset", choices=("nominal", "worst"), default="nominal", help="parameter preset (default nominal)"
    )
    add_rig(p)
    if damping:
        p.add_argument(
            "--lp", type=_damping("L_p"), default=None, help="roll damping L_p, N m s/rad (report range 0.02..0.2)"
        )
        p.add_argument(
            "--mq", type=_damping("M_q"), default=None, help="pitch damping M_q, N m s/rad (report range 0.1..0.9)"
        )


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    """A closed-loop run's options (``simulate``, ``fly``, ``run``): tuning, duration, period, sensors, parameters."""
    p.add_argument("--tuning", default=None, help="a shipped tuning name or a TOML file (default: the scenario's)")
    p.add_argument(
        "--duration", type=_seconds("duration", "duration_s"), default=None, help="seconds (default: the scenario's)"
    )
    p.add_argument(
        "--control-period",
        type=_seconds("control_period", "control_period_s"),
        default=None,
        help="controller period, s (default 0.001)",
    )
    p.add_argument("--quantize", action="store_true", help="quantise the sensors to the encoders' resolution")
    p.add_argument(
        "--noise-deg",
        type=argument_type(ScenarioFile, "measurement.noise_deg", name="noise_deg"),
        default=None,
        help="Gaussian sensor noise, standard deviation, deg",
    )
    p.add_argument(
        "--seed", type=argument_type(ScenarioFile, "measurement.seed", name="seed"), default=None, help="noise seed"
    )
    _add_params(p, damping=True)


def _add_video_options(p: argparse.ArgumentParser) -> None:
    """A video's options (``simulate --video``, ``run``)."""
    p.add_argument(
        "--fps",
        type=_positive("fps", " of frames per second"),
        default=30.0,
        help="video frames per second, 1 to 240 (default 30)",
    )
    p.add_argument("--width", type=_whole("width", 1), default=640, help="video width, px (default 640)")
    p.add_argument("--height", type=_whole("height", 1), default=480, help="video height, px (default 480)")
    p.add_argument("--camera", default="tracking", help="camera: tracking (default, follows travel) or overview")
    p.add_argument(
        "--quality",
        choices=("fast", "high"),
        default="fast",
        help="fast: no shadows, reflections or anti-aliasing (default); high: all three, 10-20x slower per frame",
    )
    p.add_argument("--no-overlay", action="store_true", help="no time and angle text on the video")


def _add_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``simulate``."""
    p.add_argument("--rrd", type=path_text, default=None, help="write a rerun recording (.rrd) of the run")
    p.add_argument("--spawn", action="store_true", help="stream the recording to a new rerun viewer")
    p.add_argument(
        "--connect",
        type=_rerun_url,
        default=None,
        metavar="URL",
        help="stream the recording to a running rerun viewer (e.g. rerun+http://127.0.0.1:9876/proxy)",
    )
    p.add_argument("--video", type=path_text, default=None, help="render the run offscreen to a video (.mp4)")
    _add_video_options(p)
    p.set_defaults(videos=False, rrds=False)


def _add_run_media_options(p: argparse.ArgumentParser) -> None:
    """Recording and video options of ``run`` (both on by default)."""
    rrd = p.add_mutually_exclusive_group()
    rrd.add_argument(
        "--no-rrd", dest="rrds", action="store_false", help="skip the .rrd recordings (plots at 100 Hz, poses at 60 Hz)"
    )
    rrd.add_argument(
        "--one-rrd",
        action="store_true",
        help="one recording file, run.rrd, every case its own recording with its own layout "
        "(open it with 'heli-mj view'), instead of an .rrd per case",
    )
    p.add_argument("--csv", action="store_true", help="also write each case's every sample as CSV (the NPZ has them)")
    p.add_argument("--no-video", dest="videos", action="store_false", help="skip the .mp4 video(s)")
    p.add_argument(
        "--all-videos",
        action="store_true",
        help="a video of every case (default: only travel+30 on the free rig, the coupled design's travel step)",
    )
    _add_video_options(p)
