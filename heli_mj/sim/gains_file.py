"""The gains-file format: a heli-mj discrete compensator as a file, written and read back.

A gains file holds the :class:`~controllers.compensator.Compensator` records a closed loop runs, named
for the rig's signals, with the operating point, the mixer, the amplifier limit and the units:

* ``FILE.mat`` (:func:`scipy.io.savemat`): MATLAB / Simulink / QUARC, ``S = load("FILE.mat")``,
  one struct per compensator block (``S.roll``, ``S.pitch``; ``S.travel`` for the coupled
  free-rig designs), strings as char arrays, name lists as cell arrays;
* ``FILE.json``: plain JSON (matrices as lists of rows) for a Python loop.

:func:`document` builds the file's document from records, :func:`write_document` writes it (atomically),
:func:`write_gains` does both for records given whole, :func:`load_export` reads either kind back into
the same plain structure (matrices as NumPy arrays of their recorded shapes) and :func:`read_gains`
rebuilds the records from it. :func:`heli_mj.export.export_compensator` (``heli-mj design --export``)
designs the records and writes them through this module; :mod:`heli_mj.sim.given` flies a file.

The file
--------
Top level (units in brackets):

========================  ====================================================================
key                       meaning
========================  ====================================================================
``format``                ``"heli-mj discrete compensator"``; ``format_version`` (1)
``heli_mj_version``       the heli-mj that wrote it
``controller``            ``lqr``, ``lqservo``, ``dofb`` (or a coupled design); ``tuning``, its
                          weights ``tuning_weights``, ``model``, ``travel``, ``design_params``
``rate_hz``               the sample rate [Hz]; ``period_s`` = 1 / rate [s]
``V_cyc0``, ``V_coll0``   the design point's inputs the deviation outputs are added to [V]
                          (level hover: 0 and ``Params.V_coll0``)
``mixer_ratio``           ``r = k_cyc / k_coll`` (780/540; 1 with static thrust); ``mixer`` the 2 x 2 matrix
                          ``[V_front; V_back] = mixer @ [V_cyc; V_coll]``, ``unmixer`` its inverse
``V_max``                 the amplifier limit on each rotor voltage [V]
``sat_tol_V``             a channel counts as saturated where it changed by more than this [V]
``blocks``                the compensator blocks, in the order the loop runs them
``operating_point``       every bound signal's design-point value (the records work on deviations)
``units``, ``meaning``    every bound signal's unit and what it is
``algorithm``             the per-tick loop below, as text
``naming``                ``"quanser"`` (a static-thrust rig: Quanser's names, ``heli_mj_names`` maps them
                          back) or ``"heli-mj"``; ``hover`` the level-hover voltages and why they have their
                          sign; ``state_feedback`` a full-state design's plain ``K`` in the lab's state order
                          (:mod:`heli_mj.export_lab`; every field in ``docs/lab-gains.md``)
========================  ====================================================================

A ``FILE.mat`` gets ``FILE.m`` beside it (:mod:`heli_mj.export_matlab`): it loads the file, builds each block
as a discrete ``ss`` and runs a step. With Quanser's naming the blocks are ``pitch``, ``elevation``
(``travel``), the channels ``V_d``, ``V_s`` (``V_d0``, ``V_s0`` for ``V_cyc0``, ``V_coll0``); the rest below is
written in heli-mj's names. Without a tuning the rig's recommended one is used
(:func:`heli_mj.plant.rig.recommended_tuning`).

Each block (``roll``, ``pitch``, or ``travel``) holds every field of its
:class:`~controllers.compensator.Compensator` record under the record's own field names
(``Phi``, ``G``, ``H``, ``D``, ``Z0``, ``freeze``, the offsets ``output_offset``, ``update_offset``,
``start_offset`` (zeros for a design made at the loop's point), ``period``, the name lists
``references``, ``measures``, ``outputs``, ``states``, ``estimates`` and the indices
``estimate``, 0-based), the matrices' shapes (``shapes``), what each field is (``kinds``:
``matrix``, ``bool matrix``, ``names``, ``indices``, ``number``) and ``state_units`` (one per
entry of ``z``). The name lists
give the vector orders: ``w = [references, measures]`` (``nr + ny``), the update's input
``[w, outputs as applied]`` (``nr + ny + nu``) and the state ``z`` (``states``).

A scheduled design (``<base>-scheduled``, :mod:`heli_mj.sim.schedule`) writes in each block its home
point's record (level hover: a loop that ignores the schedule flies the level design) and the schedule:
``schedule_variable`` (the reference it is scheduled on), ``schedule_grid`` (its value at each point,
rad), ``schedule_points`` (one record per point, as a block), ``schedule_feedforward`` (per point the
trim inputs less ``V_cyc0``, ``V_coll0``, V), ``schedule_bumpless`` (the states re-solved when the
blend changes, 0-based) and ``schedule_smoothing`` (the filter from the reference to the value blended at,
``[F (2x2, row-major), g (2), x* (2), snap, blend step]``: the expected pitch, :mod:`controllers.smoothing`).

The loop (every period ``T``, per block; signals as deviations ``s - operating_point[s]``)::

    start:  z = Z0 @ [r0; y0; u0] + start_offset   (r0, y0 the first tick's reference and reading,
                                            u0 = the trim's inputs - (V_cyc0, V_coll0))
    schedule (a scheduled block, before its tick's output; the blended record is the block's record):
            x = F @ x + g * r[schedule_variable] (x = x* r at the start; x = x* r once within snap of it)
            s = clip(x[0], grid[0], grid[-1]), kept at the last value blended at unless it moved by the
            blend step or x landed on x* r; i, a: grid[i] <= s <= grid[i+1],
            a = (s - grid[i]) / (grid[i+1] - grid[i]); every matrix and offset M = (1 - a) M_i + a M_(i+1),
            ff = (1 - a) ff_i + a ff_(i+1); where s changed since the last tick (not at the start):
            B = schedule_bumpless; solve H[:, B] @ z[B] = u_prev + ff - ff_prev - D @ [r; y] - output_offset
            - H[:, not B] @ z[not B], u_prev = the previous blend's H @ z + D @ [r; y] + output_offset
    tick:   u      = H @ z + D @ [r; y] + output_offset   (every block's outputs: V_cyc, V_coll deviations)
            V_cyc  = V_cyc0 + u[V_cyc];  V_coll = V_coll0 + u[V_coll]
            V_front, V_back = clip(mixer @ [V_cyc; V_coll], -V_max, V_max)
            V_cyc_a, V_coll_a = unmixer @ [V_front; V_back]        (as applied)
            sat[c] = |V_c_a - V_c| > sat_tol_V                     (per channel)
            z_next = Phi @ z + G @ [r; y; u_a] + update_offset   (u_a = V_a - V0 for the block's outputs)
            z_next[i] = z[i] where freeze[i, c] and sat[c] for any c (anti-windup)
            z = z_next; apply V_front, V_back until the next tick (zero-order hold)

A zero entry of a matrix means "no dependence" (skip it: a signal a block does not use
cannot reach its output through 0 * NaN).
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from controllers.compensator import Compensator
from controllers.schedule import Schedule
from controllers.tuning import Tuning
from heli_mj import export_lab
from heli_mj._version import __version__
from heli_mj.errors import InputError
from heli_mj.export_matlab import matlab_script
from heli_mj.files import atomic_path
from heli_mj.plant import names
from heli_mj.plant.params import Params
from heli_mj.sim.setup import SAT_TOL

__all__ = ["FORMAT", "SUFFIXES", "document", "load_export", "read_gains", "write_document", "write_gains"]


#: The ``format`` entry of an exported file.
FORMAT = "heli-mj discrete compensator"

_FORMAT_VERSION = 1

#: The file kinds :func:`export_compensator` writes, by suffix.
SUFFIXES = (".mat", ".json")

#: The per-tick loop of the module notes, written into every file as ``algorithm``.
_ALGORITHM = ("The loop (" + __doc__.split("The loop (", 1)[1].split("A zero entry", 1)[0]).strip() if __doc__ else ""


def _signal_table(params: Params) -> dict[str, tuple[str, float, str]]:
    """The rig's signals a record can bind to: name -> (unit, design-point value, meaning)."""
    axes = names.AXIS_ANGLE.items()  # roll phi, pitch theta, travel psi
    return {
        **{axis: ("rad", 0.0, f"{axis} reference") for axis, _ in axes},
        **{f"{angle}_meas": ("rad", 0.0, f"{axis} encoder reading") for axis, angle in axes},
        **{angle: ("rad", 0.0, f"{axis} angle") for axis, angle in axes},
        **{f"{angle}_dot": ("rad/s", 0.0, f"{axis} rate") for axis, angle in axes},
        "omega_cyc": ("rad/s", 0.0, "cyclic rotor speed, front - back"),
        "omega_coll": ("rad/s", params.omega_coll0, "collective rotor speed, front + back"),
        # The design point's inputs, as heli_mj.sim.setup.prepare_runs adds them (u_design).
        "V_cyc": ("V", 0.0, "cyclic voltage"),
        "V_coll": ("V", params.V_coll0, "collective voltage"),
    }


