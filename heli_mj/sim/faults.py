"""Disturbances, faults and the health monitor's alarms: scenario data, the kernel's schedules, typed records.

Scenario schema (SI units; every key checked by :class:`Events` through :mod:`controllers.schema`, a bad one
raises :class:`~heli_mj.errors.ScenarioError` naming itself, its value and its valid range)::

    [[disturbances]]
    kind = "torque"            # torque (on a joint's dof, qfrc_applied) | force (at a site, xfrc_applied)
    axis = "roll"              # torque: roll | pitch | travel
    site = "rotor_front"       # force: a site of the model (checked when the run is prepared)
    direction = [0, 0, 1]      # force: its direction in the world frame (normalised; not all zero)
    shape = "pulse"            # step | pulse | sinusoid
    start_s = 5.0              # >= 0, before the run's end
    duration_s = 0.2           # pulse, sinusoid: > 0 (a step lasts to the end)
    amplitude = 0.05           # N m (torque) or N (force), finite
    frequency_hz = 1.0         # sinusoid only: > 0 (value = amplitude sin(2 pi f (t - start)))

    [[faults]]
    kind = "thrust_loss"       # thrust_loss | rotor_dead | encoder_frozen | encoder_dropout
                               # | voltage_bias | amplifier_limit
    rotor = "back"             # thrust_loss, rotor_dead, voltage_bias: front | back
    axis = "pitch"             # encoder_frozen, encoder_dropout: roll | pitch | travel
    fraction = 0.2             # thrust_loss: 0 < fraction <= 1 (thrust scaled by 1 - fraction)
    bias_V = 0.5               # voltage_bias: finite, |bias| <= 24 V
    limit_V = 3.0              # amplifier_limit: 0 < limit (the lower of it and the amplifier's is used)
    start_s = 6.0              # >= 0, before the run's end
    end_s = 8.0                # optional (default: to the end), > start_s

What each does in the compiled loop (:mod:`heli_mj.sim.kernel`), per physics step ``k`` at ``t_k = k h``,
active for ``start_step <= k < end_step`` (``start_step = ceil(start_s / h)``):

* ``thrust_loss`` / ``rotor_dead``: the rotor actuator's gain (``actuator_gainprm[rotor, 0]``, thrust per
  volt of activation, a field of the run's own ``MjModel``) is scaled by ``1 - fraction`` (0 for a dead
  rotor) while active and restored after (and when the run ends). The rotor's voltage and speed are
  unchanged: a damaged blade, not a weak motor; the estimator is not told.
* ``encoder_frozen``: from the first tick it is active the axis's reading (after quantisation and noise)
  holds the last value read before (frozen from the run's start: its first reading; an encoder fault on
  a joint the rig does not have, travel on the locked rig, is refused); ``encoder_dropout``: the axis reads 0 rad (a disconnected encoder's
  counter; chosen over NaN so the loop keeps flying on a wrong reading, which is what the monitor must
  catch). Both act on what the controller reads (``*_meas``); the full-state designs (``lqr``,
  ``lqservo``) read the true state, so only their recorded ``*_meas`` change.
* ``voltage_bias``: ``bias_V`` added to the rotor's voltage after the controller (an amplifier offset the
  controller does not know: its anti-windup sees its own command), then clipped at the amplifier's limit.
* ``amplifier_limit``: the amplifier's limit per rotor becomes ``min(limit, limit_V)`` where the kernel
  saturates (the controller's anti-windup sees the lower limit, as it sees the amplifier's own).

Disturbances are evaluated in the kernel every physics step (no schedule arrays of ``n`` rows): a torque
is added to ``qfrc_applied`` at the joint's dof; a force ``F`` at a site is added to ``xfrc_applied`` of the
site's body as ``F`` and the torque ``(x_site - x_com) x F`` about the body's centre of mass.

The health monitor (every control tick, in the kernel; an alarm on the rising edge of its condition):

* ``saturation`` (axis ``front`` / ``back``): a rotor's command clipped for longer than
  :data:`SATURATION_S`; value: the command, V.
* ``stop_contact`` (axis ``roll`` / ``pitch``, from the stop sensors): a hardware stop pushes; value: the
  stop sensor's reading.
* ``innovation`` (axis ``roll`` / ``pitch`` / ``travel``, designs with an estimator only: the record's
  ``estimates`` name the angle): ``|measured - estimated angle|`` above
  ``max(INNOVATION_K * sqrt(q^2 / 12 + sigma^2), INNOVATION_FLOOR[axis]) + INNOVATION_PER_TRAVEL_RATE2 * psi_dot^2``
  (``q`` the axis's encoder step if quantised, ``sigma`` the noise's standard deviation, rad; ``psi_dot``
  the travel rate, rad/s) for :data:`INNOVATION_TICKS` ticks in a row: a sensor or actuator fault
  suspected; value: the innovation, rad. The estimate is the compensator's before its update at the tick
  (as ``est_*`` records it).
* ``divergence`` (axis ``-``): the run stopped early (non-finite state or control, travel rate over the
  limit); value: the stop's code (1 control, 2 state, 3 travel rate).

An alarm is raised where its condition starts (the rising edge) and again only after the condition stayed
clear for :data:`REARM_S`. Its time is the run's ``time`` signal at that tick. The detection delay and the
false alarms are :mod:`heli_mj.sim.metrics`'.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, PlainValidator, ValidationInfo, model_validator

from controllers.schema import Choice, Number, Schema, Text, Valid, field_error, validate
from controllers.weights import encoder_error_rms
from heli_mj.errors import InputError, ScenarioError

if TYPE_CHECKING:
    import mujoco

    from heli_mj.plant.model import Indices

__all__ = [
    "ALARM_AXES",
    "ALARM_KINDS",
    "DISTURBANCE_KINDS",
    "DISTURBANCE_SHAPES",
    "FAULT_KINDS",
    "INNOVATION_FLOOR",
    "INNOVATION_K",
    "INNOVATION_PER_TRAVEL_RATE2",
    "INNOVATION_TICKS",
    "MAX_ALARMS",
    "REARM_S",
    "SATURATION_S",
    "Alarm",
    "Disturbance",
    "Fault",
    "alarms_from_buffer",
    "innovation_threshold",
    "pack_disturbances",
    "pack_faults",
    "parse_events",
]

DISTURBANCE_KINDS = ("torque", "force")
DISTURBANCE_SHAPES = ("step", "pulse", "sinusoid")
FAULT_KINDS = ("thrust_loss", "rotor_dead", "encoder_frozen", "encoder_dropout", "voltage_bias", "amplifier_limit")
#: The alarms the monitor raises (kernel code = position).
ALARM_KINDS = ("saturation", "stop_contact", "innovation", "divergence")
#: What an alarm names (kernel code = position): the three joints, the two rotors, none.
ALARM_AXES = ("roll", "pitch", "travel", "front", "back", "-")
AXES3 = ("roll", "pitch", "travel")
ROTORS = ("front", "back")

#: A rotor clipped for longer than this raises ``saturation``, s.
SATURATION_S = 0.25
#: The innovation threshold's multiple of the sensor's standard deviation, 1.
INNOVATION_K = 10.0
#: The innovation threshold's floor per axis, rad, above the estimators' model error in the shipped
#: fault-free scenarios (both rigs, quantised, 0.02 deg noise, seeds 0-2): roll 0.5 deg (its innovation stays
#: under 0.16 deg where travel is slow), pitch 0.75 deg (0.71 deg in pitch+15-roll20 on the locked rig: the
#: hover linearisation omits the cos(roll) loss of lift), travel 1.5 deg (the coupled estimator's, 0.88 deg in
#: the 90 deg travel moves).
INNOVATION_FLOOR: dict[str, float] = {
    "roll": math.radians(0.5),
    "pitch": math.radians(0.75),
    "travel": math.radians(1.5),
}
#: The innovation threshold's widening per squared travel rate, rad per (rad/s)^2 (4 deg: the per-axis
#: estimators' model, the hover linearisation, omits the centripetal torques ~ psi_dot^2 that a roll step on
#: the free rig brings; their innovation reaches 2.8 deg per (rad/s)^2 on the fault-free Table 2 cases).
INNOVATION_PER_TRAVEL_RATE2 = math.radians(4.0)
#: An alarm whose condition clears is raised again only after it stayed clear this long, s.
REARM_S = 1.0
#: Ticks in a row the innovation must exceed its threshold to raise ``innovation``.
INNOVATION_TICKS = 5
#: The event buffer's size per run (alarms beyond it are dropped and counted in ``dropped``).
MAX_ALARMS = 64
#: The largest |voltage bias|, V (the amplifier's default limit).
MAX_BIAS_V = 24.0


@dataclass(frozen=True)
class Disturbance:
    """A torque on a joint (N m) or a force at a site (N, world ``direction``), shaped in time (s, Hz)."""

    kind: str
    shape: str
    start: float
    duration: float
    amplitude: float
    frequency: float = 0.0
    axis: str = ""
    site: str = ""
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def end(self) -> float:
        """When it stops acting, s (``inf`` for a step)."""
        return math.inf if self.shape == "step" else self.start + self.duration

    def value(self, t: float) -> float:
        """Its size at ``t`` s (N m or N)."""
        if t < self.start or t >= self.end:
            return 0.0
        if self.shape == "sinusoid":
            return self.amplitude * math.sin(2 * math.pi * self.frequency * (t - self.start))
        return self.amplitude

    def as_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind, "shape": self.shape, "start_s": self.start, "amplitude": self.amplitude}
        if self.shape != "step":
            d["duration_s"] = self.duration
        if self.shape == "sinusoid":
            d["frequency_hz"] = self.frequency
        if self.kind == "torque":
            d["axis"] = self.axis
        else:
            d["site"] = self.site
            d["direction"] = list(self.direction)
        return d


@dataclass(frozen=True)
class Fault:
    """A fault of ``kind`` on ``target`` (a rotor or an axis) from ``start`` to ``end`` s, of size ``value``.

    ``value``: the thrust fraction lost (thrust_loss; 1.0 for rotor_dead, 1), the bias (V), the limit (V);
    0 for the encoder faults.
    """

    kind: str
    target: str
    start: float
    end: float = math.inf
    value: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        key = {"thrust_loss": "fraction", "voltage_bias": "bias_V", "amplifier_limit": "limit_V"}.get(self.kind)
        d: dict[str, Any] = {"kind": self.kind, "start_s": self.start}
        if self.kind in ("thrust_loss", "rotor_dead", "voltage_bias"):
            d["rotor"] = self.target
        elif self.kind in ("encoder_frozen", "encoder_dropout"):
            d["axis"] = self.target
        if key:
            d[key] = self.value
        if math.isfinite(self.end):
            d["end_s"] = self.end
        return d


@dataclass(frozen=True)
class Alarm:
    """One alarm of the health monitor: raised at ``time_s`` (s), of ``kind`` (:data:`ALARM_KINDS`) on ``axis``
    (:data:`ALARM_AXES`), with the ``value`` that tripped it (V, rad or the stop code; see the module)."""

    time_s: float
    kind: str
    axis: str
    value: float

    def as_dict(self) -> dict[str, Any]:
        return {"time_s": self.time_s, "kind": self.kind, "axis": self.axis, "value": self.value}


# ----- the scenario file's [[disturbances]] and [[faults]] (read by controllers.schema) --------------------------

_SECONDS = Number(ge=0.0, unit="s")
_LENGTH = Number(gt=0.0, unit="s")
_FREQUENCY = Number(gt=0.0, unit="Hz")


def _unit_vector(value: object) -> tuple[float, float, float]:
    """A direction: three finite numbers, not all zero, normalised."""
    items = list(value) if isinstance(value, list | tuple) else []
    numbers = [float(v) for v in items if isinstance(v, int | float) and not isinstance(v, bool)]
    norm = math.sqrt(sum(v * v for v in numbers)) if len(items) == len(numbers) == 3 else 0.0
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError("not a direction")
    x, y, z = (v / norm for v in numbers)
    return (x, y, z)


class _Shaped(Schema):
    """What every ``[[disturbances]]`` entry has: its kind, its shape in time and its size."""

    kind: str
    """``torque`` (on a joint's dof) or ``force`` (at a site)."""
    shape: Annotated[str, Choice(*DISTURBANCE_SHAPES)]
    """``step`` (to the end of the run), ``pulse`` or ``sinusoid``."""
    start_s: Annotated[float, _SECONDS]
    """When it starts, s (before the run's end)."""
    duration_s: Annotated[float, _LENGTH] | None = None
    """How long a pulse or sinusoid lasts, s (not for a step)."""
    amplitude: Annotated[float, Number(check=bool, valid="a finite non-zero number (N m for a torque, N for a force)")]
    """Its size: N m (torque) or N (force)."""
    frequency_hz: Annotated[float, _FREQUENCY] | None = None
    """A sinusoid's frequency, Hz (``amplitude sin(2 pi f (t - start))``; sinusoid only)."""

    @model_validator(mode="after")
    def _keys_of_the_shape(self) -> Self:
        needs = {"duration_s": self.shape != "step", "frequency_hz": self.shape == "sinusoid"}
        known = [k for k in type(self).model_fields if needs.get(k, True)]
        for (key, needed), rule in zip(needs.items(), (_LENGTH, _FREQUENCY), strict=True):
            given = key in self.model_fields_set
            if given and not needed:
                raise field_error(key, f" is not a known key here; valid: {', '.join(known)}")
            if needed and not given:
                raise field_error(key, f" is missing; valid: {rule.valid} for a {self.shape}")
        return self


class TorqueEntry(_Shaped):
    """A ``[[disturbances]]`` entry of kind ``torque``: on the joint ``axis`` (``qfrc_applied``)."""

    kind: Literal["torque"]
    """``torque``."""
    axis: Annotated[str, Choice(*AXES3)]
    """The joint it acts on."""


class ForceEntry(_Shaped):
    """A ``[[disturbances]]`` entry of kind ``force``: at ``site`` along ``direction`` (``xfrc_applied``)."""

    kind: Literal["force"]
    """``force``."""
    site: Annotated[str, Text("the name of a site of the model")]
    """The site it acts at (checked when the run is prepared)."""
    direction: Annotated[
        tuple[float, float, float], PlainValidator(_unit_vector), Valid("three finite numbers, not all zero")
    ] = (0.0, 0.0, 1.0)
    """Its direction in the world frame (normalised), 1."""


class _Timed(Schema):
    """What every ``[[faults]]`` entry has: its kind and when it acts."""

    kind: str
    """The fault (:data:`FAULT_KINDS`)."""
    start_s: Annotated[float, _SECONDS]
    """When it starts, s (before the run's end)."""
    end_s: Annotated[float, _SECONDS] | None = None
    """When it ends, s (after ``start_s``; default: at the end of the run)."""

    @model_validator(mode="after")
    def _ends_after_it_starts(self) -> Self:
        if self.end_s is not None and not self.end_s > self.start_s:
            raise field_error("end_s", f"={self.end_s!r} is not valid; valid: start_s ({self.start_s:g}) < end_s")
        return self


_Rotor = Annotated[str, Choice(*ROTORS)]
_Axis = Annotated[str, Choice(*AXES3)]


class ThrustLoss(_Timed):
    """``thrust_loss``: the rotor's thrust scaled by ``1 - fraction``."""

    kind: Literal["thrust_loss"]
    rotor: _Rotor
    """The rotor that loses thrust."""
    fraction: Annotated[float, Number(gt=0.0, le=1.0, valid="0 < fraction <= 1")]
    """The fraction of thrust lost, 1."""


class RotorDead(_Timed):
    """``rotor_dead``: the rotor gives no thrust."""

    kind: Literal["rotor_dead"]
    rotor: _Rotor
    """The dead rotor."""


class EncoderFrozen(_Timed):
    """``encoder_frozen``: the axis reads its last value before the fault."""

    kind: Literal["encoder_frozen"]
    axis: _Axis
    """The frozen encoder's axis."""


class EncoderDropout(_Timed):
    """``encoder_dropout``: the axis reads 0 rad."""

    kind: Literal["encoder_dropout"]
    axis: _Axis
    """The disconnected encoder's axis."""


class VoltageBias(_Timed):
    """``voltage_bias``: ``bias_V`` added to the rotor's voltage after the controller."""

    kind: Literal["voltage_bias"]
    rotor: _Rotor
    """The biased rotor."""
    bias_V: Annotated[float, Number(ge=-MAX_BIAS_V, le=MAX_BIAS_V, unit="V", valid=f"|bias_V| <= {MAX_BIAS_V:g}")]
    """The bias, V."""


class AmplifierLimit(_Timed):
    """``amplifier_limit``: the amplifier's limit becomes ``min(limit, limit_V)``."""

    kind: Literal["amplifier_limit"]
    limit_V: Annotated[float, Number(gt=0.0, unit="V", valid="limit_V > 0 (V)")]
    """The lower limit, V."""


DisturbanceEntry = Annotated[TorqueEntry | ForceEntry, Field(discriminator="kind")]
FaultEntry = Annotated[
    ThrustLoss | RotorDead | EncoderFrozen | EncoderDropout | VoltageBias | AmplifierLimit, Field(discriminator="kind")
]


class Events(Schema):
    """A scenario's ``[[disturbances]]`` and ``[[faults]]``, each starting before the run ends.

    The run's length is the document's ``duration_s`` (a scenario file, :class:`~heli_mj.sim.scenario`'s schema
    derives from this) or the validation context's ``duration_s`` (:func:`parse_events`).
    """

    disturbances: list[DisturbanceEntry] = Field(default_factory=list)
    """Torques and forces on the rig."""
    faults: list[FaultEntry] = Field(default_factory=list)
    """Rotor, encoder and amplifier faults."""

    @model_validator(mode="after")
    def _start_before_the_end(self, info: ValidationInfo) -> Self:
        duration = getattr(self, "duration_s", None) or (info.context or {})["duration_s"]
        for what, entries in (("disturbances", self.disturbances), ("faults", self.faults)):
            for i, entry in enumerate(entries):
                if not entry.start_s < duration:
                    raise field_error(
                        f"{what}[{i}].start_s",
                        f"={entry.start_s!r} is not valid; valid: 0 <= start_s < duration_s ({duration:g})",
                    )
        return self

    def records(self) -> tuple[tuple[Disturbance, ...], tuple[Fault, ...]]:
        """The entries as the kernel's records (:class:`Disturbance`, :class:`Fault`)."""
        disturbances = tuple(
            Disturbance(
                kind=d.kind,
                shape=d.shape,
                start=d.start_s,
                duration=d.duration_s or 0.0,
                amplitude=d.amplitude,
                frequency=d.frequency_hz or 0.0,
                axis=d.axis if isinstance(d, TorqueEntry) else "",
                site=d.site if isinstance(d, ForceEntry) else "",
                direction=d.direction if isinstance(d, ForceEntry) else (0.0, 0.0, 1.0),
            )
            for d in self.disturbances
        )
        faults = tuple(
            Fault(
                kind=f.kind,
                target=getattr(f, "rotor", "") or getattr(f, "axis", ""),
                start=f.start_s,
                end=math.inf if f.end_s is None else f.end_s,
                value=_FAULT_VALUE[f.kind](f),
            )
            for f in self.faults
        )
        return disturbances, faults


_FAULT_VALUE: dict[str, Callable[[Any], float]] = {
    "thrust_loss": lambda f: f.fraction,
    "rotor_dead": lambda f: 1.0,
    "encoder_frozen": lambda f: 0.0,
    "encoder_dropout": lambda f: 0.0,
    "voltage_bias": lambda f: f.bias_V,
    "amplifier_limit": lambda f: f.limit_V,
}


def parse_events(
    data: Mapping[str, Any], *, duration: float, source: str
) -> tuple[tuple[Disturbance, ...], tuple[Fault, ...]]:
    """A mapping's ``disturbances`` and ``faults`` (as a scenario file or :meth:`Disturbance.as_dict` give them).

    Parameters
    ----------
    data
        A mapping with the keys ``disturbances`` and ``faults`` (each optional; other keys ignored).
    duration
        The run's length, s: every entry starts before it.
    source
        How messages name where the data came from (``""``: nothing).

    Raises
    ------
    ScenarioError
        Naming the entry's key, its value and what is valid.
    """
    given = {k: data[k] for k in ("disturbances", "faults") if k in data}
    events = validate(Events, given, source=source, error=ScenarioError, context={"duration_s": duration})
    return events.records()


def _steps(t: float, h: float, n: int) -> int:
    """The first step index at or after ``t`` s (``n + 1`` for never)."""
    if not math.isfinite(t):
        return n + 1
    return min(math.ceil(t / h - 1e-9), n + 1)


#: Columns of the kernel's disturbance rows (float64, one row per disturbance).
D_KIND, D_INDEX, D_SHAPE, D_K0, D_K1, D_AMP, D_FREQ, D_DIR, D_SITE = 0, 1, 2, 3, 4, 5, 6, 7, 10
N_DCOL = 11
#: Columns of the kernel's fault rows (float64, one row per fault).
F_KIND, F_TARGET, F_K0, F_K1, F_VALUE = 0, 1, 2, 3, 4
N_FCOL = 5


def pack_disturbances(
    *, disturbances: tuple[Disturbance, ...], model: mujoco.MjModel, idx: Indices, n: int
) -> NDArray[np.float64]:
    """The kernel's ``(nd, 11)`` rows: 0 kind (0 torque, 1 force), 1 dof or body id, 2 shape (0 step,
    1 pulse, 2 sinusoid), 3-4 first and end step, 5 amplitude (N m or N), 6 frequency (Hz), 7-9 direction
    (world, unit), 10 site id.

    Raises
    ------
    InputError
        A torque on travel on the locked rig, or a site the model does not have (naming the valid ones).
    """
    h = float(model.opt.timestep)
    rows = np.zeros((len(disturbances), N_DCOL))
    for j, d in enumerate(disturbances):
        row = rows[j]
        row[D_SHAPE] = DISTURBANCE_SHAPES.index(d.shape)
        row[D_K0] = _steps(d.start, h, n)
        row[D_K1] = _steps(d.end, h, n)
        row[D_AMP] = d.amplitude
        row[D_FREQ] = d.frequency
        if d.kind == "torque":
            if d.axis not in idx.dof:
                raise InputError(
                    f"disturbances[{j}].axis={d.axis!r}: this rig has no {d.axis} joint; valid: {', '.join(idx.dof)}"
                )
            row[D_KIND] = 0
            row[D_INDEX] = idx.dof[d.axis]
        else:
            try:
                site = model.site(d.site)
            except KeyError:
                valid = ", ".join(model.site(s).name for s in range(model.nsite))
                raise InputError(
                    f"disturbances[{j}].site={d.site!r} is not a site of the model; valid: {valid}"
                ) from None
            row[D_KIND] = 1
            row[D_INDEX] = int(site.bodyid[0])
            row[D_DIR : D_DIR + 3] = d.direction
            row[D_SITE] = int(site.id)
    return rows


def pack_faults(*, faults: tuple[Fault, ...], h: float, n: int, joints: tuple[str, ...] = AXES3) -> NDArray[np.float64]:
    """The kernel's ``(nf, 5)`` rows: kind (:data:`FAULT_KINDS` code), target (rotor 0 front / 1 back, or
    axis 0-2), first and end step, value (fraction, V).

    ``joints`` are the rig's joints: an encoder fault on an axis it does not have (travel on the locked rig)
    is refused with :class:`~heli_mj.errors.InputError` naming the fault and the valid axes.
    """
    rows = np.zeros((len(faults), N_FCOL))
    for j, f in enumerate(faults):
        if f.kind in ("encoder_frozen", "encoder_dropout") and f.target not in joints:
            raise InputError(
                f"faults[{j}].axis={f.target!r}: this rig has no {f.target} joint (its encoder reads nothing); "
                f"valid: {', '.join(a for a in AXES3 if a in joints)}"
            )
        rows[j, F_KIND] = FAULT_KINDS.index(f.kind)
        rows[j, F_TARGET] = (ROTORS.index(f.target) if f.target in ROTORS else AXES3.index(f.target)) if f.target else 0
        rows[j, F_K0] = _steps(f.start, h, n)
        rows[j, F_K1] = _steps(f.end, h, n)
        rows[j, F_VALUE] = f.value
    return rows


def innovation_threshold(*, axis: str, quant: float, noise: float) -> float:
    """The innovation alarm's threshold on ``axis`` at rest, rad: ``max(INNOVATION_K sqrt(quant^2 / 12 + noise^2),
    INNOVATION_FLOOR[axis])`` (``quant`` the encoder step, rad, 0 if not quantised; ``noise`` the standard
    deviation, rad)."""
    if axis not in INNOVATION_FLOOR:
        raise InputError(f"axis={axis!r} is not valid; valid: {', '.join(INNOVATION_FLOOR)}")
    return max(INNOVATION_K * encoder_error_rms(step=quant, noise=noise), INNOVATION_FLOOR[axis])


def alarms_from_buffer(*, events: NDArray[np.float64], count: int) -> tuple[Alarm, ...]:
    """The kernel's ``(MAX_ALARMS, 4)`` event rows (time, kind code, axis code, value) as :class:`Alarm` records."""
    return tuple(
        Alarm(
            time_s=float(events[j, 0]),
            kind=ALARM_KINDS[int(events[j, 1])],
            axis=ALARM_AXES[int(events[j, 2])],
            value=float(events[j, 3]),
        )
        for j in range(min(count, events.shape[0]))
    )
