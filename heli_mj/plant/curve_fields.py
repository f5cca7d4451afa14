"""A thrust curve's coefficients as fields a fit can move (``identify --fit thrust.front.scale,...``).

A curve rig (``[thrust] model = "curve"``, :mod:`heli_mj.plant.thrust_curve`) has no ``Params`` field for its
curves: they live in the rig file, ``[thrust.front]`` and ``[thrust.back]``. This module names what of them a fit
may move, each by its rig-file key, and writes the values into the rig file's document, which is then read
by the one rig reader (:func:`heli_mj.plant.rig.parse_rig`: every key's unit and range, and the curve as a whole
over ``[-V_max, V_max]``, continuous and strictly increasing). So a fitted curve is always a valid rig file's.

The fields, per rotor ``r`` (``front``, ``back``):

=================================  =======  ===========================================================
field                              unit     what it moves
=================================  =======  ===========================================================
``thrust.<r>.scale``               1        the whole curve, ``F(V) -> s F(V)`` (either form; the
                                            rig file's curve is ``s = 1``): a table's forces, or a
                                            piecewise curve's ``quad``, ``lin`` and ``offset``, times ``s``
``thrust.<r>.quad_pos``            N/V^2    ``q_+`` of ``F = q_+ V^2`` on ``0 <= V < v_pos`` (piecewise)
``thrust.<r>.lin_pos``             N/V      ``k_+`` of ``F = k_+ V + f_+`` on ``V >= v_pos``
``thrust.<r>.v_pos``               V        the positive threshold
``thrust.<r>.quad_neg``            N/V^2    ``q_-`` of ``F = q_- V^2`` on ``v_neg < V < 0``
``thrust.<r>.lin_neg``             N/V      ``k_-`` of ``F = k_- V + f_-`` on ``V <= v_neg``
``thrust.<r>.v_neg``               V        the negative threshold
=================================  =======  ===========================================================

A piecewise curve's offsets are not fields: where a sign's ``quad``, ``lin`` or threshold moves, its offset
follows from continuity at the threshold,

.. math:: f_\\pm = q_\\pm v_\\pm^2 - k_\\pm v_\\pm,

so the curve moves as one continuous curve (a sign none of whose coefficients is fitted keeps the file's
offset). A table's points are not fields one by one (a run's voltages visit a few segments of a table, and a
point's force moves only its two neighbours): its scale is. A rotor's scale and its coefficients are not
fitted together (the scale is the coefficients' common factor: one of them would be redundant).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from heli_mj.errors import InputError, RigError
from heli_mj.plant.rig import Rig, parse_rig

if TYPE_CHECKING:
    from heli_mj.plant.params import Params

__all__ = [
    "COEFFICIENTS",
    "ROTORS",
    "check_together",
    "curve_document",
    "curve_fields",
    "is_curve_field",
    "unseen",
    "with_curves",
]

#: A curve rig's rotors, as its ``[thrust.<rotor>]`` tables name them.
ROTORS = ("front", "back")
#: A piecewise curve's fitted coefficients per sign (its offset follows from continuity), by sign.
COEFFICIENTS: dict[str, tuple[str, str, str]] = {
    "pos": ("quad_pos", "lin_pos", "v_pos"),
    "neg": ("quad_neg", "lin_neg", "v_neg"),
}
_PREFIX = "thrust."
#: Voltages :func:`unseen` evaluates each rotor's curve at, evenly over the run's range (V).
_SEEN_POINTS = 401


def is_curve_field(name: str) -> bool:
    """Whether ``name`` is spelled as a curve field (``thrust.<rotor>.<key>``), valid on its rig or not."""
    return name.startswith(_PREFIX) and name.count(".") == 2


def curve_fields(*, rig: object) -> dict[str, float]:
    """The curve fields ``rig`` (a :class:`~heli_mj.plant.rig.Rig`, or ``Params.rig``) has, each at the rig
    file's value (``scale`` 1): ``{}`` for a rig without curves (or none).

    The table in the module doc: ``thrust.<rotor>.scale`` on either form, a piecewise curve's coefficients.
    """
    if not isinstance(rig, Rig) or rig.thrust.curves is None or rig.document is None:
        return {}
    doc = rig.document
    out: dict[str, float] = {}
    for rotor in ROTORS:
        table = doc["thrust"][rotor]
        out[f"{_PREFIX}{rotor}.scale"] = 1.0
        if table["form"] == "piecewise":
            out |= {f"{_PREFIX}{rotor}.{k}": float(table[k]["value"]) for ks in COEFFICIENTS.values() for k in ks}
    return out


def check_together(names: Iterable[str]) -> None:
    """A rotor's scale and its coefficients are not fitted together (:class:`InputError` naming both)."""
    names = tuple(names)
    for rotor in ROTORS:
        named = [k.rpartition(".")[2] for k in names if k.startswith(f"{_PREFIX}{rotor}.")]
        if "scale" in named and len(named) > 1:
            others = ", ".join(f"{_PREFIX}{rotor}.{k}" for k in named if k != "scale")
            raise InputError(
                f"--fit names {_PREFIX}{rotor}.scale with {others}: the scale is the coefficients' common "
                "factor; fit either the rotor's scale or its coefficients"
            )


