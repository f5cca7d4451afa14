"""How much memory a run's record takes, and the most a run or a sweep's chunk may take.

A closed-loop run records every physics step (:mod:`heli_mj.sim.kernel`): while it
derives its signals, the raw record (``qpos``, ``qvel``, ``act``, time), the
per-tick values (measurements, references, voltages, estimates) and the derived
signals of :data:`heli_mj.sim.setup.SIGNALS` are alive together. Measured with
``tracemalloc`` (peak over a 3 s run, NumPy's allocations included) that is 319
bytes per step for :func:`heli_mj.sim.simulate.simulate` (trajectory kept) and 269
bytes per step and simulation for :func:`heli_mj.sim.batch.simulate_batch` (8 runs);
:data:`RECORD_FLOATS_PER_STEP` rounds it up with a margin (``tests/test_validation.py``
checks that it still bounds the measured peak). A run of ``n`` steps of ``nsim``
simulations therefore needs about ``nsim x (n + 1) x floats x 8`` bytes, plus the
kept trajectory (``qpos``: one float per joint and step) where it is kept.

Callers check this *before* allocating anything (:func:`check_record`) and refuse
with :class:`~heli_mj.errors.InputError` naming the value and the limit, rather
than let NumPy or MuJoCo fail (or the kernel kill the process) part way.

The other size is a count of plants: a sweep's points, ``tune``'s linear-screen grid, its
sample, its heat maps' grid and ``--validate``'s grid and random points are each at most
:data:`MAX_POINTS` (:func:`check_count`), checked from the counts before any point is built.
Every entry that allocates applies these two checks and no other limit:
:func:`heli_mj.sim.batch.simulate_resolved` (every closed-loop run: ``simulate``,
``simulate_batch``, a sweep's chunk, tune's batches) bounds the records it keeps,
:func:`heli_mj.sim.sweep.sweep` bounds its points and each chunk's records, and
:mod:`heli_mj.tune` its grids and samples (its nonlinear batches flown in pieces that fit,
:func:`pieces`).
"""

from __future__ import annotations

import math

from heli_mj.errors import InputError

__all__ = [
    "MAX_POINTS",
    "MAX_RECORD_BYTES",
    "MAX_REPLAY_S",
    "RECORD_FLOATS_PER_STEP",
    "check_count",
    "check_record",
    "check_replay",
    "largest_nsim",
    "pieces",
    "record_bytes",
]

#: The longest recorded run an identification replays, s (the longest closed-loop run,
#: :data:`heli_mj.sim.setup.MAX_DURATION`: an hour of 1 ms steps is 3.6 million physics steps per replay).
MAX_REPLAY_S = 3600.0
#: Floats the fit keeps per sample and fitted value (the residuals of roll and pitch and their Jacobian's columns).
_FIT_FLOATS_PER_SAMPLE = 2
#: The most plants one study flies or screens (a sweep's points, a tune grid's or sample's points).
MAX_POINTS = 100_000

#: The most memory one run's record (or one sweep chunk's records together) may take, bytes (4 GiB).
#: A one-hour run (:data:`heli_mj.sim.setup.MAX_DURATION`) of one simulation fits (about 1.4 GB).
MAX_RECORD_BYTES = 4 * 1024**3
#: Recorded floats per physics step and simulation, trajectory excluded (measured peak, rounded up).
RECORD_FLOATS_PER_STEP = 45
_FLOAT_BYTES = 8


def record_bytes(*, duration: float, timestep: float, nsim: int = 1, qpos_floats: int = 0) -> int:
    """Bytes of the record of ``nsim`` runs of ``duration`` s at ``timestep`` s per step.

    Parameters
    ----------
    duration
        Run length, s.
    timestep
        Physics timestep, s (the model's, 0.001).
    nsim
        Simulations recorded together (a batch, a sweep chunk).
    qpos_floats
        Floats per step of a kept ``(n + 1, nq)`` trajectory: the model's ``nq`` (one per joint) where each run's
        trajectory is kept too, 0 where it is not.
    """
    steps = round(duration / timestep) + 1
    floats = RECORD_FLOATS_PER_STEP + int(qpos_floats)
    return int(nsim) * steps * floats * _FLOAT_BYTES


