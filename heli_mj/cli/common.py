"""What the command modules share: the input error, the parameters a command line names, and output helpers."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from heli_mj.errors import InputError
from heli_mj.files import FolderLock, ensure_folder, folder_path
from heli_mj.plant.params import PRESETS, Params, preset

__all__ = [
    "CliError",
    "add_rig",
    "holder",
    "note_takeover",
    "out_folder",
    "out_path",
    "params_of",
    "path_text",
    "print_json",
]

#: ``--rig``'s help where a command says nothing more of it.
RIG_HELP = "a shipped rig (report, quanser-standard) or a rig file (.toml); default report"


class CliError(InputError):
    """Bad input from the command line (exit code 2)."""


def path_text(text: str) -> str:
    """A file or folder path: not empty (an empty path would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not a path; give a file or folder name")
    return text


def add_rig(p: argparse.ArgumentParser, *, default: str | None = "report", help: str = RIG_HELP) -> None:
    """``--rig NAME|FILE``: a shipped rig or a rig file, read by :func:`params_of` (every command's one flag)."""
    p.add_argument("--rig", type=path_text, default=default, metavar="NAME|FILE", help=help)


def params_of(args: argparse.Namespace) -> Params:
    """The :class:`Params` the command line names: ``--rig``'s (default the report's), ``--preset``, ``--lp``, ``--mq``.

    Parameters
    ----------
    args
        The parsed command line (``preset``; ``rig``, ``lp``, ``mq`` where the command has them).

    Returns
    -------
    Params
    """
    overrides = {
        field: v for flag, field in (("lp", "L_p"), ("mq", "M_q")) if (v := getattr(args, flag, None)) is not None
    }
    rig_name = getattr(args, "rig", "report")
    if rig_name != "report":  # --rig: that rig's Params (the report's presets and --lp/--mq applied on top)
        from heli_mj.plant.model import checked_rig  # deferred (start-up): MuJoCo

        return checked_rig(rig_name).params().replace(**{**PRESETS[args.preset], **overrides})
    return preset(args.preset, **overrides)


def print_json(obj: Any) -> None:
    """Print ``obj`` as one indented JSON document (arrays and numpy values as lists and numbers)."""
    from heli_mj.sim.cases import json_default  # deferred (start-up): the simulator

    print(json.dumps(obj, indent=2, default=json_default))


def holder(args: argparse.Namespace) -> str:
    """How the lock file of an output folder describes this command."""
    return getattr(args, "command_line", None) or f"heli-mj {args.command}"


def note_takeover(args: argparse.Namespace, lock: FolderLock) -> None:
    """Say so on stderr when a lock left by a process that died was taken over."""
    if lock.took_over:
        old = lock.took_over
        print(
            f"heli-mj {args.command}: note: took over the lock of {str(lock.folder)!r} left by pid {old.get('pid')} "
            f"({old.get('command', '?')!r}, started {old.get('started', '?')}), which is no longer running",
            file=sys.stderr,
        )


def out_folder(text: str) -> Path:
    """``--out`` as a writable folder, created now (before any work) so a bad path fails first."""
    path = out_path(text)
    try:
        return ensure_folder(path)
    except ValueError as exc:
        raise CliError(f"--out: {exc}") from None


def out_path(text: str) -> Path:
    """``--out`` checked as a folder name (not empty, not a file) without creating it yet
    (:func:`heli_mj.files.folder_path`)."""
    return folder_path(text, label=f"--out {text!r}")
