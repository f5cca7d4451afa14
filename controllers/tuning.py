"""Controller tunings as data: TOML files shipped in ``controllers/tunings/``.

A tuning file holds the four design weights of each axis, and an optional
``description``::

    description = "what the tuning is and where it comes from"

    [roll]
    rho = 0.1          # control weight R = rho (1/V^2 relative to Q = C^T C in 1/rad^2)
    r_ww = 1.0         # process noise intensity R_ww on the plant input (V^2 s)
    r_vv = 0.01        # measurement noise intensity R_vv (rad^2 s)
    int_penalty = 100  # weight on the integrated output error xi (1/(rad^2 s^2))

    [pitch]
    ...

All four keys are required in both sections; no other keys or sections are
allowed. Valid values (finite real numbers, TOML integers or floats):

===============  ===========  =========================================================
key              valid        why
===============  ===========  =========================================================
``rho``          ``> 0``      the control weight must be positive definite
``r_ww``         ``>= 0``     a noise intensity; 0 gives the open-loop (L = 0) estimator
``r_vv``         ``> 0``      the measurement noise intensity must be positive definite
``int_penalty``  ``> 0``      with 0 the integrator mode (at s = 0) is undetectable in
                              the LQ-servo cost and the Riccati equation has no
                              stabilising solution
===============  ===========  =========================================================

An optional ``[travel]`` table holds the weights of the coupled free-rig design
(:mod:`controllers.coupled`: the LQ servo on pitch and travel and its estimator, on the
8-state model). Its keys are Bryson scales, the largest acceptable value of each
quantity (weight ``1 / scale^2``), and the estimator's noise intensities; all of
:data:`TRAVEL_KEYS` are required and each must be a finite number ``> 0``
(:class:`TravelTuning` lists them with their units). A tuning without the table has
``travel = None``. ``table3`` carries the default, chosen by the rule its comments state.

Shipped tunings (see each file's ``description``): ``table3`` (the default, the
report's Table 3), ``report-lqr``, ``report-lqservo``, ``report-lqe``,
``report-dofb-first``. Files are read through :mod:`importlib.resources`, so a
wheel carries them.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from importlib import resources
from importlib.resources.abc import Traversable
from numbers import Real
from pathlib import Path
from typing import Final

from controllers.errors import DesignInputError

__all__ = [
    "AXES",
    "DEFAULT_TUNING",
    "TRAVEL_KEYS",
    "AxisTuning",
    "TravelTuning",
    "Tuning",
    "TuningError",
    "load_tuning",
    "parse_tuning",
    "tuning_names",
]

#: The shipped tuning used when none is named: the report's Table 3.
DEFAULT_TUNING: Final = "table3"

#: The sections of a tuning file, one per controlled axis.
AXES: Final = ("roll", "pitch")

#: The optional table of the coupled free-rig design (:class:`TravelTuning`).
TRAVEL_SECTION: Final = "travel"

_TOP_LEVEL: Final = ("description", *AXES, TRAVEL_SECTION)

#: key -> (lowest valid value, whether the bound itself is valid, text for messages).
_RULES: Final[dict[str, tuple[float, bool, str]]] = {
    "rho": (0.0, False, "a finite number > 0 (the control weight R = rho)"),
    "r_ww": (0.0, True, "a finite number >= 0 (process noise intensity)"),
    "r_vv": (0.0, False, "a finite number > 0 (measurement noise intensity)"),
    "int_penalty": (
        0.0,
        False,
        "a finite number > 0 (with 0 the LQ-servo Riccati equation has no stabilising solution)",
    ),
}


class TuningError(DesignInputError):
    """A tuning is invalid or unreadable (names the key, the value and what is valid)."""


def _check(where: str, value: object, key: str) -> float:
    lo, inclusive, valid = _RULES[key]
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TuningError(f"{where} = {value!r} is not a number; valid: {valid}")
    out = float(value)
    if not math.isfinite(out) or out < lo or (out == lo and not inclusive):
        raise TuningError(f"{where} = {value!r} is not valid; valid: {valid}")
    return out


@dataclass(frozen=True, kw_only=True)
class AxisTuning:
    """The design weights of one axis (one SISO loop).

    Attributes
    ----------
    rho : float
        Control weight, :math:`R = \\rho` against :math:`Q = C^T C` (LQR, LQ servo).
    r_ww : float
        Process noise intensity :math:`R_{ww}`, entering through the plant's
        input matrix :math:`B` (LQE).
    r_vv : float
        Measurement noise intensity :math:`R_{vv}` (LQE).
    int_penalty : float
        Weight on the integrator state :math:`\\xi` in the LQ-servo cost.

    Raises
    ------
    TuningError
        A value outside the valid range (see :mod:`controllers.tuning`).
    """

    rho: float
    r_ww: float
    r_vv: float
    int_penalty: float

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check(f"AxisTuning.{f.name}", getattr(self, f.name), f.name))

    def as_dict(self) -> dict[str, float]:
        """``{"rho": ..., "r_ww": ..., "r_vv": ..., "int_penalty": ...}``."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, kw_only=True)