def largest_nsim(*, duration: float, timestep: float, qpos_floats: int = 0) -> int:
    """The most simulations of ``duration`` s whose records fit in :data:`MAX_RECORD_BYTES` (0 if none)."""
    return MAX_RECORD_BYTES // record_bytes(duration=duration, timestep=timestep, nsim=1, qpos_floats=qpos_floats)


def check_record(*, duration: float, timestep: float, nsim: int = 1, qpos_floats: int = 0, what: str) -> None:
    """Raise :class:`~heli_mj.errors.InputError` if the record would exceed :data:`MAX_RECORD_BYTES`.

    ``what`` names the value to change (e.g. ``"chunk_size=3000"``); the message gives the
    estimate, the limit and the largest count that fits.
    """
    need = record_bytes(duration=duration, timestep=timestep, nsim=nsim, qpos_floats=qpos_floats)
    if need <= MAX_RECORD_BYTES:
        return
    fit = largest_nsim(duration=duration, timestep=timestep, qpos_floats=qpos_floats)
    advice = (
        f"at most {fit} simulation(s) of {duration:g} s fit"
        if fit >= 1
        else f"even one run of {duration:g} s does not fit; shorten the duration"
    )
    raise InputError(
        f"{what}: {nsim} simulation(s) of {duration:g} s ({math.ceil(duration / timestep)} steps each) would record "
        f"about {need / 2**30:.3g} GiB, more than the {MAX_RECORD_BYTES / 2**30:g} GiB limit; {advice}"
    )


def check_count(*, count: int, what: str) -> int:
    """``count`` if it is at most :data:`MAX_POINTS`, else :class:`~heli_mj.errors.InputError`.

    ``what`` names the value to change and how the count follows from it (``"--map-grid 1000: a 1000 x
    1000 grid"``); the message gives the count and the limit.
    """
    if count > MAX_POINTS:
        raise InputError(f"{what} of {count} points is more than the {MAX_POINTS} points a study may fly or screen")
    return count


def pieces(*, n: int, duration: float, timestep: float) -> list[range]:
    """``range(n)`` cut into consecutive pieces whose runs' records each fit in :data:`MAX_RECORD_BYTES`.

    For a caller that flies ``n`` runs of ``duration`` s and keeps only what it computes from each
    (``tune``'s batches): its memory stays within the limit however many points it flies.
    ``InputError`` if not even one run fits.
    """
    check_record(duration=duration, timestep=timestep, nsim=1, what=f"duration={duration:g} s")
    size = largest_nsim(duration=duration, timestep=timestep)
    return [range(lo, min(lo + size, n)) for lo in range(0, n, size)]


def check_replay(*, samples: int, dt: float, unknowns: int, what: str) -> None:
    """Raise :class:`~heli_mj.errors.InputError` if an identification's replay is beyond the budget.

    A fit (:func:`heli_mj.plant.identify.identify`) replays the run open loop for every residual
    evaluation: ``samples x dt`` s of physics, at most :data:`MAX_REPLAY_S`; its least-squares arrays
    (residuals and Jacobian, ``2 x samples x (unknowns + 1)`` floats, and a few copies of them the solver
    makes) at most :data:`MAX_RECORD_BYTES`. ``what`` names the run (``"run file x.csv"``).
    """
    span = samples * dt
    if not span <= MAX_REPLAY_S:
        raise InputError(
            f"{what}: {samples} samples {dt:g} s apart span {span:g} s, longer than the {MAX_REPLAY_S:g} s a replay "
            f"may last (is time_s in seconds?)"
        )
    need = 4 * _FIT_FLOATS_PER_SAMPLE * samples * (unknowns + 1) * _FLOAT_BYTES
    if need > MAX_RECORD_BYTES:
        raise InputError(
            f"{what}: {samples} samples fitting {unknowns} unknown(s) would take about {need / 2**30:.3g} GiB, "
            f"more than the {MAX_RECORD_BYTES / 2**30:g} GiB limit; resample the run"
        )