def curve_document(*, document: dict[str, Any], values: dict[str, float], source: str) -> dict[str, Any]:
    """A copy of the rig file's ``document`` with the curve fields ``values`` written, each citing ``source``.

    ``scale`` multiplies the rotor's forces (a table) or its ``quad``, ``lin`` and ``offset`` (piecewise); a
    piecewise sign whose ``quad``, ``lin`` or threshold is given gets the offset continuity asks for,
    ``q v^2 - k v`` (module doc). The document is not checked here: :func:`heli_mj.plant.rig.parse_rig` does.
    """
    check_together(values)
    out = copy.deepcopy(document)
    for rotor in ROTORS:
        mine = {k.rpartition(".")[2]: v for k, v in values.items() if k.startswith(f"{_PREFIX}{rotor}.")}
        if not mine:
            continue
        table = out["thrust"][rotor]

        def put(key: str, value: float | list[float], table: dict[str, Any] = table) -> None:
            table[key] = {**table[key], "value": value, "source": source}

        if "scale" in mine:
            s = mine.pop("scale")
            if table["form"] == "table":
                put("force", [s * float(f) for f in table["force"]["value"]])
            else:
                for key in ("quad_pos", "lin_pos", "offset_pos", "quad_neg", "lin_neg", "offset_neg"):
                    put(key, s * float(table[key]["value"]))
        for key, value in mine.items():
            put(key, float(value))
        for sign, (quad, lin, threshold) in COEFFICIENTS.items():
            if any(k in mine for k in (quad, lin, threshold)):
                q, k, v = (float(table[key]["value"]) for key in (quad, lin, threshold))
                put(f"offset_{sign}", q * v * v - k * v)
    return out


def without_moved(*, document: dict[str, Any], fit: Iterable[str]) -> dict[str, Any]:
    """A copy of the rig file's ``document`` without the curve keys the fields ``fit`` move (a rotor's forces or
    ``quad``/``lin``/``offset`` for its scale; a coefficient and its sign's offset): two rigs that differ only
    in what a fit moves compare equal this way (``identify --rig`` beside a run's own rig)."""
    out = copy.deepcopy(document)
    tables = out.get("thrust", {})
    for name in fit:
        if not is_curve_field(name):
            continue
        _, rotor, key = name.split(".")
        table = tables.get(rotor)
        if not isinstance(table, dict):
            continue
        if key == "scale":
            moved = ["force", "quad_pos", "lin_pos", "offset_pos", "quad_neg", "lin_neg", "offset_neg"]
        else:
            moved = [key, *(f"offset_{sign}" for sign, keys in COEFFICIENTS.items() if key in keys)]
        for k in moved:
            table.pop(k, None)
    return out


def with_curves(*, params: Params, values: dict[str, float]) -> Params:
    """``params`` with its rig's curves moved to the curve fields ``values`` (:func:`curve_document`), read
    back by :func:`heli_mj.plant.rig.parse_rig` (a curve that is out of range, not continuous or not increasing
    raises :class:`~heli_mj.errors.RigError`, an :class:`InputError`); ``K_f`` becomes the new curves' secant
    (:func:`heli_mj.plant.rig.curve_secant`)."""
    rig = params.rig
    if not values:
        return params
    if not isinstance(rig, Rig) or rig.document is None or rig.thrust.curves is None:
        raise InputError(f"curve fields {sorted(values)} need a thrust-curve rig read from a rig file")
    doc = curve_document(document=rig.document, values=values, source="heli-mj identify (a trial of the fit)")
    moved = parse_rig(doc, where=f"<{rig.name} with {', '.join(f'{k}={v:.6g}' for k, v in values.items())}>")
    return params.replace(rig=moved, K_f=moved.params().K_f)


def unseen(*, params: Params, fit: Iterable[str], voltages: Mapping[str, ArrayLike]) -> dict[str, tuple[float, float]]:
    """The curve fields of ``fit`` that move no force the run's voltages reach: ``{field: (lowest, highest V)}``.

    ``voltages`` are each rotor's recorded voltages, by rotor (``"front"``, ``"back"``), V. A rotor's force lags
    its voltage, so it stays between the lowest and the highest recorded one; a field moved (relatively by
    1e-3) that changes the rotor's curve nowhere on that range (:data:`_SEEN_POINTS` voltages, the ends
    included) cannot be identified by the run: its residuals do not depend on it (a zero Jacobian column: a
    ``+- 0`` interval and whatever value the solver leaves). A piecewise curve's positive side, for one,
    where a rotor only ever pulls. Fields that are not curve fields are not looked at.
    """
    rig = params.rig
    out: dict[str, tuple[float, float]] = {}
    fields = curve_fields(rig=rig)
    for name in fit:
        if name not in fields:
            continue
        rotor = name.split(".")[1]
        v = np.asarray(voltages[rotor], dtype=float)
        lo, hi = float(np.min(v)), float(np.max(v))
        grid = np.linspace(lo, hi, _SEEN_POINTS)
        start = getattr(params.rig.thrust, rotor)  # type: ignore[union-attr]  # a curve rig (curve_fields)
        value = fields[name]
        for moved_value in (value * (1 + 1e-3) if value else 1e-3, value * (1 - 1e-3) if value else -1e-3):
            try:
                moved = with_curves(params=params, values={name: moved_value})
            except RigError:
                continue  # that way the curve is not valid: try the other
            curve = getattr(moved.rig.thrust, rotor)  # type: ignore[union-attr]
            if all(curve.force(x) == start.force(x) for x in grid):
                out[name] = (lo, hi)
            break
    return out