class TravelTuning:
    """The weights of the coupled free-rig design (the ``[travel]`` table), as typed.

    The servo's weights follow Bryson's rule, :math:`Q_{ii} = 1 / s_i^2`,
    :math:`R_{jj} = 1 / s_{u_j}^2`, on the Bryson scales ``s`` (the largest acceptable
    value of each quantity); :func:`controllers.coupled.bryson_weights` forms them in SI
    units. Every value is a finite number ``> 0``.

    Attributes
    ----------
    phi_max_deg, theta_max_deg, psi_max_deg : float
        Scales of roll, pitch error and travel error, deg.
    phi_dot_max_deg_per_s, theta_dot_max_deg_per_s, psi_dot_max_deg_per_s : float
        Scales of the three rates, deg/s.
    omega_cyc_max_rad_s, omega_coll_max_rad_s : float
        Scales of the cyclic and collective rotor-speed deviations, rad/s.
    xi_theta_max_deg_s, xi_psi_max_deg_s : float
        Scales of the integrated pitch and travel errors, deg s (the integral penalties).
    V_cyc_max, V_coll_max : float
        Scales of the cyclic voltage and the collective voltage's deviation from trim, V.
    r_ww_cyc, r_ww_coll : float
        Process noise intensities on ``V_cyc`` and ``V_coll``, V^2 s.
    r_vv_phi, r_vv_theta, r_vv_psi : float
        Measurement noise intensities of the roll, pitch and travel encoders, rad^2 s.

    Raises
    ------
    TuningError
        A value that is not a finite number ``> 0``.
    """

    phi_max_deg: float
    theta_max_deg: float
    psi_max_deg: float
    phi_dot_max_deg_per_s: float
    theta_dot_max_deg_per_s: float
    psi_dot_max_deg_per_s: float
    omega_cyc_max_rad_s: float
    omega_coll_max_rad_s: float
    xi_theta_max_deg_s: float
    xi_psi_max_deg_s: float
    V_cyc_max: float
    V_coll_max: float
    r_ww_cyc: float
    r_ww_coll: float
    r_vv_phi: float
    r_vv_theta: float
    r_vv_psi: float

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _check_travel(f"TravelTuning.{f.name}", getattr(self, f.name)))

    def as_dict(self) -> dict[str, float]:
        """Every key of :data:`TRAVEL_KEYS` with its value, as typed (the ``[travel]`` table)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: The keys of a ``[travel]`` table, in :class:`TravelTuning`'s order (all required).
TRAVEL_KEYS: Final = tuple(f.name for f in fields(TravelTuning))

_TRAVEL_VALID: Final = "a finite number > 0 (a Bryson scale or a noise intensity)"


def _check_travel(where: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TuningError(f"{where} = {value!r} is not a number; valid: {_TRAVEL_VALID}")
    out = float(value)
    if not math.isfinite(out) or out <= 0.0:
        raise TuningError(f"{where} = {value!r} is not valid; valid: {_TRAVEL_VALID}")
    return out


def _parse_travel(section: object, source: str) -> TravelTuning:
    if not isinstance(section, Mapping):
        raise TuningError(f"{source}: {TRAVEL_SECTION} = {section!r} is not valid; valid: a table [{TRAVEL_SECTION}]")
    extra = [k for k in section if k not in TRAVEL_KEYS]
    if extra:
        raise TuningError(
            f"{source}: unknown key(s) {', '.join(f'[{TRAVEL_SECTION}].{k}' for k in extra)}; "
            f"valid keys: {', '.join(TRAVEL_KEYS)}"
        )
    values = {}
    for key in TRAVEL_KEYS:
        if key not in section:
            raise TuningError(
                f"{source}: missing key [{TRAVEL_SECTION}].{key}; all of {', '.join(TRAVEL_KEYS)} are required"
            )
        values[key] = _check_travel(f"{source}: [{TRAVEL_SECTION}].{key}", section[key])
    return TravelTuning(**values)


@dataclass(frozen=True, kw_only=True)
class Tuning:
    """A named tuning of both axes.

    Attributes
    ----------
    name : str
        The shipped name, or the file's stem for a tuning read from a path.
    description : str
        Free text ("" if the file has none).
    roll, pitch : AxisTuning
    travel : TravelTuning or None
        The ``[travel]`` table of the coupled free-rig design; ``None`` if the file has none.
    """

    name: str
    description: str
    roll: AxisTuning
    pitch: AxisTuning
    travel: TravelTuning | None = None

    def axis(self, name: str) -> AxisTuning:
        """The tuning of axis ``"roll"`` or ``"pitch"`` (``ValueError`` otherwise)."""
        if name not in AXES:
            raise TuningError(f"axis {name!r} is not tuned; valid axes: {', '.join(AXES)}")
        return getattr(self, name)

    def as_dict(self) -> dict[str, object]:
        """JSON/TOML-ready dict: name, description, one dict per axis and ``travel`` (a dict or ``None``)."""
        return {
            "name": self.name,
            "description": self.description,
            "roll": self.roll.as_dict(),
            "pitch": self.pitch.as_dict(),
            TRAVEL_SECTION: None if self.travel is None else self.travel.as_dict(),
        }


def parse_tuning(data: Mapping[str, object], *, source: str, name: str | None = None) -> Tuning:
    """Validate a parsed tuning document (e.g. the result of ``tomllib.load``).

    Parameters
    ----------
    data
        Top-level mapping with the sections ``roll`` and ``pitch``, an optional
        ``travel`` section (all of :data:`TRAVEL_KEYS`) and an optional ``description`` string.
    source
        Where ``data`` came from (a file path or a shipped name), quoted in errors.
    name
        The tuning's name; default the stem of ``source``.

    Raises
    ------
    TuningError
        A missing or unknown section or key, or a bad value; the message reads
        ``"<source>: [section].key = value is not valid; valid: ..."``.
    """
    if not isinstance(data, Mapping):
        raise TuningError(f"{source}: a tuning must be a table (mapping); got {type(data).__name__}")
    unknown = [k for k in data if k not in _TOP_LEVEL]
    if unknown:
        raise TuningError(
            f"{source}: unknown top-level key(s) or section(s) {', '.join(map(repr, unknown))}; "
            f"valid: 'description' and the sections [roll], [pitch], [{TRAVEL_SECTION}] (optional)"
        )
    description = data.get("description", "")
    if not isinstance(description, str):
        raise TuningError(f"{source}: description = {description!r} is not valid; valid: a string")
    axes: dict[str, AxisTuning] = {}
    for axis in AXES:
        if axis not in data:
            raise TuningError(f"{source}: missing section [{axis}]; a tuning needs [roll] and [pitch]")
        section = data[axis]
        if not isinstance(section, Mapping):
            raise TuningError(f"{source}: {axis} = {section!r} is not valid; valid: a table [{axis}]")
        extra = [k for k in section if k not in _RULES]
        if extra:
            raise TuningError(
                f"{source}: unknown key(s) {', '.join(f'[{axis}].{k}' for k in extra)}; valid keys: {', '.join(_RULES)}"
            )
        values = {}
        for key in _RULES:
            if key not in section:
                raise TuningError(f"{source}: missing key [{axis}].{key}; all of {', '.join(_RULES)} are required")
            values[key] = _check(f"{source}: [{axis}].{key}", section[key], key)
        axes[axis] = AxisTuning(**values)
    travel = _parse_travel(data[TRAVEL_SECTION], source) if TRAVEL_SECTION in data else None
    return Tuning(
        name=name if name is not None else Path(source).stem,
        description=description,
        roll=axes["roll"],
        pitch=axes["pitch"],
        travel=travel,
    )


def _tuning_dir() -> Traversable:
    return resources.files("controllers").joinpath("tunings")


def tuning_names() -> tuple[str, ...]:
    """The shipped tuning names, sorted (each is ``controllers/tunings/<name>.toml``)."""
    return tuple(sorted(p.name.removesuffix(".toml") for p in _tuning_dir().iterdir() if p.name.endswith(".toml")))


def _is_path(name_or_path: str | os.PathLike[str]) -> bool:
    if isinstance(name_or_path, os.PathLike):
        return True
    return name_or_path.endswith(".toml") or "/" in name_or_path or os.sep in name_or_path


def load_tuning(name_or_path: str | os.PathLike[str] | None = None) -> Tuning:
    """Load a shipped tuning by name, or a tuning file by path.

    Parameters
    ----------
    name_or_path
        ``None`` for :data:`DEFAULT_TUNING`; a shipped name (see
        :func:`tuning_names`); or a path to a ``.toml`` file (a ``PathLike``, or
        a string ending in ``.toml`` or containing a path separator).

    Raises
    ------
    TuningError
        Unknown name (the message lists the valid names), unreadable file,
        TOML syntax error, or invalid content (see :func:`parse_tuning`).
    """
    if name_or_path is None:
        name_or_path = DEFAULT_TUNING
    if not isinstance(name_or_path, str | os.PathLike):
        raise TuningError(
            f"name_or_path={name_or_path!r} is not valid; give a shipped name "
            f"({', '.join(tuning_names())}) or a path to a .toml file"
        )
    if _is_path(name_or_path):
        path = Path(name_or_path)
        source, name = str(path), path.stem
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise TuningError(f"{source}: cannot read the tuning file: {exc.strerror or exc}") from exc
    else:
        names = tuning_names()
        if name_or_path not in names:
            raise TuningError(f"unknown tuning {name_or_path!r}; valid names: {', '.join(names)}")
        source = name = name_or_path
        raw = _tuning_dir().joinpath(f"{name}.toml").read_bytes()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise TuningError(f"{source}: the tuning file is not UTF-8 text: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise TuningError(f"{source}: TOML syntax error: {exc}") from exc
    return parse_tuning(data, source=source, name=name)