def _plain(value: Any) -> Any:
    """A record field as plain data: arrays to nested lists, tuples to lists, numbers to Python numbers."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _block(comp: Compensator, signals: dict[str, tuple[str, float, str]], *, strict: bool = True) -> dict[str, Any]:
    """Every field of ``comp`` (generically), the matrices' shapes and the unit of each state entry."""
    out: dict[str, Any] = {}
    shapes: dict[str, list[int]] = {}
    kinds: dict[str, str] = {}
    for f in dataclasses.fields(comp):
        value = getattr(comp, f.name)
        if isinstance(value, np.ndarray):
            shapes[f.name] = list(value.shape)
            kinds[f.name] = "bool matrix" if value.dtype == np.bool_ else "matrix"
        elif isinstance(value, tuple):  # by the declared item type, so an empty tuple is typed too
            kinds[f.name] = "names" if "str" in str(f.type) else "indices"
        else:
            kinds[f.name] = "number"
        out[f.name] = _plain(value)
    out["shapes"] = shapes
    out["kinds"] = kinds
    estimates = dict(zip(comp.estimate, comp.estimates, strict=True))
    # The integrators integrate a reference's error: that reference's unit times seconds.
    ref_units = [_unit(r, signals) for r in comp.references]
    units = []
    for i, name in enumerate(comp.states):
        if i in estimates:
            units.append(_unit(estimates[i], signals))
        elif name.startswith("xi") and ref_units and len(set(ref_units)) == 1:
            units.append(f"{ref_units[0]} s")
        elif name.startswith("d_") and name.endswith("_hat"):  # an input disturbance's estimate: its channel's unit
            channel = name[2:-4] if name != "d_hat" else (comp.outputs[0] if len(comp.outputs) == 1 else "")
            units.append(_unit(channel, signals))
        elif not strict:  # a compensator given whole: its states are its author's
            units.append("given")
        else:
            raise InputError(f"state {name!r} of the compensator has no known unit; cannot export it")
    out["state_units"] = units
    return out


