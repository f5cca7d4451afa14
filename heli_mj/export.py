"""Gains for the real rig: the discrete compensator, with everything a real-time loop needs, as a file.

:func:`export_compensator` designs the controllers as :func:`heli_mj.sim.simulate.simulate`
flies them (:func:`heli_mj.sim.setup.design_controllers`, then each design's
:class:`~controllers.compensator.Compensator` record at the chosen sample rate, named for
the rig's signals) and writes them, with the operating point, the mixer, the amplifier
limit and the units, to

* ``FILE.mat`` (:func:`scipy.io.savemat`): MATLAB / Simulink / QUARC, ``S = load("FILE.mat")``,
  one struct per compensator block (``S.roll``, ``S.pitch``; ``S.travel`` for the coupled
  free-rig designs), strings as char arrays, name lists as cell arrays;
* ``FILE.json``: plain JSON (matrices as lists of rows) for a Python loop.

:func:`load_export` reads either back into the same plain structure (matrices as NumPy
arrays of their recorded shapes).

The file's format (its keys and the per-tick loop it carries) is :mod:`heli_mj.sim.gains_file`'s.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

import numpy as np

from controllers.compensator import Compensator
from controllers.schedule import Schedule
from controllers.tuning import Tuning, load_tuning
from heli_mj import export_lab
from heli_mj.errors import InputError
from heli_mj.plant.model import check_travel
from heli_mj.plant.params import Params
from heli_mj.plant.rig import recommended_tuning
from heli_mj.sim import setup
from heli_mj.sim.gains_file import FORMAT, SUFFIXES, document, load_export, read_gains, write_document, write_gains
from heli_mj.sim.scenario import CONTROLLERS, EXTERNAL

__all__ = [
    "EXPORT_CONTROLLERS",
    "FORMAT",
    "SUFFIXES",
    "compensator_blocks",
    "export_compensator",
    "load_export",
    "read_gains",
    "write_gains",
]

#: Controllers whose compensators drive the rotors: every scenario controller but :data:`EXTERNAL` (no compensator;
#: ``lqe`` alone is an estimator, with no output, and no scenario controller).
EXPORT_CONTROLLERS = tuple(c for c in CONTROLLERS if c != EXTERNAL)

#: The most samples per second accepted, Hz (well above any rig's loop; the discretisation is exact at any rate).
MAX_RATE_HZ = 1.0e6


def _check_rate(rate_hz: Any) -> float:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, numbers.Real):
        raise InputError(f"rate_hz={rate_hz!r} must be a number of samples per second")
    rate = float(rate_hz)
    if not (math.isfinite(rate) and 0.0 < rate <= MAX_RATE_HZ):
        raise InputError(f"rate_hz={rate_hz!r} must be a finite sample rate > 0 and at most {MAX_RATE_HZ:g} Hz")
    return rate


def compensator_blocks(
    *, controller: str, tuning: Tuning, params: Params, travel: str = "free", model: str = "mujoco", period: float
) -> dict[str, Compensator | Schedule]:
    """The compensator records the closed loop runs, named for the rig, by block (``roll``, ``pitch`` / ``travel``).

    The same records :func:`heli_mj.sim.simulate.simulate` flies at control period ``period`` (s):
    each design's ``discretise`` (:class:`controllers.lq.Design`), a per-axis one bound to its
    axis's signals (:func:`heli_mj.sim.setup.bind_axis`), a coupled one named for the rig already, a
    scheduled one a :class:`~controllers.schedule.Schedule` (:func:`heli_mj.sim.setup.records`).
    """

    designs = _designs(controller=controller, tuning=tuning, params=params, travel=travel, model=model)
    return _records(designs=designs, period=period)


def _records(*, designs: dict[str, Any], period: float) -> dict[str, Compensator | Schedule]:
    """Each design's record at ``period`` (:func:`heli_mj.sim.setup.records`), refused where the period aliases
    the design's own fastest closed-loop pole."""
    for name, design in designs.items():
        fastest = float(np.max(np.abs(design.poles)))  # rad/s
        if period * fastest > math.pi:  # below Nyquist for the design's own fastest pole: it would alias
            raise InputError(
                f"rate_hz={1 / period:g}: the {name} design's fastest closed-loop pole is {fastest:.4g} rad/s, so "
                f"its compensator needs at least {fastest / math.pi:.4g} samples per second (Nyquist: 2 pi rate > "
                f"2 |pole|); valid: a rate in [{fastest / math.pi:.4g}, {MAX_RATE_HZ:g}] Hz"
            )
    return setup.records(designs=dict(designs), period=period)  # every design's record (controllers.lq.Design)


def _designs(*, controller: str, tuning: Tuning, params: Params, travel: str, model: str) -> dict[str, Any]:
    """The designs ``controller`` flies, by block (checked: a controller with a voltage output)."""
    if controller not in EXPORT_CONTROLLERS:
        raise InputError(
            f"controller={controller!r} cannot be exported: it has no voltage output; "
            f"valid: {', '.join(EXPORT_CONTROLLERS)}"
        )
    return dict(
        setup.design_controllers(
            controller=controller,
            tuning=tuning.require(controller=controller),
            params=params,
            travel=check_travel(travel),
            model=model,
        )
    )


def export_compensator(
    *,
    path: Path | str,
    controller: str = "dofb",
    tuning: Tuning | str | None = None,
    params: Params | None = None,
    travel: str = "free",
    model: str = "mujoco",
    rate_hz: float = 1000.0,
) -> dict[str, Any]:
    """Design ``controller`` and write its discrete compensator at ``rate_hz`` to ``path`` (.mat or .json).

    Parameters
    ----------
    path
        ``FILE.mat`` (:func:`scipy.io.savemat`, MATLAB 5 format) or ``FILE.json``; written atomically.
    controller
        One of :data:`EXPORT_CONTROLLERS`.
    tuning
        A :class:`~controllers.tuning.Tuning`, a shipped name or a TOML path (default ``table3``);
        it must set every key ``controller`` uses.
    params
        The plant the design is made for (default nominal).
    travel, model
        As :func:`heli_mj.sim.setup.design_controllers`.
    rate_hz
        The real-time loop's sample rate, Hz (> 0): the matrices are the exact zero-order-hold
        discretisation at period ``1 / rate_hz``.

    Returns
    -------
    dict
        The document written (its keys: :mod:`heli_mj.sim.gains_file`).

    Raises
    ------
    InputError
        Another suffix, a bad rate, a controller without output, a tuning lacking a key, or an
        unwritable path (each named).
    """
    target = Path(path)
    if target.suffix.lower() not in SUFFIXES:
        raise InputError(f"export path {str(target)!r} must end in {' or '.join(SUFFIXES)}")
    rate = _check_rate(rate_hz)
    p = params if params is not None else Params()
    tun = tuning if isinstance(tuning, Tuning) else load_tuning(tuning or recommended_tuning(params=p))
    designs = _designs(controller=controller, tuning=tun, params=p, travel=travel, model=model)
    blocks = _records(designs=designs, period=1 / rate)
    naming = export_lab.naming_of(p)
    feedback = export_lab.state_feedback(designs=designs, controller=controller, params=p, naming=naming)
    doc = document(
        blocks=blocks,
        controller=controller,
        tuning=tun,
        params=p,
        travel=travel,
        model=model,
        rate=rate,
        feedback=feedback,
    )
    write_document(path=target, doc=doc)
    return doc
