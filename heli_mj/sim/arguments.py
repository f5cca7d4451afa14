"""The run API's argument types, checked once before any work: plants, seeds, output folders.

Every entry that flies (:func:`heli_mj.sim.simulate.simulate`, :func:`heli_mj.sim.batch.simulate_batch`,
:func:`heli_mj.sim.sweep.sweep`) checks its arguments with these before it builds or allocates anything,
so a wrong type is an :class:`~heli_mj.errors.InputError` naming the value and what is valid (exit 2 on the
command line), never a ``TypeError`` or ``AttributeError`` from deep inside the run.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from heli_mj.errors import InputError
from heli_mj.files import folder_path
from heli_mj.plant.params import Params

__all__ = ["check_folder", "check_offsets", "check_plant", "check_plants", "check_seed", "check_seeds", "per_run"]


def check_plant(value: Any, *, name: str) -> Params:
    """``value`` if it is a :class:`~heli_mj.plant.params.Params`, else ``InputError`` naming ``name``."""
    if not isinstance(value, Params):
        raise InputError(
            f"{name}={value!r:.80} is not valid; valid: a Params (Params(...), preset(NAME) or load_rig(NAME).params())"
        )
    return value


def check_plants(values: Any, *, name: str = "params") -> list[Params]:
    """A non-empty sequence of :class:`~heli_mj.plant.params.Params` as a list (``InputError`` naming the bad entry)."""
    if isinstance(values, str | bytes | Params) or not isinstance(values, Sequence):
        raise InputError(f"{name}={values!r:.80} is not valid; valid: a sequence of Params, one per simulation")
    plist = list(values)
    if not plist:
        raise InputError(f"{name} is empty; give at least one Params")
    for i, p in enumerate(plist):
        check_plant(p, name=f"{name}[{i}]")
    return plist


def check_seeds(values: Any, *, n: int, name: str = "seeds") -> list[int]:
    """``n`` non-negative integer noise seeds (NumPy integers accepted) as ints; ``InputError`` naming a bad one."""
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise InputError(f"{name}={values!r:.80} is not valid; valid: a sequence of {n} non-negative integers")
    seeds = list(values)
    if len(seeds) != n:
        raise InputError(f"{name} has {len(seeds)} entries; expected one per simulation ({n})")
    return [check_seed(s, name=f"{name}[{i}]") for i, s in enumerate(seeds)]


def check_seed(value: Any, *, name: str = "seed") -> int:
    """A non-negative integer noise seed (NumPy integers accepted) as an int; ``InputError`` naming it otherwise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < 0:
        raise InputError(f"{name}={value!r} is not valid; valid: a non-negative integer")
    return int(value)


def check_offsets(values: Any, *, n: int, name: str = "initial_offsets_deg") -> list[tuple[float, float]]:
    """``n`` initial-attitude offsets ``(roll, pitch)`` in deg, as rad (``InputError`` naming a wrong count)."""
    if isinstance(values, str | bytes) or not isinstance(values, Sequence):
        raise InputError(f"{name}={values!r:.80} is not valid; valid: a sequence of {n} (roll, pitch) pairs in deg")
    if len(values) != n:
        raise InputError(f"{name} has {len(values)} entries; expected {n}")
    return [(math.radians(r), math.radians(p)) for r, p in values]


def per_run(
    *, n: int, seeds: Any, initial_offsets_deg: Any, default_seed: int
) -> tuple[list[int], list[tuple[float, float]] | None]:
    """A batch's per-run values: ``n`` noise seeds (default ``default_seed`` for all) and the initial offsets
    (:func:`check_offsets`; ``None``: none), each checked (:func:`check_seeds`) before any work."""
    seed_list = check_seeds(seeds, n=n) if seeds is not None else [default_seed] * n
    offsets = check_offsets(initial_offsets_deg, n=n) if initial_offsets_deg is not None else None
    return seed_list, offsets


def check_folder(value: Any, *, name: str = "out") -> Path:
    """An output folder's path: a non-blank string or path (``InputError`` naming it otherwise).

    ``""`` would be the current folder (``Path("")`` is ``Path(".")``): refused, as on the command line.
    """
    if isinstance(value, bytes) or not isinstance(value, str | os.PathLike):
        raise InputError(f"{name}={value!r:.80} is not valid; valid: a folder path (a string or a Path)")
    text = os.fspath(value)
    if not isinstance(text, str):
        raise InputError(f"{name}={value!r:.80} is not valid; valid: a folder path (a string or a Path)")
    return folder_path(text, label=f"{name}={value!r}")