def _unit(name: str, signals: dict[str, tuple[str, float, str]]) -> str:
    if name not in signals:
        raise InputError(f"signal {name!r} of the compensator is not one of the rig's ({', '.join(signals)})")
    return signals[name][0]


def document(
    *,
    blocks: Mapping[str, Compensator | Schedule],
    controller: str,
    tuning: Tuning | None,
    params: Params,
    travel: str,
    model: str,
    rate: float,
    feedback: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The file's document for ``blocks``; with Quanser's names for a static-thrust rig (:func:`heli_mj.export_lab.to_lab`).

    Parameters
    ----------
    blocks
        The records by block (``roll``, ``pitch`` / ``travel``), named for the rig's signals, one period.
    controller
        The label written as ``controller`` (a design's name, or a given controller's label).
    tuning
        The tuning the records were designed with (its weights are written), or ``None`` for records given whole.
    params
        The rig's parameters: the design point, the mixer and the amplifier limit written.
    travel, model
        Written as they are (``free`` / ``locked``; ``mujoco`` / ``analytic`` / ``given``).
    rate
        The sample rate written as ``rate_hz``, Hz.
    feedback
        A full-state design's plain state feedback (:func:`heli_mj.export_lab.state_feedback`), or ``None``.

    Raises
    ------
    InputError
        A record bound to a signal the rig does not have, or a state without a known unit.
    """
    signals = _signal_table(params)
    bound: list[str] = []
    for comp in blocks.values():
        for name in (*comp.references, *comp.measures, *comp.outputs, *comp.estimates):
            _unit(name, signals)
            if name not in bound:
                bound.append(name)
    r = params.cyc_mix
    mixer = np.array([[0.5 * r, 0.5], [-0.5 * r, 0.5]])
    period = next(iter(blocks.values())).period
    doc: dict[str, Any] = {
        "format": FORMAT,
        "format_version": _FORMAT_VERSION,
        "heli_mj_version": __version__,
        "controller": controller,
        "tuning": tuning.name if tuning is not None else "",
        "tuning_weights": _weights_used(tuning, params) if tuning else {},
        "model": model,
        "travel": travel,
        "design_params": export_lab.rig_fields(params),
        "rate_hz": rate,
        "period_s": period,
        "V_cyc0": signals["V_cyc"][1],
        "V_coll0": signals["V_coll"][1],
        "mixer_ratio": r,
        "mixer_ratio_text": (
            "1 (static thrust: V_cyc = V_front - V_back, V_coll = V_front + V_back)"
            if params.static
            else f"k_cyc / k_coll = {params.k_cyc:g} / {params.k_coll:g}"
        ),
        "mixer": mixer.tolist(),
        "mixer_text": "V_front = (V_coll + r V_cyc) / 2, V_back = (V_coll - r V_cyc) / 2",
        "unmixer": np.linalg.inv(mixer).tolist(),
        "V_max": params.V_amplifier,
        "sat_tol_V": float(SAT_TOL),
        "blocks": list(blocks),
        "operating_point": {name: signals[name][1] for name in bound},
        "units": {
            **{name: signals[name][0] for name in bound},
            "period_s": "s",
            "rate_hz": "Hz",
            "V_cyc0": "V",
            "V_coll0": "V",
            "V_max": "V",
            "sat_tol_V": "V",
        },
        "meaning": {name: signals[name][2] for name in bound},
        "algorithm": _ALGORITHM,
        "naming": "heli-mj",
        "hover": export_lab.hover_section(params, naming=export_lab.naming_of(params)),
    }
    if feedback is not None:
        doc["state_feedback"] = feedback
    for name, comp in blocks.items():
        strict = tuning is not None
        if isinstance(comp, Schedule):
            home = int(np.argmin(np.abs(comp.grid)))
            doc[name] = _block(comp.points[home], signals, strict=strict)
            doc[name]["schedule_variable"] = comp.variable
            doc[name]["schedule_grid"] = comp.grid.tolist()
            doc[name]["schedule_feedforward"] = comp.feedforward.tolist()
            doc[name]["schedule_bumpless"] = list(comp.bumpless)
            doc[name]["schedule_smoothing"] = comp.smoothing.tolist()
            doc[name]["schedule_points"] = [_block(p, signals, strict=strict) for p in comp.points]
        else:
            doc[name] = _block(comp, signals, strict=strict)
    return export_lab.to_lab(doc) if export_lab.naming_of(params) == "quanser" else doc


def _weights_used(tuning: Tuning, params: Params) -> dict[str, Any]:
    """The tuning's tables by axis; a static-thrust rig's without the rotor-speed scales (it has no rotor state)."""
    out: dict[str, Any] = {k: v for k, v in tuning.as_dict().items() if k in ("roll", "pitch", "travel") and v}
    if params.static and isinstance(out.get("travel"), dict):
        out["travel"] = {k: v for k, v in out["travel"].items() if not k.startswith("omega_")}
    return out


def _to_mat(value: Any) -> Any:
    """Plain data as :func:`scipy.io.savemat` takes it: dicts (structs) without ``None``, name lists as cells."""
    if isinstance(value, dict):
        return {k: _to_mat(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        if value and all(isinstance(v, str) for v in value):
            cells = np.empty((1, len(value)), dtype=object)
            cells[0, :] = value
            return cells
        if not value:
            return np.zeros((0, 0))
        if all(isinstance(v, dict) for v in value):  # a list of blocks (a schedule's points): a cell of structs
            cells = np.empty((1, len(value)), dtype=object)
            cells[0, :] = [_to_mat(v) for v in value]
            return cells
        return np.asarray(value)
    return value


def write_gains(
    *, path: Path | str, blocks: dict[str, Compensator], params: Params, label: str = "given", travel: str = "free"
) -> dict[str, Any]:
    """Write records named for the rig (e.g. :meth:`heli_mj.sim.given.GivenController.compensators`') as a gains file.

    The file is :func:`export_compensator`'s format (``tuning`` empty, ``controller`` = ``label``), so
    ``heli-mj simulate --gains FILE`` and a real-time loop read it alike; ``params`` gives its design point.

    Raises
    ------
    InputError
        Another suffix, no blocks, or a record bound to a signal the rig does not have.
    """
    target = Path(path)
    if target.suffix.lower() not in SUFFIXES:
        raise InputError(f"gains path {str(target)!r} must end in {' or '.join(SUFFIXES)}")
    if not blocks:
        raise InputError("blocks is empty; give the records to write")
    period = next(iter(blocks.values())).period
    doc = document(
        blocks=blocks, controller=label, tuning=None, params=params, travel=travel, model="given", rate=1.0 / period
    )
    write_document(path=target, doc=doc)
    return doc


def write_document(*, path: Path | str, doc: dict[str, Any]) -> None:
    """``doc`` (:func:`document`) to ``path`` (.json, or .mat with its ``.m`` script beside it), atomically."""
    target = Path(path)
    if target.suffix.lower() == ".json":
        with atomic_path(target) as tmp:
            tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    else:
        from scipy.io import savemat

        script = target.with_suffix(".m")  # beside it: load, build each block as ss, run a step
        with atomic_path(target, suffix=".mat") as tmp, atomic_path(script) as tmp_m:
            savemat(tmp, _to_mat(doc), appendmat=False, long_field_names=True, do_compression=True, oned_as="row")
            tmp_m.write_text(matlab_script(doc=doc, mat_name=target.name), encoding="utf-8")


def load_export(path: Path | str) -> dict[str, Any]:
    """Read a file :func:`export_compensator` wrote back into its plain structure.

    Each block's matrices come back as float (``freeze``: bool) NumPy arrays of their
    recorded ``shapes``; name lists as lists of str; everything else as written.

    Raises
    ------
    InputError
        Not a .mat / .json file heli-mj exported, or unreadable.
    """
    source = Path(path)
    try:
        if source.suffix.lower() == ".json":
            doc = json.loads(source.read_text(encoding="utf-8"))
        elif source.suffix.lower() == ".mat":
            from scipy.io import loadmat

            doc = {k: v for k, v in loadmat(source, simplify_cells=True).items() if not k.startswith("__")}
        else:
            raise InputError(f"{str(source)!r} must end in {' or '.join(SUFFIXES)}")
    except (OSError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"cannot read {str(source)!r}: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(f"{str(source)!r} is not a {FORMAT!r} file")
    doc["blocks"] = _names(doc["blocks"])
    feedback = doc.get("state_feedback")
    if isinstance(feedback, dict):  # the plain state feedback: its gains as arrays, its name lists as lists
        for key in ("K", "Nbar"):
            if key in feedback:
                feedback[key] = np.atleast_2d(np.asarray(feedback[key], dtype=np.float64))
        for key in ("inputs", "states", "state_units", "references"):
            if key in feedback:
                feedback[key] = _names(feedback[key])
    for name in doc["blocks"]:
        block = doc[name]
        _read_block(block, where=f"{str(source)!r}: {name}")
        if "schedule_points" in block:
            points = np.atleast_1d(block["schedule_points"]).tolist()
            block["schedule_points"] = [
                _read_block(p, where=f"{str(source)!r}: {name} point {i}") for i, p in enumerate(points)
            ]
            block["schedule_grid"] = np.atleast_1d(np.asarray(block["schedule_grid"], dtype=np.float64))
            ff = np.asarray(block["schedule_feedforward"], dtype=np.float64)
            block["schedule_feedforward"] = ff.reshape(block["schedule_grid"].size, -1)
            block["schedule_bumpless"] = [int(v) for v in np.atleast_1d(block["schedule_bumpless"])]
            block["schedule_smoothing"] = np.atleast_1d(np.asarray(block["schedule_smoothing"], dtype=np.float64))
    return doc


def _read_block(block: dict[str, Any], *, where: str) -> dict[str, Any]:
    """A block's fields as :func:`load_export` returns them (in place; returned); ``where`` names it in errors."""
    block["state_units"] = _names(block.get("state_units", []))
    for key, kind in block["kinds"].items():
        if key not in block:
            raise InputError(f"{where}.{key} is missing (the file lists it as a {kind})")
        value = block[key]
        try:
            if kind in ("matrix", "bool matrix"):
                dims = [int(d) for d in np.atleast_1d(block["shapes"][key])]
                dtype = bool if kind == "bool matrix" else np.float64
                block[key] = np.asarray(value, dtype=dtype).reshape(dims)
            elif kind == "names":
                block[key] = _names(value)
            elif kind == "indices":
                block[key] = [int(v) for v in np.atleast_1d(value)]
            else:
                block[key] = float(value)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"{where}.{key} is not valid as a {kind} (shape {block.get('shapes', {}).get(key)}): {exc}"
            ) from None
    return block


def _names(value: Any) -> list[str]:
    """A name list as read back (a .mat cell of one name reads as a bare string, an empty one as an empty array)."""
    if isinstance(value, str):
        return [value]
    return [str(v) for v in np.atleast_1d(value).ravel()]


def read_gains(path: Path | str) -> tuple[dict[str, Compensator], dict[str, float]]:
    """The compensator records of a gains file (as :func:`export_compensator` writes it) and their operating point.

    Returns the records by block (rebuilt field for field, so flying them is flying the exported design) and
    the file's ``operating_point`` entries (V, rad/s; e.g. ``V_coll``, ``omega_coll``).

    Raises
    ------
    InputError
        Not an exported file, or a block with a missing, mis-shaped, misnamed or non-finite key; the message
        reads ``<file>: <block>.<key> ...`` and says what is valid. A scheduled design's file (its blocks carry
        ``schedule_points``) is refused naming the design: read as records it would fly the home point alone.
    """
    source = Path(path)
    try:
        doc = load_export(source)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{str(source)!r}: not a readable gains file ({exc.__class__.__name__}: {exc})") from None
    blocks = doc["blocks"]
    if not blocks:
        raise InputError(f"{str(source)!r}: blocks is empty; valid: the compensator blocks (roll, pitch / travel)")
    naming = doc.get("naming", "heli-mj")
    if naming not in export_lab.NAMINGS:
        raise InputError(f"{str(source)!r}: naming={naming!r} is not valid; valid: {', '.join(export_lab.NAMINGS)}")
    scheduled = [name for name in blocks if isinstance(doc.get(name), dict) and "schedule_points" in doc[name]]
    if scheduled:
        # Flying the blocks' own record would fly the home point's design alone, silently not the schedule.
        raise InputError(
            f"{str(source)!r}: block {scheduled[0]} is scheduled on the {doc[scheduled[0]]['schedule_variable']} "
            f"reference (controller {doc.get('controller')!r}); a gains file flies one record per block: fly the "
            f"design by its name, {doc.get('controller')}"
        )
    records: dict[str, Compensator] = {}
    fields = [f.name for f in dataclasses.fields(Compensator)]
    for label in blocks:
        block = doc.get(label)
        if not isinstance(block, dict):
            raise InputError(f"{str(source)!r}: block {label!r} is listed in blocks but missing")
        name = export_lab.heli_block(label, naming=naming)
        for key in _NAME_FIELDS:  # the lab's names back to the rig's signals the loop binds to
            if key in block:
                block[key] = [export_lab.heli_signal(n, naming=naming) for n in block[key]]
        missing = [f for f in fields if f not in block and f not in ("estimate", "estimates")]
        if missing:
            raise InputError(f"{str(source)!r}: {label}.{missing[0]} is missing; a block has {', '.join(fields)}")
        try:
            records[name] = Compensator(**{f: _field(block[f]) for f in fields if f in block})
        except (ValueError, TypeError) as exc:
            raise InputError(f"{str(source)!r}: block {label}: {exc}") from None
    point = doc.get("operating_point", {})
    if not isinstance(point, dict):
        raise InputError(f"{str(source)!r}: operating_point must be a table of numbers; got {point!r}")
    for key, value in point.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            raise InputError(f"{str(source)!r}: operating_point.{key}={value!r} is not valid; valid: a finite number")
    return records, {export_lab.heli_signal(str(k), naming=naming): float(v) for k, v in point.items()}


#: A block's name lists (signals and states), renamed by a file's naming.
_NAME_FIELDS = ("references", "measures", "outputs", "states", "estimates")


def _field(value: Any) -> Any:
    """A block's entry as :class:`Compensator` takes it (name and index lists as tuples)."""
    return tuple(value) if isinstance(value, list) else value
